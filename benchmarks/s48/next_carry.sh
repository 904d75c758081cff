# Issue 5, session 48 (~560 s on an H100), after session 47's lax.cond form ran 2.6x slower on an H200: metrics_every 64 with
# metrics_mode "lazy" (one copy of the update; the 64th update's unreduced metric arrays carried out of each chunk's
# loop and reduced after it) on a GPU. (1) P1 at N = 2048 in one process under the command-buffer flags: the
# state_metrics64lazy row first (its compile cold: P4, the figure the trial mode failed at 50.8 s),
# the default state row (the pair), brax SAC. (2) with the time left, the update loop's steady
# call and HLO at N = 1024 for default, metrics64 (trial) and metrics64+lazy (kernels per update).
. benchmarks/device_setup.sh
N=${N:-2048}
timeout ${LIMIT:-420} python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state_metrics64lazy,state --parts gpim,sac \
  --time-budget-s $(( ${LIMIT:-420} - 30 )) --out $OUT/p1_lazy_$N.json > $OUT/p1_lazy_$N.txt 2>&1
echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_lazy_$N.txt
left=$(( 570 - $(date +%s) + s ))
if [ $left -gt 60 ]; then
  XLA_FLAGS="$GPU_XLA_FLAGS" timeout $left python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
    --update-variants default,metrics64+lazy,metrics64 --calls 2 --out $OUT/sv_lazy.json --hlo-dir $OUT/hlo > $OUT/sv_lazy.txt 2>&1
  echo "sv rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_lazy.txt
fi
