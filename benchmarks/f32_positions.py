#!/usr/bin/env python
"""f32 positions of a moving body: what the coordinates' rounding loses, and what keeping each
position as x_ref + du (``Solid2D.du``, moved into ``x_ref`` at ``solid2d.X_REBASE`` m) keeps.

``--part drift``: the paper's slope at dp 1 m with no gravity, stress, constraint or input,
given a uniform velocity (a rigid translation: no force), stepped with the time steps of the
main job at several spacings and cfl; the mean displacement against v t, with each ``--rebase``
threshold (0: a rebase every step, which is the plain update x += dt v).

``--part slope``: the main job (``benchmarks/slope_resolution.py``'s run and measures) at
``--dp``, in f32 with each ``--rebase`` threshold (0 = the plain update) and in f64 (where
the rounding is 1e-9 of f32's and the threshold is not used).

    python benchmarks/f32_positions.py --part drift --rebase 0,0.001,0.015625,0.0625
    python benchmarks/f32_positions.py --part slope --dp 0.5 --rebase 0,0.015625

Rows go to ``OUT/f32_positions_PART.csv`` as each ends; each configuration runs in its own
process.
"""
import argparse
import csv
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def drift(dt, n_steps, rebase, v=(0.01, -0.01)):
    """Mean (dx, dy) of the rigid translation after n_steps of dt, and v t."""
    from taichi_sph import solid2d
    from taichi_sph.config import SlopeConfig
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes import slope_collapse as sc
    solid2d.X_REBASE = rebase
    cfg = SlopeConfig(dp=1.0, render=False, gravity=0.0)
    st = sc.slope_structure(cfg)
    st = dataclasses.replace(st, flags=np.zeros_like(st.flags), depth=0.0 * st.depth)
    s = sc.build(cfg, GroundMotion(acc=np.zeros(8), dt=0.01, name="none"), structure=st)["solver"]
    s.begin_stage(0.0, 0.0, recording=False, origin=True)
    s.set_velocity(np.tile(v, (len(st.x), 1)))
    for _ in range(n_steps):
        s.step(dt)
    d = s.snapshot()["displacement"]
    return d.mean(axis=0), np.asarray(v) * dt * n_steps


def _one(args):
    """Run one configuration in a fresh process (the threshold is compiled in)."""
    out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("ROW ")]
    if out.returncode != 0 or not line:
        raise SystemExit(f"error: {' '.join(args)} failed:\n{out.stderr[-2000:]}")
    return json.loads(line[-1][4:])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", choices=("drift", "slope"), default="drift")
    p.add_argument("--dp", type=float, default=0.5)
    p.add_argument("--rebase", default="0,0.015625")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    from taichi_sph import backend
    if a.child is not None:                 # one configuration, in this process
        kind, prec, rebase = a.child.split(":")
        backend.init("cpu", a.threads, prec)
        if kind == "slope":
            from taichi_sph import solid2d
            import slope_resolution as sr
            solid2d.X_REBASE = float(rebase)
            row = sr.run_one(a.dp, {}, prec)
        else:
            from taichi_sph.materials import lame_from_vs
            from taichi_sph.config import SlopeConfig
            c = SlopeConfig()
            vp = lame_from_vs(max(c.vs_slope, c.vs_foundation), c.density, c.nu)["vp"]
            dp_, cfl = map(float, kind.split("_")[1:])
            dt = cfl * dp_ / vp
            t0 = time.perf_counter()
            d, want = drift(dt, 4000, float(rebase))
            row = dict(dt=dt, want_m=want[0], dx_m=float(d[0]), dy_m=float(d[1]),
                       wall_s=round(time.perf_counter() - t0, 1))
        print("ROW " + json.dumps({k: (float(v) if isinstance(v, (np.floating, float)) else v)
                                   for k, v in row.items()}))
        return 0
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / f"f32_positions_{a.part}.csv"
    rebases = [float(f) for f in a.rebase.split(",")]
    jobs = []
    if a.part == "drift":
        for dp_ in (1.0, 0.5, 0.25, 0.125):
            for cfl in (0.5, 0.25):
                for fl in rebases:
                    jobs.append((f"drift_{dp_:g}_{cfl:g}", "f32", fl))
    else:
        jobs = [("slope", "f32", fl) for fl in rebases] + [("slope", "f64", 0.0)]
    new = not table.exists()
    for kind, prec, fl in jobs:
        row = dict(part=a.part, case=kind, precision=prec, rebase=fl if prec == "f32" else "")
        row.update(_one(["--child", f"{kind}:{prec}:{fl}", "--dp", str(a.dp), "--threads",
                         str(a.threads)]))
        if kind != "slope":
            row["lost_x"] = 1.0 - row["dx_m"] / row["want_m"]
            row["lost_y"] = 1.0 + row["dy_m"] / row["want_m"]
        print(", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in row.items()), flush=True)
        with open(table, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(row), extrasaction="ignore")
            if new:
                w.writeheader()
                new = False
            w.writerow(row)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main())
