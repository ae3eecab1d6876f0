#!/usr/bin/env bash
# GPU checks and timings of the VDI tools (vdigen, render --vdi), exactly as run on the GPU machine.
#
# Here (the build machine), from the repository root:
#   cmake -S . -B build-vdi-cuda -DHPV_CUDA=ON -DHPV_OIIO=OFF -DHPV_OPENVDB=OFF -DHPV_NIFTI=OFF -DCMAKE_BUILD_TYPE=Release
#   cmake --build build-vdi-cuda -j2 --target hpv_tests render vdigen
#   /work/shared/tools/device-bundle .bundle build-vdi-cuda/tests/hpv_tests build-vdi-cuda/bin/render build-vdi-cuda/bin/vdigen
#   (with /.bundle/ and /build-vdi-cuda/ in .git/info/exclude)
# Then one device call:   run(command="bash bench/gpu_vdi.sh", carry=[".bundle"])
#
# What it does (JSON stats and logs land in $OUT, images in /tmp/gpu_vdi_img; a summary table is
# printed last and kept in $OUT/summary.txt):
#   1. nvidia-smi: card, driver, clocks (read only).
#   2. hpv_tests --gtest_filter='Vdi*': the VDI suite, VdiGpu.* included (CUDA against CPU
#      generation and rendering).
#   3. Marschner-Lobb 512^3 (f32) at 512^2, step 0.5, ert 0.99, preset "default", generating orbit
#      30,20: the CUDA raycast at rotations 0, 5, 10, 45, 90 deg (each after one warm-up);
#      vdigen --device cuda for gamma 1.5, 1, 0.5, 0.15 (generation time = count kernel + scan +
#      fill kernel, against the raycast kernel time: the overhead); render --vdi --device cuda at
#      every rotation (VDI render kernel time against the raycast kernel time; RMSE of the VDI image
#      against the CUDA raycast from the same view).
#   4. The same generation and 0/45 deg renders on the CPU (all cores) for gamma 1, for comparison.
# Tool calls go through .bundle/run; HPV_GPU_TESTS_EXE names another test executable of the bundle.
set -uo pipefail
OUT=${OUT:-/tmp/gpu_vdi_out}
IMG=/tmp/gpu_vdi_img  # images stay on the GPU machine (75 MB); only JSON and logs come back
mkdir -p "$OUT" "$IMG"
TESTS=${HPV_GPU_TESTS_EXE:-hpv_tests}
VOL='synthetic:marschner-lobb?n=512'
FRAME=(--size 512x512 --step 0.5 --ert 0.99 --tf-preset default)
GAMMAS=(1.5 1 0.5 0.15)
ANGLES=(0 5 10 45 90)
AZ0=30
EL=20

echo "== nvidia-smi"
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm,clocks.mem,memory.total,temperature.gpu,power.draw \
  --format=csv 2>&1 | tee "$OUT/gpu.txt"

echo "== tests"
# VdiCli* run the tools through the build tree's bin/ path, which the bundle does not have.
.bundle/run "$TESTS" --gtest_filter='Vdi*:-VdiCli*' 2>&1 | tee "$OUT/tests.log"
tests_rc=${PIPESTATUS[0]}

tools_rc=0
step() { "$@" || { echo "FAILED ($?): $*"; tools_rc=1; }; }

echo "== raycasts (cuda)"
step .bundle/run render "$VOL" "${FRAME[@]}" --orbit $AZ0,$EL --device cuda -q -o /tmp/warm.pfm
for a in "${ANGLES[@]}"; do
  step .bundle/run render "$VOL" "${FRAME[@]}" --orbit $((AZ0 + a)),$EL --device cuda -q \
    -o "$IMG/ray_$a.pfm" --stats "$OUT/ray_$a.json"
done

echo "== vdigen + render --vdi (cuda)"
for g in "${GAMMAS[@]}"; do
  step .bundle/run vdigen "$VOL" "${FRAME[@]}" --orbit $AZ0,$EL --gamma "$g" --device cuda -q \
    -o "/tmp/ml512_g$g.vdi.h5" --stats "$OUT/gen_cuda_g$g.json"
  for a in "${ANGLES[@]}"; do
    step .bundle/run render --vdi "/tmp/ml512_g$g.vdi.h5" --orbit $((AZ0 + a)),$EL --size 512x512 --ert 0.99 --vdi-method march \
      --device cuda -q -o "$IMG/vdi_g${g}_$a.pfm" --stats "$OUT/vdi_cuda_g${g}_$a.json"
  done
done

echo "== cpu comparison (gamma 1)"
step .bundle/run render "$VOL" "${FRAME[@]}" --orbit $AZ0,$EL --device cpu -q -o /tmp/ray_cpu.pfm --stats "$OUT/ray_cpu_0.json"
step .bundle/run vdigen "$VOL" "${FRAME[@]}" --orbit $AZ0,$EL --gamma 1 --device cpu -q -o /tmp/ml512_cpu.vdi.h5 \
  --stats "$OUT/gen_cpu_g1.json"
for a in 0 45; do
  step .bundle/run render --vdi /tmp/ml512_cpu.vdi.h5 --orbit $((AZ0 + a)),$EL --size 512x512 --ert 0.99 --vdi-method march --device cpu -q \
    -o /tmp/vdi_cpu_$a.pfm --stats "$OUT/vdi_cpu_g1_$a.json"
