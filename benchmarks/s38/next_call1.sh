# Next GPU call for issue 5 (~560 s), prepared in session 38 (not yet run):
# 1. where the N = 1024 train call's device time goes (profile_step, 512 updates; it was cut
#    at 81 s and at 100 s before: give it 230 s);
# 2. P1 at N = 1024 at HEAD (state goals; brax SAC's row in the same process; session 22 had
#    1.254 before session 23's nested rollout);
# 3. in the time left, the Triton-GEMM-off pair at N = 128 (benchmarks/s38/p4_notriton.sh).
. benchmarks/device_setup.sh
timeout 230 python3 -m benchmarks.profile_step --envs 1024 --updates 512 --out $OUT/prof1024 --top 60 > $OUT/prof1024.txt 2>&1
echo "profile rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass" $OUT/prof1024.txt | head -n 70
timeout 300 python3 -m benchmarks.gpu --envs 1024 --goal-modes state --parts raw,sac,gpim --raw-backends mjx --time-budget-s 280 \
  --out $OUT/results_1024.json > $OUT/bench1024.txt 2>&1
grep -v -i "warn\|settotalmass" $OUT/bench1024.txt | tail -n 14
echo "total $(( $(date +%s)-s )) s"
