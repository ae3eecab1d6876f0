#!/usr/bin/env bash
# Seventeenth session, device call 2: branch vdigen-launch (the generating kernel takes the
# raycast's block shape from HPV_CUDA_LAUNCH; the warp-cooperative packing).
# Bundle: /tmp/vdigen_base (main 22a62b2), build-cuda/bin/{vdigen,render,volconv} and
# build-cuda/tests/hpv_tests of the branch, this script.
# 1. GpuRender* and VdiGpu* tests (VdiGpu.SameVdiForEveryBlockShape is new).
# 2. A/B on Marschner-Lobb 512^3 at 512^2 (step 0.5, ert 0.99, orbit 30/20), three rounds,
#    alternated: the raycast at 16x8, 32x8, 16x16; main's vdigen (16x8, thread-per-pixel packing);
#    the branch's vdigen at each shape; gamma 1 and 0.15.
# 3. bench/vdi_bench.py --device cuda on Marschner-Lobb 512^3 with the branch's tools, at the
#    default shape and, if time is left, with HPV_CUDA_LAUNCH=32x8 for every tool (SKIP_BENCH=1: not;
#    END: the second after the start by which the benches must end, default 560).
set -u
O=$OUT; T0=$(date +%s); W=/tmp/vab; mkdir -p $W $O/ab; R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $O/ab/gpu.txt
grep -m1 "model name" /proc/cpuinfo > $O/ab/host.txt
timeout 150 $R hpv_tests --gtest_filter='GpuRender*:VdiGpu*' > $O/ab/tests.log 2>&1; echo "tests rc=$? at $(( $(date +%s) - T0 )) s"
grep -E "^\[  (PASSED|FAILED) |^\[  FAILED" $O/ab/tests.log | head
timeout 40 $R volconv 'synthetic:marschner-lobb?n=512' -o $W/ml512.raw -q || echo "volconv rc=$?"
F="--orbit 30,20 --size 512x512 --step 0.5 --ert 0.99"
for rep in 1 2 3; do
  [ $(( $(date +%s) - T0 )) -lt 200 ] || break
  for sh in 16x8 32x8 16x16; do
    HPV_CUDA_LAUNCH=$sh timeout 20 $R render $W/ml512.raw $F --device cuda -q -o $W/ray.pfm --stats $O/ab/ray_${sh}_$rep.json
  done
  for g in 1 0.15; do
    timeout 20 $R vdigen_base $W/ml512.raw $F --gamma $g --device cuda -q -o $W/base.$g.vdi.h5 --stats $O/ab/base_16x8_${g}_$rep.json
    for sh in 16x8 32x8 16x16; do
      HPV_CUDA_LAUNCH=$sh timeout 20 $R vdigen $W/ml512.raw $F --gamma $g --device cuda -q -o $W/new.$sh.$g.vdi.h5 --stats $O/ab/new_${sh}_${g}_$rep.json
    done
  done
done
python3 - $O/ab <<'PY'
import json, glob, os, sys, collections
rows = collections.defaultdict(list)
for f in sorted(glob.glob(sys.argv[1] + "/*_[0-9].json")):
    s = json.load(open(f)); sec = s.get("seconds", {})
    key = os.path.basename(f).rsplit("_", 1)[0]
    rows[key].append((sec.get("render") or sec.get("generate"), s.get("gpu_march_seconds"), s.get("supersegments")))
for k, v in sorted(rows.items()):
    print(k, "ms", [round(t * 1e3, 3) for t, _, _ in v], "march", [round((m or 0) * 1e3, 3) for _, m, _ in v], "segs", v[0][2])
PY
# The branch's VDIs must equal main's bit for bit (h5diff here; md5 of the data by h5py if present).
python3 - $W <<'PY' 2>&1 | tee $O/ab/same.txt
import sys, glob, hashlib
try:
    import h5py
except ImportError:
    sys.exit("no h5py: VDI equality not checked here")
def digest(p):
    h = hashlib.md5()
    with h5py.File(p, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset): h.update(name.encode()); h.update(obj[()].tobytes())
        f.visititems(visit)
    return h.hexdigest()
for g in ("1", "0.15"):
    ds = {p.split("/")[-1]: digest(p) for p in sorted(glob.glob(f"{sys.argv[1]}/*.{g}.vdi.h5"))}
    print(g, "all equal" if len(set(ds.values())) == 1 else "DIFFER", ds)
PY
echo "A/B done at $(( $(date +%s) - T0 )) s"
(cd $O && tar czf ab.tgz ab && rm -rf ab)
[ "${SKIP_BENCH:-0}" = 1 ] && { echo "bench skipped (SKIP_BENCH=1)"; exit 0; }
mkdir -p /tmp/vbb/bin; for t in render vdigen volconv; do printf '#!/bin/sh\nexec %s %s "$@"\n' "$PWD/.bundle/run" $t > /tmp/vbb/bin/$t; chmod +x /tmp/vbb/bin/$t; done
for sh in default 32x8; do
  left=$(( ${END:-560} - ($(date +%s) - T0) )); [ $left -gt 150 ] || break
  mkdir -p $O/vb_$sh
  ( [ $sh = default ] || export HPV_CUDA_LAUNCH=$sh
    timeout $left python3 bench/vdi_bench.py --build /tmp/vbb --out $O/vb_$sh --device cuda --repeat 1 --scenes "marschner-lobb 512" > $O/vb_$sh/table.txt 2> $O/vb_$sh/log.txt )
  echo "vdi_bench $sh rc=$? at $(( $(date +%s) - T0 )) s"; tail -8 $O/vb_$sh/table.txt
  (cd $O && tar czf vb_$sh.tgz vb_$sh && rm -rf vb_$sh)
done
echo "all done at $(( $(date +%s) - T0 )) s"
