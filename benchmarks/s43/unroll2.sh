# Issue 5, session 43 (its call 6; ~420 s): P1 at N = 1024 for the default update loop and for
# update_unroll = 2 (two updates per trip: one while-loop trip, i.e. one CUDA-graph conditional
# step, per two updates; session 40 measured it only without the command-buffer flags), GPIM rows
# and brax SAC in one process, all under the flags, the default GPIM row first (P4: cold).
. benchmarks/device_setup.sh
timeout 400 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes state,state_unroll2 --parts gpim,sac \
  --time-budget-s 330 --out $OUT/p1_unroll_1024.json > $OUT/p1_unroll_1024.txt 2>&1
echo "rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_unroll_1024.txt
# (Session 43 ran it with a 265 s limit and a 290 s call: brax SAC's row, which started at 100 s, was cut.)
