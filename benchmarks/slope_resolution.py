#!/usr/bin/env python
"""Resolution and sensitivity study of the main job (the Case 4 slope collapse).

Each variant is the default slope run (the Kobe record over its 5-95 % Arias window, settling,
``t_after``) with some fields of :class:`taichi_sph.config.SlopeConfig` changed; each runs at
every ``--dp``. Measured per run (from the settled state):

* the crest's |u| at 2, 4 and 8 s into the shaking and at the end, and its final dx, dy;
* the displaced area: particles whose final |u| exceeds 0.5 m, times dp^2 [m^2];
* the depth of the main slip surface below the crest: along the particles that started on the
  vertical through the crest (within dp/2), the depth below the crest at which |u| first falls
  under half the crest's |u| (interpolated between particles) [m];
* measures of the slide that do not rest on one particle: the final |mean u| of the particles
  that started within :data:`PATCH_RADIUS` of the crest (``patch_u_end``), the final |mean u|
  of the displaced particles (the shift of their centroid, ``mass_shift_m``), and how far the
  deposit's front lies beyond the toe (the 1st percentile of the displaced particles' final
  x, ``front_m``);
* how far the displaced mass is from moving as one rigid body: the RMS distance of its
  particles' final positions from the best rigid motion (translation and rotation, least
  squares) of their starting positions (``rigid_rms_m``; 0 for a block that slides whole).

    python benchmarks/slope_resolution.py --dp 1,0.5,0.25 --variants default,paper
    python benchmarks/slope_resolution.py --dp 0.5 --variants alpha0,alpha0.05,alpha0.2

``--variants`` names entries of :data:`VARIANTS` (or ``key=value[;key=value]`` overrides of
SlopeConfig fields, e.g. ``cfl=0.25``). Rows are appended to ``OUT/slope_resolution.csv`` as each
run ends (so a stopped study keeps what it measured); ``--plot`` draws ``slope_resolution.png``
from that table; each run's final state (positions, displacements, the crest's history) is kept
in ``OUT/final_VARIANT_dpDP.npz``. ``--quick`` (the CI smoke run): dp 2 m, 1 s of shaking.
``--strain-map VARIANT`` draws ``strain_map_VARIANT.png`` from the kept final states of that
variant (one panel per dp): the shear strain of the final displacement field, where the slide
sheared.
"""
import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from taichi_sph.errors import TaichiSPHError  # noqa: E402  (after the path set-up)

#: named variants: SlopeConfig field overrides (empty = the default physics)
VARIANTS = {
    "default": {},
    # the paper's law: peak -> residual strength on the first yield
    "paper": {"softening": "paper"},
    # no softening at all: the residual strength equals the peak
    "none": {"softening": "none"},
    "alpha0": {"viscosity_alpha": 0.0},
    "alpha0.05": {"viscosity_alpha": 0.05},
    "alpha0.2": {"viscosity_alpha": 0.2},
    "cfl0.25": {"cfl": 0.25},
    "cfl0.35": {"cfl": 0.35},
    "no_settle": {"t_settle": 0.0},
    "settle3": {"t_settle": 3.0},
    # on after the shaking until the slide has stopped (it does within 25 s at dp >= 0.25 m)
    "to_rest": {"t_after": 25.0},
    # the flow rule: no plastic volume change at all, or none once softened (the dilation
    # angle softening to 0 with the strength)
    "dilation0": {"dilation": 0.0},
    "dilation_residual0": {"dilation_residual": 0.0},
}

FIELDS = ["variant", "overrides", "dp", "n_particles", "u_2s", "u_4s", "u_8s", "u_end",
          "dx_end", "dy_end", "displaced_area_m2", "slip_depth_m", "t_end_s", "wall_s", "status",
          "patch_u_end", "mass_shift_m", "front_m", "rigid_rms_m"]

#: radius of the crest patch [m] (chosen: a fixed physical size, four spacings at dp 0.25 m)
PATCH_RADIUS = 1.0


def parse_variant(name):
    if name in VARIANTS:
        return dict(VARIANTS[name])
    out = {}
    for item in name.split(";"):
        if "=" not in item:
            raise SystemExit(f"error: unknown variant {name!r}; choose from {', '.join(VARIANTS)} "
                             f"or give key=value overrides")
        k, v = item.split("=", 1)
        try:
            val = float(v) if v.lower() not in ("true", "false") else v.lower() == "true"
        except ValueError:
            val = v
        out[k.strip()] = val
    return out


def slip_depth(x0, u, crest_xy, dp):
    """Depth below the crest where |u| first falls under half the crest's |u| along the
    vertical through the crest (NaN if it never does)."""
    col = np.abs(x0[:, 0] - crest_xy[0]) < 0.5 * dp + 1e-9
    order = np.argsort(-x0[col, 1])
    depth = crest_xy[1] - x0[col, 1][order]
    um = np.linalg.norm(u[col][order], axis=1)
    if len(um) == 0 or um[0] <= 0:
        return float("nan")
    half = 0.5 * um[0]
    below = np.flatnonzero(um < half)
    if len(below) == 0:
        return float("nan")
    k = below[0]
    if k == 0:
        return 0.0
    f = (um[k - 1] - half) / max(um[k - 1] - um[k], 1e-30)
    return float(depth[k - 1] + f * (depth[k] - depth[k - 1]))


