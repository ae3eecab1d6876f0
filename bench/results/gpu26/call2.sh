#!/usr/bin/env bash
# Eighteenth session, device call 2: the CUDA splat as kept (no per-row lists), built from the
# working tree (build-cuda, lean). 1. VdiGpu* and VdiSplat* tests. 2. Marschner-Lobb and
# Shepp-Logan 512^3 at 512^2 (step 0.5, ert 0.99, orbit 30/20, gamma 1, vdigen --device cuda):
# per angle 0/5/10/45/90 the CUDA raycast, then the march and the splat twice each, alternated
# (min kept), the splat's phases (HPV_VDI_SPLAT_PHASES=1), the images compared.
set -u
O=$OUT; T0=$(date +%s); W=/tmp/v26; mkdir -p $W $O/r; R=.bundle/run
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $O/r/gpu.txt
grep -m1 "model name" /proc/cpuinfo > $O/r/host.txt
timeout 200 $R hpv_tests --gtest_filter='VdiGpu*:VdiSplat*' > $O/r/tests.log 2>&1; echo "tests rc=$? at $(( $(date +%s) - T0 )) s"
grep -E "^\[  (PASSED|FAILED) |^\[  FAILED|Failure" $O/r/tests.log | head -20
cat > $W/soft.json <<'JSON'
{"points": [[0, 0, 0, 0, 0], [0.15, 0.2, 0.3, 0.8, 0], [0.22, 0.3, 0.5, 0.9, 0.03],
            [0.32, 0.95, 0.6, 0.2, 0.15], [0.5, 0.9, 0.8, 0.6, 0.06], [1, 1, 1, 1, 0.04]]}
JSON
F="--size 512x512 --step 0.5 --ert 0.99"
for sc in ml512 sl512; do
  case $sc in
    ml512) spec='synthetic:marschner-lobb?n=512'; tf="--tf-preset default" ;;
    sl512) spec='synthetic:shepp-logan?n=512'; tf="--tf $W/soft.json" ;;
  esac
  timeout 60 $R volconv "$spec" -o $W/$sc.raw -q || echo "volconv rc=$?"
  timeout 30 $R vdigen $W/$sc.raw $tf $F --orbit 30,20 --gamma 1 --device cuda -q -o $W/$sc.vdi.h5 --stats $O/r/${sc}_gen.json || echo "vdigen rc=$?"
  for a in 0 5 10 45 90; do
    az=$((30 + a))
    timeout 30 $R render $W/$sc.raw $tf $F --orbit $az,20 --device cuda -q -o $W/${sc}_ray_$a.pfm --stats $O/r/${sc}_ray_$a.json
    for rep in 1 2; do
      timeout 20 $R render --vdi $W/$sc.vdi.h5 --orbit $az,20 --size 512x512 --ert 0.99 --vdi-method march --device cuda -q -o $W/${sc}_march_$a.pfm --stats $O/r/${sc}_march_${a}_$rep.json
      HPV_VDI_SPLAT_PHASES=1 timeout 20 $R render --vdi $W/$sc.vdi.h5 --orbit $az,20 --size 512x512 --ert 0.99 --vdi-method splat --device cuda -q -o $W/${sc}_new_$a.pfm --stats $O/r/${sc}_new_${a}_$rep.json 2>> $O/r/${sc}_phases_$a.txt
    done
  done
done
python3 - $O/r $W <<'PY' 2>&1 | tee $O/r/summary.txt
import json, os, sys
import numpy as np
o, w = sys.argv[1], sys.argv[2]
def pfm(p):
    with open(p, "rb") as f:
        f.readline(); wd, ht = map(int, f.readline().split()); scale = float(f.readline())
        a = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4")
    return a.reshape(ht, wd, -1)[::-1]
def sec(p):
    try: return json.load(open(p))["seconds"]["render"] * 1e3
    except Exception: return float("nan")
for sc in ("ml512", "sl512"):
    for a in (0, 5, 10, 45, 90):
        ray = sec(f"{o}/{sc}_ray_{a}.json")
        t = {m: min(sec(f"{o}/{sc}_{m}_{a}_{r}.json") for r in (1, 2)) for m in ("march", "new")}
        try:
            d = np.abs(pfm(f"{w}/{sc}_new_{a}.pfm") - pfm(f"{w}/{sc}_march_{a}.pfm"))
            cmp = f"splat-march max {d.max():.2e} rmse {np.sqrt((d**2).mean()):.1e}"
        except Exception as e:
            cmp = f"images: {e}"
        ph = open(f"{o}/{sc}_phases_{a}.txt").read().strip().splitlines()[-1:] if os.path.exists(f"{o}/{sc}_phases_{a}.txt") else []
        print(f"{sc} {a:3d} deg: raycast {ray:.3f} march {t['march']:.3f} splat {t['new']:.3f} ms"
              f" (x raycast: march {ray/t['march']:.1f}, splat {ray/t['new']:.1f}) | {cmp} | {ph}")
PY
tar czf $O/r.tgz -C $O r
