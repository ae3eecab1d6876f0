#!/usr/bin/env bash
# alpha over seeds 2..5 on the CPU (whose seed-1 results equal the GPU's) for constant-density grid rows.
for row in 1024:4096 2048:4096 4096:4096 24576:1500 16384:4096 8192:8192; do
  IFS=: read S M <<<"$row"; n=$((S*M)); P="synthetic:balzer-constant?n=$n&seed=1&grid=1&periodic=1"
  for s in 1 2 3 4 5; do
    t=c${S}x${M}_s$s
    [ -f $t.metrics.json ] && continue
    [ $row = 8192:4096 ] && continue
    /work/main/build/bin/lccvd "$P" -o $t.h5 -m $M --device cpu -q --init thesis --seed $s --stats $t.json > $t.log 2>&1
    /work/main/build/bin/lccvd metrics $t.h5 --points "$P" --json $t.metrics.json >> $t.log 2>&1
    rm -f $t.h5
  done
done
