#!/usr/bin/env bash
# Eighteenth session, device call 3: the CUDA splat's tile kernel computing each cell's pyramid
# once (gen_pixel for both the clips and the footprint, instead of pixel_bounds + ray again).
# A/B of three renders (same run, alternated, 3 rounds, min kept): render_main (main 2601155),
# render_dedup (the change, 160 registers, no spills), render_lb2 (the change with
# __launch_bounds__(256, 2): 128 registers, 84 bytes of spills). Tests: the change's hpv_tests.
set -u
O=$OUT; W=/tmp/v26; mkdir -p $W $O/r; R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $O/r/gpu.txt
timeout 200 $R hpv_tests --gtest_filter='VdiGpu*:VdiSplat*' > $O/r/tests.log 2>&1; echo "tests rc=$?"
grep -E "^\[  (PASSED|FAILED) |^\[  FAILED|Failure" $O/r/tests.log | head -20
cat > $W/soft.json <<'JSON'
{"points": [[0, 0, 0, 0, 0], [0.15, 0.2, 0.3, 0.8, 0], [0.22, 0.3, 0.5, 0.9, 0.03],
            [0.32, 0.95, 0.6, 0.2, 0.15], [0.5, 0.9, 0.8, 0.6, 0.06], [1, 1, 1, 1, 0.04]]}
JSON
for sc in ml512 sl512; do
  case $sc in
    ml512) spec='synthetic:marschner-lobb?n=512'; tf="--tf-preset default" ;;
    sl512) spec='synthetic:shepp-logan?n=512'; tf="--tf $W/soft.json" ;;
  esac
  timeout 60 $R volconv "$spec" -o $W/$sc.raw -q || echo "volconv rc=$?"
  timeout 30 $R vdigen $W/$sc.raw $tf --size 512x512 --step 0.5 --ert 0.99 --orbit 30,20 --gamma 1 --device cuda -q -o $W/$sc.vdi.h5 || echo "vdigen rc=$?"
  rm -f $W/$sc.raw
  for a in 0 45 90; do
    for rep in 1 2 3; do
      for b in render_main render_dedup render_lb2; do
        timeout 20 $R $b --vdi $W/$sc.vdi.h5 --orbit $((30 + a)),20 --size 512x512 --ert 0.99 --vdi-method splat --device cuda -q -o $W/${sc}_${b}_$a.pfm --stats $W/s.json
        python3 -c "import json; print('$sc $a $b', json.load(open('$W/s.json'))['seconds']['render'] * 1e3)" >> $O/r/times.txt
      done
    done
  done
done
python3 - $O/r/times.txt $W <<'PY' | tee $O/r/summary.txt
import sys, collections
import numpy as np
t = collections.defaultdict(list)
for line in open(sys.argv[1]):
    sc, a, b, ms = line.split(); t[(sc, int(a), b)].append(float(ms))
def pfm(p):
    with open(p, "rb") as f:
        f.readline(); wd, ht = map(int, f.readline().split()); scale = float(f.readline())
        return np.fromfile(f, dtype="<f4" if scale < 0 else ">f4")
for sc in ("ml512", "sl512"):
    for a in (0, 45, 90):
        row = " ".join(f"{b} {min(t[(sc, a, b)]):.3f}" for b in ("render_main", "render_dedup", "render_lb2"))
        ref = pfm(f"{sys.argv[2]}/{sc}_render_main_{a}.pfm")
        same = all(np.array_equal(ref, pfm(f"{sys.argv[2]}/{sc}_{b}_{a}.pfm")) for b in ("render_dedup", "render_lb2"))
        print(f"{sc} {a:3d} deg ms (min of 3): {row}  images identical: {same}")
PY
