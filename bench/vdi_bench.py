#!/usr/bin/python3
"""VDI benchmark: the equivalent of the thesis's Table 5.1/5.2 and Fig. 5.3/5.4 (Sec. 5.1.3) with
vdigen and `render --vdi` against plain raycasting.

    /usr/bin/python3 bench/vdi_bench.py --build build --out bench/out [--quick] [--data ../shared/data]
                                        [--device cuda]

For each scene (Marschner-Lobb, Shepp-Logan, the CT head) at the base resolution and each gamma in
GAMMAS it measures: supersegment count, VDI bytes against the volume's bytes, the generation time
against the raycast time of the same frame (the overhead), and at every rotation in ANGLES the VDI
render time against the raycast time and RMSE / SSIM of the VDI image against a raycast from the
new view. A resolution sweep (Table 5.2) repeats generation and rendering for gamma = 1 at every
resolution in RESOLUTIONS. Peak RSS comes from the tools' --stats.

Writes OUT/vdi.json (every row, the machine, the sizes chosen) and OUT/vdi.png (error against
angle, one line per gamma, one panel per scene). Rotations are about the volume's vertical axis
(azimuth), starting from the generating orbit camera (azimuth 30, elevation 20).

Sizes are chosen to finish in about 10 minutes on a 2-core machine; see SIZES / QUICK_SIZES.
--device cuda runs every tool on the GPU (vdigen, the raycast and both VDI renderers) with
GPU_SIZES: the volumes of 512^3 and more the issue's target names, 1024^3 among them.
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from render_bench import read_pfm  # noqa: E402

GAMMAS = [1.5, 1.0, 0.5, 0.15]
ANGLES = [0, 5, 10, 45, 90]
AZ0, EL0 = 30.0, 20.0
STEP, ERT = 0.5, 0.99

# Scenes: (volume spec, reader options, TF, label, base resolution). TF is a preset name or
# SOFT_TF. The full run takes Marschner-Lobb 128^3 (the default scene's size), Shepp-Logan 512^3
# (as the issue asks) and the CT head, all at 512^2 (the thesis's resolution); the resolution sweep
# (256^2 .. 1024^2) runs on Marschner-Lobb and the head only, because Shepp-Logan 512^3 at 1024^2
# would take a third of the 10-minute budget by itself on 2 cores. Synthetic volumes are converted
# once to .raw with volconv (when it is built), so that each of the ~30 tool calls per scene loads
# in a second instead of re-synthesizing (14 s for Shepp-Logan 512^3). --quick: 64^3 / 256^3 / the
# head at 256^2 or 128^2, sweep 256^2 and 512^2 on the head.
HEAD = ("headsq_64x64x93_int16le.raw.gz", ["--dims", "64x64x93", "--dtype", "i16", "--spacing", "3.2,3.2,1.5"])
SIZES = {
    "scenes": [("synthetic:marschner-lobb?n=128", [], "default", "marschner-lobb 128^3", 512),
               ("synthetic:shepp-logan?n=512", [], "SOFT_TF", "shepp-logan 512^3", 512),
               ("HEAD", HEAD[1], "ct-bone", "ct-head 64x64x93", 512)],
    "resolutions": [256, 512, 1024],
    "sweep_scenes": ["marschner-lobb 128^3", "ct-head 64x64x93"],
}
# The GPU run: Marschner-Lobb and Shepp-Logan at 512^3 and Shepp-Logan at 1024^3 (the scale of the
# thesis's 42 ms / 560 ms example), all at 512^2; the sweep on Shepp-Logan 512^3.
GPU_SIZES = {
    "scenes": [("synthetic:marschner-lobb?n=512", [], "default", "marschner-lobb 512^3", 512),
               ("synthetic:shepp-logan?n=512", [], "SOFT_TF", "shepp-logan 512^3", 512),
               ("synthetic:shepp-logan?n=1024", [], "SOFT_TF", "shepp-logan 1024^3", 512)],
    "resolutions": [256, 512, 1024],
    "sweep_scenes": ["shepp-logan 512^3"],
}
QUICK_SIZES = {
    "scenes": [("synthetic:marschner-lobb?n=64", [], "default", "marschner-lobb 64^3", 256),
               ("synthetic:shepp-logan?n=256", [], "SOFT_TF", "shepp-logan 256^3", 128),
               ("HEAD", HEAD[1], "ct-bone", "ct-head 64x64x93", 256)],
    "resolutions": [256, 512],
    "sweep_scenes": ["ct-head 64x64x93"],
}
# Shepp-Logan through a soft window: the skull faint, the inner ellipsoids semi-transparent (the
# default preset makes the skull an opaque shell that hides everything else). tests/test_vdi.cpp
# uses the same one.
SOFT_TF = {"points": [[0, 0, 0, 0, 0], [0.15, 0.2, 0.3, 0.8, 0], [0.22, 0.3, 0.5, 0.9, 0.03],
                      [0.32, 0.95, 0.6, 0.2, 0.15], [0.5, 0.9, 0.8, 0.6, 0.06], [1, 1, 1, 1, 0.04]]}

# ------------------------------------------------------------------------------------- images


def gaussian_blur(a, sigma=1.5, radius=5):
    """Separable Gaussian filter with edge replication (the SSIM window)."""
    x = np.arange(-radius, radius + 1)
    k = np.exp(-0.5 * (x / sigma) ** 2)
    k /= k.sum()
    for axis in (0, 1):
        pad = [(0, 0)] * a.ndim
        pad[axis] = (radius, radius)
        p = np.pad(a, pad, mode="edge")
        out = np.zeros_like(a)
        n = a.shape[axis]
        for i, w in enumerate(k):
            out += w * np.take(p, np.arange(i, i + n), axis=axis)
        a = out
    return a


def ssim(img, ref, data_range=1.0):
    """Mean SSIM (Wang et al. 2004: Gaussian window sigma 1.5, K1 0.01, K2 0.03), averaged over RGB."""
    c1, c2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    vals = []
    for ch in range(3):
        x, y = img[..., ch], ref[..., ch]
        mx, my = gaussian_blur(x), gaussian_blur(y)
        sxx = gaussian_blur(x * x) - mx * mx
        syy = gaussian_blur(y * y) - my * my
        sxy = gaussian_blur(x * y) - mx * my
        s = ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))
        vals.append(float(np.mean(s)))
    return float(np.mean(vals))


def rmse(img, ref):
    d = img[..., :3] - ref[..., :3]
    return float(np.sqrt(np.mean(d * d)))


# ------------------------------------------------------------------------------------ process


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        sys.exit(f"vdi_bench: command failed (exit {p.returncode}): {' '.join(cmd)}\n{p.stderr}{p.stdout}")


def tool(build, name):
    path = os.path.join(build, "bin", name)
    if not os.access(path, os.X_OK):
        sys.exit(f"vdi_bench: {path} not found (build the {name} target)")
    return path


class Bench:
    def __init__(self, build, tmp, device):
        self.render = tool(build, "render")
        self.vdigen = tool(build, "vdigen")
        self.tmp = tmp
        self.device = device
        self.n = 0

    def _files(self, stem):
        self.n += 1
        base = os.path.join(self.tmp, f"{stem}{self.n}")
        return base + ".pfm", base + ".json"

    def raycast(self, vol, reader, tf, az, size):
        img, st = self._files("ray")
        run([self.render, vol, *reader, *tf, "--orbit", f"{az},{EL0}", "--size", f"{size}x{size}",
             "--step", str(STEP), "--ert", str(ERT), "--device", self.device, "-q", "-o", img, "--stats", st])
        return read_pfm(img), json.load(open(st))

    def generate(self, vol, reader, tf, gamma, size):
        out = os.path.join(self.tmp, f"g{self.n + 1}.vdi.h5")  # kept until the caller removes it
        _, st = self._files("gen")
        run([self.vdigen, vol, *reader, *tf, "--orbit", f"{AZ0},{EL0}", "--size", f"{size}x{size}",
             "--step", str(STEP), "--ert", str(ERT), "--gamma", str(gamma), "--device", self.device, "-q", "-o", out,
             "--stats", st])
        return out, json.load(open(st))

    def render_vdi(self, vdi, az, size, method="march"):
        img, st = self._files("vdi")
        run([self.render, "--vdi", vdi, "--orbit", f"{az},{EL0}", "--size", f"{size}x{size}", "--ert", str(ERT),
             "--vdi-method", method, "--device", self.device, "-q", "-o", img, "--stats", st])
        return read_pfm(img), json.load(open(st))


def angle_row(b, path, ang, size, truth, repeat, vol, reader, tf):
    """One rotation: both VDI renderers against the raycast of the new view. Each of the three is
    run `repeat` times, interleaved (raycast, march, splat, raycast, ...), so that all meet the same
    load on a shared machine; the fastest of each is kept. auto runs once (which method it picks)."""
    ref, ref_st = truth[ang]
    ray_s = [ref_st["seconds"]["render"]]
    runs = {"march": [], "splat": []}
    for i in range(repeat):
        if i > 0:
            ray_s.append(b.raycast(vol, reader, tf, AZ0 + ang, size)[1]["seconds"]["render"])
        for m in runs:
            runs[m].append(b.render_vdi(path, AZ0 + ang, size, m))
    ray_t = min(ray_s)
    out = {"angle": ang, "raycast_seconds": ray_t, "raycast_seconds_all": ray_s}
    imgs = {}
    for m, rs in runs.items():
        img, st = min(rs, key=lambda r: r[1]["seconds"]["render"])
        imgs[m] = img
        t = st["seconds"]["render"]
        pre = "" if m == "march" else "splat_"
        out.update({pre + "rmse": rmse(img, ref), pre + "ssim": ssim(img, ref), pre + "vdi_render_seconds": t,
                    pre + "vdi_render_seconds_all": [r[1]["seconds"]["render"] for r in rs],
                    pre + "speedup": ray_t / max(t, 1e-9), pre + "composited": st["composited"],
                    pre + "render_peak_rss_bytes": st["peak_rss_bytes"]})
        if m == "march":
            out["cells"] = st["cells"]
            out["steps"] = st.get("steps")  # DDA steps and leaps (absent before the skipping pyramid)
        else:
            out.update({"splat_fragments": st["fragments"], "splat_clip_tests": st["clip_tests"],
                        "splat_bin_entries": st["bin_entries"]})
    d = np.abs(imgs["splat"] - imgs["march"])
    out["splat_vs_march_rmse"] = float(np.sqrt(np.mean(d * d)))
    out["splat_vs_march_max"] = float(d.max())
    _, ast = b.render_vdi(path, AZ0 + ang, size, "auto")
    out.update({"auto_method": ast["method"], "auto_estimate": ast["estimate"],
                "auto_choose_seconds": ast["seconds"]["choose"], "auto_render_seconds": ast["seconds"]["render"]})
    return out


def scene_rows(b, vol, reader, tf, label, size, repeat, gammas):
    """Fig. 5.3/5.4 and Table 5.1: every gamma at the base resolution, every angle."""
    log(f"{label}: raycasts at {len(ANGLES)} angles, {size}^2")
    truth = {}
    for ang in ANGLES:
        truth[ang] = b.raycast(vol, reader, tf, AZ0 + ang, size)
    rows = []
    ray0_times = [truth[0][1]["seconds"]["render"]]
    for gamma in gammas:
        # Generation interleaved with raycasts of the same frame, so that both meet the same load
        # on a shared machine; the fastest of each is kept (the overhead is their ratio).
        gens = []
        for _ in range(repeat):
            gens.append(b.generate(vol, reader, tf, gamma, size))
            ray0_times.append(b.raycast(vol, reader, tf, AZ0, size)[1]["seconds"]["render"])
        path, gst = min(gens, key=lambda g: g[1]["seconds"]["generate"])
        ray_s = min(ray0_times)
        row = {"scene": label, "gamma": gamma, "resolution": size, "device": truth[0][1].get("device"),
               "supersegments": gst["supersegments"],
               "lists": gst["lists"], "longest_list": gst["longest_list"], "vdi_bytes": gst["vdi_bytes"],
               "file_bytes": gst["file_bytes"], "volume_bytes": gst["volume_bytes"],
               "vdi_to_volume": gst["vdi_to_volume"], "generate_seconds": gst["seconds"]["generate"],
               "raycast_seconds": ray_s, "generation_overhead": gst["seconds"]["generate"] / ray_s - 1.0,
               "generate_seconds_all": [g[1]["seconds"]["generate"] for g in gens],
               "vdigen_peak_rss_bytes": gst["peak_rss_bytes"], "raycast_peak_rss_bytes": truth[0][1]["peak_rss_bytes"],
               "angles": []}
        for ang in ANGLES:
            a = angle_row(b, path, ang, size, truth, repeat, vol, reader, tf)
            row["angles"].append(a)
            log(f"  gamma {gamma} {ang:3d} deg: raycast {a['raycast_seconds']:.3f} s, march {a['vdi_render_seconds']:.3f} s "
                f"(rmse {a['rmse']:.4f}), splat {a['splat_vdi_render_seconds']:.3f} s (rmse {a['splat_rmse']:.4f}), "
                f"splat-march max {a['splat_vs_march_max']:.1e}, auto {a['auto_method']}")
        for f in set(os.path.join(b.tmp, x) for x in os.listdir(b.tmp) if x.endswith(".vdi.h5")):
            os.remove(f)
        a45 = next(a for a in row["angles"] if a["angle"] == 45)
        log(f"  gamma {gamma}: {row['supersegments']} supersegments, {row['vdi_to_volume']:.3f} of the volume, "
            f"overhead {100 * row['generation_overhead']:.0f}%, 45 deg RMSE {a45['rmse']:.4f} SSIM {a45['ssim']:.3f}")
        rows.append(row)
    return rows


def sweep_rows(b, vol, reader, tf, label, resolutions):
    """Table 5.2: gamma = 1 at every resolution; raycast and VDI render at 0 and 45 degrees."""
    rows = []
    for size in resolutions:
        log(f"{label}: resolution {size}^2")
        path, gst = b.generate(vol, reader, tf, 1.0, size)
        ray0 = b.raycast(vol, reader, tf, AZ0, size)[1]["seconds"]["render"]
        r = {"scene": label, "resolution": size, "gamma": 1.0, "lists": gst["lists"],
             "supersegments": gst["supersegments"], "vdi_bytes": gst["vdi_bytes"],
             "generate_seconds": gst["seconds"]["generate"], "raycast_seconds": ray0}
        for ang in (0, 45):
            for m in ("march", "splat"):
                _, rst = b.render_vdi(path, AZ0 + ang, size, m)
                r[f"{'vdi' if m == 'march' else 'splat'}_render_seconds_{ang}"] = rst["seconds"]["render"]
        os.remove(path)
        rows.append(r)
    return rows


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(2, len(scenes), figsize=(4.5 * len(scenes), 7), squeeze=False)
    for j, sc in enumerate(scenes):
        for r in (r for r in rows if r["scene"] == sc):
            angs = [a["angle"] for a in r["angles"]]
            axes[0][j].plot(angs, [a["rmse"] for a in r["angles"]], "o-", label=f"gamma {r['gamma']}")
            axes[1][j].plot(angs, [a["ssim"] for a in r["angles"]], "o-", label=f"gamma {r['gamma']}")
        axes[0][j].set_title(sc)
        axes[0][j].set_ylabel("RMSE vs raycast")
        axes[1][j].set_ylabel("SSIM vs raycast")
        for i in (0, 1):
            axes[i][j].set_xlabel("rotation from the generating view (deg)")
            axes[i][j].grid(True, alpha=0.3)
        axes[0][j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def machine(load_at_start):
    info = {"loadavg_at_start": load_at_start, "loadavg_at_end": os.getloadavg(), "platform": platform.platform(),
            "cpus": os.cpu_count(), "python": platform.python_version()}
    try:
        with open("/proc/cpuinfo") as f:
            info["cpu"] = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return info


def cached_volume(build, vol, tmp):
    """A synthetic volume converted once to .raw (loads far faster than re-synthesizing)."""
    volconv = os.path.join(build, "bin", "volconv")
    if not vol.startswith("synthetic:") or not os.access(volconv, os.X_OK):
        return vol
    path = os.path.join(tmp, "vol%d.raw" % abs(hash(vol)))
    log(f"converting {vol} to {path}")
    run([volconv, vol, "-o", path, "-q"])
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", required=True, help="build directory with bin/render and bin/vdigen")
    ap.add_argument("--out", required=True, help="output directory for vdi.json and vdi.png")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data"))
    ap.add_argument("--quick", action="store_true", help="smaller volumes and resolutions (a few minutes)")
    ap.add_argument("--device", choices=["cpu", "cuda"], default="cpu",
                    help="where every tool runs (cuda: GPU_SIZES, the 512^3 and 1024^3 volumes)")
    ap.add_argument("--plot-only", metavar="VDI_JSON", help="redraw vdi.png in --out from an earlier vdi.json")
    ap.add_argument("--scenes", default=None, help="comma-separated substrings: run only scenes whose label matches")
    ap.add_argument("--gammas", default=None, help="comma-separated gammas (default: %s)" % ",".join(map(str, GAMMAS)))
    ap.add_argument("--no-sweep", action="store_true", help="skip the resolution sweep")
    ap.add_argument("--repeat", type=int, default=None,
                    help="runs of each generation (each followed by a raycast of the same frame), fastest kept "
                         "(default 2, quick 1)")
    a = ap.parse_args()
    if a.plot_only:
        try:
            with open(a.plot_only) as f:
                rows = json.load(f)["rows"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            sys.exit(f"vdi_bench: --plot-only {a.plot_only}: not a vdi.json of this benchmark ({e!r})")
        os.makedirs(a.out, exist_ok=True)
        plot(rows, os.path.join(a.out, "vdi.png"))
        return
    repeat = a.repeat or (1 if a.quick else 2)
    sizes = dict(QUICK_SIZES if a.quick else GPU_SIZES if a.device == "cuda" else SIZES)
    if a.scenes:
        keys = a.scenes.split(",")
        sizes["scenes"] = [sc for sc in sizes["scenes"] if any(k in sc[3] for k in keys)]
    if a.no_sweep:
        sizes["sweep_scenes"] = []
    gammas = [float(g) for g in a.gammas.split(",")] if a.gammas else GAMMAS
    os.makedirs(a.out, exist_ok=True)
    head = os.path.join(a.data, "volumes", HEAD[0])
    t_start, load_at_start = time.time(), os.getloadavg()
    rows, sweep = [], []
    with tempfile.TemporaryDirectory(prefix="vdi_bench.") as tmp:
        soft_tf = os.path.join(tmp, "soft_tf.json")
        with open(soft_tf, "w") as f:
            json.dump(SOFT_TF, f)
        b = Bench(a.build, tmp, a.device)
        for vol, reader, tf, label, base in sizes["scenes"]:
            if vol == "HEAD":
                if not os.path.exists(head):
                    log(f"skipping the CT head: {head} not found")
                    continue
                vol = head
            tf_args = ["--tf", soft_tf] if tf == "SOFT_TF" else ["--tf-preset", tf]
            path = cached_volume(a.build, vol, tmp)
            rows += scene_rows(b, path, reader, tf_args, label, base, repeat, gammas)
            if label in sizes["sweep_scenes"]:
                sweep += sweep_rows(b, path, reader, tf_args, label, sizes["resolutions"])
            if path != vol:
                os.remove(path)
                os.remove(path + ".json")
    result = {"benchmark": "vdi", "quick": a.quick, "machine": machine(load_at_start), "seconds": time.time() - t_start,
              "settings": {"gammas": gammas, "angles_deg": ANGLES, "generating_orbit": [AZ0, EL0], "step": STEP,
                           "ert": ERT, "device": a.device, "resolutions": sizes["resolutions"], "repeat": repeat,
                           "scenes": [{"label": s[3], "volume": s[0], "tf": s[2], "base_resolution": s[4]}
                                      for s in sizes["scenes"]], "soft_tf": SOFT_TF},
              "rows": rows, "resolution_sweep": sweep}
    with open(os.path.join(a.out, "vdi.json"), "w") as f:
        json.dump(result, f, indent=1)
    try:
        plot(rows, os.path.join(a.out, "vdi.png"))
    except ImportError as e:  # a GPU machine without matplotlib: --plot-only redraws it elsewhere
        log(f"no plot ({e}); redraw with --plot-only {a.out}/vdi.json")
    log(f"wrote {a.out}/vdi.json in {result['seconds']:.0f} s")
    print_table(rows, sweep)
    print_methods(rows)


def print_methods(rows):
    """Both VDI renderers side by side with the raycast, every angle."""
    print(f"{'scene':24} {'gamma':>5} {'angle':>5} {'raycast s':>9} {'march s':>8} {'x':>5} {'splat s':>8} {'x':>5} "
          f"{'rmse march':>10} {'rmse splat':>10} {'splat-march max':>15} {'auto':>6}")
    for r in rows:
        for a in r["angles"]:
            print(f"{r['scene']:24} {r['gamma']:5} {a['angle']:5} {a['raycast_seconds']:9.3f} {a['vdi_render_seconds']:8.3f} "
                  f"{a['speedup']:5.1f} {a['splat_vdi_render_seconds']:8.3f} {a['splat_speedup']:5.1f} {a['rmse']:10.4f} "
                  f"{a['splat_rmse']:10.4f} {a['splat_vs_march_max']:15.1e} {a['auto_method']:>6}")


def print_table(rows, sweep):
    print(f"{'scene':24} {'gamma':>5} {'supersegs':>10} {'vdi/vol':>8} {'gen ovh':>8} {'RSS MiB':>8} "
          + " ".join(f"{'rmse' + str(a):>8}" for a in ANGLES) + f" {'ssim45':>7} {'t45 vdi/ray':>12}")
    for r in rows:
        a45 = next(a for a in r["angles"] if a["angle"] == 45)
        print(f"{r['scene']:24} {r['gamma']:5} {r['supersegments']:10d} {r['vdi_to_volume']:8.3f} "
              f"{100 * r['generation_overhead']:7.0f}% {r['vdigen_peak_rss_bytes'] / 2**20:8.0f} " + " ".join(f"{a['rmse']:8.4f}" for a in r["angles"])
              + f" {a45['ssim']:7.3f} {a45['vdi_render_seconds']:5.3f}/{a45['raycast_seconds']:5.3f}")
    for r in sweep:
        print(f"{r['scene']:24} {r['resolution']:5}^2 lists {r['lists']:8d} supersegs {r['supersegments']:9d} "
              f"gen {r['generate_seconds']:.3f}s ray {r['raycast_seconds']:.3f}s vdi0 {r['vdi_render_seconds_0']:.3f}s "
              f"vdi45 {r['vdi_render_seconds_45']:.3f}s splat0 {r['splat_render_seconds_0']:.3f}s "
              f"splat45 {r['splat_render_seconds_45']:.3f}s")


if __name__ == "__main__":
    main()
