# Issue 5, session 42, call 1 (~560 s; from main since session 42, or the branch parallel-default it came from, where sac.parallel_update
# and parallel_disc are the defaults): (1) the CLI's CUDA-plugin check; (2) N = 1024 steady train
# call, one process under the command-buffer flags: seq (the sequential order) against default
# (the parallel order); (3) learning with the parallel order: halfcheetah GPU preset (session 37's
# command), seed 0, 5.12M env steps, GPIM alone as python -m gpim_jax runs it, then metric II
# against random on its 50 π_μ goal trajectories (before, sequential: seed 0 0.00835).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
XLA_FLAGS="$GPU_XLA_FLAGS" timeout 110 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants seq,default --calls 2 --out $OUT/sv_flags.json > $OUT/sv_flags.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_flags.txt
# (3): benchmarks/s41/next_learn.sh with this call's shorter limits (it installs the wheels again: ~3 s)
TRAIN_S=290 EVAL_S=130 . benchmarks/s41/next_learn.sh
