# session 28 call 2 (issue 5), the short form of call1.sh for a ~1,000 s device budget (~400 s):
# P1 at N = 128 at HEAD (nested lockstep rollout, state goals), one process; then, in the time
# left, the device profile of the state-goal train call at N = 1024 with 512 updates.
. benchmarks/device_setup.sh
timeout 330 python3 -m benchmarks.gpu --envs 128 --goal-modes state --parts raw,sac,gpim --time-budget-s 290 \
  --out $OUT/results_128.json > $OUT/bench128.txt 2>&1
grep -v -i "warn\|settotalmass" $OUT/bench128.txt | tail -n 22
left=$(( 400 - ($(date +%s)-s) )); echo "profile: $left s left"
[ $left -gt 60 ] && timeout $left python3 -m benchmarks.profile_step --envs 1024 --updates 512 --out $OUT/prof1024 --top 70 > $OUT/prof1024.txt 2>&1
echo "profile rc=$? $(( $(date +%s)-s )) s"
grep -v -i "warn\|warp\|settotalmass" $OUT/prof1024.txt | head -n 90
echo "total $(( $(date +%s)-s )) s"
