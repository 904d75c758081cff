# (Session 45 removed the option this measures; run it at commit 8ff7346.)
# Issue 5, prepared in session 43, not yet run (~450 s): the stacked critic applied as one wide MLP
# (sac.wide_critic: layer 0 both heads' kernels side by side, then block-diagonal layers; the same
# parameters and function, tests/test_stacked_critic.py), meant to take the heads-axis transpose
# (loop_transpose_fusion.10 in benchmarks/s43/call5/hlo/hlo_default_1024.txt.gz) off the update's
# 25-deep chain. (1) P1 at N = 1024 for the default and for wide, GPIM rows and brax SAC in one
# process under the flags, the default row first (P4: cold); (2) the wide row's optimized HLO, for
# python -m benchmarks.hlo_census --envs 1024 --updates 25600 --hlo-in $OUT/hlo/hlo_wide_1024.txt.gz --chain.
. benchmarks/device_setup.sh
timeout 380 python3 -m benchmarks.gpu --xla-defaults --envs 1024 --goal-modes state,state_wide --parts gpim,sac \
  --time-budget-s 320 --out $OUT/p1_wide_1024.json > $OUT/p1_wide_1024.txt 2>&1
echo "P1 rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P4" $OUT/p1_wide_1024.txt
XLA_FLAGS="$GPU_XLA_FLAGS" timeout 70 python3 -m benchmarks.step_variants --parts update --update-envs 1024 \
  --update-variants wide --calls 1 --out $OUT/sv_wide.json --hlo-dir $OUT/hlo > $OUT/sv_wide.txt 2>&1
echo "hlo rc=$? $(( $(date +%s)-s )) s"; grep -E "^update " $OUT/sv_wide.txt
