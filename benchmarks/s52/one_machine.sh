# Issue 5, session 52: every target on ONE machine with the GPU default (halfcheetah GPU preset,
# metrics_every 64, --xla-defaults), one process per N, one device call per PART, fired back to
# back on the same warm machine (carry [".whl"]; bash ../shared/tools/device-wheels.sh &&
# bash benchmarks/trim_wheels.sh first). In each process the state row runs first (cold compile: P4),
# then image goals (P2), then brax SAC (P1, P2); at 2048 also raw MJX and the low-UTD row (P3).
#   PART=n128  bash benchmarks/s52/one_machine.sh   # ~330 s on a slow host
#   PART=n2048 bash benchmarks/s52/one_machine.sh   # ~520 s
#   PART=n1024 bash benchmarks/s52/one_machine.sh   # ~400 s
. benchmarks/device_setup.sh
grep -m1 "model name" /proc/cpuinfo; nproc
run() {  # N LIMIT BUDGET PARTS [extra args]  (a row starts only while t < BUDGET s)
  local n=$1 lim=$2 budget=$3 parts=$4; shift 4
  timeout $lim python3 -m benchmarks.gpu --xla-defaults --envs $n --goal-modes state,image --parts $parts \
    --time-budget-s $budget --out $OUT/n$n.json "$@" > $OUT/n$n.txt 2>&1
  echo "N=$n rc=$? $(( $(date +%s)-s )) s"; grep -E "^\| [0-9]+ \||P1|P2|P3|P4" $OUT/n$n.txt
}
case ${PART:-n128} in
  n128) run 128 ${LIMIT:-560} 300 gpim,sac;;
  n1024) run 1024 ${LIMIT:-560} 300 gpim,sac;;
  n2048) run 2048 ${LIMIT:-585} 480 gpim,raw,p3,sac --raw-backends mjx;;
  *) echo "unknown PART ${PART}";;
esac
echo "total $(( $(date +%s)-s )) s"
