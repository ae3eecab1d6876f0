#!/usr/bin/python3
"""Render benchmark: step size x early ray termination, time against error, and OpenVDB's
vdb_render on the same volume, camera and optical model. See bench/README.md.

    /usr/bin/python3 bench/render_bench.py --build build --data ../shared/data [--out bench/out] [--quick]

Writes OUT/render.json (every row, the machine, the vdb_render comparison) and OUT/render.png
(render time against RMSE, log-log). Needs the `render` and `volconv` tools in BUILD/bin,
`vdb_render` (libopenvdb-tools) on PATH; vdb_render's EXR images are read directly (uncompressed).
"""
import argparse
import gzip
import json
import math
import os
import platform
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pfm_stdlib import pfm_header  # noqa: E402

STEPS = [2.0, 1.0, 0.5, 0.25]  # in reference lengths l = min spacing
ERTS = [1.0, 0.99, 0.95]       # 1 = early termination off
QUICK_STEPS = [1.0, 0.5]
QUICK_ERTS = [1.0, 0.99]
# vdb_render primary steps in voxels, with its default cutoff 0.005 (it stops a ray once
# |T|^2 = 3 T^2 < cutoff, i.e. at opacity 1 - sqrt(cutoff/3) = 0.959).
VDB_STEPS = [1.0, 0.5]
VDB_DEFAULT_CUTOFF = 0.005
# A converged vdb_render run (fine step, no termination) measures the model difference that
# no step size removes.
VDB_CONVERGED = {"step": 0.25, "cutoff": 1e-12}
KAPPA_ML = 2.5      # extinction per world unit at density 1 (ML box is 2 wide)
KAPPA_HEAD = 2.5e-5  # per mm per CT unit
TF_POINTS = 33  # control points of the density -> extinction TF (the exact path searches them)
CAM_AZ, CAM_EL, CAM_FOVY = 30.0, 20.0, 30.0
MODEL_NOTE = (
    f"render: grey TF, alpha of a slab l thick = 1 - exp(-kappa*density*l), piecewise linear "
    f"between {TF_POINTS} exact values, colour 1, no shading, black background. vdb_render: -absorb 0 "
    "-scatter sigma (sigma = kappa * voxel size), light colour 1 (albedo 1), -shadowstep 1e9 -gain 0: "
    "its shadow ray's first sample lies past the volume, so the light transmittance is 1 and it "
    "integrates pure emission-absorption with the same extinction. What still differs: vdb_render "
    "samples index space [0, N] (voxel centres at integers, trilinear to the background 0 past the "
    "last centre) where render's box is [-0.5, N-0.5] voxels with clamp-to-edge, so each min face "
    "loses half a voxel and each max face gains a fading one; it takes fixed steps from the eye "
    "with no shorter last segment; it skips densities below its cutoff and stops a ray at "
    "3T^2 < cutoff (opacity 0.959 at the default 0.005). The 'converged' vdb_render row (fine "
    "step, cutoff 1e-12) measures what remains; on copies padded with zero voxels, where the two "
    "box conventions agree, it matches our reference to RMSE ~1e-5 (--residual-check), so what "
    "remains is the boundary convention.")

# ------------------------------------------------------------------------------------- images


def read_pfm(path):
    """PFM ("PF" colour or "Pf" grey): header "PF\\n W H\\n scale\\n", rows bottom to top,
    little endian if scale < 0. Returns float64 (H, W, C), row 0 = top."""
    with open(path, "rb") as f:
        data = f.read()
    magic, w, h, scale, pos = pfm_header(data, path)
    channels = 3 if magic == "PF" else 1
    dtype = "<f4" if scale < 0 else ">f4"
    n = w * h * channels
    img = np.frombuffer(data, dtype=dtype, count=n, offset=pos).reshape(h, w, channels)
    return img[::-1].astype(np.float64)


