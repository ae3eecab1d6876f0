#!/usr/bin/env bash
# Fourteenth session: the VDI march with the next cell's head loaded ahead (render_pf) and the
# same in float (render_f32, speed only: float loses cells at 90 deg) against HEAD (render).
set -uo pipefail
B=$(cd "$(dirname "$0")" && pwd)
W=/tmp/pf_w; rm -rf $W; mkdir -p $W/img
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv > $W/gpu.txt 2>&1; cat $W/gpu.txt
cat > $W/soft_tf.json <<'JSON'
{"points": [[0, 0, 0, 0, 0], [0.15, 0.2, 0.3, 0.8, 0], [0.22, 0.3, 0.5, 0.9, 0.03],
            [0.32, 0.95, 0.6, 0.2, 0.15], [0.5, 0.9, 0.8, 0.6, 0.06], [1, 1, 1, 1, 0.04]]}
JSON
$B/run vdigen 'synthetic:marschner-lobb?n=512' --tf-preset default --size 512x512 --step 0.5 --ert 0.99 --orbit 30,20 --gamma 1 --device cuda -q -o $W/ml512.vdi.h5
$B/run vdigen 'synthetic:shepp-logan?n=512' --tf $W/soft_tf.json --size 512x512 --step 0.5 --ert 0.99 --orbit 30,20 --gamma 1 --device cuda -q -o $W/sl512.vdi.h5
for name in ml512 sl512; do
  for a in 10 45 90; do
    for rep in 1 2 3; do
      for v in render render_pf render_f32; do
        for sk in off on; do
          HPV_VDI_MARCH_SKIP=$sk $B/run $v --vdi $W/$name.vdi.h5 --orbit $((30 + a)),20 --size 512x512 --ert 0.99 --vdi-method march --device cuda -q \
            -o $W/img/${name}_${v}_${sk}_$a.pfm --stats $W/${name}_${v}_${sk}_${a}_$rep.json
        done
      done
    done
  done
done
W=$W python3 - <<'PY' | tee $W/summary.txt
import json, os, array
W = os.environ["W"]
def pfm(p):
    b = open(p, "rb").read(); parts = b.split(b"\n", 3); w, h = map(int, parts[1].split())
    a = array.array("f"); a.frombytes(parts[3][:w * h * (12 if parts[0] == b"PF" else 16)]); return a
for name in ("ml512", "sl512"):
    for a in (10, 45, 90):
        for sk in ("off", "on"):
            row = []
            for v in ("render", "render_pf", "render_f32"):
                ts = [json.load(open(f"{W}/{name}_{v}_{sk}_{a}_{r}.json"))["seconds"]["render"] * 1e3 for r in (1, 2, 3)]
                x, y = pfm(f"{W}/img/{name}_{v}_{sk}_{a}.pfm"), pfm(f"{W}/img/{name}_render_off_{a}.pfm")
                mx = max(abs(p - q) for p, q in zip(x, y))
                row.append(f"{v[7:] or 'head'} {min(ts):.3f} ({' '.join('%.3f' % t for t in ts)}; max diff {mx:.1e})")
            print(name, a, "skip", sk, " | ".join(row))
PY
tar czf $OUT/pf.tgz -C $W --exclude=img --exclude='*.h5' .
