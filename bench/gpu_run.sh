#!/usr/bin/env bash
# GPU checks and benchmark of the CUDA raycaster, exactly as run on the GPU machine.
#
# Here (the build machine), from the repository root:
#   cmake -S . -B build-cuda -DHPV_CUDA=ON -DHPV_OIIO=OFF -DHPV_OPENVDB=OFF -DHPV_NIFTI=OFF -DCMAKE_BUILD_TYPE=Release
#   cmake --build build-cuda -j2 --target hpv_tests render
#   /work/shared/tools/device-bundle .bundle build-cuda/tests/hpv_tests build-cuda/bin/render
#   (with /.bundle/ and /build-cuda/ in .git/info/exclude)
# Then one device call:   run(command="bash bench/gpu_run.sh", carry=[".bundle"])
#
# What it does (everything lands in $OUT, and a summary is printed last):
#   1. nvidia-smi: card, driver, clocks (read only; the card's settings are left alone).
#   2. hpv_tests --gtest_filter='Gpu*': CPU-vs-CUDA agreement tests (tests/test_gpu.cpp).
#   3. HPV_GPU_BENCH=1 GpuBench.*: Marschner-Lobb 512^3 at 1024^2, step 0.5, ert 0.99, preset
#      "default", through render_gpu, for several launch shapes (HPV_CUDA_LAUNCH); median of 5
#      kernel times (cudaEvents); then the same frame on the CPU (all cores) and the difference.
#   4. The render tool, if bundled: the same frame with --device cuda (twice; the second is the
#      figure) and --device cpu, with --stats JSON.
#   5. ncu (if present, unless HPV_GPU_NO_NCU=1): one profiled launch of the default shape.
# HPV_GPU_TESTS_EXE names another test executable of the bundle (default hpv_tests).
set -uo pipefail
OUT=${OUT:-/tmp/gpu_run_out}
mkdir -p "$OUT"
TESTS=${HPV_GPU_TESTS_EXE:-hpv_tests}
ML='synthetic:marschner-lobb?n=512'
FRAME=(--size 1024x1024 --step 0.5 --ert 0.99 --shading off --tf-preset default)

echo "== nvidia-smi"
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm,clocks.mem,memory.total,temperature.gpu,power.draw \
  --format=csv 2>&1 | tee "$OUT/gpu.txt"

echo "== tests"
.bundle/run "$TESTS" --gtest_filter='Gpu*' 2>&1 | tee "$OUT/tests.log"
tests_rc=${PIPESTATUS[0]}

echo "== bench (render_gpu, launch shapes)"
HPV_GPU_BENCH=1 .bundle/run "$TESTS" --gtest_filter='GpuBench*' 2>&1 | tee "$OUT/bench.log"
bench_rc=${PIPESTATUS[0]}

render_rc=skipped
if .bundle/run render --help >/dev/null 2>&1; then
  echo "== render tool"
  render_rc=0
  .bundle/run render "$ML" "${FRAME[@]}" --device cuda -q --stats "$OUT/render_cuda_1.json" -o /tmp/ml512_cuda_1.pfm || render_rc=$?
  .bundle/run render "$ML" "${FRAME[@]}" --device cuda --stats "$OUT/render_cuda.json" -o "$OUT/ml512_cuda.pfm" || render_rc=$?
  .bundle/run render "$ML" "${FRAME[@]}" --device cpu --stats "$OUT/render_cpu.json" -o "$OUT/ml512_cpu.pfm" || render_rc=$?
fi

if [ -z "${HPV_GPU_NO_NCU:-}" ] && command -v ncu >/dev/null 2>&1; then
  echo "== ncu (one launch, default shape)"
  HPV_GPU_BENCH=1 HPV_GPU_BENCH_QUICK=1 timeout 180 ncu --clock-control none --target-processes all \
    --kernel-name regex:raycast_kernel --launch-count 1 \
    --section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats \
    --section MemoryWorkloadAnalysis \
    .bundle/run "$TESTS" --gtest_filter='GpuBench*' >"$OUT/ncu.txt" 2>&1
  grep -E "Duration|Throughput|Achieved Occupancy|Theoretical Occupancy|Registers Per|Block Limit|Hit Rate|Warp Cycles Per Issued|Stall|L1/TEX|L2 Cache|DRAM" \
    "$OUT/ncu.txt" | head -40
fi

echo "== summary"
grep -E "\[ gpu +\]" "$OUT/tests.log" | grep -v "pixels covered"
grep -E "^\[ *(FAILED|PASSED) *\]|^\[ *SKIPPED *\] [0-9]+ tests" "$OUT/tests.log"
sed -n '/^dtype/,$p' "$OUT/bench.log" | head -40
for f in "$OUT"/render_cuda.json "$OUT"/render_cpu.json; do
  [ -f "$f" ] && python3 -c "import json,sys; j=json.load(open('$f')); print('$(basename "$f")', j['device'], j['samples'], 'samples', j['seconds']['render'], 's', '%.3g samples/s' % j['samples_per_second'])"
done
echo "rc: tests=$tests_rc bench=$bench_rc render=$render_rc"
