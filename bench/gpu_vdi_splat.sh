#!/usr/bin/env bash
# GPU checks and timings of the two VDI renderers (render --vdi --vdi-method march|splat), as
# run on the GPU machine.
#
# Here (the build machine), from the repository root:
#   cmake -S . -B build-cuda -DHPV_CUDA=ON -DHPV_OIIO=OFF -DHPV_OPENVDB=OFF -DHPV_NIFTI=OFF -DCMAKE_BUILD_TYPE=Release
#   nice cmake --build build-cuda -j2 --target hpv_tests render vdigen
#   /work/shared/tools/device-bundle .bundle build-cuda/tests/hpv_tests build-cuda/bin/render build-cuda/bin/vdigen \
#     build-cuda/bin/volconv
#   (with /.bundle/ and /build-cuda/ in .git/info/exclude)
# Then one device call:   run(command="bash bench/gpu_vdi_splat.sh", carry=[".bundle"])
#
# What it does (JSON stats and logs in $OUT, images in /tmp/gpu_vdi_splat_img; a summary table
# is printed last and kept in $OUT/summary.txt):
#   1. nvidia-smi (read only).
#   2. hpv_tests --gtest_filter='Vdi*:-VdiCli*': the VDI suite, VdiGpu.* included
#      (VdiGpu.SplatMatchesCpuSplat: the CUDA splat against the CPU splat and the CUDA march).
#   3. (below: also the CPU splat at 45 and 90 deg, the reference of both CUDA renderers)
#      For Marschner-Lobb 512^3 (preset "default") and Shepp-Logan 512^3 (the soft window of
#      bench/vdi_bench.py) at 512^2, step 0.5, ert 0.99, generating orbit 30,20, gamma 1
#      (vdigen --device cuda): the CUDA raycast, render --vdi --vdi-method march and splat
#      (--device cuda) at rotations 0, 5, 10, 45, 90 deg, each run twice (the second kept: the
#      first loads the modules), plus auto once (which method it picks), and the march with the
#      empty-space pyramid the CPU uses (HPV_VDI_MARCH_SKIP=on; off by default on the GPU, where
#      it was slower: the same-run comparison, which must give the same image). RMSE of each VDI
#      image against the raycast of the new view, and of splat against march.
#      SCENES=... ml1024 sl1024: the same scenes at 1024^3 (bundle volconv too).
# Environment: OUT, SCENES (ml512, sl512, ml1024, sl1024), SKIP_TESTS=1 (no test suite).
set -uo pipefail
OUT=${OUT:-/tmp/gpu_vdi_splat_out}
IMG=/tmp/gpu_vdi_splat_img
mkdir -p "$OUT" "$IMG"
TESTS=${HPV_GPU_TESTS_EXE:-hpv_tests}
ANGLES=(0 5 10 45 90)
AZ0=30
EL=20
cat > /tmp/soft_tf.json <<'JSON'
{"points": [[0, 0, 0, 0, 0], [0.15, 0.2, 0.3, 0.8, 0], [0.22, 0.3, 0.5, 0.9, 0.03],
            [0.32, 0.95, 0.6, 0.2, 0.15], [0.5, 0.9, 0.8, 0.6, 0.06], [1, 1, 1, 1, 0.04]]}
JSON

echo "== nvidia-smi"
nvidia-smi --query-gpu=name,driver_version,clocks.sm,clocks.max.sm,clocks.mem,memory.total,temperature.gpu,power.draw \
  --format=csv 2>&1 | tee "$OUT/gpu.txt"

tests_rc=0
if [ "${SKIP_TESTS:-0}" != 1 ]; then
  echo "== tests"
  .bundle/run "$TESTS" --gtest_filter='Vdi*:-VdiCli*' 2>&1 | tee "$OUT/tests.log"
  tests_rc=${PIPESTATUS[0]}
fi

tools_rc=0
step() { "$@" || { echo "FAILED ($?): $*"; tools_rc=1; }; }

