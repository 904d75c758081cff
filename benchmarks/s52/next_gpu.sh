# Issue 5, prepared in session 52 for the next GPU session (carry [".whl"]; bash
# ../shared/tools/device-wheels.sh && bash benchmarks/trim_wheels.sh first). Session 52 left P1 at
# 2048 on the bar (1.496; session 50: 1.502) and P4 at 1024 0.2 s over (30.2 s) on its host.
#   PART=p1_2048 bash benchmarks/s52/next_gpu.sh  # ~420 s: P1 + P4 at 2048 again (the spread), and
#       metrics_every 256 beside the default (200 trial readings per call instead of 800)
#   PART=dm bash benchmarks/s52/next_gpu.sh       # ~250 s: the same state row and brax SAC at 2048 with XLA's GPU dot
#       merger off (--xla_gpu_dot_merger_threshold_mb=0), one process; compare with p1_2048's rows
#   PART=p4 bash benchmarks/s52/next_gpu.sh       # ~180 s: three cold compiles of the 1024 state row, one process each
# Why dm: in session 48's GPU HLO of the update loop (N = 1024, metrics_every 64;
# benchmarks/s48/call2_carry/hlo/hlo_metrics64_1024.txt.gz, read with python -m benchmarks.hlo_census
# --envs 1024 --updates 25600 --override metrics_every=64 --hlo-in ... --chain) XLA's dot merger
# joined the actor's forward on obs and on next_obs (the same weights) into one [2, 1024, 256] GEMM,
# and the critic's on the replay action and on the actor's action likewise. The bias add then runs
# as its own kernel that splits the rows again (loop_add_fusion.13: two slices plus adds), so each
# merged layer is two kernels on the update's longest chain (25 kernels). Unmerged, each GEMM may take
# its bias add as a fused epilogue (in that whole HLO 11 of the 51 GEMM fusion computations fuse an add, 21 a
# concatenate), or may not; whether the update gets faster on the GPU is what dm measures.
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
case ${PART:-p1_2048} in
  p1_2048) timeout 560 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state,state_metrics256 \
             --parts gpim,sac --time-budget-s 300 --out $OUT/p1_2048.json > $OUT/p1_2048.txt 2>&1
           echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_2048.txt;;
  dm) XLA_FLAGS=--xla_gpu_dot_merger_threshold_mb=0 timeout 400 python3 -m benchmarks.gpu --xla-defaults --envs 2048 \
        --goal-modes state --parts gpim,sac --time-budget-s 150 --out $OUT/dm_2048.json > $OUT/dm_2048.txt 2>&1
      echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4|xla_flags" $OUT/dm_2048.txt;;
  p4) for i in 1 2 3; do
        timeout 170 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes state --parts gpim \
          --gpim-calls 1 --time-budget-s 60 --out $OUT/p4_1024_$i.json > $OUT/p4_1024_$i.txt 2>&1
        echo "i=$i rc=$? $(( $(date +%s)-s )) s"; grep -E "P4" $OUT/p4_1024_$i.txt
      done;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
