# Issue 5, prepared in session 40, not yet run (~500 s): (1) that the CLI's flag detection finds
# the GPU machine's CUDA plugin; (2) P1 at N = 2048, then 128, every row of the process (GPIM and
# brax SAC) under the flags python -m gpim_jax sets (benchmarks.gpu --xla-defaults).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
for N in 2048 128; do
  timeout 270 python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state --parts gpim,sac \
    --time-budget-s 240 --out $OUT/p1flags_$N.json > $OUT/p1flags_$N.txt 2>&1
  echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1flags_$N.txt
done
