# Issue 5, session 40: brax SAC with no XLA flags (as brax ships) at N = 1024, then GPIM's
# state-goal row with the command-buffer flags at N = 2048 and brax SAC with no flags at 2048;
# one process per row (XLA flags hold for a whole process), one machine.
. benchmarks/device_setup.sh
F="--xla_gpu_command_buffer_scheduling_mode=CONCURRENT --xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL"
XLA_FLAGS= timeout 165 python3 -m benchmarks.gpu --envs 1024 --goal-modes state --parts sac --out $OUT/sac1024.json > $OUT/sac1024.txt 2>&1
echo "sac1024 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \|" $OUT/sac1024.txt
XLA_FLAGS="$F" timeout 80 python3 -m benchmarks.gpu --envs 2048 --goal-modes state --parts gpim --out $OUT/gpim2048.json > $OUT/gpim2048.txt 2>&1
echo "gpim2048 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \|" $OUT/gpim2048.txt
XLA_FLAGS= timeout 150 python3 -m benchmarks.gpu --envs 2048 --goal-modes state --parts sac --out $OUT/sac2048.json > $OUT/sac2048.txt 2>&1
echo "sac2048 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \|" $OUT/sac2048.txt
