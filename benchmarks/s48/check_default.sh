# Issue 5, session 48 call 4 (~200 s): the GPU default after session 48 (the halfcheetah GPU
# preset's metrics_every 64; --xla-defaults now appends --xla_gpu_autotune_max_solutions=4) at
# N = 2048: the state row first (its compile cold: P4), then state_metrics1 (every update's own
# metrics, the default before). GPIM rows only: no brax SAC, so no P1 (see next_p1.sh).
. benchmarks/device_setup.sh
N=${N:-2048}
echo "GPU_XLA_FLAGS=$GPU_XLA_FLAGS"
timeout ${LIMIT:-200} python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state,state_metrics1 --parts gpim \
  --time-budget-s $(( ${LIMIT:-200} - 20 )) --out $OUT/default_$N.json > $OUT/default_$N.txt 2>&1
echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P4|xla" $OUT/default_$N.txt
python3 - $OUT/default_$N.json <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); print("xla_flags:", r["device"].get("xla_flags"))
for k, v in r["rows"].items(): print(k, v.get("config", {}).get("metrics_every") if isinstance(v.get("config"), dict) else "")
PY
