# Issue 5, session 41 (~330 s; run from the branch where sac.parallel_update and parallel_disc are
# the defaults): (1) the CLI's flag detection on the GPU machine; (2) N = 1024 steady train call,
# one process under the command-buffer flags: seq (the sequential order) against default (parallel);
# (3) P1 at N = 2048, GPIM (parallel) and brax SAC both under the flags (benchmarks.gpu --xla-defaults).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
XLA_FLAGS="$GPU_XLA_FLAGS" timeout 120 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants seq,default --calls 2 --out $OUT/sv_flags.json > $OUT/sv_flags.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_flags.txt
N=2048
timeout 250 python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state --parts gpim,sac \
  --time-budget-s 220 --out $OUT/p1flags_$N.json > $OUT/p1flags_$N.txt 2>&1
echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1flags_$N.txt
