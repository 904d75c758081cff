# Issue 5, session 57's GPU calls (carry [".whl"]): P4 with JAX's RngBitGenerator PRNGs. Each row
# is benchmarks/s56/rows.sh's `row` (the 2048 state row alone in its own process, cold compile,
# 2 train calls, a CPU probe before it). Results: benchmarks/s57/README.md.
#   A  the GPU default (threefry2x32 keys: 19,748 lowered ops, 4,976 of them threefry's)
#   U  JAX_DEFAULT_PRNG_IMPL=unsafe_rbg: every draw, split and fold_in as XLA's RngBitGenerator
#      (14,578 lowered ops, none threefry's; `python -m benchmarks.lowered_size` under the same
#      variable, this repo's CPU)
#   R  JAX_DEFAULT_PRNG_IMPL=rbg: draws as RngBitGenerator, splits and fold_in still threefry
#      (17,258 ops, 2,506 threefry's)
#   UL U + lockstep_layout "flat" (goal mode state_flat)
# PART=p4ab: see below (prepared, not run).
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
. benchmarks/s56/rows.sh; export s
JAX_DEFAULT_PRNG_IMPL=unsafe_rbg python3 -c "import jax; print('impl', jax.config.jax_default_prng_impl, jax.random.PRNGKey(0).shape)"
case ${PART:-screen} in
  screen)
    ( timeout 500 bash -c '. benchmarks/s56/rows.sh
      row 1_A state 2048
      row 2_U state 2048 JAX_DEFAULT_PRNG_IMPL=unsafe_rbg
      row 3_R state 2048 JAX_DEFAULT_PRNG_IMPL=rbg
      row 4_A state 2048
      row 5_U state 2048 JAX_DEFAULT_PRNG_IMPL=unsafe_rbg
      row 6_UL state_flat 2048 JAX_DEFAULT_PRNG_IMPL=unsafe_rbg' )
    tar czf $OUT/screen.tgz -C $OUT $(cd $OUT && ls *.json *.txt) && (cd $OUT && rm -f *.json *.txt);;
  p4ab)  # prepared for the next session (not run in session 57): the default (state) against the
          # flat layout (state_flat) at 2048, alternating, each row cold in its own process with a
          # CPU probe before it (python -m benchmarks.p4_cold), ~70 s a row on an H100
    timeout 540 python3 -m benchmarks.p4_cold --envs 2048 --goal-modes state,state_flat --repeat 3 \
      --out $OUT/p4ab.json -- --xla-defaults;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
