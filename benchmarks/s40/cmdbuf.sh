# Issue 5, session 40: the N = 1024 train call (this session's code) under XLA command-buffer
# settings, one process each (XLA flags hold for a whole process), steady call = the 2nd call.
# CONCURRENT: XLA builds each CUDA graph as a DAG of its kernels' data dependencies, so
# independent kernels (the optimizer's per-leaf updates, q_φ's step beside the SAC step) may run
# at once; WHILE/CONDITIONAL put the update loop itself into a graph.
. benchmarks/device_setup.sh
T="FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL"
i=0
for f in "" "--xla_gpu_command_buffer_scheduling_mode=CONCURRENT" \
         "--xla_gpu_command_buffer_scheduling_mode=CONCURRENT --xla_gpu_enable_command_buffer=$T" \
         "--xla_gpu_enable_command_buffer=$T"; do
  i=$((i+1))
  XLA_FLAGS="$f" timeout ${PROC_S:-100} python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
    --update-variants default --calls 2 --out $OUT/cb$i.json > $OUT/cb$i.txt 2>&1
  echo "[$i] rc=$? $(( $(date +%s)-s )) s  XLA_FLAGS='$f'"
  grep -v -i "warn\|warp\|settotalmass" $OUT/cb$i.txt | grep -E "update |Error|error" | tail -n 2
done
