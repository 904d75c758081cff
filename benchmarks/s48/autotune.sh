# Issue 5, session 48 call 3 (~450 s on an H100/H200): can XLA's autotuner settings bring
# metrics_every 64 (trial update; P1 1.636 at N = 2048 in session 47, but its cold compile 50.8 s
# fails P4 <= 30 s) under 30 s without losing its speed? One process per setting, so each
# first row's compile is cold, all under the command-buffer flags (--xla-defaults appends them):
#   A: --xla_gpu_autotune_max_solutions=4 (metrics64 first, then default state);
#   B: --xla_gpu_autotune_level=0 (metrics64 only);  C: no extra flag (metrics64 only: the reference);
#   D: brax SAC at the same N (no GPIM flags), for P1 by `python -m benchmarks.gpu --combine`.
. benchmarks/device_setup.sh
N=${N:-2048}
one() {  # one process: name, XLA_FLAGS, goal modes, parts, limit s
  XLA_FLAGS="$2" timeout $5 python3 -m benchmarks.gpu --xla-defaults --envs $N --goal-modes $3 --parts $4 \
    --time-budget-s $(( $5 - 20 )) --out $OUT/$1_$N.json > $OUT/$1_$N.txt 2>&1
  echo "$1 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \|" $OUT/$1_$N.txt
}
one A_maxsol4 "--xla_gpu_autotune_max_solutions=4" state_metrics64,state gpim 170
one B_level0 "--xla_gpu_autotune_level=0" state_metrics64 gpim 95
one C_ref "" state_metrics64 gpim 110
XLA_FLAGS= timeout 175 python3 -m benchmarks.gpu --envs $N --parts sac --time-budget-s 160 --out $OUT/D_sac_$N.json > $OUT/D_sac_$N.txt 2>&1
echo "D rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \|" $OUT/D_sac_$N.txt
