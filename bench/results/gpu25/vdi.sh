#!/usr/bin/env bash
# Not yet run. VDI generation A/B on Marschner-Lobb 512^3 (512^2, step 0.5, ert 0.99, orbit
# 30/20, gamma 1 and 0.15) for branch vdigen-regs. Build here first (build-cuda, Release, HPV_CUDA=ON):
#   main's vdigen -> /tmp/vdigen_base; this branch's -> /tmp/vdigen; this branch with
#   __launch_bounds__(kBlockX * kBlockY, 8) on vdi_budget_kernel -> /tmp/vdigen_lb8;
#   device-bundle .bundle /tmp/vdigen_base /tmp/vdigen /tmp/vdigen_lb8 build-cuda/bin/render \
#     build-cuda/bin/volconv build-cuda/tests/hpv_tests; cp this file .bundle/
# then run(command="timeout 200 bash .bundle/vdi.sh", carry=[".bundle"]) (about 150 s).
# Arms, alternated twice: the raycast of the same frame with the TF table in shared memory
# (default) and in global memory (HPV_CUDA_LAUNCH=16x8,global); vdigen_base; vdigen with the
# table shared and global (HPV_VDI_GEN_LUT); vdigen_lb8 global. The 64 KiB shared table holds both
# kernels to 3 blocks per SM; read in place, registers decide (70: 7 blocks, 64: 8).
# Compare gpu_march_seconds (the budget kernel) and seconds.generate against seconds.render.
set -u
O=$OUT; T0=$(date +%s); W=/tmp/vab; mkdir -p $W $O/vdi; R=.bundle/run
nvidia-smi > "$O/smi.txt"; grep -m1 "model name" /proc/cpuinfo > $O/host.txt
timeout 60 $R hpv_tests --gtest_filter='VdiGpu*' > $O/vdi/tests.log 2>&1; echo "tests rc=$?"; tail -3 $O/vdi/tests.log
HPV_VDI_GEN_LUT=global timeout 60 $R hpv_tests --gtest_filter='VdiGpu.Generation*:VdiGpu.Budget*' > $O/vdi/tests_global.log 2>&1
echo "tests (global table) rc=$?"; tail -3 $O/vdi/tests_global.log
timeout 40 $R volconv 'synthetic:marschner-lobb?n=512' -o $W/ml512.h5 -q || echo "volconv rc=$?"
F="--orbit 30,20 --size 512x512 --step 0.5 --ert 0.99"
for rep in 1 2; do
  timeout 20 $R render $W/ml512.h5 $F --device cuda -q -o $W/ray.pfm --stats $O/vdi/ray_shared_$rep.json
  HPV_CUDA_LAUNCH=16x8,global timeout 20 $R render $W/ml512.h5 $F --device cuda -q -o $W/ray.pfm --stats $O/vdi/ray_global_$rep.json
  for g in 1 0.15; do
    [ $(( $(date +%s) - T0 )) -lt 140 ] || break 2
    timeout 20 $R vdigen_base $W/ml512.h5 $F --gamma $g --device cuda -q -o $W/base.$g.vdi.h5 --stats $O/vdi/base_${g}_$rep.json
    timeout 20 $R vdigen $W/ml512.h5 $F --gamma $g --device cuda -q -o $W/br.$g.vdi.h5 --stats $O/vdi/branch_shared_${g}_$rep.json
    HPV_VDI_GEN_LUT=global timeout 20 $R vdigen $W/ml512.h5 $F --gamma $g --device cuda -q -o $W/brg.$g.vdi.h5 --stats $O/vdi/branch_global_${g}_$rep.json
    HPV_VDI_GEN_LUT=global timeout 20 $R vdigen_lb8 $W/ml512.h5 $F --gamma $g --device cuda -q -o $W/lb8.$g.vdi.h5 --stats $O/vdi/lb8_global_${g}_$rep.json
  done
done
python3 - $O/vdi <<'PY'
import json, glob, os, sys
for f in sorted(glob.glob(sys.argv[1] + "/*.json")):
    s = json.load(open(f)); sec = s.get("seconds", {})
    print(os.path.basename(f), {k: round(v * 1e3, 3) for k, v in sec.items() if isinstance(v, float)},
          "march_ms", round(s.get("gpu_march_seconds", 0) * 1e3, 3), "segs", s.get("supersegments"), "overflow", s.get("gpu_overflow_rays"))
PY
echo "done at $(( $(date +%s) - T0 )) s"
# The VDIs of each arm at gamma 1, for h5diff on the build machine (the data must be identical).
cp $W/base.1.vdi.h5 $W/br.1.vdi.h5 $W/brg.1.vdi.h5 $W/lb8.1.vdi.h5 $O/vdi/ 2>/dev/null
cd "$O" && tar czf vdi.tgz vdi smi.txt host.txt; rm -rf vdi
