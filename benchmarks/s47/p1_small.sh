# Issue 5, session 47: P1 at N = 1024 (NS="1024 128" for both sizes, one process each) with
# metrics_every = 64 (goal mode state_metrics64) under the command-buffer flags: the
# state_metrics64 row first (its compile cold: P4), the default state row beside it (the pair),
# then brax SAC. Run in session 47 as `NS=1024 LIMIT=300 bash benchmarks/s47/p1_small.sh` (call 2):
# 300 s was too short there (brax SAC's row, started at 133 s, had not finished), so LIMIT is
# now 420 s per N by default (~400 s for N = 1024 on that H100).
. benchmarks/device_setup.sh
for N in ${NS:-1024}; do
  timeout ${LIMIT:-420} python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state_metrics64,state --parts gpim,sac \
    --time-budget-s $(( ${LIMIT:-420} - 30 )) --out $OUT/p1_metrics64_$N.json > $OUT/p1_metrics64_$N.txt 2>&1
  echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_metrics64_$N.txt
done
