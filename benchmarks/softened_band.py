#!/usr/bin/env python
"""The main job's softened band against the spacing, from run files.

For each run file of the slope (``taichi-sph run slope_collapse --dp DP --no-render
--frame-dt 0.5 --out DIR``), at each frame ``--every`` s apart: the area softened past half-way
(s = min(eps_hat / eps_r, 1) > 0.5, eps_hat the nonlocal softening variable), the area with
accumulated plastic strain above 0.05, and how far the mass that moved more than 0.25 m is
from a rigid motion (the RMS residual of the best rigid fit, as ``slope_resolution.py``'s
``rigid_rms_m``). With a regularised law whose band width is set by its material length, the
softened area would not change with dp. Writes ``OUT/softened_band.csv`` and, at ``--t``,
``OUT/softened_band.png`` (one panel of s per run).

    python benchmarks/softened_band.py RUN_dp0.5.h5 RUN_dp0.25.h5 RUN_dp0.125.h5 [--t 8]
"""
import argparse
import csv
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

#: the strength's softening variable past which the band counts as softened (half-way)
S_SOFT = 0.5
#: accumulated plastic strain that counts in the plastic area (chosen: half the default ε_r)
EP_YIELD = 0.05
#: the displacement [m] past which a particle counts in the moved mass
MOVED = 0.25


def band_rows(path, every=1.0):
    from slope_resolution import rigid_rms
    from taichi_sph.io.hdf5 import read_run
    run = read_run(path, fields=["x", "displacement", "plastic_strain", "softening"])
    cfg = run.attrs.get("config", {}).get("scene", {})
    dp, er = float(run.attrs["dp"]), float(cfg.get("softening_strain", 0.1))
    fr = run.frames
    t = fr["t"]
    rows = []
    for k in range(len(t)):
        if k and abs(t[k] / every - round(t[k] / every)) > 1e-6 and k != len(t) - 1:
            continue
        u, x = fr["displacement"][k], fr["x"][k]
        s = np.minimum(fr["softening"][k] / er, 1.0)
        moved = np.linalg.norm(u, axis=1) > MOVED
        rows.append(dict(dp=dp, t=round(float(t[k]), 4),
                         softened_m2=round(float((s > S_SOFT).sum() * dp * dp), 3),
                         plastic_m2=round(float((fr["plastic_strain"][k] > EP_YIELD).sum()
                                                * dp * dp), 3),
                         moved_m2=round(float(moved.sum() * dp * dp), 3),
                         off_rigid_m=round(rigid_rms(x[moved] - u[moved], x[moved])
                                           if moved.sum() > 3 else 0.0, 4)))
    return rows, run, dp, er


def plot(runs, t_at, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(runs), 1, figsize=(8.5, 3.2 * len(runs)), dpi=70, squeeze=False)
    sc = None
    for ax, (run, dp, er) in zip(axes[:, 0], runs):
        t = run.frames["t"]
        k = int(np.argmin(np.abs(t - t_at)))
        s = np.minimum(run.frames["softening"][k] / er, 1.0)
        x = run.frames["x"][k]
        sc = ax.scatter(x[:, 0], x[:, 1], c=s, s=14 * dp, vmin=0, vmax=1, cmap="magma_r",
                        linewidths=0)
        ax.set_aspect("equal")
        ax.set_xlim(8, 42)
        ax.set_ylim(2, 19)
        ax.set_title(f"dp {dp:g} m, t = {t[k]:.1f} s: area softened past half-way "
                     f"{(s > S_SOFT).sum() * dp * dp:.1f} m$^2$", fontsize=10)
        ax.set_ylabel("y [m]")
    axes[-1, 0].set_xlabel("x [m]")
    fig.colorbar(sc, ax=axes[:, 0], shrink=0.6,
                 label="s = min(eps_hat / eps_r, 1): 0 peak, 1 residual strength")
    fig.savefig(png)
    plt.close(fig)
    return png


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="run files (HDF5) of the slope at several spacings")
    p.add_argument("--every", type=float, default=1.0, help="table interval [s]")
    p.add_argument("--t", type=float, default=8.0, help="time of the picture [s]")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    a = p.parse_args(argv)
    os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")   # a run still writing is readable
    from taichi_sph.errors import TaichiSPHError
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, runs = [], []
    for path in a.runs:
        try:
            r, run, dp, er = band_rows(path, a.every)
        except (TaichiSPHError, KeyError) as e:
            print(f"error: {path}: {e}", file=sys.stderr)
            return 2
        rows += r
        runs.append((run, dp, er))
        for row in r:
            print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    with open(out / "softened_band.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out / 'softened_band.csv'} and {plot(runs, a.t, out / 'softened_band.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
