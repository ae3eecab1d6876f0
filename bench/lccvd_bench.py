#!/usr/bin/python3
"""lccvd benchmark: thesis Tables 3.2 and 3.3 (Sec. 3.2.3) on the CPU.

    /usr/bin/python3 bench/lccvd_bench.py --build build --out bench/out [--quick] [--repeat R]

Table 3.2 (2-D, Balzer's constant and rho densities): strict CCVD (L = 0) for sites x points per
site in SITES x PPS; records wall time (the tool's solve seconds), alpha and delta_c
(`lccvd metrics`), peak RSS per point. --quick runs 1024 x 1024 only (both densities).
Table 3.3 (3-D data sets, L in LOOSENESS, no relaxation): q and time, plus random sampling's q.
Alpha target (issue 6): strict CCVD of 1024 x 1024 in Balzer et al.'s setup (regular grid of
points, torus, --init balzer) for seeds TARGET_SEEDS: alpha and time.
Every run passes --device cpu (--device auto would take a GPU where one is present).
Writes OUT/lccvd.json, OUT/lccvd_sites.png (2-D site distributions) and copies both into
bench/results/.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from render_bench import host_info  # noqa: E402

SITES = [1024, 4096, 16384]
PPS = [1024, 4096]
LOOSENESS = [5, 0.5, 0.3, 0.2, 0.1, 0]
DATA3D = [("abc", "synthetic:abc?n=262144", 512), ("argon", "synthetic:argon?n=262144", 64),
          ("droplets", "synthetic:droplets?n=81672", 24)]
TARGET_SPEC = "synthetic:balzer-constant?n=1048576&grid=1&periodic=1"
TARGET_SEEDS = [1, 2, 3]
DATA3D_QUICK = [("abc", "synthetic:abc?n=65536", 512), ("argon", "synthetic:argon?n=65536", 64),
                ("droplets", "synthetic:droplets?n=81672", 24)]


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] lccvd_bench: {msg}", file=sys.stderr, flush=True)


def lccvd_run(tool, spec, m, looseness, tmp, tag, extra=()):
    out = os.path.join(tmp, f"{tag}.h5")
    stats = os.path.join(tmp, f"{tag}.json")
    metrics = os.path.join(tmp, f"{tag}.metrics.json")
    cmd = [tool, spec, "-o", out, "-m", str(m), "-l", str(looseness), "-q", "--device", "cpu", "--stats", stats, *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - t0
    subprocess.run([tool, "metrics", out, "--points", spec, "--random", "--json", metrics], check=True)
    st = json.load(open(stats))
    me = json.load(open(metrics))["frames"][0]
    f = st["frame_stats"][0]
    return {"input": spec, "m": m, "looseness": looseness, "sites": st["sites"], "points": st["points"],
            "wall_s": wall, "solve_s": st["seconds"]["solve"], "load_s": st["seconds"]["load"],
            "init_s": f["seconds"]["init"], "exchange_s": f["seconds"]["exchange"],
            "iterations": f["iterations"], "stop": f["stop_reason"], "alpha": me["alpha"], "delta_c": me["delta_c"],
            "q": me["q"], "q_random": me["random"]["q"], "peak_rss_bytes_per_point": st["peak_rss_bytes_per_point"],
            "data_rss_bytes_per_point": st["data_rss_bytes_per_point"], "threads": st["threads"], "sites_file": out}


def plot(rows, path):
    try:
        import h5py
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        log(f"no plot ({e})")
        return
    rows = [r for r in rows if r.get("plot")]
    fig, axes = plt.subplots(1, len(rows), figsize=(6 * len(rows), 6))
    if len(rows) == 1:
        axes = [axes]
    for ax, r in zip(axes, rows):
        s = h5py.File(r["sites_file"])["particles/sites/position/value"][0]
        ax.scatter(s[:, 0], s[:, 1], s=2, c="k")
        ax.set_aspect("equal")
        ax.set_title(f"{r['input'].split('?')[0].split(':')[1]}: {r['sites']} sites x {r['m']}, L={r['looseness']}\n"
                     f"alpha={r['alpha']:.3f} delta_c={r['delta_c']:.4f} {r['solve_s']:.2f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="bench/out")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="repeat each Table 3.2 case (timings are noisy)")
    args = ap.parse_args()
    tool = os.path.join(args.build, "bin", "lccvd")
    os.makedirs(args.out, exist_ok=True)
    result = {"machine": host_info(), "quick": args.quick, "table_3_2": [], "table_3_3": [], "alpha_target": []}
    result["machine"]["lccvd_version"] = subprocess.run([tool, "--version"], capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        cases = [(1024, 1024)] if args.quick else [(s, m) for s in SITES for m in PPS]
        for density in ["balzer-constant", "balzer-rho"]:
            for sites, m in cases:
                spec = f"synthetic:{density}?n={sites * m}"
                for rep in range(args.repeat):
                    tag = f"{density}-{sites}-{m}-{rep}"
                    log(f"Table 3.2 {tag}")
                    r = lccvd_run(tool, spec, m, 0, tmp, tag)
                    r["repeat"] = rep
                    r["plot"] = rep == 0 and sites == cases[0][0] and m == cases[0][1]
                    result["table_3_2"].append(r)
                    log(f"  {r['solve_s']:.2f} s alpha {r['alpha']:.4f} delta_c {r['delta_c']:.5f}")
        for seed in TARGET_SEEDS:
            tag = f"target-seed{seed}"
            log(f"alpha target {tag}")
            r = lccvd_run(tool, TARGET_SPEC, 1024, 0, tmp, tag, ("--init", "balzer", "--seed", str(seed)))
            r["seed"] = seed
            result["alpha_target"].append(r)
            log(f"  {r['solve_s']:.2f} s alpha {r['alpha']:.4f} delta_c {r['delta_c']:.5f}")
        for name, spec, m in (DATA3D_QUICK if args.quick else DATA3D):
            for L in LOOSENESS:
                tag = f"{name}-{m}-{L}"
                log(f"Table 3.3 {tag}")
                r = lccvd_run(tool, spec, m, L, tmp, tag)
                r["dataset"] = name
                result["table_3_3"].append(r)
                log(f"  q {r['q']:.5f} (random {r['q_random']:.5f}) {r['solve_s']:.2f} s")
        plot(result["table_3_2"], os.path.join(args.out, "lccvd_sites.png"))
    for r in result["table_3_2"] + result["table_3_3"] + result["alpha_target"]:
        r.pop("sites_file", None)
    path = os.path.join(args.out, "lccvd.json")
    json.dump(result, open(path, "w"), indent=2)
    os.makedirs("bench/results", exist_ok=True)
    shutil.copy(path, "bench/results/lccvd.json")
    if os.path.exists(os.path.join(args.out, "lccvd_sites.png")):
        shutil.copy(os.path.join(args.out, "lccvd_sites.png"), "bench/results/lccvd_sites.png")
    log(f"wrote {path}")


if __name__ == "__main__":
    main()
