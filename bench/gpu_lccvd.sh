#!/usr/bin/env bash
# GPU checks and timings of lccvd (issue 6, thesis Table 3.2), exactly as run on the GPU machine.
#
# Here (the build machine), from the repository root:
#   cmake -S . -B build-cuda -DHPV_CUDA=ON -DHPV_OIIO=OFF -DHPV_OPENVDB=OFF -DHPV_NIFTI=OFF -DCMAKE_BUILD_TYPE=Release
#   cmake --build build-cuda -j2 --target hpv_tests lccvd
#   rm -rf .bundle && /work/shared/tools/device-bundle .bundle build-cuda/tests/hpv_tests build-cuda/bin/lccvd
#   cp bench/gpu_lccvd.sh .bundle/      (so that the bundle alone suffices, whatever tree travels)
#   (with /.bundle/ and /build-cuda/ in .git/info/exclude)
# Then one device call:   run(command="bash .bundle/gpu_lccvd.sh", carry=[".bundle"], timeout_s=...)
#
# What it does (everything lands in $OUT: at most 8 files come back):
#   1. nvidia-smi: card, driver, memory (read only)                      -> gpu.txt
#   2. hpv_tests --gtest_filter='GpuLccvd*:LccvdSlots*:-LccvdSlots.DeviceCuda*': CUDA against CPU
#                                                                        -> tests.log
#      SANITIZE=1: also one GPU test under compute-sanitizer memcheck   -> sanitizer.log
#   3. Table 3.2 on the GPU: 2-D strict CCVD (L = 0), constant and rho densities, sites S x
#      points per site M, smallest first (CASES overrides, e.g. CASES="constant:1024:1024", or
#      "constant:4096:4096:grid" for Balzer et al.'s grid points on a torus, see run_case);
#      per case lccvd --device cuda --stats (solve time, iterations, peak device memory, peak
#      RSS) and lccvd metrics (alpha, delta_c, q); plus the CPU (all cores) on the smallest case.
#      Each case is capped by EXCHANGE_LIMIT seconds of exchange (--time-limit; stop_reason
#      "time" says it was cut) and CASE_TIMEOUT seconds in all; the summary is rewritten after
#      every case, so a run cut short keeps what finished                -> gpu_lccvd.json, cases.log
# Environment: OUT (default /tmp/gpu_lccvd_out), CASES, EXCHANGE_LIMIT (default 120),
# CASE_TIMEOUT (default 240), SKIP_TESTS=1, SKIP_METRICS=1 (timings only: the GPU path is
# deterministic, so a row's sites and metrics are those of an earlier run with the same
# iterations and energy; 172 of the 246 s of a 12-row call on the H200 were outside the solves),
# DEVICE (default cuda; cpu: a dry run without a GPU), LCCVD_ARGS (extra lccvd options for every
# case, e.g. "--group-size 64"), HPV_LCCVD_KERNEL (kernel variants for a same-run baseline:
# "warp", "heaps"; lib/cuda/lccvd_kernel.cu).
set -uo pipefail
OUT=${OUT:-/tmp/gpu_lccvd_out}
HERE=$(cd "$(dirname "$0")" && pwd)
RUN="$HERE/run"
[ -x "$RUN" ] || RUN=.bundle/run
WORK=/tmp/gpu_lccvd_work
mkdir -p "$OUT" "$WORK"
CASES=${CASES:-"constant:1024:1024 rho:1024:1024 constant:4096:1024 rho:4096:1024 constant:1024:4096 rho:1024:4096 constant:16384:1024 constant:4096:4096 rho:16384:1024 rho:4096:4096 constant:16384:4096 rho:16384:4096"}
EXCHANGE_LIMIT=${EXCHANGE_LIMIT:-120}
CASE_TIMEOUT=${CASE_TIMEOUT:-240}
DEVICE=${DEVICE:-cuda}

echo "== nvidia-smi"
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.max.sm --format=csv 2>&1 | tee "$OUT/gpu.txt"

tests_rc=0
if [ "${SKIP_TESTS:-0}" != 1 ]; then
  echo "== tests"
  "$RUN" hpv_tests --gtest_filter='GpuLccvd*:LccvdSlots*:-LccvdSlots.DeviceCuda*' 2>&1 | tee "$OUT/tests.log"
  tests_rc=${PIPESTATUS[0]}
fi
if [ "${SANITIZE:-0}" = 1 ]; then
  # Out-of-bounds and misaligned accesses of the kernels on a small time series with (C).
  echo "== compute-sanitizer memcheck"
  compute-sanitizer --tool memcheck --error-exitcode 3 "$RUN" hpv_tests \
    --gtest_filter='GpuLccvd.FramesAndRelaxationKeepCapacities' 2>&1 | tail -20 | tee "$OUT/sanitizer.log"
  [ "${PIPESTATUS[0]}" = 0 ] || tests_rc=1
fi

