#!/usr/bin/python3
"""Distributed renderer benchmark (issue 8, the thesis's Sec. 7.2.3, Table 7.2, Fig. 7.14/7.15):
`mpirun -np P render VOLUME --distributed` along a camera path that zooms and orbits, for
P in RANKS and the variants standard, no redundancy, clustered bricks (BC), BC + no redundancy,
no job split, BC + no job split. Per frame: max and min rank render time, predicted against
measured time, compositing time; per run: the mean over the frames after the first (the first
has no timings to predict from) of the max rank time (Table 7.2's figure), of max/min, and the
speedup against P = 1 of the same variant measured in this run.

    /usr/bin/python3 bench/distributed_bench.py --render build/bin/render [--mpirun mpirun]
        [--ranks 1,2,3,4] [--threads 1] [--volume SPEC] [--size 256x256] [--frames 16]
        [--bricks 27] [--device cpu] [--speeds auto] [--out bench/out] [--quick]
    /usr/bin/python3 bench/distributed_bench.py --plot OUT/distributed.json   (matplotlib)

Runs with the standard library only (the GPU machine has no numpy); --plot draws the PNG.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

VARIANTS = [
    ("standard", []),
    ("no redundancy", ["--no-redundancy"]),
    ("clustered", ["--clustered"]),
    ("clustered + no redundancy", ["--clustered", "--no-redundancy"]),
    ("no job split", ["--no-split"]),
    ("clustered + no job split", ["--clustered", "--no-split"]),
]


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def run_one(a, ranks, variant_args, tmp, tag):
    stats = os.path.join(tmp, tag + ".json")
    cmd = [a.mpirun, "--oversubscribe", "--bind-to", "none", "-np", str(ranks), a.render, a.volume, "-q",
           "--distributed", "--device", a.device, "--threads", str(a.threads), "--camera-path", a.path,
           "--frames", str(a.frames), "--size", a.size, "--bricks", str(a.bricks),
           "-o", os.path.join(tmp, tag + "_%03d.pfm"), "--stats", stats, *variant_args]
    if a.speeds:
        cmd += ["--simulate-speed", ",".join(a.speeds.split(",")[:ranks])]
    if a.brick_memory:
        cmd += ["--brick-memory", a.brick_memory]
    if a.split_share:
        cmd += ["--split-share", a.split_share]
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    t0 = time.time()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr[-3000:]}")
    with open(stats) as f:
        s = json.load(f)
    s["wall_seconds"] = time.time() - t0
    return s


def summarize(s):
    frames = s["frames"][1:] or s["frames"]  # frame 0 has nothing to predict from
    mean = lambda xs: sum(xs) / max(len(xs), 1)
    pred_err = [abs(max(f["predicted_seconds"]) - f["max_rank_seconds"]) / f["max_rank_seconds"]
                for f in frames if f["max_rank_seconds"] > 0]
    return {
        "mean_max_rank_seconds": mean([f["max_rank_seconds"] for f in frames]),
        "mean_min_rank_seconds": mean([f["min_rank_seconds"] for f in frames]),
        "mean_max_over_min": mean([f["max_over_min"] for f in frames]),
        "worst_max_over_min": max(f["max_over_min"] for f in frames),
        "mean_composite_seconds": mean([f["composite_seconds"] for f in frames]),
        "mean_schedule_seconds": mean([f["schedule_seconds"] for f in frames]),
        "mean_frame_seconds": mean([f["frame_seconds"] for f in frames]),
        "mean_prediction_error": mean(pred_err),
        "mean_jobs": mean([f["jobs"] for f in frames]),
        "redundancy": s["redundancy"],
    }


def bench(a):
    ranks = [int(r) for r in a.ranks.split(",")]
    variants = VARIANTS[:2] if a.quick else VARIANTS
    out = {"volume": a.volume, "path": a.path, "size": a.size, "frames": a.frames, "bricks": a.bricks, "threads_per_rank": a.threads,
           "device": a.device, "speeds": a.speeds, "split_share": a.split_share, "host": os.uname().nodename, "cores": os.cpu_count(), "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in variants:
            base = None
            for p in ranks:
                s = run_one(a, p, args, tmp, f"v{len(out['runs'])}")
                row = {"variant": name, "ranks": p, **summarize(s), "devices": s.get("devices"),
                       "per_frame": [{k: f[k] for k in ("frame", "jobs", "rank_seconds", "predicted_seconds",
                                                        "max_rank_seconds", "min_rank_seconds", "composite_seconds",
                                                        "schedule_seconds")} for f in s["frames"]]}
                if p == 1:
                    base = row["mean_max_rank_seconds"]
                row["speedup_vs_1"] = base / row["mean_max_rank_seconds"] if base and row["mean_max_rank_seconds"] else None
                out["runs"].append(row)
                log(f"{name:28s} P={p}: max rank {1e3 * row['mean_max_rank_seconds']:8.2f} ms, max/min "
                    f"{row['mean_max_over_min']:.2f} (worst {row['worst_max_over_min']:.2f}), composite "
                    f"{1e3 * row['mean_composite_seconds']:.2f} ms, prediction error {100 * row['mean_prediction_error']:.1f} %")
    return out


def table(out):
    ranks = sorted({r["ranks"] for r in out["runs"]})
    lines = ["| variant | " + " | ".join(f"P={p}" for p in ranks) + " |", "|---" * (len(ranks) + 1) + "|"]
    for name in dict.fromkeys(r["variant"] for r in out["runs"]):
        cells = []
        for p in ranks:
            r = next((x for x in out["runs"] if x["variant"] == name and x["ranks"] == p), None)
            cells.append("" if r is None else f"{1e3 * r['mean_max_rank_seconds']:.1f} ms ({r['mean_max_over_min']:.2f})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with open(path) as f:
        out = json.load(f)
    runs = out["runs"]
    pmax = max(r["ranks"] for r in runs)
    std = next(r for r in runs if r["variant"] == "standard" and r["ranks"] == pmax)
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.5))
    fr = [f["frame"] for f in std["per_frame"]]
    ax[0].plot(fr, [1e3 * f["max_rank_seconds"] for f in std["per_frame"]], label="max rank (measured)")
    ax[0].plot(fr, [1e3 * f["min_rank_seconds"] for f in std["per_frame"]], label="min rank (measured)")
    ax[0].plot(fr, [1e3 * max(f["predicted_seconds"]) for f in std["per_frame"]], "--", label="max rank (predicted)")
    ax[0].plot(fr, [1e3 * f["composite_seconds"] for f in std["per_frame"]], ":", label="compositing")
    ax[0].set_xlabel("frame")
    ax[0].set_ylabel("ms")
    ax[0].set_title(f"standard, P = {pmax}")
    ax[0].legend()
    # Speedups against each variant's own P = 1 and the per-frame max/min ratio: both compare
    # times measured in one run, so a host that runs faster or slower between runs does not show.
    for name in dict.fromkeys(r["variant"] for r in runs):
        rs = sorted((r for r in runs if r["variant"] == name), key=lambda r: r["ranks"])
        if all(r.get("speedup_vs_1") for r in rs):
            ax[1].plot([r["ranks"] for r in rs], [r["speedup_vs_1"] for r in rs], "o-", label=name)
        ax[2].plot([r["ranks"] for r in rs], [r["mean_max_over_min"] for r in rs], "o-", label=name)
    ax[1].plot([1, pmax], [1, pmax], "k:", lw=0.8, label="linear")
    ax[1].set_xlabel("ranks")
    ax[1].set_ylabel("speedup over the variant's P = 1")
    ax[1].set_title("scaling")
    ax[1].legend(fontsize=8)
    ax[2].axhline(1.2, color="k", lw=0.8, ls=":")
    ax[2].set_xlabel("ranks")
    ax[2].set_ylabel("mean max/min rank time per frame")
    ax[2].set_title("Table 7.2 variants: balance")
    ax[2].legend(fontsize=8)
    fig.suptitle(f"{out['volume']} {out['size']}, {out.get('path', 'zoom-orbit')}, {out['bricks']} bricks, "
                 f"{out['device']}, {out['threads_per_rank']} threads per rank ({out['host']})", fontsize=9)
    fig.tight_layout()
    png = os.path.splitext(path)[0] + ".png"
    fig.savefig(png, dpi=110)
    log("wrote", png)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--render", default="build/bin/render")
    ap.add_argument("--mpirun", default="mpirun")
    ap.add_argument("--ranks", default="1,2,3,4")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--volume", default="synthetic:shepp-logan?n=128")
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--bricks", type=int, default=27)
    ap.add_argument("--path", default="zoom-orbit", help="--camera-path, e.g. zoom-orbit:3,0.7 (flies through the volume)")
    ap.add_argument("--brick-memory", default="")
    ap.add_argument("--split-share", default="", help="render --split-share (default: render's)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--speeds", default="", help="e.g. 1,0.5,1,0.75: --simulate-speed per rank")
    ap.add_argument("--out", default="bench/out")
    ap.add_argument("--name", default="distributed")
    ap.add_argument("--quick", action="store_true", help="standard and no redundancy only")
    ap.add_argument("--plot", help="draw the PNG of a JSON this script wrote, and exit")
    a = ap.parse_args()
    if a.plot:
        plot(a.plot)
        return
    out = bench(a)
    out["table"] = table(out)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, a.name + ".json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(out["table"])
    log("wrote", path)
    try:
        plot(path)
    except ImportError:
        log("no matplotlib here: run --plot", path, "where it is installed")


if __name__ == "__main__":
    main()
