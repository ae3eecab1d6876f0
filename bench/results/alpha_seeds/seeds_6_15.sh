S=8192; M=4096; n=$((S*M)); P="synthetic:balzer-constant?n=$n&seed=1&grid=1&periodic=1"
for s in 6 7 8 9 10 11 12 13 14 15; do
  t=c${S}x${M}_s$s
  [ -f $t.metrics.json ] && continue
  /work/main/build/bin/lccvd "$P" -o $t.h5 -m $M --device cpu -q --init thesis --seed $s --stats $t.json > $t.log 2>&1
  /work/main/build/bin/lccvd metrics $t.h5 --points "$P" --json $t.metrics.json >> $t.log 2>&1
  rm -f $t.h5
done
