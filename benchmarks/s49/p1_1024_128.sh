# Issue 5, prepared in session 49, not yet run (~500 s on an H100/H200): P1, P2 and P4 with session 48's GPU default
# at N = 1024 and N = 128, one process per N: the state row first (its compile cold: P4),
# state_metrics1 (the default before session 48) beside it, the image row (P2), then brax SAC.
NS="${NS:-1024 128}" IMAGE=1 LIMIT=${LIMIT:-270} bash benchmarks/s48/next_p1.sh
