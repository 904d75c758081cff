# Issue 5, prepared in session 49, not yet run (~560 s on an H100/H200; run with the 600 s call
# limit, or NS=1024 and NS=128 as two calls): P1, P2 and P4 with session 48's GPU default at
# N = 1024 and N = 128, one process per N: the state row first (its compile cold: P4),
# state_metrics1 (the default before session 48) beside it, the image row (P2), then brax SAC.
# LIMIT 285 s per N: session 45's rows at 1024 took 47 s (state), 37 s (a second state row) and
# 135 s (brax SAC), at 128 37 s, 33 s (image) and 147 s (benchmarks/s45/call3, call5).
NS="${NS:-1024 128}" IMAGE=1 LIMIT=${LIMIT:-285} bash benchmarks/s48/next_p1.sh
