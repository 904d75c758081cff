# Issue 5 (P4, P1): lockstep_layout "flat" (session 38) against the default "nested", the
# state-goal train call at N (default 128; UTD 0.5), one process each (compile caches stay apart),
# on one GPU, one after the other: compile (lower + XLA) and steady call. ~150 s at N = 128.
. benchmarks/device_setup.sh
N=${N:-128}
for m in state_flat state; do
  timeout 100 python3 -m benchmarks.gpu --envs $N --goal-modes $m --parts gpim --time-budget-s 90 \
    --out $OUT/flat_${N}_$m.json > $OUT/flat_${N}_$m.txt 2>&1
  echo "== $m rc=$?"; grep "gpim_$m" $OUT/flat_${N}_$m.txt | tail -n 1
done
echo "total $(( $(date +%s)-s )) s"
