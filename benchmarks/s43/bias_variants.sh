# Issue 5, session 43 (its call 5; ~420 s): the GEMM bias (1) N = 1024 steady train call, one process
# under the command-buffer flags: default against fold (sac.fold_bias + disc.fold_bias: each
# layer's bias inside its matmul, networks.FoldedDense), lt+notriton (every GEMM to cuBLASLt,
# whose epilogues can take the bias and ReLU; compile options of that row) and fold+lt+notriton;
# each row's optimized HLO goes to $OUT/hlo (python -m benchmarks.hlo_census --hlo-in) and its
# GEMM counts into the row. (2) P1 at N = 1024: GPIM (fold if its row beat default, else the
# default) against brax SAC, one process, both under the flags, GPIM's row first (P4: cold).
. benchmarks/device_setup.sh
XLA_FLAGS="$GPU_XLA_FLAGS" timeout 260 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants default,fold,lt+notriton,fold+lt+notriton --calls 2 --out $OUT/sv.json --hlo-dir $OUT/hlo > $OUT/sv.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv.txt
MODE=$(python3 -c "
import json; r = {x['variant']: x for x in json.load(open('$OUT/sv.json'))['rows'] if 'steady_call_s' in x}
print('state_fold' if 'fold' in r and 'default' in r and r['fold']['steady_call_s'] < r['default']['steady_call_s'] else 'state')")
echo "P1 row: $MODE"
timeout 250 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes $MODE --parts gpim,sac \
  --time-budget-s 220 --out $OUT/p1_1024.json > $OUT/p1_1024.txt 2>&1
echo "P1 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_1024.txt
