#!/usr/bin/env python
"""The SPH slope's permanent crest displacement without softening against the rigid-block
Newmark displacement and the Jibson (2007) and Bray & Travasarou (2007) regressions, for several
records and intensities.

Each run is the main job's slope with ``softening = "none"`` (the peak strength throughout, as
the rigid block assumes) under one record scaled to one PGA, over its 5-95 % Arias window
(+ ``t_after``); Newmark and the regressions use the same windowed motion and k_y from the
limit-equilibrium reference (simplified Bishop, peak strength) -- see
:func:`taichi_sph.scenes.slope_collapse.newmark_estimates`.

    python benchmarks/newmark_compare.py [--dp 1.0] [--pga 1.0,1.4] [--records NAME,...]
        [--set capture_stress="kept"] [--no-decoupled]

``--set`` overrides configuration fields (TOML values) of the SPH runs (``capture_stress =
"kept"``: the surface the stability analyses stand on); ``--no-decoupled`` leaves the decoupled
columns out (nan).

Beside it, the decoupled analysis (Makdisi & Seed 1978; Bray & Rathje 1998): the same slope
run elastic (the strength out of reach) under the same motion gives the average horizontal
acceleration of the mass above the critical circle at k_y (the limit-equilibrium reference's;
particles at their settled positions), k_avg(t) = d<v_x>/dt + a_base(t), sampled every 5 ms;
the rigid block slides on k_avg instead of the base motion. It measures what the slope's own
response (amplification) adds to the rigid-block estimate; ``hea_max_g`` is max |k_avg|. The
elastic run's damping is the runs' own (0.2 1/s, mass-proportional: 0.4 % of critical at the
slope's period 4H/Vs = 0.24 s) and, in ``newmark_decoupled5_m``, 5 % of critical at that
period (c = 4 pi zeta / Ts = 2.6 1/s; 5 % is chosen, a small-strain soil damping: the two
columns show how much the answer moves with it).

Beside the crest's displacement, ``sph_mass_m``: the |mean u| at the end of the particles that
started inside that critical circle (the sliding mass the rigid block stands for).

Records: the packaged Kobe NIS090 and ``../shared/motions/suite/*.csv`` (``--records`` picks by
substring). Writes ``OUT/newmark_compare.csv`` (appended as each run ends) and
``OUT/newmark_compare.png``.
"""
import argparse
import csv
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
SUITE = ROOT.parent / "shared" / "motions" / "suite"
DEFAULT_RECORDS = "NIS090,Landers,Duzce,Imperial,Cape"


def records(names, suite=SUITE):
    out = []
    suite = Path(suite)
    files = sorted(suite.glob("*.csv")) if suite.exists() else []
    for n in names.split(","):
        if n == "NIS090":
            out.append(None)                       # the packaged default
            continue
        hit = [f for f in files if n.lower() in f.name.lower()]
        if not hit:
            raise SystemExit(f"error: no record matching {n!r} in {suite}")
        out.append(hit[0])
    return out


#: sampling interval of the sliding mass's average acceleration [s]
HEA_DT = 0.005


#: the damping ratio at the slope's period of the second decoupled column (chosen)
HEA_ZETA = 0.05


def sliding_mass_acceleration(cfg, motion, circle, opts, damping=None):
    """(t, k_avg [g]) of the mass above ``circle`` = (xc, yc, R) in an elastic run of cfg's
    slope under ``motion`` (t from the start of the shaking), with ``damping`` [1/s] (None:
    cfg's)."""
    from taichi_sph.reference import newmark as nm
    from taichi_sph.scenes.slope_collapse import simulate
    big = 1e15                                    # Pa: a strength no stress here reaches
    ecfg = dataclasses.replace(cfg, softening="none", cohesion=big, cohesion_residual=big,
                               frame_dt=HEA_DT,
                               damping=cfg.damping if damping is None else damping)
    xc, yc, R = circle
    t, vx, inside = [], [], []

    def on_frame(tt, snap):
        if not inside:
            x0 = snap["x"] - snap["displacement"]
            inside.append(np.hypot(x0[:, 0] - xc, x0[:, 1] - yc) < R)
        t.append(tt)
        vx.append(float(snap["v"][inside[0], 0].mean()))
    simulate(ecfg, opts, motion=motion, on_frame=on_frame)
    t, vx = np.asarray(t), np.asarray(vx)
    tm = np.arange(len(motion.acc)) * motion.dt
    a_base = np.interp(t, tm, np.asarray(motion.acc), right=0.0)
    return t, (np.gradient(vx, t) + a_base) / nm.G


