# Issue 5, session 53's GPU calls (run at d9dee56; since e4bacd1 the GPU default includes B's flag,
# so A below is B there) (carry [".whl"]; the wheels from ../shared/tools/device-wheels.sh,
# trimmed by benchmarks/trim_wheels.sh). Session 52 left P1 at 2048 on the bar (1.496; steady call
# 8.128 s where 8.106 s passes). In session 48's GPU HLO every GEMM of the update loop is a Triton
# fusion (51 __triton_nested_gemm_fusion, no cuBLAS call), and XLA's dot merger joins the two actor
# forwards (obs, next_obs) and the critic's two first layers into [2, N, 256] GEMMs whose bias add
# then runs as its own kernel on the update's longest chain.
#   PART=screen: the 2048 state row alone, one process per XLA setting (each on top of the GPU
#     default flags), in the order A B C D A B; three calls each (two steady readings):
#       A  the GPU default
#       B  + --xla_gpu_dot_merger_threshold_mb=0 (no dot merger)
#       C  + --xla_gpu_enable_triton_gemm=false --xla_gpu_enable_cublaslt=true (cuBLASLt GEMMs with
#            bias/ReLU epilogues instead of Triton's)
#       D  B and C together
#   PART=p1 X="flags": P1 and P4 at 2048 (state row first, then state_metrics256, then brax SAC),
#     every row under the GPU default plus X
#   PART=p4: three cold compiles of the 1024 state row, one process each (X as for p1)
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
declare -A V=([A]="" [B]="--xla_gpu_dot_merger_threshold_mb=0"
  [C]="--xla_gpu_enable_triton_gemm=false --xla_gpu_enable_cublaslt=true"
  [D]="--xla_gpu_dot_merger_threshold_mb=0 --xla_gpu_enable_triton_gemm=false --xla_gpu_enable_cublaslt=true")
case ${PART:-screen} in
  screen) n=0; for v in ${ORDER:-A B C D A B}; do n=$((n+1))
            XLA_FLAGS="${V[$v]}" timeout 100 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state \
              --parts gpim --gpim-calls 3 --time-budget-s 90 --out $OUT/screen_${n}_$v.json > $OUT/screen_${n}_$v.txt 2>&1
            echo "$n $v rc=$? $(( $(date +%s)-s )) s: $(grep -E '^\| 2048 \| gpim_state' $OUT/screen_${n}_$v.txt)"
          done;;
  p1) XLA_FLAGS="$X" timeout 580 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state,state_metrics256 \
        --parts gpim,sac --time-budget-s 300 --out $OUT/p1_2048.json > $OUT/p1_2048.txt 2>&1
      echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_2048.txt;;
  p4) for i in 1 2 3; do
        XLA_FLAGS="$X" timeout 170 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes state --parts gpim \
          --gpim-calls 1 --time-budget-s 60 --out $OUT/p4_1024_$i.json > $OUT/p4_1024_$i.txt 2>&1
        echo "i=$i rc=$? $(( $(date +%s)-s )) s"; grep -E "P4" $OUT/p4_1024_$i.txt
      done;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
