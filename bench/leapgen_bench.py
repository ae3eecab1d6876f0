#!/usr/bin/python3
"""leapgen benchmark: the preprocessing half of the leap-volume study (thesis Sec. 4.1.3).

    /usr/bin/python3 bench/leapgen_bench.py --build build --out bench/out [--quick] [--data DIR] [--keep]

For each data set and segmentation range R in RANGES, runs `leapgen --stats` and records the
seconds per stage (load, quantize, segment, features, edt, classify, write, total), the CPU time,
the regions, leap/guard/feature fractions, mean and max leap (in reference lengths = voxels of
the smallest spacing, and world units) and the peak RSS per voxel (whole process, and less the
start-up baseline). Then times the exact EDT against the thesis's centre approximation at one
setting (CENTERS_SETTING). Writes OUT/leapgen.json:

    {"machine": {...}, "quick": bool, "datasets": [...], "runs": [...], "methods": [...]}

Data sets: synthetic:shepp-logan?n=512&noise=0.01 (n=256 with --quick), the CT head
(DATA/volumes/headsq_64x64x93_int16le.raw.gz) and DATA/volumes/smoke.vdb (skipped with a note when
a file is missing or the build lacks OpenVDB). With --keep the leap volumes stay in OUT/leap/
(for the render half of the study); otherwise they are deleted after each run.
"""
import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from render_bench import host_info  # noqa: E402

RANGES = [0.0, 0.01, 0.03, 0.1, 0.2]
# The method comparison: the centre approximation's cost grows with P * candidates * (Q * S)^3,
# so it is timed where it finishes in reasonable time (256^3 / 128^3 with --quick).
CENTERS_SETTING = {"range": 0.1, "center_probability": 0.25, "center_radius": 0.25}


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] leapgen_bench: {msg}", file=sys.stderr, flush=True)


