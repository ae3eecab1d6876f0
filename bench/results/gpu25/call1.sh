#!/usr/bin/env bash
# Seventeenth session, device call 1 (H100 asked for): issue 6's Table 3.2, all 14 rows, timings
# only (main 22a62b2's lccvd), then issue 4's VDI generation A/B of branch vdigen-regs (vdi.sh,
# its build steps in its header). Bundle: /tmp/lccvd (main), /tmp/vdigen_base (main),
# /tmp/vdigen and /tmp/vdigen_lb8 (branch), /tmp/render, /tmp/volconv (main),
# /tmp/hpv_tests (branch), plus bench/gpu_lccvd.sh and this directory's vdi.sh.
set -u
ALL=$OUT; T0=$(date +%s); mkdir -p "$ALL/lccvd"
OUT=$ALL/lccvd SKIP_TESTS=1 SKIP_METRICS=1 EXCHANGE_LIMIT=60 CASE_TIMEOUT=100 \
  CASES="constant:24576:1500:grid rho:24576:1500 constant:4096:4096:grid constant:8192:4096:grid rho:1024:4096 constant:16384:4096:grid rho:4096:4096 rho:16384:4096 constant:1024:4096:grid constant:2048:4096:grid rho:2048:4096 rho:8192:4096 constant:8192:8192:grid rho:8192:8192" \
  timeout 330 bash .bundle/gpu_lccvd.sh > "$ALL/lccvd/log.txt" 2>&1
echo "lccvd rc=$? at $(( $(date +%s) - T0 )) s"; grep -m1 "model name" /proc/cpuinfo > "$ALL/lccvd/host.txt"
tail -30 "$ALL/lccvd/log.txt"
(cd "$ALL" && tar czf lccvd.tgz lccvd && rm -rf lccvd)
OUT=$ALL timeout $(( 570 - ($(date +%s) - T0) )) bash .bundle/vdi.sh
echo "all done at $(( $(date +%s) - T0 )) s"
