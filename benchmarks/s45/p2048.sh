# Issue 5, session 45, call 4 (~345 s on an H100; run inline then, the same command): N = 2048, one
# process under the command-buffer flags: GPIM's state-goal row first (its compile cold, P4), the
# image-goal row (P2), raw MJX stepping, brax SAC (P1, P2) and the low-UTD row (P3).
. benchmarks/device_setup.sh
timeout 570 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state,image --parts gpim,raw,p3,sac \
  --time-budget-s 420 --out $OUT/p2048.json > $OUT/p2048.txt 2>&1
echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P2|P3|P4" $OUT/p2048.txt