def run(cmd):
    """Runs cmd; returns exit code, wall and CPU seconds (children), peak RSS, output."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as out:
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        out.seek(0)
        text = out.read().decode(errors="replace")
    return {"rc": os.waitstatus_to_exitcode(status), "wall": wall, "cpu": ru.ru_utime + ru.ru_stime,
            "user": ru.ru_utime, "sys": ru.ru_stime, "maxrss_bytes": ru.ru_maxrss * 1024, "output": text}


def machine_info(leapgen):
    info = host_info()
    info["leapgen_version"] = run([leapgen, "--version"])["output"].strip()
    return info


def datasets(args):
    n = 256 if args.quick else 512
    vol = os.path.join(args.data, "volumes")
    head = os.path.join(vol, "headsq_64x64x93_int16le.raw.gz")
    smoke = os.path.join(vol, "smoke.vdb")
    return [
        {"name": f"shepp-logan-{n}", "input": f"synthetic:shepp-logan?n={n}&noise=0.01", "reader": []},
        {"name": "ct-head", "input": head, "reader": ["--dims", "64x64x93", "--dtype", "i16", "--spacing", "3.2,3.2,1.5"],
         "file": head},
        {"name": "smoke", "input": smoke, "reader": [], "file": smoke},
    ]


def leapgen_run(args, leapgen, ds, extra, tag, tmp):
    out_h5 = os.path.join(args.out, "leap", f"{tag}.h5") if args.keep else os.path.join(tmp, f"{tag}.h5")
    stats = os.path.join(tmp, f"{tag}.json")
    cmd = [leapgen, ds["input"], *ds["reader"], "-q", "-o", out_h5, "--stats", stats, *extra]
    r = run(cmd)
    row = {"dataset": ds["name"], "input": ds["input"], "command": cmd[1:], "exit_code": r["rc"],
           "wall_seconds": r["wall"], "cpu_seconds": r["cpu"], "user_seconds": r["user"], "sys_seconds": r["sys"]}
    if r["rc"] != 0:
        row["error"] = r["output"].strip()
        log(f"{tag}: failed (exit {r['rc']}): {row['error']}")
        return row
    with open(stats) as f:
        s = json.load(f)
    row.update({
        "dims": s["dims"], "voxels": s["voxels"], "threads": s["threads"],
        "range": s["parameters"]["range"], "guard": s["parameters"]["guard"],
        "leap_method": s["parameters"]["leap_method"],
        "seconds": s["seconds"],
        "seconds_without_load": s["seconds"]["total"] - s["seconds"].get("load", 0.0),
        "regions": s["regions"], "regions_with_leap_voxels": s["regions_with_leap_voxels"],
        "feature_fraction": s["feature_fraction"], "candidate_fraction": s["candidate_voxels"] / s["voxels"],
        "leap_fraction": s["leap_fraction"], "guard_fraction": s["guard_fraction"],
        "mean_leap_voxels": s["mean_leap"]["voxels"], "mean_leap_world": s["mean_leap"]["world"],
        "max_leap_voxels": s["max_leap"]["voxels"], "max_leap_world": s["max_leap"]["world"],
        "peak_rss_bytes": s["peak_rss_bytes"], "peak_rss_bytes_per_voxel": s["peak_rss_bytes_per_voxel"],
        "data_rss_bytes_per_voxel": s["data_rss_bytes_per_voxel"],
        "output_bytes": os.path.getsize(out_h5),
    })
    if "centers" in s:
        row["centers"] = s["centers"]
    if not args.keep:
        os.remove(out_h5)
    sec = s["seconds"]
    log(f"{tag}: {s['dims']} R={row['range']} {row['leap_method']}: total {sec['total']:.2f} s "
        f"(load {sec.get('load', 0):.2f}, segment {sec['segment']:.2f}, features {sec['features']:.2f}, "
        f"{row['leap_method']} {sec.get(row['leap_method'], 0):.2f}, write {sec.get('write', 0):.2f}), "
        f"leap {100 * row['leap_fraction']:.1f}%, mean leap {row['mean_leap_voxels']:.2f} voxels, "
        f"{row['peak_rss_bytes_per_voxel']:.2f} B/voxel peak")
    return row


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True, help="build directory holding bin/leapgen")
    ap.add_argument("--out", required=True, help="output directory (leapgen.json)")
    ap.add_argument("--data", default=os.path.normpath(os.path.join(here, "..", "..", "shared", "data")),
                    help="shared data directory (default: ../shared/data beside the repository)")
    ap.add_argument("--quick", action="store_true", help="shepp-logan 256^3 instead of 512^3")
    ap.add_argument("--keep", action="store_true", help="keep the leap volumes in OUT/leap/")
    ap.add_argument("--threads", type=int, default=0, help="leapgen --threads (default: all)")
    args = ap.parse_args()
    leapgen = os.path.join(args.build, "bin", "leapgen")
    if not os.access(leapgen, os.X_OK):
        sys.exit(f"leapgen_bench: {leapgen} not found (build the leapgen target)")
    os.makedirs(args.out, exist_ok=True)
    if args.keep:
        os.makedirs(os.path.join(args.out, "leap"), exist_ok=True)
    thread_args = ["--threads", str(args.threads)] if args.threads > 0 else []

    result = {"machine": machine_info(leapgen), "quick": args.quick, "ranges": RANGES, "datasets": [], "runs": [],
              "methods": [], "notes": []}
    with tempfile.TemporaryDirectory(prefix="leapgen_bench.") as tmp:
        for ds in datasets(args):
            if "file" in ds and not os.path.exists(ds["file"]):
                result["notes"].append(f"{ds['name']}: {ds['file']} missing, skipped")
                log(result["notes"][-1])
                continue
            result["datasets"].append({k: v for k, v in ds.items() if k != "file"})
            for r in RANGES:
                row = leapgen_run(args, leapgen, ds, ["--range", repr(r), *thread_args], f"{ds['name']}-R{r}", tmp)
                if row["exit_code"] != 0 and "OpenVDB" in row.get("error", ""):
                    result["notes"].append(f"{ds['name']}: this build lacks OpenVDB, skipped")
                    break
                result["runs"].append(row)
        # exact EDT against the thesis's approximation
        n = 128 if args.quick else 256
        ds = {"name": f"shepp-logan-{n}", "input": f"synthetic:shepp-logan?n={n}&noise=0.01", "reader": []}
        cs = CENTERS_SETTING
        for method in ("edt", "centers"):
            extra = ["--range", repr(cs["range"]), "--leap-method", method, *thread_args]
            if method == "centers":
                extra += ["--center-probability", repr(cs["center_probability"]),
                          "--center-radius", repr(cs["center_radius"])]
            row = leapgen_run(args, leapgen, ds, extra, f"{ds['name']}-{method}", tmp)
            result["methods"].append(row)
    result["machine"]["loadavg_end"] = list(os.getloadavg())
    path = os.path.join(args.out, "leapgen.json")
    tmp_path = path + ".tmp"
    with open(tmp_path, "w") as f:
        json.dump(result, f, indent=1)
        f.write("\n")
    os.replace(tmp_path, path)
    log(f"wrote {path}")
    failed = [r for r in result["runs"] + result["methods"] if r["exit_code"] != 0]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
