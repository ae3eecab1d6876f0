#!/usr/bin/env bash
# Fifteenth session: GPU lccvd tests with HEAD, then the constant 24576 x 1500 row, 8bddcf9's
# lccvd_old against HEAD's lccvd alternated three times, and rho 24576 x 1500 with HEAD.
set -u
W=/tmp/ab15; rm -rf $W; mkdir -p $W
R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv | tee $W/gpu.txt
nproc > $W/host.txt; grep -m1 "model name" /proc/cpuinfo >> $W/host.txt
timeout 200 $R hpv_tests --gtest_filter='GpuLccvd*:LccvdSlots*:LccvdGroups*:LccvdKdTree*:LccvdGeometry*:-LccvdSlots.DeviceCuda*' > $W/tests.log 2>&1; echo "tests rc=$?" | tee -a $W/summary.txt
tail -3 $W/tests.log
run_one() {  # tag binary input
  HPV_LCCVD_TRACE=$W/trace_$1.jsonl timeout 120 $R $2 "$3" -o $W/$1.h5 -m 1500 --device cuda -q --init thesis --stats $W/$1.json
  echo "$1 rc=$?" >> $W/summary.txt
  python3 -c "
import json; d=json.load(open('$W/$1.json')); f=d['frame_stats'][0]
print('$1', 'solve %.3f' % d['seconds']['solve'], json.dumps(f['seconds']), f['iterations'], repr(f['energy']), 'rss', d['peak_rss_bytes'], 'dev', d['peak_device_bytes'])" >> $W/summary.txt 2>&1
}
P='synthetic:balzer-constant?n=36864000&seed=1&grid=1&periodic=1'
k=0
for arm in old new old new old new; do
  k=$((k+1)); bin=lccvd; [ $arm = old ] && bin=lccvd_old
  run_one ${arm}_$k $bin "$P"
done
run_one rho_new lccvd 'synthetic:balzer-rho?n=36864000&seed=1'
cat $W/summary.txt
gzip $W/trace_*.jsonl
cd $W && rm -f old_3.h5 old_5.h5 new_4.h5 new_6.h5 && tar czf $OUT/ab15.tgz .
