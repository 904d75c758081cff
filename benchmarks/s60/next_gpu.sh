# Issue 5, session 60's GPU calls (carry [".whl"]): P4 with XLA compile options set per program of
# the split train call (SplitTrainCall's rollout_options / learn_options, benchmarks.gpu's
# --rollout-options / --learn-options), each row alone in its own process (a cold compile), a CPU
# probe before it, under --xla-defaults (the GPU default: split call, fusion autotuner off), XLA's
# per-program compile timers on (TF_CPP_VMODULE=gpu_compiler=1).
#   D    the GPU default
#   Ra0  the rollout's program with xla_gpu_autotune_level 0 (no GEMM autotuning there)
#   Rtg  the rollout's program with xla_gpu_enable_triton_gemm off (its GEMMs on cuBLAS)
# PART=screen (~540 s): D Ra0 Rtg D Ra0 Rtg at 2048 state
#   A    the rollout's program on cuBLAS without autotuning (both of the above)
# PART=call2 (~500 s): D and A at 2048 state with XLA's per-pass timers (hlo_pass_pipeline=1;
#   benchmarks/s60/passes.py sums them per program), then D Ra0 A D at 128 image (s59's slowest row)
# PART=call3 (~540 s): A's P4 rows, cold: state 2048, image 128, state 1024, image 1024; A with
#   the learn program's GEMM autotuner at 2 candidates (xla_gpu_autotune_max_solutions 2) at 2048
#   state; then P3 under A in one process (raw MJX and the low-UTD row at 2048)
# PART=rows: rows given as ROWS="tag mode n 'rollout_json' 'learn_json';..." (typed per call)
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
. benchmarks/s56/rows.sh; export s
export TF_CPP_MIN_LOG_LEVEL=0 TF_CPP_VMODULE=gpu_compiler=1
A0='{"xla_gpu_autotune_level": 0}'
TG='{"xla_gpu_enable_triton_gemm": false}'
AA='{"xla_gpu_enable_triton_gemm": false, "xla_gpu_autotune_level": 0}'
orow() {  # orow TAG MODE N ROLLOUT_JSON LEARN_JSON: one GPIM row alone in its own process
  local tag=$1 mode=$2 n=$3 ro=${4:-'{}'} lo=${5:-'{}'}
  local probe; probe=$(cpu_probe)
  timeout 130 python3 -m benchmarks.gpu --xla-defaults --envs $n --goal-modes $mode --parts gpim \
    --gpim-calls 2 --time-budget-s 100 --rollout-options "$ro" --learn-options "$lo" \
    --out $OUT/${tag}.json > $OUT/${tag}.txt 2>&1
  echo "$tag rc=$? $(( $(date +%s)-s )) s, $probe: $(grep -E "^\| $n \| gpim_" $OUT/${tag}.txt | cut -d'|' -f2-6)"
  grep -E "(RunHloPasses|RunBackend) for jit_(rollout_phase|learn_phase) " $OUT/${tag}.txt \
    | sed 's/^.*GpuCompiler::/  /; s/(cumulative.*//'
}
pack() {  # every row's log as its last 25 lines + the gzipped log, and all files in one $OUT/$1.tgz
  for f in $OUT/*.txt; do tail -n 25 $f > ${f%.txt}.tail; gzip -f $f; done
  tar czf $OUT/$1.tgz -C $OUT $(cd $OUT && ls *.json *.tail *.txt.gz) && (cd $OUT && rm -f *.json *.tail *.txt.gz)
}
case ${PART:-screen} in
  screen)
    orow 1_D state 2048; orow 2_Ra0 state 2048 "$A0"; orow 3_Rtg state 2048 "$TG"
    orow 4_D state 2048; orow 5_Ra0 state 2048 "$A0"; orow 6_Rtg state 2048 "$TG"
    pack screen;;
  call2)
    TF_CPP_VMODULE=gpu_compiler=1,hlo_pass_pipeline=1 orow P_D state 2048
    python3 benchmarks/s60/passes.py $OUT/P_D.txt --top 10
    TF_CPP_VMODULE=gpu_compiler=1,hlo_pass_pipeline=1 orow P_A state 2048 "$AA"
    python3 benchmarks/s60/passes.py $OUT/P_A.txt --top 10
    orow I_D image 128; orow I_Ra0 image 128 "$A0"; orow I_A image 128 "$AA"; orow I_D2 image 128
    pack call2;;
  call3)
    orow G_A_s2048 state 2048 "$AA"; orow G_A_i128 image 128 "$AA"; orow G_A_s1024 state 1024 "$AA"
    orow G_A_i1024 image 1024 "$AA"; orow G_AL2_s2048 state 2048 "$AA" '{"xla_gpu_autotune_max_solutions": 2}'
    unset TF_CPP_VMODULE
    timeout 150 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --parts raw,p3 --time-budget-s 130 \
      --rollout-options "$AA" --out $OUT/P3_A.json > $OUT/P3_A.txt 2>&1
    echo "P3_A rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| (2048|P3)" $OUT/P3_A.txt
    pack call3;;
  rows)
    IFS=';' read -ra R <<< "$ROWS"
    for r in "${R[@]}"; do eval "orow $r"; done
    pack rows;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