scene() {  # name volume tf-args...
  local name=$1 vol=$2
  shift 2
  local frame=(--size 512x512 --step 0.5 --ert 0.99 "$@")
  echo "== $name: raycasts (cuda)"
  step .bundle/run render "$vol" "${frame[@]}" --orbit $AZ0,$EL --device cuda -q -o /tmp/warm.pfm
  for a in "${ANGLES[@]}"; do
    step .bundle/run render "$vol" "${frame[@]}" --orbit $((AZ0 + a)),$EL --device cuda -q \
      -o "$IMG/${name}_ray_$a.pfm" --stats "$OUT/${name}_ray_$a.json"
  done
  echo "== $name: vdigen gamma 1 (cuda)"
  step .bundle/run vdigen "$vol" "${frame[@]}" --orbit $AZ0,$EL --gamma 1 --device cuda -q \
    -o "/tmp/${name}.vdi.h5" --stats "$OUT/${name}_gen.json"
  for a in "${ANGLES[@]}"; do
    for m in march splat; do
      for rep in 1 2; do  # the second run is kept
        step .bundle/run render --vdi "/tmp/${name}.vdi.h5" --orbit $((AZ0 + a)),$EL --size 512x512 --ert 0.99 \
          --vdi-method $m --device cuda -q -o "$IMG/${name}_${m}_$a.pfm" --stats "$OUT/${name}_${m}_$a.json"
      done
    done
    # The march with the empty-space pyramid (off by default on the GPU): the same-run comparison.
    for rep in 1 2; do
      HPV_VDI_MARCH_SKIP=on step .bundle/run render --vdi "/tmp/${name}.vdi.h5" --orbit $((AZ0 + a)),$EL --size 512x512 \
        --ert 0.99 --vdi-method march --device cuda -q -o "$IMG/${name}_skip_$a.pfm" --stats "$OUT/${name}_skip_$a.json"
    done
    step .bundle/run render --vdi "/tmp/${name}.vdi.h5" --orbit $((AZ0 + a)),$EL --size 512x512 --ert 0.99 \
      --vdi-method auto --device cuda -q -o /tmp/auto.pfm --stats "$OUT/${name}_auto_$a.json"
  done
  # The CPU splat (geometry in double) as the reference of both CUDA renderers at 45 and 90 deg.
  for a in 45 90; do
    step .bundle/run render --vdi "/tmp/${name}.vdi.h5" --orbit $((AZ0 + a)),$EL --size 512x512 --ert 0.99 \
      --vdi-method splat --device cpu -q -o "$IMG/${name}_cpusplat_$a.pfm"
  done
}

# The 1024^3 scenes are converted to .raw once (volconv): making them takes longer than reading
# them back, and every raycast and vdigen run would make them again.
raw_of() {  # name synthetic-spec -> prints the .raw path
  local f=/tmp/$1.raw
  [ -f "$f" ] || step .bundle/run volconv "$2" -o "$f" -q >&2
  echo "$f"
}

# SCENES: which to run (default ml512 sl512), e.g. SCENES=ml512 when device time is short;
# ml1024 and sl1024 are the same scenes at 1024^3 (4 GiB of float32 each).
for sc in ${SCENES:-ml512 sl512}; do
  case "$sc" in
    ml512) scene ml512 'synthetic:marschner-lobb?n=512' --tf-preset default ;;
    sl512) scene sl512 'synthetic:shepp-logan?n=512' --tf /tmp/soft_tf.json ;;
    ml1024) scene ml1024 "$(raw_of ml1024 'synthetic:marschner-lobb?n=1024')" --tf-preset default ;;
    sl1024) scene sl1024 "$(raw_of sl1024 'synthetic:shepp-logan?n=1024')" --tf /tmp/soft_tf.json ;;
  esac
done

echo "== summary"
grep -E "^\[ *(OK|FAILED|SKIPPED|PASSED) *\]" "$OUT/tests.log" | tail -40
OUT="$OUT" IMG="$IMG" python3 - <<'PY' | tee "$OUT/summary.txt"
import json, os, sys
out, img = os.environ["OUT"], os.environ["IMG"]
angles = [0, 5, 10, 45, 90]

sys.path.insert(0, "bench")
from pfm_stdlib import errors  # noqa: E402


def diff(p, q):
    if not (os.path.exists(p) and os.path.exists(q)):
        return float("nan"), float("nan")
    e = errors(p, q)
    return e["rmse"], e["max_error"]

def load(name):
    p = os.path.join(out, name)
    return json.load(open(p)) if os.path.exists(p) else None

