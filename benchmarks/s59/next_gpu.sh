# Issue 5, session 59's GPU calls (carry [".whl"]): P4 with the split train call
# (gpim_jax/split_call.py: Steps I-II and Step III as two programs, the second compiled on its own
# thread while the first is lowered and compiled), against the one-program call, each row alone in
# its own process (a cold compile), a CPU probe before it, under --xla-defaults, XLA's compile
# timers on (TF_CPP_VMODULE=gpu_compiler=1: RunHloPasses / RunBackend per program).
#   M  the one-program train call (make_train_call), the GPU default
#   S  M's step as two programs (benchmarks.gpu --split-call)
# PART=screen (~520 s): M S S M at 2048 state, then S M at 128 image (s57's slowest row)
# PART=screen2 (~520 s): the split call compiling the rollout first (S2), with F
#   (--xla_gpu_experimental_enable_fusion_autotuner=false: the MJX step's block-level fusions are
#   not autotuned) and with the flat lockstep layout (state_flat: faster to trace and lower), and M
# PART=grid4  (~290 s): call 4, four S2F rows (typed inline then): image 128, state 1024, state 128,
#   image 1024
# PART=grid   (~560 s): python -m benchmarks.p4_cold over 128/1024/2048 x state/image, the new
#   GPU default (the split call is benchmarks.gpu's default since session 59, F is in its flags)
# PART=flat   (not run, ~520 s): the new default against it with the flat lockstep layout, paired
#   (call 2's one flat row compiled in 26.4 s with a ~5% longer call), and an M row for the host
# PART=n128 / n1024 / n2048: P1-P3 of the new default (benchmarks/s52/one_machine.sh, not run)
# PART=p1     P1-P3 at 2048 with the split call and F (benchmarks.gpu, one process)
case ${PART:-screen} in n128|n1024|n2048) exec bash benchmarks/s52/one_machine.sh;; esac  # (its own setup)
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
. benchmarks/s56/rows.sh; export s
srow() {  # srow TAG MODE N [benchmarks.gpu args...]: one GPIM row alone in its own process
  local tag=$1 mode=$2 n=$3; shift 3
  local probe; probe=$(cpu_probe)
  timeout 130 python3 -m benchmarks.gpu --xla-defaults --envs $n --goal-modes $mode --parts gpim \
    --gpim-calls 2 --time-budget-s 100 --out $OUT/${tag}.json "$@" > $OUT/${tag}.txt 2>&1
  echo "$tag rc=$? $(( $(date +%s)-s )) s, $probe: $(grep -E "^\| $n \| gpim_" $OUT/${tag}.txt | cut -d'|' -f2-6)"
  grep -E "(RunHloPasses|RunBackend) for jit_(call|rollout_phase|learn_phase) " $OUT/${tag}.txt \
    | sed 's/^.*GpuCompiler::/  /; s/(cumulative.*//'
}
pack() {  # every row's log as its last 25 lines + the gzipped log, and all files in one $OUT/$1.tgz
  for f in $OUT/*.txt; do tail -n 25 $f > ${f%.txt}.tail; gzip -f $f; done
  tar czf $OUT/$1.tgz -C $OUT $(cd $OUT && ls *.json *.tail *.txt.gz) && (cd $OUT && rm -f *.json *.tail *.txt.gz)
}
export TF_CPP_MIN_LOG_LEVEL=0 TF_CPP_VMODULE=gpu_compiler=1
case ${PART:-screen} in
  screen)
    ( timeout 540 bash -c ". benchmarks/s56/rows.sh; $(declare -f srow)
      srow 1_M state 2048; srow 2_S state 2048 --split-call; srow 3_S state 2048 --split-call
      srow 4_M state 2048; srow 5_S image 128 --split-call; srow 6_M image 128" )
    pack screen;;
  screen2)
    F=--xla_gpu_experimental_enable_fusion_autotuner=false
    ( timeout 545 bash -c ". benchmarks/s56/rows.sh; $(declare -f srow)
      srow 7_S2 state 2048 --split-call; XLA_FLAGS=$F srow 8_S2F state 2048 --split-call
      srow 9_S2flat state_flat 2048 --split-call; XLA_FLAGS=$F srow 10_S2F state 2048 --split-call
      srow 11_M state 2048; srow 12_S2 state 2048 --split-call" )
    pack screen2;;
  grid4)
    F=--xla_gpu_experimental_enable_fusion_autotuner=false
    ( timeout 300 bash -c ". benchmarks/s56/rows.sh; $(declare -f srow)
      XLA_FLAGS=$F srow 13_S2F image 128 --split-call; XLA_FLAGS=$F srow 14_S2F state 1024 --split-call
      XLA_FLAGS=$F srow 15_S2F state 128 --split-call; XLA_FLAGS=$F srow 16_S2F image 1024 --split-call" )
    pack grid4;;
  flat)
    ( timeout 545 bash -c ". benchmarks/s56/rows.sh; $(declare -f srow)
      srow 17_D state 2048; srow 18_Dflat state_flat 2048; srow 19_Dflat state_flat 2048
      srow 20_D state 2048; srow 21_M state 2048 --no-split-call; srow 22_Dflat image_flat 128" )
    pack flat;;
  grid)
    unset TF_CPP_VMODULE
    timeout 560 python3 -m benchmarks.p4_cold --envs 128,1024,2048 --goal-modes state,image \
      --out $OUT/p4_grid.json --row-timeout-s 150 -- --xla-defaults --time-budget-s 100;;
  p1)
    unset TF_CPP_VMODULE
    XLA_FLAGS=--xla_gpu_experimental_enable_fusion_autotuner=false \
      timeout 560 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --split-call --goal-modes state,image \
      --time-budget-s 480 --out $OUT/p1_2048.json > $OUT/p1_2048.txt 2>&1
    grep -E "^\| |P[1-4]" $OUT/p1_2048.txt; pack p1;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
