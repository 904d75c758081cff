# Issue 5, session 41, calls 1 + 2 as one (device starts were scarce; ~520 s):
# (1) that python -m gpim_jax's flag detection finds the GPU machine's CUDA plugin;
# (2) N = 1024 steady train call, one process under the command-buffer flags: default against
#     parallel (sac.parallel_update + parallel_disc);
# (3) learning, halfcheetah GPU preset (session 37's command: --disc.time-input, --theta-hindsight
#     0.25), seed 0, 5.12M env steps, GPIM alone on the GPU as python -m gpim_jax runs it (flags,
#     stacked critic), with the parallel update if (2) found it ≥ 7% faster (else the default);
#     then metric II against a random policy on 50 π_μ goal trajectories (before: 0.00835,
#     seed 0, session 37, H100);
# (4) with the time left: a process with no XLA_FLAGS where the train call's compile gets the same
#     flags as its options (step_variants cmdopts).
. benchmarks/device_setup.sh
python3 -c "from gpim_jax.xla_flags import has_cuda_plugin, apply_gpu_defaults; print('cuda plugin', has_cuda_plugin(), '| XLA_FLAGS', apply_gpu_defaults({}))"
FLAGS="$(python3 -c 'from gpim_jax.xla_flags import GPU_FLAGS; print(" ".join(GPU_FLAGS))')"
XLA_FLAGS="$FLAGS" timeout 130 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants default,parallel --calls 2 --out $OUT/sv_flags.json > $OUT/sv_flags.txt 2>&1
echo "variants rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_flags.txt
V=$(python3 -c "
import json; r={x['variant']: x.get('steady_call_s') for x in json.load(open('$OUT/sv_flags.json'))['rows']}
print('parallel' if r.get('parallel') and r.get('default') and r['parallel'] < 0.93 * r['default'] else 'default')" 2>/dev/null || echo default)
[ $V = parallel ] && X="--sac.parallel-update --parallel-disc" || X=""
echo "learning run: $V"
E=halfcheetah; N=5120000; mkdir -p $OUT/learn_$V/$E
timeout 300 python3 -m gpim_jax train --env $E --run-dir $OUT/learn_$V/$E/gpim --total-env-steps $N \
  --theta-hindsight 0.25 --disc.time-input $X > $OUT/learn_$V/train.log 2>&1
echo "train rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/learn_$V/train.log | tail -n 2
timeout 150 python3 -m experiments.mujoco --env $E --out $OUT/learn_$V/$E --no-html --eval-only \
  --overrides "{\"total_env_steps\": $N}" > $OUT/learn_$V/eval.log 2>&1
echo "eval rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp" $OUT/learn_$V/eval.log | tail -n 6
rm -rf $OUT/learn_$V/$E/gpim/checkpoints; tar czf $OUT/learn_$V.tgz -C $OUT learn_$V && rm -rf $OUT/learn_$V
LEFT=$(( 560 - ($(date +%s)-s) ))
if [ $LEFT -gt 60 ]; then
  timeout $LEFT python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
    --update-variants cmdopts --calls 2 --out $OUT/sv_opts.json > $OUT/sv_opts.txt 2>&1
  echo "cmdopts rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_opts.txt
fi
