# Issue 5, session 55's GPU calls (carry [".whl"]: the wheels of ../shared/tools/device-wheels.sh,
# trimmed by benchmarks/trim_wheels.sh). Fire each call right after the last (30 s idle release).
# They ran at f0ca245, whose GPU default had the threefry kernel on; each call set
# JAX_THREEFRY_GPU_KERNEL_LOWERING=0 where it needed the default without it (the default now).
# Results: benchmarks/s55/README.md.
#   PART=tf    (~440 s) JAX's threefry kernel (jax_threefry_gpu_kernel_lowering): first a check on
#              this GPU that the kernel draws the same numbers as JAX's unrolled lowering, then the
#              state row alone, one process per setting, cold compile each: N = 2048 in the order
#              A T A T (3 calls each), then N = 128 A T.
#                A  the GPU default (JAX's unrolled threefry)
#                T  the GPU default + JAX_THREEFRY_GPU_KERNEL_LOWERING=1 (the kernel)
#   PART=p1    (~480 s) P1 and P4 at 2048 with the GPU default (state row cold, then brax SAC in
#              the same process), then brax SAC alone with no settings of ours (XLA's and JAX's
#              defaults: brax as its users run it), and P1 against that one too
#   SEED=2 PART=learn (~270 s) the learning check's seed 2 (session 41's script, the GPU default)
#   PART=fa    (~190 s) the 2048 state row with XLA's timers, one process each: A the GPU default,
#              F the same + --xla_gpu_experimental_enable_fusion_autotuner=false (no autotuning of
#              the tile sizes of XLA's Triton block-level fusions); prints config-assigner's time
#              and how many candidate modules it compiled (its fusion-dispatch-pipeline runs)
#   PART=gemms (~100 s, not yet run) which GEMM fusions XLA autotunes, and the search per fusion: the
#              2048 state row with --xla_gpu_dump_autotune_logs_to (every candidate config tried,
#              per fusion) and --xla_gpu_dump_autotune_results_to (the config chosen per fusion);
#              both files come back gzipped. The logs' format has not been seen here yet: count
#              the fusions and the candidates per fusion from it once it comes back
#   PART=timers (~170 s) XLA's pass timers of the 2048 state row's cold compile, one process each:
#              the GPU default, then the same with --xla_gpu_autotune_level=0
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
row() {  # tag N calls [env...]: the state row alone in its own process
  local tag=$1 n=$2 calls=$3; shift 3
  env "$@" timeout 120 python3 -m benchmarks.gpu --xla-defaults --envs $n --goal-modes state --parts gpim \
    --gpim-calls $calls --time-budget-s 90 --out $OUT/tf_$tag.json > $OUT/tf_$tag.txt 2>&1
  echo "$tag rc=$? $(( $(date +%s)-s )) s: $(grep -E "^\| $n \| gpim_state" $OUT/tf_$tag.txt)"
}
case ${PART:-tf} in
  tf) python3 benchmarks/s55/threefry_check.py 2>&1 | grep -v -i "warp\|warn" | tail -n 5
      row 1_A_2048 2048 3
      row 2_T_2048 2048 3 JAX_THREEFRY_GPU_KERNEL_LOWERING=1
      row 3_A_2048 2048 3
      row 4_T_2048 2048 3 JAX_THREEFRY_GPU_KERNEL_LOWERING=1
      row 5_A_128 128 3
      row 6_T_128 128 3 JAX_THREEFRY_GPU_KERNEL_LOWERING=1;;
  p1) timeout 300 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state --parts gpim,sac \
        --time-budget-s 200 --out $OUT/p1_2048.json > $OUT/p1_2048.txt 2>&1
      echo "default rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| 2048 \||P1|P4" $OUT/p1_2048.txt
      GPIM_XLA_DEFAULTS=0 timeout 240 python3 -m benchmarks.gpu --envs 2048 --parts sac \
        --time-budget-s 180 --out $OUT/brax_plain.json > $OUT/brax_plain.txt 2>&1
      echo "plain rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| 2048 \|" $OUT/brax_plain.txt
      python3 -m benchmarks.gpu --combine $OUT/p1_2048.json:gpim_state/2048 $OUT/brax_plain.json:brax_sac/2048 \
        --out $OUT/p1_vs_plain.json 2>&1 | grep -E "^\| 2048|P1";;
  fa) for v in A F; do X=; [ $v = F ] && X=--xla_gpu_experimental_enable_fusion_autotuner=false
        XLA_FLAGS="$X" TF_CPP_MIN_LOG_LEVEL=0 TF_CPP_VMODULE=gpu_compiler=1,hlo_pass_pipeline=1 timeout 120 \
          python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state --parts gpim --gpim-calls 2 \
          --time-budget-s 90 --out $OUT/fa_$v.json > $OUT/fa_$v.log 2>&1
        echo "$v rc=$? $(( $(date +%s)-s )) s: $(grep -E '^\| 2048 \| gpim_state' $OUT/fa_$v.log)"
        grep -E "RunHloPasses for jit_call|RunBackend for jit_call" $OUT/fa_$v.log | sed 's/^.*\] //; s/(cumulative.*//'
        awk '/HLO pass: config-assigner time/{c=$0} /RunHloPasses for jit_call/{print c; exit}' $OUT/fa_$v.log | sed 's/^.*HLO pass: //; s/(cumulative.*//'
        echo "candidate compiles (the train call's): $(awk '/RunHloPasses for jit_init/{a=1} a && /fusion-dispatch-pipeline/{n++} /RunHloPasses for jit_call/{print n+0; exit}' $OUT/fa_$v.log)"
        grep -E "RunHloPasses|RunBackend|HLO pass: |^\| 2048 \|" $OUT/fa_$v.log | sed 's/^.*\] //' | grep -vE "time: [0-9.]+ us |time: [0-9](\.[0-9]+)? ms " | gzip -9 > $OUT/fa_${v}_passes.txt.gz; rm -f $OUT/fa_$v.log
      done;;
  gemms) XLA_FLAGS="--xla_gpu_dump_autotune_logs_to=$OUT/gemm_logs.txt --xla_gpu_dump_autotune_results_to=$OUT/gemm_results.txt" \
          timeout 120 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state --parts gpim --gpim-calls 2 \
          --time-budget-s 90 --out $OUT/gemms.json > $OUT/gemms.txt 2>&1
        echo "rc=$? $(( $(date +%s)-s )) s: $(grep -E '^\| 2048 \| gpim_state' $OUT/gemms.txt)"
        ls -la $OUT; gzip -f $OUT/gemm_logs.txt $OUT/gemm_results.txt;;
  timers) for v in default at0; do X=; [ $v = at0 ] && X=--xla_gpu_autotune_level=0
            XLA_FLAGS="$X" TF_CPP_MIN_LOG_LEVEL=0 TF_CPP_VMODULE=gpu_compiler=1,hlo_pass_pipeline=1 timeout 150 \
              python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state --parts gpim --gpim-calls 2 \
              --time-budget-s 90 --out $OUT/timers_$v.json > $OUT/timers_$v.log 2>&1
            echo "$v rc=$? $(( $(date +%s)-s )) s: $(grep -E '^\| 2048 \| gpim_state' $OUT/timers_$v.log)"
            grep -E "RunHloPasses for jit_call|RunBackend for jit_call" $OUT/timers_$v.log | sed 's/^.*\] //' | head -4
            grep -E "HLO pass: .* time: ([0-9.]+ s|[1-9][0-9][0-9] ms)" $OUT/timers_$v.log | sed 's/^.*HLO pass: //; s/(cumulative.*//' | head -30
            gzip -f $OUT/timers_$v.log
          done;;
  learn) TRAIN_S=320 EVAL_S=140 . benchmarks/s41/next_learn.sh;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
