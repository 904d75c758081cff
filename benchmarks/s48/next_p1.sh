# Issue 5, prepared in session 48, not yet run (~420 s per N on an H100/H200): P1 and P4 with the
# GPU default of session 48 (the halfcheetah GPU preset's metrics_every 64; --xla-defaults adds
# --xla_gpu_autotune_max_solutions=4 to the command-buffer flags). One process per N: the state
# row first (its compile cold: P4), state_metrics1 (the default before session 48) beside it,
# then brax SAC (all under the same flags). NS="2048" (default), "1024" or "128"; LIMIT s per N.
# With IMAGE=1 the image row (P2) runs after the state rows; EXTRA=state_metrics256 (say) adds rows.
. benchmarks/device_setup.sh
for N in ${NS:-2048}; do
  modes=state,state_metrics1; [ "${IMAGE:-0}" = 1 ] && modes=$modes,image; [ -n "${EXTRA:-}" ] && modes=$modes,$EXTRA
  timeout ${LIMIT:-420} python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes $modes --parts gpim,sac \
    --time-budget-s $(( ${LIMIT:-420} - 30 )) --out $OUT/p1_$N.json > $OUT/p1_$N.txt 2>&1
  echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P2|P4" $OUT/p1_$N.txt
done
