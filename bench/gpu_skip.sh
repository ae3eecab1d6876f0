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
for noise in 0 0.01; do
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