def rigid_rms(x0, x):
    """RMS distance of the points x from the least-squares rigid motion (rotation and
    translation) of x0 (2D Kabsch)."""
    a = x0 - x0.mean(axis=0)
    b = x - x.mean(axis=0)
    uu, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(vt.T @ uu.T))
    rot = vt.T @ np.diag([1.0, d]) @ uu.T
    r = b - a @ rot.T
    return float(np.sqrt((r ** 2).sum(axis=1).mean()))


def shear_strain(x0, u, dp):
    """Engineering shear strain of the displacement field u over the starting positions x0:
    per particle, the least-squares gradient du/dx0 over its neighbours within 2 dp (NaN where
    they do not span the plane), gamma = sqrt((G_xx - G_yy)^2 + (G_xy + G_yx)^2)."""
    from scipy.spatial import cKDTree
    g = np.full(len(x0), np.nan)
    for i, js in enumerate(cKDTree(x0).query_ball_point(x0, 2.01 * dp)):
        dx = x0[js] - x0[i]
        a = dx.T @ dx
        if len(js) < 4 or np.linalg.cond(a) > 1e6:
            continue
        grad = np.linalg.solve(a, dx.T @ (u[js] - u[i])).T
        g[i] = math.hypot(grad[0, 0] - grad[1, 1], grad[0, 1] + grad[1, 0])
    return g