# case NAME DENSITY S M DEVICE [SETUP]; SETUP: random (default: uniform random points, thesis
# init), grid (Balzer et al.'s setup for constant density: points on a regular grid, periodic
# domain, thesis init) or balzer (the same with --init balzer)
run_case() {
  local name=$1 density=$2 S=$3 M=$4 dev=$5 setup=${6:-random}
  local n=$((S * M)) pts="synthetic:balzer-$2?n=$((S * M))&seed=1" init=thesis
  case "$setup" in
    grid) pts="$pts&grid=1&periodic=1" ;;
    balzer) pts="$pts&grid=1&periodic=1"; init=balzer ;;
  esac
  echo "== $name: $density, $S sites x $M points ($n points), setup $setup, --device $dev"
  # shellcheck disable=SC2086  # LCCVD_ARGS: extra options, split on spaces (e.g. --group-size 64)
  timeout "$CASE_TIMEOUT" "$RUN" lccvd "$pts" -o "$WORK/$name.h5" -m "$M" --device "$dev" -q --init "$init" ${LCCVD_ARGS:-} \
    --time-limit "$EXCHANGE_LIMIT" --stats "$WORK/$name.stats.json" || { echo "FAILED or timed out ($?): $name"; return 1; }
  [ "${SKIP_METRICS:-0}" = 1 ] && return 0
  timeout "$CASE_TIMEOUT" "$RUN" lccvd metrics "$WORK/$name.h5" --points "$pts" --json "$WORK/$name.metrics.json" ||
    echo "metrics FAILED or timed out ($?): $name"
}

summarize() {
  WORK="$WORK" python3 - "$@" <<'PY' > "$OUT/gpu_lccvd.json"
import json, os, sys
work = os.environ["WORK"]
rows = []
for name in sys.argv[1:]:
    row = {"case": name}
    try:
        st = json.load(open(os.path.join(work, name + ".stats.json")))
        f = st["frame_stats"][0]
        row.update(device=st["device"], gpu=st.get("gpu"), points=st["points"], sites=st["sites"],
                   seconds_solve=st["seconds"]["solve"], seconds_total=st["seconds"]["total"],
                   seconds_init=f["seconds"]["init"], seconds_exchange=f["seconds"]["exchange"],
                   seconds_exchange_store=f["seconds"].get("exchange_store"), lockstep_steps=f.get("lockstep_steps"),
                   seconds_exchange_plan=f["seconds"].get("exchange_plan"),
                   seconds_exchange_kernel=f["seconds"].get("exchange_kernel"),
                   iterations=f["iterations"], stop_reason=f["stop_reason"], energy=f["energy"],
                   peak_device_bytes=st.get("peak_device_bytes"), peak_rss_bytes=st["peak_rss_bytes"])
    except (OSError, KeyError, ValueError) as e:
        row["error"] = "no stats: " + str(e)
    try:
        m = json.load(open(os.path.join(work, name + ".metrics.json")))["frames"][0]
        row.update(alpha=m["alpha"], delta_c=m["delta_c"], q=m["q"])
    except (OSError, KeyError, ValueError):
        pass
    rows.append(row)
print(json.dumps({"cases": rows}, indent=1))
PY
}

done_cases=()
cases_rc=0
echo 0 > "$WORK/cases_rc"
{
  for c in $CASES; do
    IFS=: read -r density S M setup <<<"$c"
    name="gpu_${density}_${S}x${M}${setup:+_$setup}"
    run_case "$name" "$density" "$S" "$M" "$DEVICE" "${setup:-random}" || cases_rc=1
    done_cases+=("$name")
    summarize "${done_cases[@]}"
    if [ "$c" = "constant:1024:1024" ]; then
      run_case cpu_constant_1024x1024 constant 1024 1024 cpu || cases_rc=1
      done_cases+=(cpu_constant_1024x1024)
      summarize "${done_cases[@]}"
    fi
  done
  echo "$cases_rc" > "$WORK/cases_rc"
} 2>&1 | tee "$OUT/cases.log"
cases_rc=$(cat "$WORK/cases_rc")

echo "== summary"
python3 - "$OUT/gpu_lccvd.json" <<'PY'
import json, sys
rows = json.load(open(sys.argv[1]))["cases"]
print(f"{'case':28} {'device':6} {'solve s':>8} {'exch s':>8} {'store s':>8} {'kern s':>7} {'plan s':>7} {'iter':>5} {'stop':>10} {'alpha':>7} {'delta_c':>8} {'q':>6} {'dev MiB':>8}")
for r in rows:
    if "error" in r:
        print(f"{r['case']:28} {r['error']}")
        continue
    dev = (r.get("peak_device_bytes") or 0) / 2**20
    print(f"{r['case']:28} {r['device']:6} {r['seconds_solve']:8.2f} {r['seconds_exchange']:8.2f} "
          f"{r.get('seconds_exchange_store') or 0:8.2f} {r.get('seconds_exchange_kernel') or 0:7.2f} "
          f"{r.get('seconds_exchange_plan') or 0:7.2f} {r['iterations']:5d} "
          f"{r['stop_reason']:>10} {r.get('alpha', float('nan')):7.4f} {r.get('delta_c', float('nan')):8.4f} "
          f"{r.get('q', float('nan')):6.3f} {dev:8.1f}")
print("gpu:", next((r.get("gpu") for r in rows if r.get("gpu")), None))
PY
echo "rc: tests=$tests_rc cases=$cases_rc"
