# Issue 5, session 56's GPU calls (carry [".whl"]). Fire each call right after the last (30 s idle
# release). Results: benchmarks/s56/README.md (python benchmarks/s56/summarize.py prints its tables
# from the files the calls brought back). The device returns at most 8 files per call: parts after
# `screen` tar theirs. Each row is ~60-80 s on an H100; `pairs` (8 rows) ran past the 600 s limit.
#   PART=screen (~520 s) P4 levers, the 2048 state row alone, one process per row, cold compile each,
#              2 train calls (the first a warm-up), in the order A L S G X A D:
#                A  the GPU default (code after session 55's draws change: 19,748 lowered ops)
#                L  + lockstep_layout "flat" (goal mode state_flat: the [2, B] env step as one vmap
#                   over 2B; traces 0.7 s faster on this repo's CPU; session 39: 6.2 s faster compile
#                   and an 18% slower call at N = 128, never measured at 2048)
#                S  + --xla_gpu_enable_split_k_autotuning=false (no split-K GEMM candidates): this
#                   jaxlib (0.11.2) aborts on it, "Unknown flag in XLA_FLAGS" (call 1: rc 1)
#                G  + --xla_gpu_gemm_rewrite_size_threshold=1000 (MJX's batched 9x46 / 9x6 products
#                   stay elemental dots, fused, instead of autotuned GEMMs; the MLPs' are far larger)
#                X  L + S + G
#                D  A with XLA's autotune logs and results dumped (gzipped): the GEMM fusions and
#                   candidates per fusion
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
row() {  # tag mode N [env...]: one row alone in its own process
  local tag=$1 mode=$2 n=$3; shift 3
  env "$@" timeout 130 python3 -m benchmarks.gpu --xla-defaults --envs $n --goal-modes $mode --parts gpim \
    --gpim-calls 2 --time-budget-s 100 --out $OUT/${tag}.json > $OUT/${tag}.txt 2>&1
  echo "$tag rc=$? $(( $(date +%s)-s )) s: $(grep -E "^\| $n \| gpim_" $OUT/${tag}.txt)"
}
SK=--xla_gpu_enable_split_k_autotuning=false
GT=--xla_gpu_gemm_rewrite_size_threshold=1000
case ${PART:-screen} in
  screen)
    row 1_A state 2048
    row 2_L state_flat 2048
    row 3_S state 2048 XLA_FLAGS="$SK"
    row 4_G state 2048 XLA_FLAGS="$GT"
    row 5_X state_flat 2048 XLA_FLAGS="$SK $GT"
    row 6_A state 2048
    row 7_D state 2048 XLA_FLAGS="--xla_gpu_dump_autotune_logs_to=$OUT/gemm_logs.txt --xla_gpu_dump_autotune_results_to=$OUT/gemm_results.txt"
    gzip -f $OUT/gemm_logs.txt $OUT/gemm_results.txt; ls -la $OUT | tail -n 4;;
    # (the device returns at most 8 files: 6_A's and 7_D's files and the dumps did not come back)
  pairs)  # call 2: A against G and G + L, interleaved (call 1's A took 33.6 s first and 27.6 s sixth),
          # G2 with the threshold at 2000 (the updates' K = 2 first layers too)
    ( row 1_A state 2048
      row 2_G state 2048 XLA_FLAGS="$GT"
      row 3_GL state_flat 2048 XLA_FLAGS="$GT"
      row 4_A state 2048
      row 5_G2 state 2048 XLA_FLAGS="--xla_gpu_gemm_rewrite_size_threshold=2000"
      row 6_G state 2048 XLA_FLAGS="$GT"
      row 7_GL state_flat 2048 XLA_FLAGS="$GT"
      row 8_A state 2048 )
    tar czf $OUT/pairs.tgz -C $OUT $(cd $OUT && ls *.json *.txt) && rm -f $OUT/*.json $OUT/*.txt;;
  dump)  # call 3: the autotune dump, then L against A again; a fixed Python loop before each row
          # times the host's CPU (call 2: A's compile went 44.5 s -> 31.6 s on one machine)
    ( timeout 470 bash -c '. benchmarks/s56/rows.sh
      row 1_D state 2048 XLA_FLAGS="--xla_gpu_dump_autotune_logs_to=$OUT/gemm_logs.txt --xla_gpu_dump_autotune_results_to=$OUT/gemm_results.txt"
      row 2_L state_flat 2048
      row 3_A state 2048
      row 4_L state_flat 2048
      row 5_A state 2048' )
    gzip -f $OUT/gemm_logs.txt $OUT/gemm_results.txt
    tar czf $OUT/dump.tgz -C $OUT $(cd $OUT && ls *.json *.txt *.gz) && (cd $OUT && rm -f *.json *.txt *.gz);;
  backends)  # call 4: XLA's autotuner without the cuBLASLt backends. Call 3's dump: 48 GEMM fusions
          # timed 493 Triton and 343 CUBLASLT_FISSION candidates, and Triton won all 48 (no cuBLAS
          # backend won anything), so B should pick the same kernels with a third fewer candidates
    . benchmarks/s56/rows.sh
    B="--xla_gpu_experimental_autotune_backends=TRITON,CUBLAS,BLOCK_LEVEL_EMITTER,NATIVE_EMITTER"
    row 1_B state 2048 XLA_FLAGS="$B"
    row 2_A state 2048
    row 3_B state 2048 XLA_FLAGS="$B"
    row 4_A state 2048;;
    # (this XLA rejects CUBLAS there: "Illegal value for --xla_gpu_experimental_autotune_backends
    # 'CUBLAS'", so rows 1 and 3 exited at once; call 5 ran the list without it)
  backends2)  # call 5 (run inline as the same two steps, on call 4's machine): the flag's parse, then B once
    . benchmarks/s56/rows.sh
    B="--xla_gpu_experimental_autotune_backends=TRITON,BLOCK_LEVEL_EMITTER,NATIVE_EMITTER"
    XLA_FLAGS="$B" timeout 20 python3 -c "import jax; print(jax.devices())" 2>&1 | grep -i "illegal\|cuda\|Device" | head -3
    row 5_B state 2048 XLA_FLAGS="$B";;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
