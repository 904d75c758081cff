# Issue 5, session 41, call 2 (~420 s): learning, halfcheetah GPU preset (session 37's command:
# --disc.time-input, GPIM's --theta-hindsight 0.25), seed 0, 5.12M env steps, two GPIM runs side
# by side on the one GPU (each ~45% of its memory), both as python -m gpim_jax runs them (with the
# command-buffer flags; stacked critic): the default update and parallel (--sac.parallel-update
# --parallel-disc). Then metric II of each against a random policy on its own 50 π_μ goal
# trajectories (experiments.mujoco --eval-only). Before: 0.00835 (seed 0, session 37, H100).
. benchmarks/device_setup.sh
E=halfcheetah; N=5120000
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.45
for v in default parallel; do
  mkdir -p $OUT/$v/$E
  [ $v = parallel ] && X="--sac.parallel-update --parallel-disc" || X=""
  timeout 380 python3 -m gpim_jax train --env $E --run-dir $OUT/$v/$E/gpim --total-env-steps $N \
    --theta-hindsight 0.25 --disc.time-input $X > $OUT/$v/train.log 2>&1 &
done
wait
echo "training: $(( $(date +%s)-s )) s"
for v in default parallel; do  # both evals at once too (still ~45% of the memory each)
  (grep -v -i "warn\|warp" $OUT/$v/train.log | tail -n 2
   timeout 170 python3 -m experiments.mujoco --env $E --out $OUT/$v/$E --no-html --eval-only \
     --overrides "{\"total_env_steps\": $N}" > $OUT/$v/eval.log 2>&1
   rc=$?; rm -rf $OUT/$v/$E/gpim/checkpoints; echo "$v eval rc=$rc $(( $(date +%s)-s )) s") &
done
wait
for v in default parallel; do
  echo "== $v"; grep -v -i "warn\|warp" $OUT/$v/eval.log | tail -n 6
  tar czf $OUT/$v.tgz -C $OUT $v && rm -rf $OUT/$v  # few files come back per call: one archive each
done
echo "total $(( $(date +%s)-s )) s"
