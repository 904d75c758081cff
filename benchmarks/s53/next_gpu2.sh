# Issue 5, prepared in session 53 for the next GPU session (session 54 ran PART=learn for seeds 0-2, see benchmarks/s54/README.md; PART=brax2 not yet run; carry [".whl"], the wheels
# from ../shared/tools/device-wheels.sh trimmed by benchmarks/trim_wheels.sh). Fire each call right
# after the last: the machine is given back after 30 s idle.
#   PART=brax2 bash benchmarks/s53/next_gpu2.sh   # ~440 s: is brax SAC slower with the dot merger off?
#       Two processes at N = 2048, each GPIM's state row then brax SAC: (1) the GPU default (merger
#       off), (2) the same with XLA's default threshold back (--xla_gpu_dot_merger_threshold_mb=32,
#       the merger on: session 52's setting). Session 53 had brax SAC at 15,495 with it off against
#       session 52's 16,844 with it on, on two H200s. P1 against the faster brax SAC:
#       python -m benchmarks.gpu --combine A.json:gpim_state/2048 B.json:brax_sac/2048
#   SEED=0|1|2 PART=learn bash benchmarks/s53/next_gpu2.sh  # ~470 s each: the learning check with
#       the current GPU default (metrics_every 64 in the preset; the CLI's flags: command buffers,
#       autotune 4, dot merger off): halfcheetah GPU preset, 5.12M env steps, metric II against random
#       (session 41's script). Before: s42-s43 (parallel order) 0.00682 ± 0.0074, GPIM / random
#       0.307 ± 0.345; s37-s38 (sequential) 0.00798 ± 0.0030.
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo
case ${PART:-brax2} in
  brax2) for v in off on; do
           if [ $v = on ]; then X=--xla_gpu_dot_merger_threshold_mb=32; else X=; fi
           XLA_FLAGS="$X" timeout 225 python3 -m benchmarks.gpu --xla-defaults --envs 2048 --goal-modes state \
             --parts gpim,sac --time-budget-s 120 --out $OUT/brax2_$v.json > $OUT/brax2_$v.txt 2>&1
           echo "merger $v rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| 2048 \||P1" $OUT/brax2_$v.txt
         done;;
  learn) TRAIN_S=320 EVAL_S=140 . benchmarks/s41/next_learn.sh;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
