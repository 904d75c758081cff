# Issue 5, prepared in session 45, not yet run (~330 s on an H100): P1 at N = 2048 (the size still
# short on host 2) with metrics_every = 64 (goal mode state_metrics64: the update loop's metrics read
# once per 64 updates instead of from every update; the same learning), first in its process (its
# compile cold: P4, which the extra forward copy may lengthen), then the default state row (the
# pair) and brax SAC, one process under the command-buffer flags. For its kernels per update at
# N = 1024 (default against metrics64, with the HLO): V=metrics64 bash benchmarks/s44/pair.sh.
. benchmarks/device_setup.sh
N=${N:-2048}
timeout 570 python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes state_metrics64,state --parts gpim,sac \
  --time-budget-s 500 --out $OUT/p1_metrics64_$N.json > $OUT/p1_metrics64_$N.txt 2>&1
echo "N=$N rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_metrics64_$N.txt
