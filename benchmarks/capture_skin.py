#!/usr/bin/env python
"""The skin of an inclined face under the boundary capture: ``models/cut_slope.toml`` under
gravity alone at its full (peak) strength, the run one strength-reduction trial makes at F = 1
(:func:`taichi_sph.stability.run_reduced`, 8 s, the settling damping), with one thing changed
at a time:

* ``default``: the model as shipped (a 45 deg face, the capture on);
* ``no_capture``: ``capture_eps = 100`` (no particle captured: every one keeps its stress);
* ``kept``: ``capture_stress = "kept"`` (captured particles keep their stress, with plain SPH's
  gradients there: taichi_sph/capture.py);
* ``cohesion_x3``: the residual soil's cohesion three times the shipped 20 kPa;
* ``face_A``: the face's top corner moved so that the face rises at A deg (41.6, 48.8, 60).

Measured at each ``--dp``: the motion ratio of the body's RMS |u| (the stability criterion),
the body's RMS |u|, the crest's |u|, and the mean and largest |u| of the face's skin (the
particles that start within one dp of the line from its toe to its top corner: its outer two
particle layers), all at the end.

    python benchmarks/capture_skin.py [--dp 1,0.5] [--variants default,no_capture,...]

Rows go to ``OUT/capture_skin.csv`` as each run ends.
"""
import argparse
import csv
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

MODEL = ROOT / "models" / "cut_slope.toml"
TOE, TOP = (17.0, 8.0), (25.0, 16.0)          # the shipped face's toe and top corner [m]
VARIANTS = ("default", "no_capture", "kept", "cohesion_x3", "face_41.6", "face_48.8", "face_60")


def variant(model, name):
    """(model, config overrides, the face's top corner) of a variant."""
    if name == "default":
        return model, {}, TOP
    if name == "no_capture":
        return model, {"capture_eps": 100.0}, TOP
    if name == "kept":
        return model, {"capture_stress": "kept"}, TOP
    if name == "cohesion_x3":
        return model.with_materials(lambda m: m if m.model == "elastic" else
                                    dataclasses.replace(m, cohesion=3.0 * m.cohesion)), {}, TOP
    if name.startswith("face_"):
        ang = float(name.split("_", 1)[1])
        top = (round(TOE[0] + (TOP[1] - TOE[1]) / math.tan(math.radians(ang)), 2), TOP[1])
        regs = tuple(dataclasses.replace(r, polygon=tuple(
            top if tuple(p) == TOP else tuple(p) for p in r.polygon)) for r in model.regions)
        return dataclasses.replace(model, regions=regs), {}, top
    raise SystemExit(f"error: --variants: unknown variant {name!r} (one of {', '.join(VARIANTS)})")


def on_face(x0, top, dp):
    """The face's skin: particles that start within dp of the face's line from TOE to ``top``."""
    a, b = np.array(TOE), np.array(top)
    d = b - a
    s = np.clip(((x0 - a) @ d) / (d @ d), 0.0, 1.0)
    return np.linalg.norm(x0 - (a + s[:, None] * d), axis=1) <= dp + 1e-9


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dp", default="1.0,0.5")
    p.add_argument("--variants", default=",".join(VARIANTS))
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    a = p.parse_args(argv)
    from taichi_sph import backend, model as mdl, stability
    from taichi_sph.config import RunOptions
    backend.init("cpu", a.threads, "f32")
    opts = RunOptions(precision="f32", progress=False)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "capture_skin.csv"
    new = not table.exists()
    for dp in (float(d) for d in a.dp.split(",")):
        for name in a.variants.split(","):
            m, over, top = variant(dataclasses.replace(mdl.load(MODEL), dp=dp), name)
            cfg = dataclasses.replace(m.slope_config(render=False), **over)
            first, last = [], []

            def keep(t, snap):
                (first if not first else last)[:] = [snap["x"] - snap["displacement"],
                                                     snap["displacement"].copy()]
            t0 = time.perf_counter()
            failed, ratio, crest, _, rms = stability.run_reduced(cfg, opts, 1.0, 8.0, m, keep)
            face = on_face(first[0], top, dp)
            uf = np.linalg.norm(last[1][face], axis=1)
            row = dict(variant=name, dp=dp, face_angle_deg=round(math.degrees(math.atan2(
                top[1] - TOE[1], top[0] - TOE[0])), 1), motion_ratio=round(float(ratio), 3),
                body_rms_u_m=round(float(rms[-1]), 5), crest_u_m=round(crest, 4),
                skin_particles=int(face.sum()), skin_mean_u_m=round(float(uf.mean()), 4),
                skin_max_u_m=round(float(uf.max()), 4), wall_s=round(time.perf_counter() - t0, 1))
            print(row, flush=True)
            with open(table, "a", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(row))
                if new:
                    w.writeheader()
                    new = False
                w.writerow(row)


if __name__ == "__main__":
    main()