done

echo "== cpu generation overhead, 2 threads (a quiet stand-in for the 2-core build machine)"
# bench/vdi_bench.py's CPU scenes and frame (512^2, orbit 30,20): raycast vs vdigen, fastest of 2.
cpu_case() {  # name source reader/tf args...
  local name=$1 src=$2; shift 2
  for rep in 1 2; do
    step .bundle/run render "$src" "$@" --size 512x512 --step 0.5 --ert 0.99 --orbit $AZ0,$EL --device cpu --threads 2 -q \
      -o /tmp/cpu_ray.pfm --stats "$OUT/cpu2_ray_${name}_$rep.json"
    for g in 1.5 0.15; do
      step .bundle/run vdigen "$src" "$@" --size 512x512 --step 0.5 --ert 0.99 --orbit $AZ0,$EL --gamma $g --device cpu \
        --threads 2 -q -o /tmp/cpu_vdi.h5 --stats "$OUT/cpu2_gen_${name}_g${g}_$rep.json"
    done
  done
}
cpu_case ml128 'synthetic:marschner-lobb?n=128' --tf-preset default
[ -f .bundle/data/headsq.raw.gz ] && cpu_case ct-head .bundle/data/headsq.raw.gz --dims 64x64x93 --dtype i16 \
  --spacing 3.2,3.2,1.5 --tf-preset ct-bone
python3 - "$OUT" <<'PY' | tee "$OUT/cpu2_overhead.txt"
import glob, json, os, sys
out = sys.argv[1]
for name in ("ml128", "ct-head"):
    rays = [json.load(open(f))["seconds"]["render"] for f in glob.glob(os.path.join(out, f"cpu2_ray_{name}_*.json"))]
    if not rays:
        continue
    for g in ("1.5", "0.15"):
        gens = [json.load(open(f)) for f in glob.glob(os.path.join(out, f"cpu2_gen_{name}_g{g}_*.json"))]
        best = min(gens, key=lambda s: s["seconds"]["generate"])
        t = best["seconds"]["generate"]
        print(f"{name} gamma {g}: raycast {min(rays):.3f} s, generation {t:.3f} s, overhead {100 * (t / min(rays) - 1):.0f} %, "
              f"{best['supersegments']} supersegments ({best['device']})")
PY

echo "== summary"
grep -E "^\[ *(OK|FAILED|SKIPPED|PASSED) *\]" "$OUT/tests.log" | tail -30
OUT="$OUT" IMG="$IMG" python3 - "${GAMMAS[@]}" <<'PY' | tee "$OUT/summary.txt"
import json, os, sys
out, img = os.environ["OUT"], os.environ["IMG"]
angles = [0, 5, 10, 45, 90]

sys.path.insert(0, "bench")
from pfm_stdlib import errors  # noqa: E402


def rmse(p, q):
    return errors(p, q)["rmse"]

def load(name):
    p = os.path.join(out, name)
    return json.load(open(p)) if os.path.exists(p) else None

ray = {a: load(f"ray_{a}.json") for a in angles}
print("device:", (ray[0] or {}).get("device"))
print("raycast kernel seconds:", {a: round(r["seconds"]["render"], 5) for a, r in ray.items() if r})
print(f"{'gamma':>5} {'supersegs':>10} {'MiB':>7} {'gen s':>8} {'ovh':>6}  " +
      "  ".join(f"{'vdi' + str(a) + ' s':>9} {'rmse':>7}" for a in angles))
for g in sys.argv[1:]:
    gen = load(f"gen_cuda_g{g}.json")
    if not gen or not ray[0]:
        print(g, "missing")
        continue
    ovh = gen["seconds"]["generate"] / ray[0]["seconds"]["render"] - 1
    cells = []
    for a in angles:
        v = load(f"vdi_cuda_g{g}_{a}.json")
        e = rmse(os.path.join(img, f"vdi_g{g}_{a}.pfm"), os.path.join(img, f"ray_{a}.pfm")) if v else float("nan")
        cells.append(f"{v['seconds']['render'] if v else float('nan'):9.5f} {e:7.4f}")
    print(f"{g:>5} {gen['supersegments']:10d} {gen['vdi_bytes'] / 2**20:7.1f} {gen['seconds']['generate']:8.5f} "
          f"{100 * ovh:5.0f}%  " + "  ".join(cells))
cpu_ray, cpu_gen = load("ray_cpu_0.json"), load("gen_cpu_g1.json")
if cpu_ray and cpu_gen:
    v0, v45 = load("vdi_cpu_g1_0.json"), load("vdi_cpu_g1_45.json")
    print(f"cpu ({cpu_ray['device']}): raycast {cpu_ray['seconds']['render']:.3f} s, vdigen gamma 1 "
          f"{cpu_gen['seconds']['generate']:.3f} s, render --vdi 0 deg {v0['seconds']['render'] if v0 else float('nan'):.3f} s, "
          f"45 deg {v45['seconds']['render'] if v45 else float('nan'):.3f} s")
PY
echo "rc: tests=$tests_rc tools=$tools_rc"
