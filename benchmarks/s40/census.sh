# Issue 5, session 40: which instructions the N = 1024 train call's update loop runs per trip
# (optimized HLO census), and the device profile with 256 updates (against session 40's 2,560:
# the per-update share of each kernel).
. benchmarks/device_setup.sh
timeout 150 python3 -m benchmarks.hlo_census --envs 1024 --updates 2560 --out $OUT/census1024.json \
  --hlo-out $OUT/hlo1024.txt.gz > $OUT/census1024.txt 2>&1
echo "census rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass\|  loop while" $OUT/census1024.txt | head -n 60
timeout 150 python3 -m benchmarks.profile_step --envs 1024 --updates 256 --out $OUT/prof256 --top 80 > $OUT/prof256.txt 2>&1
echo "profile rc=$? $(( $(date +%s)-s )) s"; grep -v -i "warn\|warp\|settotalmass" $OUT/prof256.txt | head -n 12
