# (Session 45 removed the option this measures; run it at commit 8ff7346.)
# Issue 5, session 44, call 3: update_carry = "flat" (the update loop carries the learners' float32
# leaves as one vector) against the default; see pair.sh.
V=fcarry bash benchmarks/s44/pair.sh
