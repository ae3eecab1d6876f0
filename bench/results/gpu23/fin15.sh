#!/usr/bin/env bash
# Fifteenth session, final call: every GPU test with HEAD's hpv_tests, then the constant
# 24576 x 1500 row: 8bddcf9 (lccvd_old), HEAD (lccvd) and HEAD with a sampled selection in
# the point tree's build (lccvd_sel), alternated twice; rho 24576 x 1500 with HEAD.
set -u
W=/tmp/fin15; rm -rf $W; mkdir -p $W
R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv | tee $W/gpu.txt
nproc > $W/host.txt; grep -m1 "model name" /proc/cpuinfo >> $W/host.txt
timeout 300 $R hpv_tests --gtest_filter='Gpu*:VdiGpu*:LccvdSlots*:LccvdGroups*:LccvdKdTree*:LccvdGeometry*:LccvdInit*:-LccvdSlots.DeviceCuda*' > $W/tests.log 2>&1; echo "tests rc=$?" | tee -a $W/summary.txt
grep -E "^\[  (PASSED|FAILED|SKIPPED)|tests ran" $W/tests.log | tee -a $W/summary.txt
run_one() {  # tag binary input
  HPV_LCCVD_TRACE=$W/trace_$1.jsonl timeout 120 $R $2 "$3" -o $W/$1.h5 -m 1500 --device cuda -q --init thesis --stats $W/$1.json
  echo "$1 rc=$?" >> $W/summary.txt
  python3 -c "
import json; d=json.load(open('$W/$1.json')); f=d['frame_stats'][0]
print('$1', 'solve %.3f' % d['seconds']['solve'], json.dumps(f['seconds']), f['iterations'], repr(f['energy']), 'rss', d['peak_rss_bytes'], 'dev', d['peak_device_bytes'])" >> $W/summary.txt 2>&1
}
P='synthetic:balzer-constant?n=36864000&seed=1&grid=1&periodic=1'
k=0
for arm in old new sel old new sel; do
  k=$((k+1)); bin=lccvd; [ $arm = old ] && bin=lccvd_old; [ $arm = sel ] && bin=lccvd_sel
  run_one ${arm}_$k $bin "$P"
done
run_one rho_new lccvd 'synthetic:balzer-rho?n=36864000&seed=1'
cat $W/summary.txt
gzip $W/trace_*.jsonl
cd $W && rm -f old_4.h5 new_5.h5 sel_6.h5 && tar czf $OUT/fin15.tgz .
