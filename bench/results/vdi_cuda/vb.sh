#!/usr/bin/env bash
# bench/vdi_bench.py --device cuda on the card (repeat 1: a dedicated machine), a scene per run so
# that each one's results are saved (tarred) as it ends.
W=/tmp/vb_w; rm -rf $W; mkdir -p $W
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $W/gpu.txt
for sc in "shepp-logan 1024" "shepp-logan 512" "marschner-lobb 512"; do
  n=${sc// /_}
  echo "$(date +%T) $sc"
  python3 bench/vdi_bench.py --build .bundle --out $W/$n --device cuda --repeat 1 --scenes "$sc" > $W/$n.txt 2> $W/$n.log
  echo "rc=$?"; tail -8 $W/$n.txt
  tar czf $OUT/vb.tgz.tmp -C $W . && mv $OUT/vb.tgz.tmp $OUT/vb.tgz
done
echo "$(date +%T) end"
