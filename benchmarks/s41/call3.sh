# Issue 5, session 41, call 3 (~420 s): P1 at N = 1024 and 2048, one process per N, GPIM and brax
# SAC both under the command-buffer flags python -m gpim_jax sets on a GPU (benchmarks.gpu
# --xla-defaults), GPIM's state-goal row first (its compile cold: P4). LIMIT (default 250 s per N,
# so that two N fit one 600 s call) is too short for brax SAC at 2048 on an H200 (session 45): run
# NS=2048 LIMIT=560 alone there.
. benchmarks/device_setup.sh
for N in ${NS:-1024 2048}; do
  timeout ${LIMIT:-250} python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state --parts gpim,sac \
    --time-budget-s $(( ${LIMIT:-250} - 30 )) --out $OUT/p1flags_$N.json > $OUT/p1flags_$N.txt 2>&1
  echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1flags_$N.txt
done
