#!/usr/bin/python3
"""simmat benchmark (issue 7): accuracy against run time, and throughput as sharded jobs.

    /usr/bin/python3 bench/simmat_bench.py --build build --out bench/out [--quick] [--data DIR]

1. Quality sweep on synthetic:regions (ground truth known): for each similarity threshold
   epsilon, `simmat run` is timed and its clusters are scored by the adjusted Rand index against
   the regions the generator planted (computed here independently from the generator's
   definition in lib/simmat/synthetic_field.cpp), with the fraction of matrix cells the block
   lower bound let it skip.
2. Throughput: for synthetic:karman at the thesis's size (301 x 101 x 800; 151 x 51 x 400 with
   --quick) and for the netCDF field in DATA/fields, `simmat extract` with 1 and with 2 shards
   (each shard a separate process, as a cluster job would run it), then `merge` and `cluster`.
   Per run: seconds of field loading/generation, Task 1, Tasks 2-4 (fused per signal), matrix
   cells per second per core, peak RSS; end to end sequentially and as if the shards ran in
   parallel (slowest shard + merge + cluster). The merged file of 2 shards is compared with the
   1-shard file by h5diff (it must be identical).

Writes OUT/simmat.json and OUT/simmat.png.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from leapgen_bench import run  # noqa: E402
from render_bench import host_info  # noqa: E402

EPSILONS = [0.03, 0.05, 0.1, 0.2, 0.3]
REGIONS = (24, 24, 192)  # w, h, t


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] simmat_bench: {msg}", file=sys.stderr, flush=True)


def regions_truth(w, h, t):
    """The planted regions of synthetic:regions, [T, H, W]: quadrant q (0 top-left, 1 top-right,
    2 bottom-left, 3 bottom-right) oscillates in its window [a_q, b_q); label q + 1 there, else 0."""
    a = [0, t // 4, 0, t // 8]
    b = [t, t, 3 * t // 4, 7 * t // 8]
    out = np.zeros((t, h, w), dtype=np.int64)
    for y in range(h):
        for x in range(w):
            q = (y >= h // 2) * 2 + (x >= w // 2)
            out[a[q]:b[q], y, x] = q + 1
    return out


def adjusted_rand_index(u, v):
    """ARI of two labelings (Hubert & Arabie 1985), from the contingency table."""
    u = np.asarray(u).ravel()
    v = np.asarray(v).ravel()
    _, ui = np.unique(u, return_inverse=True)
    _, vi = np.unique(v, return_inverse=True)
    table = np.zeros((ui.max() + 1, vi.max() + 1), dtype=np.float64)
    np.add.at(table, (ui, vi), 1)
    c2 = lambda x: x * (x - 1) / 2  # noqa: E731
    sum_ij = c2(table).sum()
    sum_a = c2(table.sum(axis=1)).sum()
    sum_b = c2(table.sum(axis=0)).sum()
    expected = sum_a * sum_b / c2(float(u.size))
    top = 0.5 * (sum_a + sum_b)
    return 1.0 if top == expected else (sum_ij - expected) / (top - expected)


def checked(cmd):
    r = run(cmd)
    if r["rc"] != 0:
        raise SystemExit(f"simmat_bench: {' '.join(cmd)} failed ({r['rc']}):\n{r['output']}")
    return r


def quality_sweep(simmat, tmp):
    import h5py
    w, h, t = REGIONS
    field = f"synthetic:regions?w={w}&h={h}&t={t}"
    truth = regions_truth(w, h, t)
    rows = []
    for eps in EPSILONS:
        out, stats = os.path.join(tmp, "c.h5"), os.path.join(tmp, "c.json")
        r = checked([simmat, "run", field, "-q", "--epsilon", str(eps), "-o", out, "--stats", stats])
        st = json.load(open(stats))
        with h5py.File(out, "r") as f:
            labels = f["/labels"][...].reshape(t, h, w)
            clusters = int(labels.max())
        row = {"epsilon": eps, "wall_s": r["wall"], "ari": adjusted_rand_index(truth, labels), "clusters": clusters,
               "cells_skipped_fraction": 1 - st["cells_computed"] / max(st["cells_total"], 1),
               "seconds": st["seconds"]}
        rows.append(row)
        log(f"epsilon {eps}: {r['wall']:.2f} s, ARI {row['ari']:.3f}, {clusters} clusters, "
            f"{100 * row['cells_skipped_fraction']:.0f}% cells skipped")
    return rows


def same_datasets(a, b):
    """h5diff of the similarity datasets (attributes record the shard layout and may differ)."""
    for ds in ["/normalized", "/flags", "/self_count", "/cross_count", "/self_lines", "/self_longest"]:
        if subprocess.run(["h5diff", a, b, ds, ds], capture_output=True).returncode != 0:
            return False
    return True


def sharded_run(simmat, field, extra, shards, tmp, tag):
    parts, shard_rows = [], []
    for i in range(1, shards + 1):
        part, stats = os.path.join(tmp, f"{tag}_p{i}.h5"), os.path.join(tmp, f"{tag}_p{i}.json")
        cmd = [simmat, "extract", field, *extra, "-q", "--shard", f"{i}/{shards}", "-o", part, "--stats", stats]
        r = checked(cmd)
        st = json.load(open(stats))
        shard_rows.append({"shard": f"{i}/{shards}", "wall_s": r["wall"], "cpu_s": r["cpu"],
                           "peak_rss_bytes": r["maxrss_bytes"], "stats": st})
        log(f"{tag} shard {i}/{shards}: {r['wall']:.1f} s (load {st['seconds']['load']:.1f}, task1 "
            f"{st['seconds']['task1']:.2f}, tasks2-4 {st['seconds']['tasks234']:.1f}; "
            f"{st['cells_per_second_per_core'] / 1e6:.0f} M cells/s/core, {r['maxrss_bytes'] / 2**20:.0f} MiB)")
        parts.append(part)
    sim = os.path.join(tmp, f"{tag}_sim.h5")
    m = checked([simmat, "merge", *parts, "-o", sim])
    c = checked([simmat, "cluster", sim, "-o", os.path.join(tmp, f"{tag}_clusters.h5")])
    walls = [s["wall_s"] for s in shard_rows]
    row = {"shards": shards, "parts": shard_rows, "merge_s": m["wall"], "cluster_s": c["wall"],
           "cluster_peak_rss_bytes": c["maxrss_bytes"],
           "end_to_end_sequential_s": sum(walls) + m["wall"] + c["wall"],
           "end_to_end_parallel_shards_s": max(walls) + m["wall"] + c["wall"]}
    log(f"{tag} {shards} shard(s): merge {m['wall']:.1f} s, cluster {c['wall']:.1f} s, end to end "
        f"{row['end_to_end_sequential_s']:.1f} s sequential / {row['end_to_end_parallel_shards_s']:.1f} s parallel")
    return row, sim


def throughput(simmat, fields, tmp):
    out = []
    for name, field, extra in fields:
        rows, sims = [], []
        for shards in (1, 2):
            row, sim = sharded_run(simmat, field, extra, shards, tmp, f"{name}_{shards}")
            rows.append(row)
            sims.append(sim)
        identical = same_datasets(sims[0], sims[1])
        log(f"{name}: merged 2 shards {'==' if identical else '!='} 1 shard")
        out.append({"name": name, "field": field, "runs": rows, "two_shards_identical": identical})
    return out


def plot(sweep, fields, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    eps = [r["epsilon"] for r in sweep]
    a1.plot(eps, [r["ari"] for r in sweep], "o-", color="C0")
    a1.set_xlabel("epsilon (similarity threshold)")
    a1.set_ylabel("adjusted Rand index (regions)", color="C0")
    a1.set_xscale("log")
    a1b = a1.twinx()
    a1b.plot(eps, [r["wall_s"] for r in sweep], "s--", color="C1")
    a1b.set_ylabel("simmat run wall s", color="C1")
    a1.set_title("synthetic:regions: accuracy and time against epsilon")
    labels, stacks = [], []
    for f in fields:
        for r in f["runs"]:
            p = r["parts"]
            labels.append(f"{f['name']}\n{r['shards']} shard(s)")
            stacks.append([max(x["stats"]["seconds"]["load"] for x in p), max(x["stats"]["seconds"]["task1"] for x in p),
                           max(x["stats"]["seconds"]["tasks234"] for x in p), r["merge_s"], r["cluster_s"]])
    stacks = np.array(stacks)
    bottom = np.zeros(len(labels))
    for k, name in enumerate(["load", "task 1", "tasks 2-4", "merge", "cluster"]):
        a2.bar(labels, stacks[:, k], bottom=bottom, label=name)
        bottom += stacks[:, k]
    a2.set_ylabel("seconds (slowest shard, shards in parallel)")
    a2.legend(fontsize=8)
    a2.set_title("end to end per field")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="bench/out")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data"))
    ap.add_argument("--quick", action="store_true", help="karman at 151 x 51 x 400 instead of 301 x 101 x 800")
    args = ap.parse_args()
    simmat = os.path.join(args.build, "bin", "simmat")
    if not os.path.exists(simmat):
        raise SystemExit(f"simmat_bench: {simmat} not found (build first)")
    os.makedirs(args.out, exist_ok=True)
    karman = "synthetic:karman?w=151&h=51&t=400" if args.quick else "synthetic:karman?w=301&h=101&t=800"
    fields = [("karman", karman, [])]
    nc = os.path.join(args.data, "fields", "A1B_north_america.nc")
    if os.path.exists(nc):
        fields.append(("netcdf-A1B", nc, []))
    else:
        log(f"{nc} missing: netCDF field skipped")
    with tempfile.TemporaryDirectory() as tmp:
        machine = host_info()
        machine["simmat_version"] = run([simmat, "--version"])["output"].strip()
        sweep = quality_sweep(simmat, tmp)
        thr = throughput(simmat, fields, tmp)
    result = {"machine": machine, "quick": args.quick, "regions": {"w": REGIONS[0], "h": REGIONS[1], "t": REGIONS[2]},
              "quality_sweep": sweep, "fields": thr}
    with open(os.path.join(args.out, "simmat.json"), "w") as f:
        json.dump(result, f, indent=1)
    plot(sweep, thr, os.path.join(args.out, "simmat.png"))
    log(f"wrote {args.out}/simmat.json and simmat.png")
    ok = all(f["two_shards_identical"] for f in thr)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
