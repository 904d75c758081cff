# session 38 (issue 5, P4): the state-goal train call at N = 128 (UTD 0.5, P1's row), one process
# per XLA_FLAGS setting on the same GPU, one after the other: Triton GEMM fusions off (cuBLAS for
# every matmul, so no Triton tile autotuning), then the default for the pair.
. benchmarks/device_setup.sh
for t in notriton default; do
  case $t in notriton) F="--xla_gpu_enable_triton_gemm=false";; default) F="";; esac
  XLA_FLAGS="$F" timeout 75 python3 -m benchmarks.gpu --envs 128 --goal-modes state --parts gpim --time-budget-s 70 \
    --out $OUT/p4_128_$t.json > $OUT/p4_128_$t.txt 2>&1
  echo "== $t rc=$? '$F'"; grep "gpim_state" $OUT/p4_128_$t.txt | tail -n 1
done
echo "total $(( $(date +%s)-s )) s"
