# Issue 5, prepared in session 41, not yet run (~470 s): learning with the parallel update order,
# from the branch parallel-default (sac.parallel_update and parallel_disc on by default there):
# halfcheetah GPU preset (session 37's command: --disc.time-input, --theta-hindsight 0.25),
# SEED (default 0), 5.12M env steps, GPIM alone on the GPU as python -m gpim_jax runs it
# (command-buffer flags, stacked critic, parallel order); then metric II against a random policy
# on its 50 π_μ goal trajectories. Before (sequential order): seed 0 0.00835 (session 37, H100),
# seeds 0–2 0.0080 ± 0.0030.
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.config import GPIMConfig as C; c = C(); assert c.sac.parallel_update and c.parallel_disc, 'the parallel order is not the default here'" || exit 1
E=halfcheetah; N=5120000; SEED=${SEED:-0}; R=learn_seed$SEED; mkdir -p $OUT/$R/$E
timeout ${TRAIN_S:-320} python3 -m gpim_jax train --env $E --run-dir $OUT/$R/$E/gpim --total-env-steps $N --seed $SEED \
  --theta-hindsight 0.25 --disc.time-input > $OUT/$R/train.log 2>&1
echo "train rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/$R/train.log | tail -n 2
# the training run without its checkpoints, in case the call ends during the eval (session 54: seed 2)
tar czf $OUT/${R}_train.tgz --exclude=checkpoints -C $OUT $R
timeout ${EVAL_S:-150} python3 -m experiments.mujoco --env $E --out $OUT/$R/$E --no-html --eval-only \
  --overrides "{\"total_env_steps\": $N}" > $OUT/$R/eval.log 2>&1
echo "eval rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/$R/eval.log | tail -n 6
rm -rf $OUT/$R/$E/gpim/checkpoints; tar czf $OUT/$R.tgz -C $OUT $R && rm -rf $OUT/$R $OUT/${R}_train.tgz
