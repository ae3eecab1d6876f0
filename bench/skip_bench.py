#!/usr/bin/python3
"""Skipping benchmark (issue 3, the thesis's Fig. 4.3/4.4): for each data set and leapgen range,
render time with --skip none / macrocell / leap, speedups, mean leap, and image RMSE / max error
against --reference. Writes OUT/skip.json and OUT/skip.png (speedup against error).

    /usr/bin/python3 bench/skip_bench.py --build build --data ../shared/data [--out bench/out] [--quick]

Every time is the render phase of `render --stats` (best of REPS runs), measured in this run; the
baseline (--skip none) is measured on the same machine in the same run, so ratios are honest.
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from render_bench import image_errors, log, read_pfm, run  # noqa: E402

RANGES = [0.0, 0.01, 0.03, 0.1, 0.2]
# Every material visible (not only empty space skippable): the case leaping is for.
TF = {"points": [[0, 0, 0, 0, 0], [0.1, 0.2, 0.3, 0.8, 0.02], [0.3, 0.3, 0.8, 0.4, 0.05],
                 [0.6, 0.9, 0.5, 0.2, 0.1], [1, 1, 1, 1, 0.3]]}


def datasets(data, n):
    vol = os.path.join(data, "volumes")
    head = os.path.join(vol, "headsq_64x64x93_int16le.raw.gz")
    return [
        {"name": f"shepp-logan-{n}", "input": f"synthetic:shepp-logan?n={n}&noise=0.01", "reader": []},
        {"name": "ct-head", "input": head, "reader": ["--dims", "64x64x93", "--dtype", "i16", "--spacing", "3.2,3.2,1.5"]},
        {"name": "smoke", "input": os.path.join(vol, "smoke.vdb"), "reader": []},
    ]


def render(bin_dir, src, reader, tmp, tag, extra, reps):
    img, st = os.path.join(tmp, tag + ".pfm"), os.path.join(tmp, tag + ".json")
    best = None
    for _ in range(reps):
        run([os.path.join(bin_dir, "render"), src, *reader, "-q", "-o", img, "--stats", st, *extra])
        with open(st) as f:
            s = json.load(f)
        if best is None or s["seconds"]["render"] < best["seconds"]["render"]:
            best = s
    return read_pfm(img), best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--data", default="../shared/data")
    ap.add_argument("--out", default="bench/out")
    ap.add_argument("--quick", action="store_true", help="n=256 phantom, 2 ranges, 1 repetition")
    ap.add_argument("--size", default="256x256")
    args = ap.parse_args()
    bin_dir = os.path.join(args.build, "bin")
    os.makedirs(args.out, exist_ok=True)
    n = 256 if args.quick else 512
    ranges = [0.0, 0.03] if args.quick else RANGES
    reps = 1 if args.quick else 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tf = os.path.join(tmp, "tf.json")
        with open(tf, "w") as f:
            json.dump(TF, f)
        common = ["--tf", tf, "--size", args.size, "--orbit", "30,20", "--device", "cpu"]
        for ds in datasets(args.data, n):
            if not ds["input"].startswith("synthetic:") and not os.path.exists(ds["input"]):
                log(f"{ds['name']}: {ds['input']} missing, skipped")
                continue
            log(f"{ds['name']}: reference")
            ref, _ = render(bin_dir, ds["input"], ds["reader"], tmp, "ref", common + ["--reference"], 1)
            base = {}
            for skip in ("none", "macrocell"):
                img, st = render(bin_dir, ds["input"], ds["reader"], tmp, skip, common + ["--skip", skip], reps)
                base[skip] = {"seconds": st["seconds"]["render"], "samples": st["samples"], **image_errors(img, ref)}
                log(f"{ds['name']}: {skip} {base[skip]['seconds']:.3f} s rmse {base[skip]['rmse']:.2e}")
            for r in ranges:
                h5 = os.path.join(tmp, "leap.h5")
                gst = os.path.join(tmp, "leapgen.json")
                run([os.path.join(bin_dir, "leapgen"), ds["input"], *ds["reader"], "-q", "-o", h5, "--range", str(r),
                     "--stats", gst])
                with open(gst) as f:
                    g = json.load(f)
                img, st = render(bin_dir, h5, [], tmp, "leap", common, reps)
                e = image_errors(img, ref)
                row = {"dataset": ds["name"], "range": r, "leapgen_seconds": g["seconds"],
                       "leap_fraction": g["leap_fraction"], "mean_leap_voxels": g["mean_leap"]["voxels"],
                       "none": base["none"], "macrocell": base["macrocell"],
                       "leap": {"seconds": st["seconds"]["render"], "samples": st["samples"], "leaps": st["leaps"],
                                "path": st.get("skip"), **e},
                       "speedup_vs_none": base["none"]["seconds"] / st["seconds"]["render"],
                       "speedup_vs_macrocell": base["macrocell"]["seconds"] / st["seconds"]["render"],
                       "macrocell_speedup_vs_none": base["none"]["seconds"] / base["macrocell"]["seconds"]}
                rows.append(row)
                log(f"{ds['name']} R={r}: leapgen {g['seconds']['total']:.2f} s, leap {st['seconds']['render']:.3f} s "
                    f"(x{row['speedup_vs_none']:.2f} vs none, x{row['speedup_vs_macrocell']:.2f} vs macrocell), "
                    f"rmse {e['rmse']:.2e} max {e['max_error']:.2e}")
    out = {"benchmark": "skip", "image": args.size, "quick": args.quick, "tf": TF, "nproc": os.cpu_count(), "rows": rows}
    with open(os.path.join(args.out, "skip.json"), "w") as f:
        json.dump(out, f, indent=2)
    plot(rows, os.path.join(args.out, "skip.png"))
    log(f"wrote {args.out}/skip.json and skip.png")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name in sorted({r["dataset"] for r in rows}):
        rs = [r for r in rows if r["dataset"] == name]
        ax.plot([max(r["leap"]["rmse"], 1e-7) for r in rs], [r["speedup_vs_none"] for r in rs], "o-", label=f"{name} leap")
        ax.plot([max(rs[0]["macrocell"]["rmse"], 1e-7)], [rs[0]["macrocell_speedup_vs_none"]], "s", label=f"{name} macrocell")
        for r in rs:
            ax.annotate(f"{100 * r['range']:g}%", (max(r["leap"]["rmse"], 1e-7), r["speedup_vs_none"]), fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("RMSE vs --reference")
    ax.set_ylabel("speedup over --skip none")
    ax.axvline(1e-3, color="grey", lw=0.5, ls="--")
    ax.legend(fontsize=7)
    ax.set_title("leap (per range) and macrocell against plain raycasting")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
