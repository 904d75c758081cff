# (Session 45 removed the option this measures; run it at commit 8ff7346.)
# Issue 5, session 44, call 4: update_carry = "rows" (only the hidden-wide float32 leaves, as the
# rows of one [R, 256] matrix; fcarry's packed vector made every weight a slice-kernel copy) against
# the default; see pair.sh.
V=frows bash benchmarks/s44/pair.sh
