# Issue 5, session 41, call 1 (~300 s): (1) that python -m gpim_jax's flag detection finds the GPU
# machine's CUDA plugin; (2) N = 1024 steady train call, one process under the command-buffer
# flags (XLA_FLAGS): default, parallel (sac.parallel_update + parallel_disc),
# parallel+unroll2; (3) a second process with no XLA_FLAGS: the same flags given to the train
# call's compile as its options (cmdopts).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
FLAGS="$(python3 -c 'from gpim_jax.xla_flags import GPU_FLAGS; print(" ".join(GPU_FLAGS))')"
XLA_FLAGS="$FLAGS" timeout 200 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants default,parallel,parallel+unroll2 --calls 2 --out $OUT/sv_flags.json > $OUT/sv_flags.txt 2>&1
echo "flags rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_flags.txt
timeout 90 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants cmdopts --calls 2 --out $OUT/sv_opts.json > $OUT/sv_opts.txt 2>&1
echo "opts rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_opts.txt
