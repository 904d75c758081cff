# Issue 5, prepared in session 40, not yet run (~150 s).
. benchmarks/device_setup.sh
# The update's steps made independent of each other (sac.parallel_update + parallel_disc,
# default off: a different update, its learning not measured) against the default, N = 1024,
# one process, under the same flags: if it is much faster, its learning is the next thing to measure.
XLA_FLAGS="$GPU_XLA_FLAGS" timeout 150 \
  python3 -m benchmarks.step_variants --parts update --update-envs 1024 --update-variants default,parallel \
  --calls 2 --out $OUT/sv_parallel.json > $OUT/sv_parallel.txt 2>&1
echo "parallel rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_parallel.txt