def strain_map(out, variant):
    """Draw OUT/strain_map_VARIANT.png from OUT/final_VARIANT_dp*.npz (one panel per dp)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tag = variant.replace(";", "_").replace("=", "")
    files = sorted(Path(out).glob(f"final_{tag}_dp*.npz"),
                   key=lambda f: -float(f.stem.rsplit("_dp", 1)[1]))
    if not files:
        raise SystemExit(f"error: no final states of variant {variant!r} in {out}")
    fig, axes = plt.subplots(len(files), 1, figsize=(9, 3.3 * len(files)), dpi=70, squeeze=False)
    for ax, f in zip(axes[:, 0], files):
        dp = float(f.stem.rsplit("_dp", 1)[1])
        d = np.load(f)
        x, u = d["x"], d["u"]
        x0 = x - u
        g = shear_strain(x0, u, dp)
        moved = np.linalg.norm(u, axis=1) > 0.5
        rr = rigid_rms(x0[moved], x[moved]) if moved.sum() > 2 else float("nan")
        sc = ax.scatter(x[:, 0], x[:, 1], c=np.log10(np.clip(g, 1e-3, None)), s=max(0.3, 8 * dp),
                        vmin=-2.0, vmax=0.5, cmap="viridis", linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(f"dp {dp:g} m: crest |u| {np.linalg.norm(d['crest_disp'][-1]):.2f} m, "
                     f"displaced mass off a rigid motion by {rr:.2f} m RMS", fontsize=9)
        ax.set_ylabel("y [m]")
    axes[-1, 0].set_xlabel("x [m] (final positions)")
    fig.colorbar(sc, ax=axes[:, 0], label="log10 shear strain of the final displacement")
    png = Path(out) / f"strain_map_{tag}.png"
    fig.savefig(png)
    plt.close(fig)
    return png


def measure(res, cfg):
    t = res["hist"]["t"]
    d = res["hist"]["crest_disp"]
    um = np.linalg.norm(d, axis=1)
    fin = res["final"]
    u = fin["displacement"]
    x0 = fin["x"] - u
    top = cfg.foundation_height + cfg.slope_height
    crest = x0[res["crest"]]
    moved = np.linalg.norm(u, axis=1) > 0.5
    area = float(moved.sum() * cfg.dp ** 2)
    patch = np.hypot(x0[:, 0] - crest[0], x0[:, 1] - crest[1]) <= PATCH_RADIUS
    mass_shift = float(np.linalg.norm(u[moved].mean(axis=0))) if moved.any() else 0.0
    # the deposit's front beyond the toe (downslope is -x): the 1st percentile of the displaced
    # particles' final x, so that one particle thrown ahead does not set it
    front = float(cfg.toe_x - np.quantile(fin["x"][moved, 0], 0.01)) if moved.any() else 0.0

    def at(ts):
        return float(np.interp(ts, t, um)) if t[-1] >= ts - 1e-9 else float("nan")
    return dict(u_2s=at(2.0), u_4s=at(4.0), u_8s=at(8.0), u_end=float(um[-1]),
                dx_end=float(d[-1, 0]), dy_end=float(d[-1, 1]), displaced_area_m2=area,
                slip_depth_m=slip_depth(x0, u, (crest[0], top), cfg.dp), t_end_s=float(t[-1]),
                patch_u_end=float(np.linalg.norm(u[patch].mean(axis=0))),
                mass_shift_m=mass_shift, front_m=front,
                rigid_rms_m=rigid_rms(x0[moved], fin["x"][moved]) if moved.sum() > 2 else 0.0)


def run_one(dp, overrides, precision, t_end=None, keep=None):
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.scenes.slope_collapse import simulate
    kw = dict(dp=dp, render=False, frame_dt=0.25)
    if t_end is not None:
        kw["t_end"] = t_end
    kw.update(overrides)
    cfg = SlopeConfig(**kw)
    t0 = time.perf_counter()
    res = simulate(cfg, RunOptions(precision=precision, progress=False))
    row = dict(dp=dp, n_particles=res["n_particles"], wall_s=round(time.perf_counter() - t0, 1))
    row.update(measure(res, cfg))
    if keep is not None:       # the final state, for measures not in the table
        fin = res["final"]
        np.savez_compressed(keep, x=fin["x"], u=fin["displacement"], crest=res["crest"],
                            t=res["hist"]["t"], crest_disp=res["hist"]["crest_disp"])
    return row


def plot(csv_path, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = list(csv.DictReader(open(csv_path)))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), dpi=110)
    for name in dict.fromkeys(r["variant"] for r in rows):
        rs = sorted([r for r in rows if r["variant"] == name], key=lambda r: -float(r["dp"]))
        if len(rs) < 2:
            continue
        dp = [float(r["dp"]) for r in rs]
        for ax, key, lab in zip(axes, ("u_end", "displaced_area_m2", "slip_depth_m"),
                                ("crest |u| at the end [m]", "area moved > 0.5 m [m$^2$]",
                                 "slip surface depth below the crest [m]")):
            ax.plot(dp, [float(r[key]) for r in rs], "o-", label=name)
            ax.set_xscale("log", base=2)
            ax.set_xlabel("dp [m]")
            ax.set_ylabel(lab)
            ax.invert_xaxis() if not ax.xaxis_inverted() else None
            ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Slope collapse (Kobe, 0.82 g): resolution study")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return png


def _append(path, row, new):
    with open(path, "a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        if new:
            w.writeheader()
        w.writerow({k: (f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else v)
                    for k, v in row.items()})


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dp", default="1.0,0.5,0.25")
    p.add_argument("--variants", default="default,paper",
                   help="comma-separated names of VARIANTS or key=value;key=value overrides")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--precision", default="f32")
    p.add_argument("--t-end", type=float, default=None, help="shaking duration [s] (default: the scene's)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--plot", action="store_true", help="only draw the plot from the table")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--strain-map", metavar="VARIANT", default=None,
                   help="only draw the shear-strain map of VARIANT's kept final states")
    p.add_argument("--no-progress", action="store_true", help="accepted for uniformity")
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "slope_resolution.csv"
    if a.plot:
        print(f"wrote {plot(path, out / 'slope_resolution.png')}")
        return 0
    if a.strain_map is not None:
        print(f"wrote {strain_map(out, a.strain_map)}")
        return 0
    if a.quick:
        a.dp, a.t_end = "2.0", 1.0
    from taichi_sph import backend
    backend.init("cpu", a.threads, a.precision)
    new = not path.exists()
    for dp in [float(d) for d in a.dp.split(",")]:
        for name in a.variants.split(","):
            ov = parse_variant(name)
            row = dict(variant=name, overrides=";".join(f"{k}={v}" for k, v in ov.items()))
            try:
                keep = out / f"final_{name.replace(';', '_').replace('=', '')}_dp{dp:g}.npz"
                row.update(run_one(dp, ov, a.precision, a.t_end, keep))
            except TaichiSPHError as e:          # a run that diverged is a result too
                row.update(dp=dp, status=f"{type(e).__name__}: {e}"[:300])
                print(f"{name:12s} dp={dp:<6g} stopped: {row['status']}", flush=True)
                _append(path, row, new)
                new = False
                continue
            row["status"] = "ok"
            _append(path, row, new)
            new = False
            print(f"{name:12s} dp={dp:<6g} n={row['n_particles']:6d} |u| 2/4/8 s/end "
                  f"{row['u_2s']:.3f} {row['u_4s']:.3f} {row['u_8s']:.3f} {row['u_end']:.3f} m, "
                  f"area {row['displaced_area_m2']:.1f} m2, slip depth {row['slip_depth_m']:.2f} m, "
                  f"patch {row['patch_u_end']:.3f} m, mass shift {row['mass_shift_m']:.3f} m, "
                  f"front {row['front_m']:.2f} m, off rigid {row['rigid_rms_m']:.3f} m "
                  f"(wall {row['wall_s']:.0f} s)", flush=True)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
