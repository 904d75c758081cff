# Issue 5, session 40: the train call at N = 1024 (UTD 0.5, state goals) with this session's two
# changes (the twin critic's heads stacked; the update loop's metrics packed into one vector per
# update) against session 39's code (runs/s40_head: gpim_jax, envs and benchmarks of c38642c,
# `git archive c38642c gpim_jax envs benchmarks`), one process each, steady calls; then the census.
. benchmarks/device_setup.sh
(cd runs/s40_head && PYTHONPATH=/tmp/site:$PWD timeout 150 python3 -m benchmarks.step_variants --parts update \
  --update-envs 1024 --update-variants default --calls 3 --out $OUT/sv_old.json > $OUT/sv_old.txt 2>&1)
echo "old rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass" $OUT/sv_old.txt | tail -n 3
timeout 200 python3 -m benchmarks.step_variants --parts update --update-envs 1024 --update-variants default,twin \
  --calls 3 --out $OUT/sv_new.json > $OUT/sv_new.txt 2>&1
echo "new rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass" $OUT/sv_new.txt | tail -n 4
timeout 100 python3 -m benchmarks.hlo_census --envs 1024 --updates 2560 --out $OUT/census_new.json > $OUT/census_new.txt 2>&1
echo "census rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass\|  loop while" $OUT/census_new.txt | head -n 20
