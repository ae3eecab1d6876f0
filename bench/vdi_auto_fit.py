#!/usr/bin/python3
"""Refits the weights of `render --vdi-method auto`'s CPU cost model (kCpuCost in
lib/vdi/vdi_method.cpp) to measured march and splat times.

    /usr/bin/python3 bench/vdi_auto_fit.py --build build --out bench/out [--rounds 2] [--data ../shared/data]

The cases are those of bench/vdi_bench.py's full run: Shepp-Logan 512^3 (soft window),
Marschner-Lobb 128^3 and the CT head, gamma 1 and 0.15, 512^2, rotations 0/5/10/45/90 degrees from
the generating orbit (30, 20). Per case and round: the march, the splat and auto (whose --stats
record the estimate's sampled features), interleaved so that all meet the same load; the fastest of
each is kept. The model is

    march = rays * per_ray + cells * per_cell + F * per_fragment
    splat = runs * per_run + run_pixels * per_run_pixel + F * per_fragment_splat + rays * per_pixel

(nanoseconds per unit), fitted by non-negative least squares with residuals weighted by
1 / sqrt(time). Writes OUT/vdi_auto_fit.json (cases, times, features, weights, in-sample picks) and
prints the weights as the C++ initializer, and how often the refitted model picks the faster method.
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vdi_bench import AZ0, EL0, ERT, HEAD, SOFT_TF, STEP, log, run  # noqa: E402

ANGLES = [0, 5, 10, 45, 90]
GAMMAS = [1.0, 0.15]
SIZE = 512
MARCH_TERMS = ["rays", "cells", "F"]
SPLAT_TERMS = ["runs", "run_pixels", "F", "rays"]


def nnls(A, b, iters=200):
    """Lawson-Hanson active-set non-negative least squares: argmin |A x - b| with x >= 0."""
    n = A.shape[1]
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    for _ in range(iters):
        w = A.T @ (b - A @ x)
        if passive.all() or w[~passive].max(initial=-np.inf) <= 1e-12 * max(1.0, np.abs(A.T @ b).max()):
            break
        j = np.argmax(np.where(passive, -np.inf, w))
        passive[j] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(A[:, passive], b, rcond=None)[0]
            if (z[passive] > 0).all():
                x = z
                break
            neg = passive & (z <= 0)
            alpha = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + alpha * (z - x)
            passive &= x > 1e-15
    return x


def fit(rows, terms, key):
    A = np.array([[r["features"][t] for t in terms] for r in rows], dtype=float)
    t = np.array([r[key] for r in rows], dtype=float)
    wgt = 1.0 / np.sqrt(t)
    x = nnls(A * wgt[:, None], t * wgt)
    return x * 1e9  # ns per unit


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="bench/out")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data"))
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    render, vdigen = (os.path.join(a.build, "bin", t) for t in ("render", "vdigen"))
    for t in (render, vdigen):
        if not os.access(t, os.X_OK):
            sys.exit(f"vdi_auto_fit: {t} not found (build the render and vdigen targets)")
    os.makedirs(a.out, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="vdi_auto_fit_")
    tf_soft = os.path.join(tmp, "soft_tf.json")
    json.dump(SOFT_TF, open(tf_soft, "w"))
    head = os.path.join(a.data, "volumes", HEAD[0])
    scenes = [("g", "synthetic:shepp-logan?n=512", [], ["--tf", tf_soft]),
              ("ml", "synthetic:marschner-lobb?n=128", [], ["--tf-preset", "default"]),
              ("head", head, HEAD[1], ["--tf-preset", "ct-bone"])]
    frame = ["--size", f"{SIZE}x{SIZE}", "--ert", str(ERT)]
    rows = []
    for name, vol, reader, tf in scenes:
        for gamma in GAMMAS:
            label = f"{name}{'1' if gamma == 1.0 else '015'}"
            vdi = os.path.join(tmp, label + ".vdi.h5")
            log(f"{label}: vdigen")
            run([vdigen, vol, *reader, *tf, "--orbit", f"{AZ0},{EL0}", *frame, "--step", str(STEP), "--gamma", str(gamma),
                 "--device", "cpu", "-q", "-o", vdi])
            for ang in ANGLES:
                times = {"march": [], "splat": []}
                auto = None
                for _ in range(a.rounds):
                    for m in ("march", "splat", "auto"):
                        st = os.path.join(tmp, "st.json")
                        run([render, "--vdi", vdi, "--orbit", f"{AZ0 + ang},{EL0}", *frame, "--vdi-method", m,
                             "--device", "cpu", "-q", "-o", os.path.join(tmp, "img.pfm"), "--stats", st])
                        j = json.load(open(st))
                        if m == "auto":
                            auto = j
                        else:
                            times[m].append(j["seconds"]["render"])
                row = {"vdi": label, "angle": ang, "march": min(times["march"]), "splat": min(times["splat"]),
                       "march_all": times["march"], "splat_all": times["splat"],
                       "features": auto["estimate"]["features"], "old_pick": auto["method"]}
                rows.append(row)
                log(f"  {ang:3} march {row['march']:.3f} splat {row['splat']:.3f} (old auto: {row['old_pick']})")
    wm = fit(rows, MARCH_TERMS, "march")
    ws = fit(rows, SPLAT_TERMS, "splat")
    right = 0
    for r in rows:
        em = sum(w * r["features"][t] for w, t in zip(wm, MARCH_TERMS)) * 1e-9
        es = sum(w * r["features"][t] for w, t in zip(ws, SPLAT_TERMS)) * 1e-9
        r["estimate"] = {"march": em, "splat": es}
        r["new_pick"] = "splat" if es < em else "march"
        best = "splat" if r["splat"] < r["march"] else "march"
        right += r["new_pick"] == best
        r["miss_cost"] = r[r["new_pick"]] / r[best]
    load = os.getloadavg()
    res = {"machine": {"cpus": os.cpu_count(), "load_at_end": load},
           "march_weights_ns": dict(zip(MARCH_TERMS, wm)), "splat_weights_ns": dict(zip(SPLAT_TERMS, ws)),
           "picks_right": right, "cases": len(rows), "rows": rows}
    json.dump(res, open(os.path.join(a.out, "vdi_auto_fit.json"), "w"), indent=1)
    print(f"constexpr CostModel kCpuCost{{{wm[0]:.3g}, {wm[1]:.3g}, {wm[2]:.3g}, {ws[0]:.3g}, {ws[1]:.3g}, {ws[2]:.3g}, {ws[3]:.3g}}};")
    print(f"in-sample: the faster method in {right} of {len(rows)} cases; misses:")
    for r in rows:
        if r["miss_cost"] > 1:
            print(f"  {r['vdi']} {r['angle']} deg: picks {r['new_pick']}, {r['miss_cost']:.2f}x slower")
    print(f"load average at the end: {load}")


if __name__ == "__main__":
    main()
