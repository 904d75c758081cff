# Issue 5, session 45 (~300 s): P1 and P2 at N = 128 with the code of session 44 (sac.wide_first on),
# one process under the command-buffer flags: GPIM's state-goal row first (its compile cold, P4),
# then the image-goal row, raw MJX stepping and brax SAC.
. benchmarks/device_setup.sh
timeout 560 python3 -m benchmarks.gpu --xla-defaults --envs 128 --goal-modes state,image --parts gpim,raw,sac \
  --time-budget-s 500 --out $OUT/p128.json > $OUT/p128.txt 2>&1
echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P2|P4" $OUT/p128.txt
