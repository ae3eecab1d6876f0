#!/usr/bin/env bash
# Fifteenth session, last call: HEAD's lccvd (2813242) against 8bddcf9 on the constant
# 24576 x 1500 row (alternated twice), HEAD on constant 4096 x 4096 and 8192 x 4096 (grid), and
# per-kernel GPU times (ncu) of vdigen and the raycast on Marschner-Lobb 512^3 (gamma 1, 512^2).
set -u
W=/tmp/fin15b; rm -rf $W; mkdir -p $W
R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv | tee $W/gpu.txt
nproc > $W/host.txt; grep -m1 "model name" /proc/cpuinfo >> $W/host.txt
run_one() {  # tag binary input M
  HPV_LCCVD_TRACE=$W/trace_$1.jsonl timeout 150 $R $2 "$3" -o $W/$1.h5 -m $4 --device cuda -q --init thesis --stats $W/$1.json
  echo "$1 rc=$?" >> $W/summary.txt
  python3 -c "
import json; d=json.load(open('$W/$1.json')); f=d['frame_stats'][0]
print('$1', 'solve %.3f' % d['seconds']['solve'], json.dumps(f['seconds']), f['iterations'], repr(f['energy']), 'rss', d['peak_rss_bytes'], 'dev', d['peak_device_bytes'])" >> $W/summary.txt 2>&1
}
P='synthetic:balzer-constant?n=36864000&seed=1&grid=1&periodic=1'
k=0
for arm in old new old new; do
  k=$((k+1)); bin=lccvd; [ $arm = old ] && bin=lccvd_old
  run_one ${arm}_$k $bin "$P" 1500
done
run_one c4096x4096 lccvd "synthetic:balzer-constant?n=$((4096*4096))&seed=1&grid=1&periodic=1" 4096
run_one c8192x4096 lccvd "synthetic:balzer-constant?n=$((8192*4096))&seed=1&grid=1&periodic=1" 4096
cat $W/summary.txt
$R volconv 'synthetic:marschner-lobb?n=512' -o $W/ml512.h5 -q > $W/volconv.log 2>&1 || echo "volconv rc=$?"
ls -la $W/ml512* | head
V=$W/ml512.h5; [ -f $W/ml512.h5 ] || V='synthetic:marschner-lobb?n=512'
RD=""
export LD_LIBRARY_PATH=/tmp/hpv-bundle/lib
$R vdigen "$V" $RD --orbit 30,20 --size 512x512 --step 0.5 --ert 0.99 --gamma 1 --device cuda -q -o $W/ml.vdi.h5 --stats $W/gen_plain.json
timeout 200 ncu --metrics gpu__time_duration.sum /tmp/hpv-bundle/bin/vdigen "$V" $RD --orbit 30,20 --size 512x512 --step 0.5 --ert 0.99 --gamma 1 --device cuda -q -o $W/ml2.vdi.h5 --stats $W/gen_ncu.json > $W/ncu_vdigen.txt 2>&1; echo "ncu vdigen rc=$?"
timeout 200 ncu --metrics gpu__time_duration.sum /tmp/hpv-bundle/bin/render "$V" $RD --orbit 30,20 --size 512x512 --step 0.5 --ert 0.99 --device cuda -q -o $W/ray.pfm --stats $W/ray_ncu.json > $W/ncu_render.txt 2>&1; echo "ncu render rc=$?"
grep -E "^\s+[a-zA-Z_<>:]+.*\(|gpu__time_duration" $W/ncu_vdigen.txt | head -30
grep -E "^\s+[a-zA-Z_<>:]+.*\(|gpu__time_duration" $W/ncu_render.txt | head -12
gzip $W/trace_*.jsonl
cd $W && rm -f *.h5 *.raw *.pfm && tar czf $OUT/fin15b.tgz .
