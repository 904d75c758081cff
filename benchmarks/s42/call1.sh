# Issue 5, session 42, call 1 (~560 s; from main since session 42, or the branch parallel-default it came from, where sac.parallel_update
# and parallel_disc are the defaults): (1) the CLI's CUDA-plugin check; (2) N = 1024 steady train
# call, one process under the command-buffer flags: seq (the sequential order) against default
# (the parallel order); (3) learning with the parallel order: halfcheetah GPU preset (session 37's
# command), seed 0, 5.12M env steps, GPIM alone as python -m gpim_jax runs it, then metric II
# against random on its 50 π_μ goal trajectories (before, sequential: seed 0 0.00835).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.config import GPIMConfig as C; c = C(); assert c.sac.parallel_update and c.parallel_disc, 'the parallel order is not the default here'" || exit 1
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
FLAGS="$(python3 -c 'from gpim_jax.xla_flags import GPU_FLAGS; print(" ".join(GPU_FLAGS))' 2>/dev/null | tail -n 1)"  # the last line: importing gpim_jax prints mujoco's warp notes to stdout
XLA_FLAGS="$FLAGS" timeout 110 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants seq,default --calls 2 --out $OUT/sv_flags.json > $OUT/sv_flags.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_flags.txt
E=halfcheetah; N=5120000; SEED=${SEED:-0}; R=learn_seed$SEED; mkdir -p $OUT/$R/$E
timeout 290 python3 -m gpim_jax train --env $E --run-dir $OUT/$R/$E/gpim --total-env-steps $N --seed $SEED \
  --theta-hindsight 0.25 --disc.time-input > $OUT/$R/train.log 2>&1
echo "train rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/$R/train.log | tail -n 2
timeout 130 python3 -m experiments.mujoco --env $E --out $OUT/$R/$E --no-html --eval-only \
  --overrides "{\"total_env_steps\": $N}" > $OUT/$R/eval.log 2>&1
echo "eval rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/$R/eval.log | tail -n 6
rm -rf $OUT/$R/$E/gpim/checkpoints; tar czf $OUT/$R.tgz -C $OUT $R && rm -rf $OUT/$R
