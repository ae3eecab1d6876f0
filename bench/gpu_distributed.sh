#!/usr/bin/env bash
# The distributed renderer on the GPU machine (one GPU, 16 cores): its GPU tests, several MPI
# ranks sharing the GPU (render --distributed --device cuda) against the single-process CUDA
# image, and bench/distributed_bench.py with CPU ranks (4 threads each) on the host's cores.
#
# Here (the build machine), from the repository root:
#   cmake -S . -B build-cuda -DHPV_CUDA=ON -DHPV_OIIO=OFF -DHPV_OPENVDB=OFF -DHPV_NIFTI=OFF -DCMAKE_BUILD_TYPE=Release
#   nice cmake --build build-cuda -j2 --target hpv_tests render
#   /work/shared/tools/device-bundle .bundle build-cuda/tests/hpv_tests build-cuda/bin/render
#   scripts/mpi-bundle .bundle          (Open MPI's runtime: the GPU machine has none)
# Then one device call:   run(command="bash bench/gpu_distributed.sh", carry=[".bundle"])
# Results in $OUT: tests.log, gpu_ranks.txt, distributed_cpu16.json, distributed_speeds.json.
# A multi-GPU machine (nvidia-h100-x2 or larger) would run the same with one rank per GPU:
#   .bundle/mpirun --bind-to none -np G /tmp/hpv-bundle/bin/render VOLUME --distributed --device cuda ...
# and   python3 bench/distributed_bench.py --mpirun .bundle/mpirun --render /tmp/hpv-bundle/bin/render \
#         --device cuda --ranks 1,2,4,8 --volume 'synthetic:shepp-logan?n=512' --size 1024x1024
set -uo pipefail
OUT=${OUT:-/tmp/gpu_distributed_out}
mkdir -p "$OUT"
QUICK=${QUICK:-0}
# The camera path: a turn closing in from 3 to 0.7 bounding-sphere radii, through the volume
# at the end, where a few bricks carry most of the cost (what redundancy and splitting are for).
CPATH=${CPATH:-zoom-orbit:3,0.7}
.bundle/run render --version | tee "$OUT/version.txt"
R=/tmp/hpv-bundle/bin/render
MPI=.bundle/mpirun

echo "== nvidia-smi"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>&1 | tee "$OUT/gpu.txt"

if [ "${SKIP_TESTS:-0}" != 1 ]; then
  echo "== tests"
  timeout 300 .bundle/run hpv_tests --gtest_filter="${TESTS_FILTER:-GpuBricks*:Gpu*:VdiGpu*:Brick*}" 2>&1 | tail -40 | tee "$OUT/tests.log"
fi

FR=${FRAMES:-48}; [ "$QUICK" = 1 ] && FR=8
if [ "${SKIP_MAIN:-0}" != 1 ]; then
echo "== ranks sharing the GPU against the single-process CUDA image"
V='synthetic:shepp-logan?n=256'
T=/tmp/gd; mkdir -p $T
$R "$V" -q --device cuda --orbit 30,20 --size 512x512 --ert 1 -o $T/single.pfm --stats $T/single.json
for np in 1 2 4; do
  timeout 120 $MPI --oversubscribe --bind-to none -np $np $R "$V" -q --distributed --device cuda --orbit 30,20 \
    --size 512x512 --ert 1 --bricks 27 -o $T/gpu$np.pfm --stats $OUT/gpu_ranks$np.json > $T/log$np 2>&1
  echo "np=$np rc=$? $(python3 bench/pfm_stdlib.py $T/gpu$np.pfm $T/single.pfm 2>&1)"
done | tee "$OUT/gpu_ranks.txt"
timeout 120 $MPI --oversubscribe --bind-to none -np 2 $R "$V" -q --distributed --device cpu --threads 8 --orbit 30,20 \
  --size 512x512 --ert 1 --bricks 27 -o $T/cpu2.pfm > $T/logc 2>&1
echo "cpu np=2 against the CUDA single image: $(python3 bench/pfm_stdlib.py $T/cpu2.pfm $T/single.pfm 2>&1)" | tee -a "$OUT/gpu_ranks.txt"

echo "== CPU ranks, 4 threads each, memory for every brick (full redundancy): scaling"
FR=${FRAMES:-48}; [ "$QUICK" = 1 ] && FR=8
timeout 300 python3 bench/distributed_bench.py --mpirun $MPI --render $R --path "$CPATH" --ranks 1,2,3,4 --threads 4 --quick \
  --volume 'synthetic:shepp-logan?n=128' --size 256x256 --frames $FR --bricks 27 --out "$OUT" --name distributed_cpu16 \
  2>&1 | grep -v -e dlopen -e Perhaps | tail -12
echo "== Table 7.2: memory for 10 of the 27 bricks per rank (the thesis's setting), 3 and 4 ranks, every variant"
timeout 300 python3 bench/distributed_bench.py --mpirun $MPI --render $R --path "$CPATH" --ranks 3,4 --threads 4 --brick-memory 3.7M \
  --volume 'synthetic:shepp-logan?n=128' --size 256x256 --frames $FR --bricks 27 --out "$OUT" --name distributed_cap10 \
  2>&1 | grep -v -e dlopen -e Perhaps | tail -20
echo "== ranks sharing the GPU (Table 7.2's two main variants; one GPU, so not a scaling measurement)"
timeout 200 python3 bench/distributed_bench.py --mpirun $MPI --render $R --path "$CPATH" --ranks 1,2,4 --threads 4 --device cuda \
  --volume 'synthetic:shepp-logan?n=256' --size 512x512 --frames 16 --bricks 27 --quick --out "$OUT" --name distributed_gpu_shared \
  2>&1 | grep -v -e dlopen -e Perhaps | tail -8
echo "== simulated unequal devices (speeds 1, 0.5, 1, 0.25)"
timeout 200 python3 bench/distributed_bench.py --mpirun $MPI --render $R --path "$CPATH" --ranks 4 --threads 4 --speeds 1,0.5,1,0.25 \
  --volume 'synthetic:shepp-logan?n=128' --size 256x256 --frames $FR --bricks 27 --quick --out "$OUT" --name distributed_speeds \
  2>&1 | grep -v -e dlopen -e Perhaps | tail -10
fi
if [ "${SPLIT_SWEEP:-0}" = 1 ]; then
  echo "== job splitting: --split-share 0.5 (default), 0.25, 0.125 against --no-split, P = 4"
  for share in 0.5 0.25 0.125; do
    timeout 200 python3 bench/distributed_bench.py --mpirun $MPI --render $R --path "$CPATH" --ranks 4 --threads 4 \
      --split-share $share --volume 'synthetic:shepp-logan?n=128' --size 256x256 --frames $FR --bricks 27 --quick \
      --out "$OUT" --name distributed_split_$share 2>&1 | grep -v -e dlopen -e Perhaps | grep "P=4"
  done
fi
