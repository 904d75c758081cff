# Issue 5, prepared in session 52 for the next GPU session (carry [".whl"]; bash
# ../shared/tools/device-wheels.sh && bash benchmarks/trim_wheels.sh first). Session 52 left P1 at
# 2048 on the bar (1.496; session 50: 1.502) and P4 at 1024 0.2 s over (30.2 s) on its host.
#   PART=p1_2048 bash benchmarks/s52/next_gpu.sh  # ~420 s: P1 + P4 at 2048 again (the spread), and
#       metrics_every 256 beside the default (200 trial readings per call instead of 800)
#   PART=p4 bash benchmarks/s52/next_gpu.sh       # ~180 s: three cold compiles of the 1024 state row, one process each
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
case ${PART:-p1_2048} in
  p1_2048) timeout 560 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state,state_metrics256 \
             --parts gpim,sac --time-budget-s 300 --out $OUT/p1_2048.json > $OUT/p1_2048.txt 2>&1
           echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_2048.txt;;
  p4) for i in 1 2 3; do
        timeout 170 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes state --parts gpim \
          --gpim-calls 1 --time-budget-s 60 --out $OUT/p4_1024_$i.json > $OUT/p4_1024_$i.txt 2>&1
        echo "i=$i rc=$? $(( $(date +%s)-s )) s"; grep -E "P4" $OUT/p4_1024_$i.txt
      done;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