rows = []
for name in ("ml512", "sl512", "ml1024", "sl1024"):
    gen = load(f"{name}_gen.json")
    if gen is None and load(name + "_ray_0.json") is None:
        continue  # not run (SCENES)
    ray0 = load(name + "_ray_0.json") or {}
    # Generation overhead: the generating raycast against the plain raycast of the same view.
    overhead = (gen["seconds"]["generate"] / ray0["seconds"]["render"] - 1) if gen and ray0 else float("nan")
    print(f"{name}: device {ray0.get('device')}, "
          f"{gen['supersegments'] if gen else '?'} supersegments (gamma 1), VDI {gen['vdi_bytes'] if gen else '?'} bytes, "
          f"generation {1e3 * gen['seconds']['generate'] if gen else float('nan'):.3f} ms: overhead {100 * overhead:.0f} %")
    rows.append({"scene": name, "supersegments": (gen or {}).get("supersegments"), "vdi_bytes": (gen or {}).get("vdi_bytes"),
                 "generate_ms": 1e3 * gen["seconds"]["generate"] if gen else None, "generation_overhead": overhead})
    print(f"{'angle':>5} {'ray ms':>8} {'march ms':>9} {'x':>6} {'steps/ray':>9} {'skip ms':>9} {'max diff':>8} {'splat ms':>9} {'x':>6} {'rmse march':>10} "
          f"{'rmse splat':>10} {'splat-march rmse/max':>22} {'auto':>6}")
    for a in angles:
        ray, mar, spl, aut = (load(f"{name}_{k}_{a}.json") for k in ("ray", "march", "splat", "auto"))
        if not (ray and mar and spl):
            print(f"{a:5} missing")
            continue
        r_ms, m_ms, s_ms = (1e3 * j["seconds"]["render"] for j in (ray, mar, spl))
        em, _ = diff(f"{img}/{name}_march_{a}.pfm", f"{img}/{name}_ray_{a}.pfm")
        es, _ = diff(f"{img}/{name}_splat_{a}.pfm", f"{img}/{name}_ray_{a}.pfm")
        dr, dm = diff(f"{img}/{name}_splat_{a}.pfm", f"{img}/{name}_march_{a}.pfm")
        steps = mar.get("steps", float("nan")) / max(1, mar.get("rays", 1))  # march DDA steps and leaps per ray
        sk = load(f"{name}_skip_{a}.json")
        n_ms = 1e3 * sk["seconds"]["render"] if sk else float("nan")
        _, nx = diff(f"{img}/{name}_skip_{a}.pfm", f"{img}/{name}_march_{a}.pfm")  # 0: the same image
        print(f"{a:5} {r_ms:8.3f} {m_ms:9.3f} {r_ms / m_ms:6.1f} {steps:9.1f} {n_ms:9.3f} {nx:8.1e} {s_ms:9.3f} {r_ms / s_ms:6.1f} {em:10.4f} {es:10.4f} "
              f"{dr:10.2e}/{dm:9.2e} {(aut or {}).get('method', '?'):>6}")
        rows.append({"scene": name, "angle": a, "raycast_ms": r_ms, "march_ms": m_ms, "march_skip_ms": n_ms,
                     "skip_vs_march_max": nx, "splat_ms": s_ms,
                     "rmse_march": em, "rmse_splat": es, "splat_vs_march_rmse": dr, "splat_vs_march_max": dm,
                     "splat_fragments": spl.get("fragments"), "splat_bin_entries": spl.get("bin_entries"),
                     "march_cells": mar.get("cells"), "march_steps": mar.get("steps"), "auto": (aut or {}).get("method"),
                     "auto_estimate": (aut or {}).get("estimate")})
    for a in (45, 90):
        cs, cx = diff(f"{img}/{name}_splat_{a}.pfm", f"{img}/{name}_cpusplat_{a}.pfm")
        ms, mx = diff(f"{img}/{name}_march_{a}.pfm", f"{img}/{name}_cpusplat_{a}.pfm")
        print(f"  {a} deg against the CPU splat (rmse/max): CUDA splat {cs:.2e}/{cx:.2e}, CUDA march {ms:.2e}/{mx:.2e}")
        rows.append({"scene": name, "angle": a, "cuda_splat_vs_cpu_splat": [cs, cx], "cuda_march_vs_cpu_splat": [ms, mx]})
json.dump(rows, open(os.path.join(out, "summary.json"), "w"), indent=1)
PY
echo "rc: tests=$tests_rc tools=$tools_rc"
