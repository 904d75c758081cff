# Issue 5, prepared in session 49, not yet run (~420 s on an H100/H200): N = 2048 with the GPU default of session 48
# (halfcheetah GPU preset's metrics_every 64; --xla-defaults adds --xla_gpu_autotune_max_solutions=4
# to the command-buffer flags), one process: the state row first (its compile cold: P4),
# state_metrics1 (the default before session 48) beside it, the image row (P2), raw MJX stepping,
# brax SAC (P1, P2) and the low-UTD row (P3).
. benchmarks/device_setup.sh
timeout ${LIMIT:-560} python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state,state_metrics1,image \
  --parts gpim,raw,p3,sac --raw-backends mjx --time-budget-s $(( ${LIMIT:-560} - 140 )) \
  --out $OUT/all2048.json > $OUT/all2048.txt 2>&1
echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P2|P3|P4" $OUT/all2048.txt
