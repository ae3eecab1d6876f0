#!/usr/bin/env bash
# GPU timings of --skip none / macrocell / leap (issue 3), as run on the GPU machine:
#   run(command="bash bench/gpu_skip.sh", carry=[".bundle"]) with render and leapgen bundled.
# Shepp-Logan 512^3 (noise-free: large homogeneous regions) and with noise 0.01, 1024^2, step 0.5.
set -uo pipefail
OUT=${OUT:-/tmp/gpu_skip_out}
mkdir -p "$OUT"
TF="$OUT/tf.json"
echo '{"points": [[0,0,0,0,0],[0.1,0.2,0.3,0.8,0.02],[0.3,0.3,0.8,0.4,0.05],[0.6,0.9,0.5,0.2,0.1],[1,1,1,1,0.3]]}' > "$TF"
FRAME=(--tf "$TF" --size 1024x1024 --step 0.5 --orbit 30,20 -q)
# REAL_ONLY=1 skips the Shepp-Logan part (only the real volumes below).
for noise in $([ -n "${REAL_ONLY:-}" ] || echo 0 0.01); do
  src="synthetic:shepp-logan?n=512&noise=$noise"
  .bundle/run leapgen "$src" -q -o "$OUT/leap.h5" --stats "$OUT/leapgen_$noise.json" || exit 1
  for dev in cuda cpu; do
    # macrocell with bricks of 8^3 (the default), 16^3 and 32^3: fewer DDA steps per ray
    for cfg in none:8 macrocell:8 macrocell:16 macrocell:32; do
      skip=${cfg%%:*} brick=${cfg##*:}
      [ "$dev" = cpu ] && [ "$skip" = macrocell ] && continue
      tag=$skip; [ "$skip" = macrocell ] && [ "$brick" != 8 ] && tag=macrocell$brick
      .bundle/run render "$src" "${FRAME[@]}" --device $dev --skip $skip --brick $brick -o "$OUT/${tag}_$dev.pfm" --stats "$OUT/${tag}_${dev}_$noise.json"
      .bundle/run render "$src" "${FRAME[@]}" --device $dev --skip $skip --brick $brick -o "$OUT/${tag}_$dev.pfm" --stats "$OUT/${tag}_${dev}_$noise.json"
    done
    .bundle/run render "$OUT/leap.h5" "${FRAME[@]}" --device $dev -o "$OUT/leap_$dev.pfm" --stats "$OUT/leap_${dev}_$noise.json"
    .bundle/run render "$OUT/leap.h5" "${FRAME[@]}" --device $dev -o "$OUT/leap_$dev.pfm" --stats "$OUT/leap_${dev}_$noise.json"
    [ "$dev" = cuda ] && break  # the CPU at 1024^2 on 512^3 is measured on the build machine instead
  done
  for f in "$OUT"/*_"$noise".json; do
    python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[1].split('/')[-1], d.get('device',''), 'render_s', d.get('seconds',{}).get('render', d.get('seconds',{}).get('total')), 'samples/s', d.get('samples_per_second'), 'leaps', d.get('leaps'))" "$f" 2>/dev/null || true
  done
done

# Real volumes (issue 3's CPU benchmark, bench/skip_bench.py, on the GPU): the CT head (a few
# small homogeneous regions: the "never more than 5 % slower than none" case) and smoke.vdb
# (large empty and homogeneous regions: the "1.5x faster than macrocell" case), 1024^2, the same
# TF. The data come in the bundle: .bundle/data/headsq.raw.gz (the shared CT head) and
# .bundle/data/smoke.h5 (volconv of the shared smoke.vdb; the GPU build has no OpenVDB).
# Each time is the fastest of three runs; errors are against --skip none of the same device
# (bench/pfm_stdlib.py).
real_case() {  # name source reader-args... -- ranges...
  local name=$1 src=$2; shift 2
  local reader=() ranges=()
  while [ $# -gt 0 ] && [ "$1" != -- ]; do reader+=("$1"); shift; done
  shift
  ranges=("$@")
  local R=(--tf "$TF" --size "${SIZE:-1024x1024}" --step 0.5 --orbit 30,20 -q --device "${DEV:-cuda}" ${THREADS:+--threads $THREADS})
  local L=(${POLICY:+--leap $POLICY})
  for skip in none macrocell; do
    for rep in 1 2 3; do
      .bundle/run render "$src" "${reader[@]}" "${R[@]}" --skip $skip -o "$OUT/${name}_$skip.pfm" \
        --stats "$OUT/${name}_${skip}_$rep.json"
    done
  done
  for r in "${ranges[@]}"; do
    .bundle/run leapgen "$src" "${reader[@]}" -q --range "$r" -o "$OUT/${name}_leap.h5" \
      --stats "$OUT/${name}_leapgen_$r.json" || return 1
    for rep in 1 2 3; do
      .bundle/run render "$OUT/${name}_leap.h5" "${R[@]}" "${L[@]}" -o "$OUT/${name}_leap_$r.pfm" \
        --stats "$OUT/${name}_leap_${r}_$rep.json"
    done
  done
  OUT="$OUT" DEV="${DEV:-cuda}" TAG="${TAG:-}" python3 - "$name" "${ranges[@]}" <<'PY'
import json, os, sys
sys.path.insert(0, "bench")
from pfm_stdlib import errors  # noqa: E402
out, name, ranges = os.environ["OUT"], sys.argv[1], sys.argv[2:]
def best(tag):
    runs = [json.load(open(os.path.join(out, f"{name}_{tag}_{k}.json"))) for k in (1, 2, 3)]
    return min(runs, key=lambda s: s["seconds"]["render"])
none, mc = best("none"), best("macrocell")
tn, tm = none["seconds"]["render"], mc["seconds"]["render"]
rows = {"dataset": name, "device": none.get("device"), "none_s": tn, "macrocell_s": tm, "leap": []}
print(f"{name}{os.environ.get('TAG', '')} ({none.get('device')}): none {1e3 * tn:.3f} ms, macrocell {1e3 * tm:.3f} ms ({mc.get('skip')})")
for r in ranges:
    lp = best(f"leap_{r}")
    g = json.load(open(os.path.join(out, f"{name}_leapgen_{r}.json")))
    e = errors(os.path.join(out, f"{name}_leap_{r}.pfm"), os.path.join(out, f"{name}_none.pfm"))
    tl = lp["seconds"]["render"]
    rows["leap"].append({"range": float(r), "seconds": tl, "leaps": lp.get("leaps"), "skip": lp.get("skip"),
                         "leap_fraction": g.get("leap_fraction"), **e})
    print(f"  range {r}: leap {1e3 * tl:.3f} ms = x{tn / tl:.2f} vs none, x{tm / tl:.2f} vs macrocell; "
          f"{100 * g.get('leap_fraction', 0):.0f} % leap voxels, {lp.get('leaps')} leaps, "
          f"RMSE vs none {e['rmse']:.2e}, max {e['max_error']:.2e} ({lp.get('skip')})")
tag = os.environ.get("TAG", "")
json.dump(rows, open(os.path.join(out, f"real_{name}_{os.environ.get('DEV', 'cuda')}{tag}.json"), "w"), indent=1)
PY
  rm -f "$OUT"/${name}_*.pfm "$OUT/${name}_leap.h5"
}
# CUDA at 1024^2, then the host's CPU with 2 threads at 256^2 (skip_bench.py's frame: a quiet
# stand-in for the shared 2-core build machine).
# LEAP=always adds passes with the leap integrator forced (--leap always) where auto would take
# the plain path on the decoded volume.
configs="cuda:1024x1024 cpu:256x256:2"
[ -n "${LEAP:-}" ] && configs="cuda:1024x1024::$LEAP cpu:256x256:2:$LEAP $configs"
for cfg in $configs; do
  IFS=: read -r DEV SIZE THREADS POLICY <<< "$cfg"
  TAG=${POLICY:+_$POLICY}
  export DEV SIZE THREADS TAG POLICY
  if [ -f .bundle/data/headsq.raw.gz ]; then
    real_case ct-head .bundle/data/headsq.raw.gz --dims 64x64x93 --dtype i16 --spacing 3.2,3.2,1.5 -- 0 0.03 0.2
  fi
  if [ -f .bundle/data/smoke.h5 ]; then
    real_case smoke .bundle/data/smoke.h5 -- 0 0.01 0.03
  fi
done