def sliding_mass_displacement(final, circle):
    """|mean u| at the end of the particles that started (settled) inside the critical circle
    (xc, yc, R): the SPH's counterpart of the rigid block's displacement, which is the sliding
    mass's and not one point's."""
    xc, yc, R = circle
    u = final["displacement"]
    x0 = final["x"] - u
    inside = np.hypot(x0[:, 0] - xc, x0[:, 1] - yc) < R
    return float(np.linalg.norm(u[inside].mean(axis=0))) if inside.any() else float("nan")


def decoupled_newmark(t, k_avg, ky):
    """Rigid-block Newmark on the sliding mass's average acceleration (resampled to HEA_DT,
    padded with 10 s of quiet)."""
    from taichi_sph.reference import newmark as nm
    tt = np.arange(0.0, t[-1] + 1e-12, HEA_DT)
    acc = np.concatenate([np.interp(tt, t, k_avg), np.zeros(int(10.0 / HEA_DT))])
    return float(nm.rigid_block(acc, HEA_DT, ky, downslope=-1)["displacement_m"])


def plot(rows, png):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.2, 5.4), dpi=110)
    nm = np.array([float(r["newmark_rigid_m"]) for r in rows])
    sph = np.array([float(r["sph_crest_m"]) for r in rows])
    jib = np.array([float(r["jibson_eq6_m"]) for r in rows])
    bt = np.array([float(r["bray_travasarou_m"] or "nan") for r in rows])
    floor = 1e-3
    dec_all = [float(r[k]) for r in rows for k in ("newmark_decoupled_m", "newmark_decoupled5_m")
               if r.get(k)]
    lo, hi = floor, max(3.0, np.nanmax([nm.max(), sph.max(), *dec_all]) * 2)
    xx = np.logspace(np.log10(lo), np.log10(hi), 10)
    ax.fill_between(xx, xx / 3, xx * 3, color="0.9", label="factor of 3")
    ax.plot(xx, xx, "k-", lw=0.8)
    ax.loglog(np.maximum(nm, floor), np.maximum(sph, floor), "o", color="C0",
              label="SPH vs rigid-block Newmark")
    if rows and "newmark_decoupled_m" in rows[0]:
        dec = np.array([float(r["newmark_decoupled_m"]) for r in rows])
        ax.loglog(np.maximum(dec, floor), np.maximum(sph, floor), "D", color="C3", mfc="none",
                  label="SPH vs decoupled Newmark (elastic slope, 0.2 1/s damping)")
    if rows and "newmark_decoupled5_m" in rows[0]:
        dec5 = np.array([float(r["newmark_decoupled5_m"]) for r in rows])
        ax.loglog(np.maximum(dec5, floor), np.maximum(sph, floor), "D", color="C4",
                  label=f"SPH vs decoupled Newmark (elastic slope, {100 * HEA_ZETA:g} % damping)")
    ax.loglog(np.maximum(jib, floor), np.maximum(sph, floor), "^", color="C1", mfc="none",
              label="SPH vs Jibson (2007) eq. 6 median (band: $\\pm\\sigma$)")
    for j, s in zip(jib, sph):
        if j > 0:
            ax.plot([j / 10 ** 0.510, j * 10 ** 0.510], [max(s, floor)] * 2, color="C1", lw=0.6)
    ax.loglog(np.maximum(bt, floor), np.maximum(sph, floor), "s", color="C2", mfc="none",
              label="SPH vs Bray & Travasarou (2007) median ($\\pm\\sigma$)")
    for b, s in zip(bt, sph):
        if b > 0:
            ax.plot([b * np.exp(-0.66), b * np.exp(0.66)], [max(s, floor)] * 2, color="C2", lw=0.6)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("Newmark / regression displacement [m] (values < 1 mm drawn at 1 mm)")
    ax.set_ylabel("SPH permanent crest displacement [m] (no softening)")
    ax.set_title("Slope without softening: SPH against Newmark", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dp", type=float, default=1.0)
    p.add_argument("--pga", default="1.0,1.4")
    p.add_argument("--records", default=DEFAULT_RECORDS)
    p.add_argument("--suite", default=str(SUITE), help="folder of the two-column records")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--precision", default="f32")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--plot", action="store_true", help="only redraw the plot from the table")
    p.add_argument("--newmark-only", type=float, default=None, metavar="KY",
                   help="only the rigid-block Newmark displacement at this k_y [g] for each "
                        "record and PGA (no SPH), e.g. the SPH's own k_y")
    p.add_argument("--set", default="", help="KEY=VALUE[,KEY=VALUE]: config overrides (TOML values)")
    p.add_argument("--no-decoupled", action="store_true", help="leave the decoupled columns out")
    a = p.parse_args(argv)
    from stability_checks import parse_set
    over = parse_set(a.set)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "newmark_compare.csv"
    if a.plot:
        plot(list(csv.DictReader(open(path))), out / "newmark_compare.png")
        return 0
    if a.newmark_only is not None:
        from taichi_sph.config import SlopeConfig
        from taichi_sph.reference import newmark as nm
        from taichi_sph.scenes.slope_collapse import shaking_motion
        for rec in records(a.records, a.suite):
            for pga in [float(v) for v in a.pga.split(",")]:
                m = shaking_motion(SlopeConfig(pga=pga, motion=None if rec is None else str(rec),
                                               motion_units=None if rec is None else "g"))
                acc = np.concatenate([m.acc / nm.G, np.zeros(int(10.0 / m.dt))])
                d = nm.rigid_block(acc, m.dt, a.newmark_only, downslope=-1)["displacement_m"]
                print(f"{m.name}: k_y {a.newmark_only:g} g, rigid-block Newmark {d:.4f} m")
        return 0
    from taichi_sph import backend
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.reference import limit_equilibrium as lem
    from taichi_sph.scenes.slope_collapse import newmark_estimates, shaking_motion, simulate
    from taichi_sph.stability import lem_section
    backend.init("cpu", a.threads, a.precision)
    lky = lem.yield_acceleration(lem_section(SlopeConfig()), method="bishop")
    ky = lky["ky_g"]
    circle = (lky["xc"], lky["yc"], lky["R"])
    print(f"k_y (Bishop, peak strength) = {ky:.4f} g, critical circle centre ({circle[0]:.2f}, "
          f"{circle[1]:.2f}) m, R {circle[2]:.2f} m", flush=True)
    new = not path.exists()
    for rec in records(a.records, a.suite):
        for pga in [float(v) for v in a.pga.split(",")]:
            cfg = SlopeConfig(dp=a.dp, softening="none", render=False, pga=pga, ky_g=ky,
                              motion=None if rec is None else str(rec),
                              motion_units=None if rec is None else "g")
            if over:
                cfg = dataclasses.replace(cfg, **over)
            motion = shaking_motion(cfg)
            t0 = time.perf_counter()
            opts = RunOptions(precision=a.precision, progress=False)
            res = simulate(cfg, opts, motion=motion)
            d = res["hist"]["crest_disp"][-1]
            mass = sliding_mass_displacement(res["final"], circle)
            nm = newmark_estimates(cfg, motion)
            if a.no_decoupled:
                k_avg = k5 = np.array([np.nan])
                dec = dec5 = float("nan")
            else:
                th, k_avg = sliding_mass_acceleration(cfg, motion, circle, opts)
                dec = decoupled_newmark(th, k_avg, ky)
                c5 = 4.0 * np.pi * HEA_ZETA / nm["ts_s"]
                th5, k5 = sliding_mass_acceleration(cfg, motion, circle, opts, damping=c5)
                dec5 = decoupled_newmark(th5, k5, ky)
            row = dict(record=motion.name, pga_g=pga, dp=a.dp, ky_g=round(ky, 4),
                       capture_stress=cfg.capture_stress,
                       sph_crest_m=f"{float(np.hypot(*d)):.4f}", sph_dx_m=f"{d[0]:.4f}",
                       sph_mass_m=f"{mass:.4f}",
                       newmark_rigid_m=f"{nm['newmark_rigid_m']:.4f}",
                       newmark_decoupled_m=f"{dec:.4f}", hea_max_g=f"{np.abs(k_avg).max():.3f}",
                       newmark_decoupled5_m=f"{dec5:.4f}", hea5_max_g=f"{np.abs(k5).max():.3f}",
                       jibson_eq6_m=f"{nm['jibson_2007_m'].get('eq6', float('nan')):.4f}",
                       bray_travasarou_m=f"{nm.get('bray_travasarou_2007_m', float('nan')):.4f}",
                       arias_m_s=f"{nm['arias_m_s']:.3f}", magnitude=nm["magnitude"],
                       wall_s=round(time.perf_counter() - t0, 1))
            with open(path, "a", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(row))
                if new:
                    w.writeheader()
                    new = False
                w.writerow(row)
            print(" ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    plot(list(csv.DictReader(open(path))), out / "newmark_compare.png")
    print(f"wrote {path} and {out / 'newmark_compare.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