def read_exr(path):
    """Uncompressed single-part scanline OpenEXR (vdb_render -compression none). Returns float64
    (H, W, C), channels in R, G, B, A order when present, row 0 = top (EXR's y grows down)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"\x76\x2f\x31\x01":
        raise ValueError(f"{path}: not an OpenEXR file")
    if struct.unpack_from("<I", data, 4)[0] & 0x1A00:  # tiled, deep or multi-part
        raise ValueError(f"{path}: only single-part scanline EXR is supported")
    pos, attrs = 8, {}
    while data[pos] != 0:  # attributes: name\0 type\0 int32 size, value
        e = data.index(b"\0", pos)
        name = data[pos:e].decode()
        e2 = data.index(b"\0", e + 1)
        size = struct.unpack_from("<i", data, e2 + 1)[0]
        attrs[name] = data[e2 + 5:e2 + 5 + size]
        pos = e2 + 5 + size
    pos += 1
    if attrs["compression"][0] != 0:
        raise ValueError(f"{path}: compressed EXR (convert with oiiotool IN --compression none -o OUT)")
    x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    chl, channels, p = attrs["channels"], [], 0
    while chl[p] != 0:  # name\0 int32 type, uint8 linear, 3 reserved, int32 xs, int32 ys
        e = chl.index(b"\0", p)
        name = chl[p:e].decode()
        ptype, _, xs, ys = struct.unpack_from("<iIii", chl, e + 1)
        p = e + 17
        if xs != 1 or ys != 1:
            raise ValueError(f"{path}: subsampled channel {name}")
        channels.append((name, {0: "<u4", 1: "<f2", 2: "<f4"}[ptype]))
    out = {n: np.empty((h, w)) for n, _ in channels}
    for off in struct.unpack_from(f"<{h}Q", data, pos):  # one scanline per block, uncompressed
        y = struct.unpack_from("<i", data, off)[0]
        q = off + 8
        for n, dt in channels:  # channels of a line are stored one after the other
            a = np.frombuffer(data, dt, w, q)
            q += a.nbytes
            out[n][y - y0] = a
    order = [c for c in "RGBA" if c in out] or [n for n, _ in channels]
    return np.stack([out[c] for c in order], axis=-1)


def image_errors(img, ref):
    if img.shape != ref.shape:
        raise ValueError(f"image shape {img.shape} != reference {ref.shape}")
    d = img[..., :3] - ref[..., :3]
    return {"rmse": float(np.sqrt(np.mean(d * d))), "max_error": float(np.max(np.abs(d))),
            "mean_error": float(np.mean(d))}


# ------------------------------------------------------------------------------------ process


def proc_threads(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("Threads:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def run(cmd, check=True):
    """Runs cmd; returns rc, wall seconds, user+sys CPU seconds and peak RSS of this process
    (wait4), the most threads seen in /proc while it ran (sampled every 20 ms), stdout, stderr."""
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=fo, stderr=fe)
        threads = 0
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            threads = max(threads, proc_threads(p.pid))
            time.sleep(0.02)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read().decode(errors="replace"), fe.read().decode(errors="replace")
    res = {"rc": p.returncode, "wall": wall, "cpu": ru.ru_utime + ru.ru_stime,
           "maxrss_bytes": ru.ru_maxrss * 1024, "threads_seen": threads, "stdout": out, "stderr": err}
    if check and p.returncode != 0:
        sys.exit(f"render_bench: command failed (exit {p.returncode}): {' '.join(cmd)}\n{err}{out}")
    return res


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------- volumes, TFs


def headsq_iso(data_dir, out_path, spacing=1.6):
    """The CT head resampled to isotropic voxels (vdb_render's VolumeRayIntersector refuses
    non-uniform voxels). Trilinear with clamp-to-edge, voxel centres at (i+0.5)s as in hpvkit;
    64x64x93 at 3.2x3.2x1.5 mm -> 128x128x87 at 1.6 mm (the box is 204.8x204.8x139.2 mm, inside
    the original 204.8x204.8x139.5). Rounded back to int16."""
    src = os.path.join(data_dir, "volumes", "headsq_64x64x93_int16le.raw.gz")
    a = np.frombuffer(gzip.open(src).read(), "<i2").reshape(93, 64, 64).astype(np.float64)  # z, y, x
    s_old = (1.5, 3.2, 3.2)  # z, y, x
    n_new = (87, 128, 128)
    coords = []
    for axis in range(3):
        c = (np.arange(n_new[axis]) + 0.5) * spacing / s_old[axis] - 0.5  # in old voxel indices
        c = np.clip(c, 0, a.shape[axis] - 1)
        i0 = np.minimum(np.floor(c).astype(int), a.shape[axis] - 2)
        coords.append((i0, c - i0))
    (z0, fz), (y0, fy), (x0, fx) = coords
    out = np.zeros(n_new)
    for dz, wz in ((0, 1 - fz), (1, fz)):
        for dy, wy in ((0, 1 - fy), (1, fy)):
            for dx, wx in ((0, 1 - fx), (1, fx)):
                w = wz[:, None, None] * wy[None, :, None] * wx[None, None, :]
                out += w * a[np.ix_(z0 + dz, y0 + dy, x0 + dx)]
    np.rint(out).astype("<i2").tofile(out_path)
    return {"dims": [n_new[2], n_new[1], n_new[0]], "spacing": spacing}


def extinction_tf(kappa, ref_length, lo, hi):
    """Grey TF mimicking vdb_render: extinction kappa*density per world unit, so a slab l thick
    has alpha = 1 - exp(-kappa*density*l); colour 1 (vdb_render with absorb 0 and light colour 1
    has albedo 1). Piecewise linear in alpha between TF_POINTS exact values."""
    pts = []
    for i in range(TF_POINTS):
        x = i / (TF_POINTS - 1)
        d = lo + x * (hi - lo)
        pts.append([x, 1.0, 1.0, 1.0, -math.expm1(-kappa * d * ref_length)])
    # Worst relative error of the interpolated extinction -ln(1 - alpha) against kappa*d*l.
    xs = np.linspace(0, 1, 4001)[1:]
    a = np.interp(xs, [p[0] for p in pts], [p[4] for p in pts])
    exact = kappa * (lo + xs * (hi - lo)) * ref_length
    rel = float(np.max(np.abs(-np.log1p(-a) - exact) / np.maximum(exact, 1e-300)))
    return {"domain": [lo, hi], "points": pts}, rel


def orbit_camera(bmin, bmax, w, h, az=CAM_AZ, el=CAM_EL, fovy=CAM_FOVY):
    """Same as hpv::orbit_camera: the bounding sphere just fits the view (x 1.02)."""
    bmin, bmax = np.asarray(bmin, float), np.asarray(bmax, float)
    c = 0.5 * (bmin + bmax)
    radius = 0.5 * np.linalg.norm(bmax - bmin)
    half = math.atan(math.tan(math.radians(0.5 * fovy)) * min(1.0, w / h))
    d = radius / math.sin(half) * 1.02
    az, el = math.radians(az), math.radians(el)
    direction = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    eye = c + direction * d
    return {"projection": "perspective", "eye": eye.tolist(), "center": c.tolist(), "up": [0.0, 0.0, 1.0],
            "fovy_deg": fovy, "ortho_height": 2 * radius, "width": w, "height": h}


# ------------------------------------------------------------------------------------- machine


def host_info():
    """CPU model, cores, memory, kernel, load: the machine a benchmark ran on (shared by the bench scripts)."""
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal"):
                    mem = int(line.split()[1]) * 1024
    except OSError:
        pass
    info = {"nproc": os.cpu_count(), "nproc_available": len(os.sched_getaffinity(0)), "cpu_model": model,
            "mem_total_bytes": mem, "kernel": platform.release(), "python": platform.python_version(),
            "numpy": np.__version__, "loadavg_start": list(os.getloadavg()),
            "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    return info


def machine_info(render_bin):
    info = host_info()
    info["render_version"] = run([render_bin, "--version"], check=False)["stdout"].strip()
    v = run(["vdb_render", "-version"], check=False)
    info["vdb_render_version"] = " ".join(v["stdout"].split())
    try:
        info["git_commit"] = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                            cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    except OSError:
        pass
    return info


# ---------------------------------------------------------------------------------- our render


def render_cmd(ctx, ds, out_img, stats, extra):
    return ([ctx.render, ds["spec"]] + ds["reader"] +
            ["--camera", ds["camera_path"], "--tf", ds["tf_path"], "--shading", "off", "--device", "cpu",
             "-q", "-o", out_img, "--stats", stats] + extra)


def render_reference(ctx, ds, where=None):
    ref = os.path.join(where or ctx.out, f"{ds['name']}_reference.pfm")
    stats = os.path.join(where or ctx.out, f"{ds['name']}_reference.json")
    cmd = render_cmd(ctx, ds, ref, stats, ["--reference"])
    cmd_file = ref + ".cmd"
    if ctx.reuse_reference and all(os.path.exists(f) for f in (ref, stats, cmd_file)):
        with open(cmd_file) as f:
            if f.read() == json.dumps(cmd):
                log(f"{ds['name']}: reusing {ref}")
                with open(stats) as g:
                    return ref, json.load(g), cmd, None
    log(f"{ds['name']}: reference render ...")
    r = run(cmd)
    with open(cmd_file, "w") as f:
        f.write(json.dumps(cmd))
    with open(stats) as f:
        st = json.load(f)
    log(f"{ds['name']}: reference {st['seconds']['render']:.1f} s render, {st['samples']:.3g} samples")
    return ref, st, cmd, r["wall"]


def memory_check(st, baseline):
    w, h = st["image"]
    vol = st["volume"]["bytes"]
    img = w * h * 16
    budget = vol * 1.1 + img
    rss = st["peak_rss_bytes"]
    return {"peak_rss_bytes": rss, "volume_bytes": vol, "image_bytes": img, "budget_bytes": int(budget),
            "ok": rss <= budget, "process_baseline_rss_bytes": baseline,
            "above_baseline_bytes": rss - baseline, "ok_above_baseline": (rss - baseline) <= budget}


def sweep(ctx, ds, ref_img, steps, erts):
    rows = []
    img = os.path.join(ctx.tmp, f"{ds['name']}.pfm")
    stats = os.path.join(ctx.tmp, f"{ds['name']}.json")
    for step in steps:
        for ert in erts:
            cmd = render_cmd(ctx, ds, img, stats, ["--step", repr(step), "--ert", repr(ert)])
            best, best_wall, threads_seen, st = None, None, 0, None
            for _ in range(ctx.reps):
                r = run(cmd)
                with open(stats) as f:
                    s = json.load(f)
                if best is None or s["seconds"]["render"] < best:
                    best = s["seconds"]["render"]
                best_wall = r["wall"] if best_wall is None else min(best_wall, r["wall"])
                threads_seen = max(threads_seen, r["threads_seen"])
                st = s
            err = image_errors(read_pfm(img), ref_img)
            sps = st["samples"] / best if best > 0 else 0.0
            rows.append({
                "dataset": ds["name"], "renderer": "hpvkit render", "step": step, "ert": ert,
                "seconds_render": best, "loadavg_1min": os.getloadavg()[0],
                "wall_seconds_process": best_wall, "samples": st["samples"], "rays": st["rays"],
                "samples_per_second": sps, "threads": st["threads"], "threads_seen": threads_seen,
                "samples_per_second_per_core": sps / max(1, st["threads"]), "device": st["device"], **err,
                "memory": memory_check(st, ctx.baseline_rss), "command": cmd})
            log(f"{ds['name']}: step {step:<5} ert {ert:<5} {best:7.3f} s  {sps / 1e6:7.1f} Msamples/s  "
                f"rmse {err['rmse']:.3g}  max {err['max_error']:.3g}")
    return rows


# ---------------------------------------------------------------------------------- vdb_render


def vdb_cmd(ds, out_exr, step, cutoff, lighting=False, res=None):
    cam = ds["camera"]
    sigma = ds["kappa"] * ds["voxel"]  # extinction of density 1 per voxel (vdb_render's unit)
    s3 = f"{sigma:.9g},{sigma:.9g},{sigma:.9g}"
    cmd = ["vdb_render", ds["vdb_path"], out_exr, "-res", res or f"{cam['width']}x{cam['height']}",
           "-camera", "perspective", "-fov", repr(cam["fovy_deg"]),
           "-translate", ",".join(f"{v:.17g}" for v in cam["eye"]),
           "-lookat", ",".join(f"{v:.17g}" for v in cam["center"]),
           "-up", ",".join(f"{v:.17g}" for v in cam["up"]),
           "-step", repr(step), "-cutoff", repr(cutoff), "-compression", "none", "-cpus", "0", "-v",
           "-absorb", "0,0,0", "-scatter", s3]
    if lighting:  # vdb_render's own shadowed single scattering (default light direction, gain, shadow step)
        cmd += ["-light", "0.3,0.3,0,1,1,1"]
    else:  # pure emission-absorption: albedo 1, the shadow ray's first sample lies past the volume
        cmd += ["-light", "0.3,0.3,0,1,1,1", "-shadowstep", "1e9", "-gain", "0"]
    return cmd


def vdb_render_time(stdout):
    """vdb_render -v prints '...completed in X sec' after 'ray-tracing'."""
    m = re.search(r"ray-tracing.*?completed in ([0-9.eE+-]+) sec", stdout, re.S)
    return float(m.group(1)) if m else None


def run_vdb(ctx, ds, ref_img, step, cutoff, reps, lighting=False, keep=False):
    name = f"{ds['name']}_vdb_step{step:g}_cutoff{cutoff:g}{'_lit' if lighting else ''}.exr"
    exr = os.path.join(ctx.out if keep else ctx.tmp, name)
    cmd = vdb_cmd(ds, exr, step, cutoff, lighting)
    best_t, best_wall, rss, threads_seen = None, None, 0, 0
    for _ in range(reps):
        r = run(cmd)
        t = vdb_render_time(r["stdout"])
        if t is not None and (best_t is None or t < best_t):
            best_t = t
        best_wall = r["wall"] if best_wall is None else min(best_wall, r["wall"])
        rss = max(rss, r["maxrss_bytes"])
        threads_seen = max(threads_seen, r["threads_seen"])
    err = image_errors(read_exr(exr)[..., :3], ref_img)
    return {"dataset": ds["name"], "renderer": "vdb_render", "step_voxels": step, "cutoff": cutoff,
            "equivalent_ert": 1 - math.sqrt(cutoff / 3),
            "lighting": "shadowed single scattering" if lighting else "emission-absorption (no shadow samples)",
            "seconds_render": best_t, "loadavg_1min": os.getloadavg()[0],
            "wall_seconds_process": best_wall, "threads_seen": threads_seen, "peak_rss_bytes": rss, **err,
            "image": exr if keep else None, "command": cmd}


def padded_check(ctx, ds, pad=2):
    """The same volume with `pad` zero voxels on every side (and the origin moved out by pad
    voxels, so the data stay where they were): both renderers then see an empty boundary, where
    their box conventions agree. What vdb_render still differs from our reference by there is
    discretization, not the model."""
    raw = os.path.join(ctx.tmp, f"{ds['name']}_stored.raw")
    run([ctx.volconv, ds["spec"], *ds["reader"], "-o", raw, "-q"])
    with open(raw + ".json") as f:
        side = json.load(f)
    nx, ny, nz = side["dims"]
    dt = {"u8": "u1", "u16": "<u2", "f32": "<f4"}[side["dtype"]]
    vals = np.fromfile(raw, dt).reshape(nz, ny, nx).astype(np.float64) * side["value_scale"] + side["value_offset"]
    padded = np.pad(vals, pad).astype("<f4")
    sp = side["spacing"]
    padded_raw = os.path.join(ctx.tmp, f"{ds['name']}_padded.raw")
    padded.tofile(padded_raw)
    with open(padded_raw + ".json", "w") as f:
        json.dump({"hpvkit_format": "hpvkit.volume/1", "dims": [nx + 2 * pad, ny + 2 * pad, nz + 2 * pad],
                   "dtype": "f32", "endian": "little", "spacing": sp,
                   "origin": [o - pad * s_ for o, s_ in zip(side["origin"], sp)]}, f)
    pds = dict(ds, name=ds["name"] + "-padded", spec=padded_raw, reader=[])
    ref = render_reference(ctx, pds, where=ctx.tmp)[0]
    ref_img = read_pfm(ref)
    base_ref = read_pfm(os.path.join(ctx.out, f"{ds['name']}_reference.pfm"))
    pds["vdb_path"] = os.path.join(ctx.tmp, pds["name"] + ".vdb")
    run([ctx.volconv, padded_raw, "-o", pds["vdb_path"], "-q"])
    conv = run_vdb(ctx, pds, ref_img, VDB_CONVERGED["step"], VDB_CONVERGED["cutoff"], 1)
    step1 = run_vdb(ctx, pds, ref_img, 1.0, VDB_DEFAULT_CUTOFF, 1)
    return {"pad_voxels": pad,
            "our_reference_padded_vs_unpadded": image_errors(ref_img, base_ref),
            "vdb_converged_vs_our_reference": {k: conv[k] for k in ("rmse", "max_error", "mean_error")},
            "vdb_step1_cutoff_default_vs_our_reference": {k: step1[k] for k in ("rmse", "max_error", "mean_error")}}


def thread_scaling(ctx, ds, reps):
    """Render time with one thread and with all, for both renderers (step 1, their default
    termination): how far each one uses the cores."""
    img, stats = os.path.join(ctx.tmp, "ts.pfm"), os.path.join(ctx.tmp, "ts.json")
    exr = os.path.join(ctx.tmp, "ts.exr")
    res = {}
    for label, extra in (("one", ["--threads", "1"]), ("all", [])):
        times = []
        for _ in range(reps):
            run(render_cmd(ctx, ds, img, stats, ["--step", "1", "--ert", "0.99"] + extra))
            with open(stats) as f:
                times.append(json.load(f)["seconds"]["render"])
        res[f"render_seconds_{label}_thread{'s' if label == 'all' else ''}"] = min(times)
    for label, cpus in (("one", "1"), ("all", "0")):
        cmd = vdb_cmd(ds, exr, 1.0, VDB_DEFAULT_CUTOFF)
        cmd[cmd.index("-cpus") + 1] = cpus
        times = [vdb_render_time(run(cmd)["stdout"]) for _ in range(reps)]
        res[f"vdb_render_seconds_{label}_thread{'s' if label == 'all' else ''}"] = min(t for t in times if t)
    res["render_speedup"] = res["render_seconds_one_thread"] / res["render_seconds_all_threads"]
    res["vdb_render_speedup"] = res["vdb_render_seconds_one_thread"] / res["vdb_render_seconds_all_threads"]
    res["cores"] = len(os.sched_getaffinity(0))
    return res


def matched(our_rows, vdb_row):
    """Our time at vdb_render's error: the fastest setting with RMSE <= vdb's, and log-log
    interpolation along our Pareto front (render time against RMSE)."""
    target = vdb_row["rmse"]
    res = {"vdb_rmse": target, "vdb_max_error": vdb_row["max_error"], "vdb_seconds": vdb_row["seconds_render"]}
    ok = [r for r in our_rows if r["rmse"] <= target]
    if ok:
        best = min(ok, key=lambda r: r["seconds_render"])
        res["fastest_at_or_below"] = {k: best[k] for k in ("step", "ert", "seconds_render", "rmse", "max_error")}
        res["ratio_fastest"] = best["seconds_render"] / vdb_row["seconds_render"]
        res["max_error_also_lower"] = best["max_error"] <= vdb_row["max_error"]
    else:
        res["fastest_at_or_below"] = res["ratio_fastest"] = None
        res["max_error_also_lower"] = None
    front = []  # Pareto front: by time, keeping only settings that lower the error
    for r in sorted(our_rows, key=lambda r: r["seconds_render"]):
        if not front or r["rmse"] < front[-1]["rmse"]:
            front.append(r)
    interp = None
    if front and target >= front[0]["rmse"]:
        interp = front[0]["seconds_render"]  # even our fastest setting is at least as accurate
    else:
        for a, b in zip(front, front[1:]):
            if b["rmse"] <= target <= a["rmse"] and b["rmse"] > 0:
                f = (math.log(target) - math.log(a["rmse"])) / (math.log(b["rmse"]) - math.log(a["rmse"]))
                interp = math.exp(math.log(a["seconds_render"]) +
                                  f * (math.log(b["seconds_render"]) - math.log(a["seconds_render"])))
    res["interpolated_seconds"] = interp
    res["ratio_interpolated"] = interp / vdb_row["seconds_render"] if interp else None
    res["pareto_front"] = [{"step": r["step"], "ert": r["ert"], "seconds_render": r["seconds_render"],
                            "rmse": r["rmse"]} for r in front]
    res["target_2x_met"] = res["ratio_fastest"] is not None and res["ratio_fastest"] <= 0.5
    # The same work: our step in voxels (l = voxel size here) and the ert closest to vdb_render's
    # termination; errors differ, times compare the two marchers.
    same = [r for r in our_rows if r["step"] == vdb_row["step_voxels"]]
    if same:
        r = min(same, key=lambda r: abs(r["ert"] - vdb_row["equivalent_ert"]))
        res["same_settings"] = {"step": r["step"], "ert": r["ert"], "seconds_render": r["seconds_render"],
                                "rmse": r["rmse"], "ratio": r["seconds_render"] / vdb_row["seconds_render"]}
    return res


# ------------------------------------------------------------------------------------- plot


def step_list(pts):
    return ", ".join(f"{p['step']:g}" for p in pts)


def vox_list(pts):
    return ", ".join(f"{p['step_voxels']:g}" for p in pts)


def plot(rows, vdb_rows, path, size):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 6.5))
    markers = {"ml256": "o", "head": "s", "head-iso": "^"}
    styles = {"ml256": "-", "head": "--", "head-iso": ":"}
    colours = {1.0: "tab:blue", 0.99: "tab:orange", 0.95: "tab:green"}
    for ds in [d for d in markers if any(r["dataset"] == d for r in rows)]:
        for ert in ERTS:
            pts = sorted([r for r in rows if r["dataset"] == ds and r["ert"] == ert], key=lambda r: -r["step"])
            if pts:
                ax.plot([max(p["rmse"], 1e-7) for p in pts], [p["seconds_render"] for p in pts],
                        marker=markers[ds], linestyle=styles[ds], color=colours[ert], alpha=0.8,
                        label=f"render {ds}, ert {'off' if ert >= 1 else ert} (steps {step_list(pts)} l)")
    for ds, colour in (("ml256", "tab:red"), ("head-iso", "tab:purple")):
        pts = [r for r in vdb_rows if r["dataset"] == ds]
        if pts:
            ax.plot([p["rmse"] for p in pts], [p["seconds_render"] for p in pts], marker="*", markersize=13,
                    color=colour, linestyle="none",
                    label=f"vdb_render {ds} (steps {vox_list(pts)} voxels)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("RMSE against render --reference (linear RGB, whole image)")
    ax.set_ylabel("render time [s], best of runs")
    ax.set_title(f"CPU, {size[0]}x{size[1]}, emission-absorption, no shading")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6.5, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


# --------------------------------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", required=True, help="CMake build directory (tools in BUILD/bin)")
    ap.add_argument("--data", required=True, help="shared data directory (holds volumes/)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "out"),
                    help="output directory (default bench/out)")
    ap.add_argument("--quick", action="store_true",
                    help="subset: steps 1, 0.5; ert off, 0.99; one run each; vdb_render step 1 only")
    ap.add_argument("--size", default="256x256", help="image size WxH of every render (default 256x256)")
    ap.add_argument("--reps", type=int, default=None, help="runs per setting, best taken (default 3, quick 1)")
    ap.add_argument("--datasets", default="ml256,head,head-iso", help="comma-separated subset")
    ap.add_argument("--vdb-lighting", action="store_true",
                    help="also run vdb_render with its own shadowed lighting once (slow), for contrast")
    ap.add_argument("--residual-check", action="store_true",
                    help="also compare on zero-padded copies, where the box conventions agree (slower)")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="reuse OUT/*_reference.pfm made by the identical command (development only)")
    args = ap.parse_args()

    ctx = argparse.Namespace()
    ctx.render = os.path.join(os.path.abspath(args.build), "bin", "render")
    ctx.volconv = os.path.join(os.path.abspath(args.build), "bin", "volconv")
    for exe in (ctx.render, ctx.volconv):
        if not os.access(exe, os.X_OK):
            sys.exit(f"render_bench: {exe} not found (build the 'render' and 'volconv' targets)")
    if shutil.which("vdb_render") is None:
        sys.exit("render_bench: vdb_render not on PATH (Debian: libopenvdb-tools)")
    ctx.out = os.path.abspath(args.out)
    os.makedirs(ctx.out, exist_ok=True)
    ctx.tmp = tempfile.mkdtemp(prefix="render_bench.")
    ctx.reps = args.reps or (1 if args.quick else 3)
    ctx.reuse_reference = args.reuse_reference
    m = re.fullmatch(r"(\d+)x(\d+)", args.size.lower())
    if not m:
        sys.exit(f"render_bench: --size: expected WxH, got {args.size!r}")
    w, h = int(m.group(1)), int(m.group(2))
    steps, erts = (QUICK_STEPS, QUICK_ERTS) if args.quick else (STEPS, ERTS)
    vdb_steps = [1.0] if args.quick else VDB_STEPS
    data = os.path.abspath(args.data)
    t_start = time.perf_counter()

    machine = machine_info(ctx.render)
    # Peak RSS of a render of a trivial volume: the process's own footprint (code, libraries).
    base_stats = os.path.join(ctx.tmp, "baseline.json")
    run([ctx.render, "synthetic:sphere?n=8", "--size", "8x8", "--device", "cpu", "-q", "-o",
         os.path.join(ctx.tmp, "baseline.pfm"), "--stats", base_stats])
    with open(base_stats) as f:
        ctx.baseline_rss = json.load(f)["peak_rss_bytes"]

    head_raw = os.path.join(data, "volumes", "headsq_64x64x93_int16le.raw.gz")
    if not os.path.exists(head_raw):
        sys.exit(f"render_bench: {head_raw} not found (--data names the directory that holds volumes/)")
    iso_raw = os.path.join(ctx.out, "headsq_iso_1.6mm_128x128x87_int16le.raw")
    datasets = {
        "ml256": {"spec": "synthetic:marschner-lobb?n=256", "reader": [], "box": ([-1, -1, -1], [1, 1, 1]),
                  "voxel": 2.0 / 256, "ref_length": 2.0 / 256, "range": (0.0, 1.0), "kappa": KAPPA_ML,
                  "note": "Marschner-Lobb 256^3 f32 on [-1,1]^3 (64 MiB)"},
        "head": {"spec": head_raw, "reader": ["--dims", "64x64x93", "--dtype", "i16", "--spacing", "3.2,3.2,1.5"],
                 "box": ([0, 0, 0], [204.8, 204.8, 139.5]), "voxel": None, "ref_length": 1.5,
                 "range": (0.0, 3926.0), "kappa": KAPPA_HEAD,
                 "note": "CT head 64x64x93 i16 (stored u16) at 3.2x3.2x1.5 mm; non-uniform voxels, "
                         "which vdb_render refuses"},
        "head-iso": {"spec": iso_raw, "reader": ["--dims", "128x128x87", "--dtype", "i16",
                                                 "--spacing", "1.6,1.6,1.6"],
                     "box": ([0, 0, 0], [204.8, 204.8, 139.2]), "voxel": 1.6, "ref_length": 1.6, "range": None,
                     "kappa": KAPPA_HEAD,
                     "note": "the CT head resampled (trilinear, clamp-to-edge) to 128x128x87 i16 at 1.6 mm "
                             "isotropic, so that vdb_render can render it"},
    }
    wanted = [d for d in args.datasets.split(",") if d]
    for d in wanted:
        if d not in datasets:
            sys.exit(f"render_bench: unknown data set {d!r} (have {', '.join(datasets)})")
    rows, vdb_rows, comparisons, refs, notes = [], [], {}, {}, {}
    for name in wanted:
        ds = datasets[name]
        ds["name"] = name
        if name == "head-iso":
            headsq_iso(data, iso_raw)
            ds["range"] = (0.0, float(np.fromfile(iso_raw, "<i2").max()))
        tf, tf_rel = extinction_tf(ds["kappa"], ds["ref_length"], *ds["range"])
        ds["tf_path"] = os.path.join(ctx.out, f"{name}_tf.json")
        with open(ds["tf_path"], "w") as f:
            json.dump(tf, f, indent=1)
        ds["camera"] = orbit_camera(*ds["box"], w, h)
        ds["camera_path"] = os.path.join(ctx.out, f"{name}_camera.json")
        with open(ds["camera_path"], "w") as f:
            json.dump(ds["camera"], f, indent=1)

        ref, ref_stats, ref_cmd, ref_wall = render_reference(ctx, ds)
        ref_img = read_pfm(ref)
        refs[name] = {"image": ref, "seconds_render": ref_stats["seconds"]["render"], "wall_seconds": ref_wall,
                      "samples": ref_stats["samples"], "command": ref_cmd, "volume": ref_stats["volume"],
                      "mean_value": float(ref_img.mean()), "max_value": float(ref_img.max()),
                      "memory": memory_check(ref_stats, ctx.baseline_rss)}
        notes[name] = {"description": ds["note"], "spec": ds["spec"], "reader_options": ds["reader"],
                       "kappa_per_world_unit": ds["kappa"], "ref_length": ds["ref_length"], "tf": ds["tf_path"],
                       "tf_extinction_max_relative_error": tf_rel, "camera": ds["camera"]}
        rows += sweep(ctx, ds, ref_img, steps, erts)

        if ds["voxel"] is None:  # record what vdb_render says about non-uniform voxels
            ds["vdb_path"], ds["voxel"] = os.path.join(ctx.tmp, f"{name}.vdb"), ds["ref_length"]
            run([ctx.volconv, ds["spec"], *ds["reader"], "-o", ds["vdb_path"], "-q"])
            r_cmd = vdb_cmd(ds, os.path.join(ctx.tmp, "x.exr"), 1.0, VDB_DEFAULT_CUTOFF)
            r = run(r_cmd, check=False)
            msg = [ln.strip() for ln in re.sub(r"\x1b\[[0-9;]*m", "", r["stderr"] + r["stdout"]).splitlines()
                   if ln.strip()]
            msg = [ln for ln in msg if "FATAL" in ln or "rror" in ln] or msg
            notes[name]["vdb_render"] = {"rc": r["rc"], "message": msg[-1] if msg else "", "command": r_cmd}
            log(f"{name}: vdb_render exit {r['rc']}: {notes[name]['vdb_render']['message']}")
            continue
        ds["vdb_path"] = os.path.join(ctx.tmp, f"{name}.vdb")  # reproducible with volconv; large
        run([ctx.volconv, ds["spec"], *ds["reader"], "-o", ds["vdb_path"], "-q"])
        this = []
        for st in vdb_steps:
            r = run_vdb(ctx, ds, ref_img, st, VDB_DEFAULT_CUTOFF, ctx.reps, keep=(st == 1.0))
            r["role"] = "timed"
            this.append(r)
            log(f"{name}: vdb_render step {st} vox: {r['seconds_render']:.3f} s (process {r['wall_seconds_process']:.2f} s,"
                f" {r['threads_seen']} threads)  rmse {r['rmse']:.3g}  max {r['max_error']:.3g}")
        extra = []
        if not args.quick:
            conv = run_vdb(ctx, ds, ref_img, VDB_CONVERGED["step"], VDB_CONVERGED["cutoff"], 1)
            conv["role"] = "converged: the model difference that a finer step does not remove"
            extra.append(conv)
            log(f"{name}: vdb_render converged: rmse {conv['rmse']:.3g}  max {conv['max_error']:.3g}  "
                f"mean {conv['mean_error']:.3g}")
        if args.vdb_lighting:
            lit = run_vdb(ctx, ds, ref_img, 1.0, VDB_DEFAULT_CUTOFF, 1, lighting=True, keep=True)
            lit["role"] = "vdb_render's own lighting (shadowed single scattering), for contrast"
            extra.append(lit)
            log(f"{name}: vdb_render with its lighting: {lit['seconds_render']:.2f} s  rmse {lit['rmse']:.3g}")
        vdb_rows += this + extra
        ours = [r for r in rows if r["dataset"] == name]
        comparisons[name] = {f"vdb_step_{r['step_voxels']:g}": matched(ours, r) for r in this}
        if not args.quick and name == "head-iso":  # cheap enough to repeat
            comparisons[name]["thread_scaling"] = ts = thread_scaling(ctx, ds, ctx.reps)
            log(f"{name}: speedup all/one thread: render {ts['render_speedup']:.2f}, "
                f"vdb_render {ts['vdb_render_speedup']:.2f} ({ts['cores']} cores)")
        if args.residual_check:
            log(f"{name}: residual check on a zero-padded copy ...")
            comparisons[name]["padded_check"] = pc = padded_check(ctx, ds)
            log(f"{name}: padded: vdb converged rmse {pc['vdb_converged_vs_our_reference']['rmse']:.3g}, "
                f"step 1 rmse {pc['vdb_step1_cutoff_default_vs_our_reference']['rmse']:.3g}")
        if extra and extra[0]["role"].startswith("converged"):
            comparisons[name]["residual_model_difference"] = {
                "rmse": extra[0]["rmse"], "max_error": extra[0]["max_error"], "mean_error": extra[0]["mean_error"],
                "reference_mean_value": refs[name]["mean_value"]}

    shutil.rmtree(ctx.tmp, ignore_errors=True)
    machine["loadavg_end"] = list(os.getloadavg())
    doc = {
        "benchmark": "render_bench", "quick": args.quick, "image_size": [w, h], "runs_per_setting": ctx.reps,
        "machine": machine,
        "settings": {"steps_l": steps, "erts": erts, "vdb_steps_voxels": vdb_steps,
                     "vdb_default_cutoff": VDB_DEFAULT_CUTOFF, "vdb_converged": VDB_CONVERGED,
                     "camera_orbit_az_el_deg": [CAM_AZ, CAM_EL], "fovy_deg": CAM_FOVY, "tf_points": TF_POINTS},
        "optical_model_match": MODEL_NOTE,
        "datasets": notes, "references": refs, "rows": rows, "vdb_render": vdb_rows, "comparison": comparisons,
        "wall_seconds_total": time.perf_counter() - t_start,
    }
    path = os.path.join(ctx.out, "render.json")
    with open(path + ".tmp", "w") as f:
        json.dump(doc, f, indent=1)
    os.replace(path + ".tmp", path)
    plot(rows, [r for r in vdb_rows if r["role"] == "timed"], os.path.join(ctx.out, "render.png"), (w, h))
    log(f"wrote {path} and render.png ({doc['wall_seconds_total']:.0f} s)")
    for name, c in comparisons.items():
        for k, v in c.items():
            if k.startswith("vdb_step"):
                fa = v["fastest_at_or_below"]
                log(f"{name} {k}: vdb {v['vdb_seconds']:.3f} s rmse {v['vdb_rmse']:.3g}; ours fastest at <= error: "
                    + (f"step {fa['step']} ert {fa['ert']} {fa['seconds_render']:.3f} s rmse {fa['rmse']:.3g} "
                       f"-> ratio {v['ratio_fastest']:.3f}" if fa else "none"))


if __name__ == "__main__":
    main()
