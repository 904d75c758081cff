# session 28 call 1 (issue 5), ~580 s: a device profile of the state-goal train call at N = 1024
# with 512 updates (where an update's time goes), the update loop at N = 1024 with unroll 1 and 2
# (one process), then P1 at N = 128 at HEAD (nested lockstep rollout, state goals), one process.
# mujoco_studio's wheel left out of .whl (64 MiB carry limit).
. benchmarks/device_setup.sh
timeout 150 python3 -m benchmarks.profile_step --envs 1024 --updates 512 --out $OUT/prof1024 --top 70 > $OUT/prof1024.txt 2>&1
echo "profile rc=$? $(( $(date +%s)-s )) s"
grep -v -i "warn\|warp\|settotalmass" $OUT/prof1024.txt | head -n 90
timeout 130 python3 -m benchmarks.step_variants --parts update --update-envs 1024 --update-variants default,unroll2 \
  --out $OUT/sv_update.json > $OUT/sv_update.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"
grep -E "^update|rror" $OUT/sv_update.txt | tail -n 6
left=$(( 575 - ($(date +%s)-s) )); echo "bench: $left s left"
timeout $left python3 -m benchmarks.gpu --envs 128 --goal-modes state --parts raw,sac,gpim --time-budget-s $(( left - 40 )) \
  --out $OUT/results_128.json > $OUT/bench128.txt 2>&1
grep -v -i "warn\|settotalmass" $OUT/bench128.txt | tail -n 22
echo "total $(( $(date +%s)-s )) s"
