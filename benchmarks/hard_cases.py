#!/usr/bin/env python
"""Hard cases for the solvers: the long runs, with their figures.

Cases (``--cases 1,2,...``; all by default), each writing a CSV (and most a PNG) to ``--out``
(default ``benchmarks/out``):

1. ``hard_incompressible``: the paper's Case 3 ground (``taichi_sph.scenes.ground_2d``) with
   nu = 0.49 (and 0.40 for comparison, and 0.49 with Monaghan viscosity 0.1) through the whole
   Kobe record. Checkerboard / hourglass metric per frame: for every interior lattice particle
   (>= 3 spacings from every edge) the difference between its dynamic stress (sigma - sigma at
   t = 0) and the mean of its 4 lattice neighbours', RMS over the particles, per component
   (xx, yy, xy); normalised by the RMS dynamic shear stress sigma_xy (the physical signal of
   vertically propagating shear waves). A zero-energy (hourglass) mode of the collocated
   gradient shows as a ratio that grows; a smooth field as a ratio ~ (k dp)^2 / 4.
2. ``hard_granular``: the granular column collapse (``taichi_sph.scenes.granular_collapse``)
   to rest (KE < 1e-4 of the potential drop), run-out / final height against the planar laws,
   at three resolutions (dp 10 / 5 / 2.5 mm; ``--quick``: 10 mm), with the edge of the deposit
   at least 20 mm thick (``body_edge_20mm``) and the length of the initial top that moved less
   than 5 mm (``top_moved_lt_5mm``), from ``benchmarks/granular_deposit.py``; then (``variant``)
   the viscosity halved and doubled at dp 5 mm, open grains (``open_packing``) and the
   numerical viscosity relative to h (alpha = 0.1, approaching pairs) at the three dp.
3. ``hard_tension``: a plane-strain block pulled apart at both ends (prescribed velocities on
   three end columns, +-V), Lagrangian CSPM, with and without Gray-Monaghan artificial stress,
   for an elastic block and a cohesive Mohr-Coulomb block that softens to c = 0 on yielding
   (so it cracks). Clumping = min pair distance / dp over the run; crack = the block splits into
   pieces (pairs closer than 1.5 dp as links), with the gap width.
4. ``hard_timestep``: the 2D ground at dt = m dp / Vp for a ladder of m (the scene's own step is
   cfl dp / Vp, cfl = 0.3): where it stays bounded, where it diverges, and whether the run stops
   with SimulationDiverged or writes frames with absurd (finite) velocities.
5. ``hard_jitter``: Case 1 (1D bar) on 20 %-jittered particles (masses from the Voronoi
   lengths) vs the regular lattice, SPH and CSPM, eta (eq. 3.5) of the end and middle velocity
   against the analytic solution, several seeds.
6. ``hard_long_shaking``: the slope (``taichi_sph.scenes.slope_collapse``, dp = 1 m) through
   the whole 41 s Kobe record (scaled to 0.82 g) and 20 s of free vibration after it. Energy in
   the frame of the base: E = KE + elastic strain energy + gravity potential, from snapshots at
   the motion's interval; input work W(t) = int sum_i -m_i a_g(t) v_x,i dt (trapezoid). Bounded:
   E(t) - E(0) <= W(t) (the rest is dissipated: damping, plasticity, viscosity).
7. ``hard_precision``: Cases 1-3 in f32 and in f64, each in its own process (``ti.init``
   precision is per process); eta of the f32 probe velocity against the f64 one.

``--quick`` shrinks every case to a smoke run (seconds to a minute each).

Run: ``python benchmarks/hard_cases.py [--quick] [--cases 1,4] [--out DIR]``.
"""

import argparse
import contextlib
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import granular_deposit  # noqa: E402  (benchmarks/granular_deposit.py)
G0 = 9.80665


# ============================================================================ small helpers
def write_csv(path: Path, rows: list[dict]):
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def lattice_neighbours(x, dp, margin=3):
    """Indices of the interior particles of a regular lattice (>= ``margin`` spacings from
    every edge) and their 4 lattice neighbours, (idx (K,), nb (K, 4))."""
    ij = np.round((x - x.min(0)) / dp).astype(int)
    nx, ny = ij.max(0)
    where = {(int(a), int(b)): n for n, (a, b) in enumerate(ij)}
    idx, nb = [], []
    for n, (i, j) in enumerate(ij):
        if margin <= i <= nx - margin and margin <= j <= ny - margin:
            q = [where.get((i + 1, j)), where.get((i - 1, j)), where.get((i, j + 1)),
                 where.get((i, j - 1))]
            if None not in q:
                idx.append(n)
                nb.append(q)
    return np.asarray(idx, int), np.asarray(nb, int).reshape(-1, 4)


def checkerboard(stress, stress0, idx, nb) -> dict:
    """RMS of sigma_i - mean(4 lattice neighbours) of the dynamic stress, per component, and
    the RMS dynamic shear stress (the signal)."""
    d = np.asarray(stress, float)[:, :2, :2] - np.asarray(stress0, float)[:, :2, :2]
    c = d[idx] - d[nb].mean(axis=1)
    out = {}
    for name, (a, b) in (("xx", (0, 0)), ("yy", (1, 1)), ("xy", (0, 1))):
        out[f"checker_{name}"] = float(np.sqrt(np.mean(c[:, a, b] ** 2)))
    out["signal_xy"] = float(np.sqrt(np.mean(d[idx, 0, 1] ** 2)))
    out["dynamic_rms"] = float(np.sqrt(np.mean(d[idx] ** 2)))
    return out


def strain_energy_density(s2, szz, G, lam):
    """Elastic strain energy per volume of plane-strain stresses: s:s_dev / (4G) + p^2 / (2K)."""
    s2 = np.asarray(s2, float)
    szz = np.asarray(szz, float)
    K = lam + 2.0 * G / 3.0
    p = (s2[:, 0, 0] + s2[:, 1, 1] + szz) / 3.0
    dev2 = (s2[:, 0, 0] - p) ** 2 + (s2[:, 1, 1] - p) ** 2 + (szz - p) ** 2 + 2 * s2[:, 0, 1] ** 2
    return dev2 / (4.0 * G) + p ** 2 / (2.0 * K)


def min_pair_distance(x):
    from scipy.spatial import cKDTree
    d, _ = cKDTree(x).query(x, k=2)
    return float(d[:, 1].min())


def components(x, link):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    n = len(x)
    pairs = cKDTree(x).query_pairs(link, output_type="ndarray")
    if len(pairs) == 0:
        return n, np.arange(n)
    A = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(A, directed=False)


# ============================================================================ case 1
def run_incompressible(nu=0.49, dp=1.0, t_end=None, viscosity_alpha=0.0, frame_dt=0.25):
    """Case 3 ground at Poisson's ratio ``nu``; the checkerboard metric per frame."""
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.scenes.ground_2d import simulate
    cfg = Ground2DConfig(dp=dp, nu=nu, t_end=t_end, frame_dt=frame_dt,
                         viscosity_alpha=viscosity_alpha)
    t0 = time.perf_counter()
    res = simulate(cfg, RunOptions())
    wall = time.perf_counter() - t0
    x0 = res["x0"]
    idx, nb = lattice_neighbours(x0, dp)
    s0 = res["frames"][0][1]["stress"]
    rows = []
    for t, snap in res["frames"]:
        c = checkerboard(snap["stress"], s0, idx, nb)
        sig = max(c["signal_xy"], 1e-30)
        rows.append(dict(nu=nu, alpha=viscosity_alpha, t=float(t), **c,
                         ratio_xx=c["checker_xx"] / sig, ratio_yy=c["checker_yy"] / sig,
                         ratio_xy=c["checker_xy"] / sig,
                         vmax=float(np.abs(snap["v"]).max()),
                         eps_p_max=float(np.max(snap.get("plastic_strain", np.zeros(1))))))
    return dict(rows=rows, wall_s=wall, dt=res["dt"], n_steps=res["n_steps"],
                n_particles=res["n_particles"])


def summarise_checker(rows, signal_floor=0.0):
    """Per half of the run (first / second): the max ratio checker / signal over frames whose
    signal exceeds ``signal_floor`` [Pa] (dominated by the frames where the shear signal
    crosses zero), the time-RMS ratio (RMS over the frames of the checker over that of the
    signal) and the time-RMS checker itself [Pa], per component. Growth shows as a second
    half larger than the first."""
    t = np.array([r["t"] for r in rows])
    T = t.max()
    sig = np.array([r["signal_xy"] for r in rows])
    out = {}
    for half, sel in (("first", t <= T / 2), ("second", t > T / 2)):
        big = sel & (sig > signal_floor)
        for comp in ("xx", "yy", "xy"):
            vals = np.array([r[f"ratio_{comp}"] for r in rows])[big]
            out[f"max_ratio_{comp}_{half}"] = float(vals.max()) if len(vals) else float("nan")
            chk = np.array([r[f"checker_{comp}"] for r in rows])[sel]
            rms_c = float(np.sqrt(np.mean(chk ** 2))) if len(chk) else float("nan")
            rms_s = float(np.sqrt(np.mean(sig[sel] ** 2))) if sel.any() else float("nan")
            out[f"rms_ratio_{comp}_{half}"] = rms_c / rms_s if rms_s > 0 else float("nan")
            out[f"rms_checker_{comp}_{half}"] = rms_c
    return out


def case_incompressible(out: Path, quick: bool):
    runs = [(0.49, 0.0), (0.40, 0.0), (0.49, 0.1)]
    t_end = 4.0 if quick else None
    allrows, summary = [], []
    for nu, alpha in runs:
        r = run_incompressible(nu=nu, dp=1.0, t_end=t_end, viscosity_alpha=alpha)
        allrows += r["rows"]
        s = summarise_checker(r["rows"], signal_floor=1e3)
        s.update(nu=nu, alpha=alpha, wall_s=r["wall_s"], dt=r["dt"], n_steps=r["n_steps"],
                 t_end=r["rows"][-1]["t"],
                 final_ratio_yy=r["rows"][-1]["ratio_yy"], final_checker_yy=r["rows"][-1]["checker_yy"],
                 max_vmax=max(q["vmax"] for q in r["rows"]))
        summary.append(s)
        print(f"[1] nu={nu} alpha={alpha}: {json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in s.items()})}",
              flush=True)
    write_csv(out / "hard_incompressible.csv", allrows)
    write_csv(out / "hard_incompressible_summary.csv", summary)
    plt = _plt()
    fig, axs = plt.subplots(2, 1, figsize=(9, 7), dpi=110, sharex=True)
    for nu, alpha in runs:
        rr = [q for q in allrows if q["nu"] == nu and q["alpha"] == alpha]
        t = [q["t"] for q in rr]
        lab = f"nu={nu} alpha={alpha}"
        axs[0].semilogy(t, [max(q["checker_yy"], 1e-9) for q in rr], label=f"checker yy, {lab}")
        axs[0].semilogy(t, [max(q["signal_xy"], 1e-9) for q in rr], "--", label=f"signal xy, {lab}")
        axs[1].plot(t, [q["ratio_yy"] for q in rr], label=f"yy / signal, {lab}")
        axs[1].plot(t, [q["ratio_xy"] for q in rr], ":", label=f"xy / signal, {lab}")
    axs[0].set_ylabel("RMS [Pa]")
    axs[1].set_ylabel("checker / signal")
    axs[1].set_xlabel("t [s]")
    axs[1].set_ylim(0, 3)
    for a in axs:
        a.grid(alpha=0.3)
        a.legend(fontsize=6)
    fig.suptitle("Case 3 ground, checkerboard metric (interior, 4-neighbour difference)")
    fig.tight_layout()
    fig.savefig(out / "hard_incompressible.png")
    plt.close(fig)
    return summary


# ============================================================================ case 2
def case_granular(out: Path, quick: bool):
    from taichi_sph.config import GranularCollapseConfig
    from taichi_sph.config import RunOptions
    from taichi_sph.scenes import granular_collapse as gc
    # (variant, dp, config fields): the default (physical viscosity nu = 5e-4 m^2/s) at three
    # dp; its viscosity halved and doubled at dp 5 mm; with open grains at the three dp; and
    # the numerical viscosity relative to h (alpha = 0.1, the scene's default before)
    dps = [0.01] if quick else [0.01, 0.005, 0.0025]
    runs = [("default", dp, {}) for dp in dps]
    if not quick:
        runs += [("nu=2.5e-4", 0.005, dict(viscosity_nu=2.5e-4)),
                 ("nu=1e-3", 0.005, dict(viscosity_nu=1e-3))]
        runs += [("open", dp, dict(open_packing=True)) for dp in dps]
        runs += [("alpha=0.1", dp, dict(viscosity_alpha=0.1)) for dp in dps]
    rows = []
    for variant, dp, extra in runs:
        cfg = GranularCollapseConfig(dp=dp, t_end=1.5, stop_at_rest=True, png=True, **extra)
        tag = "" if variant == "default" else "_" + variant.replace("=", "").replace(",", "_")
        opts = RunOptions(out=str(out / f"hard_granular_dp{dp * 1000:g}mm{tag}"), progress=False)
        t0 = time.perf_counter()
        from taichi_sph.io import RunWriter
        from taichi_sph.runner import contract_attrs
        from taichi_sph import backend
        Path(opts.out).mkdir(parents=True, exist_ok=True)
        x, fixed, n_col = gc.particles(cfg)
        attrs = contract_attrs(scene=gc.SCENE, method=cfg.method, dp=cfg.dp, kh=cfg.kh, dim=2,
                               backend=backend.current(), n_particles=len(x), n_steps=0, dt=0.0,
                               wall_time_s=0.0, compile_time_s=0.0,
                               config_json=json.dumps(cfg.to_dict(), default=str))
        with RunWriter(Path(opts.out) / f"{gc.SCENE}.h5", gc.SCENE, attrs, len(x), 2,
                       frame_fields=gc.FIELDS) as w:
            res = gc.simulate(cfg, opts, writer=w)
        gc.plot_deposit(res, cfg, Path(opts.out) / f"{gc.SCENE}.png")
        me = res["measures"]
        law = gc.scaling_laws(cfg.aspect_ratio)
        h = res["hist"]
        ke_rel = h["ke"][-1] / max(res["pe_drop"], 1e-30)
        row = dict(variant=variant, dp=dp, viscosity_nu=res["viscosity_nu"] or float("nan"),
                   viscosity_alpha=res["viscosity_alpha"],
                   viscosity_receding=cfg.viscosity_receding_used,
                   open_packing=cfg.open_packing, n_column=res["n_column"], n_steps=res["n_steps"], dt=res["dt"],
                   wall_s=time.perf_counter() - t0, t_rest=res["t_rest"] if res["t_rest"] else float("nan"),
                   t_end=res["n_steps"] * res["dt"], ke_over_pe_drop_end=float(ke_rel),
                   ke_peak_over_pe_drop=float(h["ke"].max() / max(res["pe_drop"], 1e-30)),
                   pe_drop=res["pe_drop"], runout=me["runout"],
                   runout_norm=(me["runout"] - cfg.width) / cfg.width,
                   lube2005=law["lube2005"]["runout"], lajeunesse2005=law["lajeunesse2005"]["runout"],
                   nguyen2015_extrapolated=law["nguyen2015"]["runout"],
                   final_height=me["height"], height_ratio=me["height"] / cfg.height,
                   flat_top=me["flat_top"], core_fraction=me["core_fraction"],
                   n_thrown=me["n_thrown"], n_outside=me["n_outside"],
                   repulsion_steps=res["repulsion_steps"], n_fallback=res["n_fallback"])
        # the body (deposit >= 20 mm thick) and the undisturbed top at a fixed 5 mm
        # (benchmarks/granular_deposit.py: the HDF5 reader's measures, on the final state)
        mv = ~np.asarray(res["fixed"], bool)
        xf, uf = res["final"]["x"][mv], res["final"]["displacement"][mv]
        edge = granular_deposit.deposit_edges(xf, dp, [0.02])["0.02"]
        row.update(body_edge_20mm=edge, body_edge_20mm_norm=(edge - cfg.width) / cfg.width,
                   top_moved_lt_5mm=granular_deposit.undisturbed_top(xf - uf, uf, dp, [0.005])["0.005"])
        rows.append(row)
        print(f"[2] {variant} dp={dp}: {json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()})}",
              flush=True)
    write_csv(out / "hard_granular.csv", rows)
    return rows


# ============================================================================ case 3
def _pin_kernel():
    import taichi as ti

    @ti.kernel
    def pin(x: ti.template(), v: ti.template(), xpin: ti.template(), vpin: ti.template(),
            pinned: ti.template(), dt: float, n: ti.i32, scale_now: float, scale_next: float):
        """The step just taken moved a pinned particle with the prescribed velocity at scale
        ``scale_now``; the next one starts from ``scale_next``."""
        for i in range(n):
            if pinned[i] != 0:
                xpin[i] += dt * scale_now * vpin[i]
                x[i] = xpin[i]
                v[i] = scale_next * vpin[i]
    return pin


def run_tension(material="mc", art_stress=0.0, dp=0.05, length=1.0, height=0.5, V=0.5,
                strain=0.2, kh=2.5, cfl=0.3, n_snap=40, t_ramp=0.05, capture=True, notch=1):
    """A plane-strain block pulled at both ends (three end columns at -V and +V, prescribed
    every step, ramped up over ``t_ramp`` so the grips do not start with an impact), gravity
    off, Lagrangian CSPM with Jaumann rate and (``capture``) boundary capture.

    material: "elastic" or "mc" (c = 20 kPa, phi = 30 deg, softening to c = 0 on first yield,
    so a crack can open). A notch at mid-length on both faces, one column wide and ``notch``
    particles deep, seeds the crack.
    Returns the history of min pair distance / dp, number of pieces, and the final gap."""
    import taichi as ti
    from taichi_sph.materials import LinearElastic, MohrCoulomb, lame_from_vs
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.operators import Operators
    from taichi_sph.particles import ParticleState
    from taichi_sph.solid2d import Solid2D, stable_dt
    nx, ny = int(round(length / dp)) + 1, int(round(height / dp)) + 1
    X, Y = np.meshgrid(np.arange(nx) * dp, np.arange(ny) * dp, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    mid = np.isclose(x[:, 0], round(nx // 2) * dp) & ((x[:, 1] < (notch - 0.5) * dp) |
                                                       (x[:, 1] > height - (notch - 0.5) * dp))
    x = x[~mid]
    n = len(x)
    rho = 1900.0
    el = lame_from_vs(100.0, rho, 0.3)
    left = x[:, 0] < 2.5 * dp
    right = x[:, 0] > length - 2.5 * dp
    vpin = np.zeros((n, 2))
    vpin[left, 0] = -V
    vpin[right, 0] = V
    pinned = (left | right).astype(np.int32)
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, v=0 * vpin, mass=np.full(n, rho * dp * dp), rho=np.full(n, rho))
    h = 0.5 * kh * dp
    ext = 0.5 * strain * length + 4 * dp          # room for the stretch of each end
    grid = NeighbourGrid(2, n, [-ext - 2 * h - dp, -height - 2 * h], [length + ext + 2 * h + dp, 2 * height + 2 * h], h)
    grid.build(ps.x)
    ops = Operators(ps, grid, "cspm")
    ops.bake()
    mat = LinearElastic() if material == "elastic" else MohrCoulomb(
        20e3, 30.0, c_residual=0.0, phi_residual_deg=30.0, decomposition="plane_strain")
    s = Solid2D(ps, grid, ops, mat, G=np.full(n, el["G"]), lam=np.full(n, el["lam"]),
                lagrangian=True, jaumann=True, gravity=0.0, av_alpha=0.1, art_stress=art_stress,
                capture=capture, dp=dp)
    s.remember_x0()
    xpin = ti.Vector.field(2, float, shape=n)
    vp_f = ti.Vector.field(2, float, shape=n)
    pin_f = ti.field(ti.i32, shape=n)
    xpin.from_numpy(x.astype(ps.x.to_numpy().dtype))
    vp_f.from_numpy(vpin.astype(ps.x.to_numpy().dtype))
    pin_f.from_numpy(pinned)
    pin = _pin_kernel()
    dt = stable_dt(dp, el["vp"], cfl)
    ramp = (lambda t: min(t / t_ramp, 1.0)) if t_ramp > 0 else (lambda t: 1.0)
    t_end = strain * length / (2 * V) + 0.5 * t_ramp       # the ends' travel = strain L / 2
    n_steps = int(round(t_end / dt))
    stretch = lambda t: 2 * V * (t - 0.5 * t_ramp if t > t_ramp else t * t / (2 * t_ramp)) / length
    every = max(1, n_steps // n_snap)
    hist = []
    t0 = time.perf_counter()
    for k in range(1, n_steps + 1):
        s.step(dt)
        pin(ps.x, ps.v, xpin, vp_f, pin_f, dt, n, ramp((k - 1) * dt), ramp(k * dt))
        if k % every == 0 or k == n_steps:
            xx = ps.x.to_numpy().astype(float)
            vv = ps.v.to_numpy().astype(float)
            if not np.isfinite(xx).all() or not np.isfinite(vv).all():
                hist.append(dict(t=k * dt, min_dist=float("nan"), pieces=-1))
                break
            ncomp, lab = components(xx, 1.5 * dp)
            # gap between the pieces holding the left and the right grips
            gap = 0.0
            if lab[left].min() != lab[right].min():
                from scipy.spatial import cKDTree
                A = xx[lab == lab[np.flatnonzero(left)[0]]]
                B = xx[lab != lab[np.flatnonzero(left)[0]]]
                gap = float(cKDTree(A).query(B)[0].min())
            from scipy.spatial import cKDTree
            d2, _ = cKDTree(xx).query(xx, k=2)
            hist.append(dict(t=k * dt, strain=stretch(k * dt),
                             min_dist=float(d2[:, 1].min() / dp),
                             frac_close=float((d2[:, 1] < 0.6 * dp).mean()),
                             pieces=int(ncomp), split=int(lab[left].min() != lab[right].min()),
                             gap=gap / dp, vmax=float(np.abs(vv).max()),
                             yielded=int(s.yielded.to_numpy().sum()) if s.plastic else 0))
    wall = time.perf_counter() - t0
    final_x = ps.x.to_numpy().astype(float)
    # where it opened: the mean x of each initial column of particles, and the gaps between
    # neighbouring columns (a gap > 1.5 dp is a crack; a uniform stretch gives 1 + strain)
    col = np.round(x[:, 0] / dp).astype(int)
    cx = np.array([final_x[col == c, 0].mean() for c in range(col.max() + 1)])
    gaps = np.diff(cx) / dp
    cracks = [float((c + 0.5) * dp) for c in np.flatnonzero(gaps > 1.5)]
    return dict(hist=hist, wall_s=wall, dt=dt, n_steps=n_steps, n=n, x=final_x,
                flags=ps.flags.to_numpy(), column_gaps=gaps, crack_x=cracks)


def case_tension(out: Path, quick: bool):
    rows, finals = [], {}
    dp = 0.05
    strain = 0.1 if quick else 0.3
    for material in ("elastic", "mc"):
        for eps in (0.0, 0.3):
            r = run_tension(material=material, art_stress=eps, dp=dp, strain=strain)
            hst = r["hist"]
            ok = [q for q in hst if q.get("min_dist") == q.get("min_dist")]
            split_at = next((q["strain"] for q in ok if q["split"]), float("nan"))
            row = dict(material=material, art_stress=eps, dp=dp, n=r["n"], n_steps=r["n_steps"],
                       wall_s=r["wall_s"], strain_end=ok[-1]["strain"] if ok else float("nan"),
                       min_dist_over_dp=min(q["min_dist"] for q in ok) if ok else float("nan"),
                       max_frac_close=max(q["frac_close"] for q in ok) if ok else float("nan"),
                       cracked=int(any(q["split"] for q in ok)), split_at_strain=split_at,
                       pieces_end=ok[-1]["pieces"] if ok else -1,
                       gap_end_over_dp=ok[-1]["gap"] if ok else float("nan"),
                       crack_x=" ".join(f"{c:.3f}" for c in r["crack_x"]),
                       max_column_gap_over_dp=float(r["column_gaps"].max()),
                       finite=int(len(ok) == len(hst)))
            rows.append(row)
            finals[(material, eps)] = r
            print(f"[3] {json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()})}",
                  flush=True)
    write_csv(out / "hard_tension.csv", rows)
    plt = _plt()
    fig, axs = plt.subplots(2, 2, figsize=(11, 6), dpi=110)
    for ax, ((mat, eps), r) in zip(axs.ravel(), finals.items()):
        x = r["x"]
        ax.scatter(x[:, 0], x[:, 1], s=5, c=(r["flags"] & 32) != 0, cmap="coolwarm", lw=0)
        q = [row for row in rows if row["material"] == mat and row["art_stress"] == eps][0]
        ax.set_title(f"{mat}, art. stress {eps}: min d/dp={q['min_dist_over_dp']:.2f}, "
                     f"cracked={q['cracked']}", fontsize=8)
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(out / "hard_tension.png")
    plt.close(fig)
    return rows


# ============================================================================ case 4
@contextlib.contextmanager
def ground_dt_multiple(mult):
    """Make ground_2d step at dt = mult dp / Vp (its own plan is cfl dp / Vp, cfl <= 1 by the
    config's validation) by wrapping its step planner; restored on exit."""
    import taichi_sph.scenes.ground_2d as g2
    orig = g2.step_plan
    state = {}

    def plan(dt_cfl, sample_dt):
        state["dt_cfl"] = dt_cfl
        return mult * dt_cfl / state["cfl"], 1
    g2.step_plan = plan
    try:
        yield state
    finally:
        g2.step_plan = orig


class FrameProbe:
    """A stand-in writer: records max |v| of each frame it is given."""

    def __init__(self):
        self.frames = []

    def write_frame(self, t, **arrays):
        v = np.asarray(arrays["v"], float)
        self.frames.append((float(t), float(np.abs(v).max()), bool(np.isfinite(v).all())))


def run_timestep(mult, material="mohr-coulomb", dp=1.0, t_end=4.0, frame_dt=0.5, pga=0.8):
    """Case 3 ground at dt = mult dp / Vp: status, message and the frames it wrote."""
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.errors import SimulationDiverged
    from taichi_sph.materials import lame_from_vs
    from taichi_sph.scenes.ground_2d import simulate
    cfg = Ground2DConfig(dp=dp, t_end=t_end, frame_dt=frame_dt, pga=pga, material=material)
    vp = lame_from_vs(cfg.vs, cfg.density, cfg.nu)["vp"]
    w = FrameProbe()
    t0 = time.perf_counter()
    with ground_dt_multiple(mult) as st:
        st["cfl"] = cfg.cfl
        try:
            simulate(cfg, RunOptions(), writer=w)
            status, msg = "completed", ""
        except SimulationDiverged as e:
            status, msg = "SimulationDiverged", str(e)
    vmax_written = max(f[1] for f in w.frames)
    return dict(mult=mult, material=material, status=status, message=msg,
                dt=mult * dp / vp, vp=vp, frames_written=len(w.frames),
                vmax_written=vmax_written, absurd_frames=sum(f[1] > vp for f in w.frames),
                nonfinite_frames=sum(not f[2] for f in w.frames),
                wall_s=time.perf_counter() - t0)


def case_timestep(out: Path, quick: bool):
    mults = [0.3, 1.5, 3.0, 4.0] if quick else [0.3, 0.6, 1.0, 1.2, 1.5, 1.7, 2.0, 2.5, 3.0, 4.0, 6.0]
    rows = []
    for material in ("mohr-coulomb", "elastic"):
        for m in mults:
            r = run_timestep(m, material=material, t_end=4.0 if quick else 10.0)
            rows.append(r)
            print(f"[4] {material} dt={m} dp/Vp: {r['status']}, {r['frames_written']} frames, "
                  f"max|v| written {r['vmax_written']:.3g} m/s ({r['absurd_frames']} frames beyond Vp), "
                  f"{r['message'][:160]}", flush=True)
    write_csv(out / "hard_timestep.csv", rows)
    return rows


# ============================================================================ case 5
def jittered_bar(cfg, jitter=0.2, seed=0):
    """Case 1's bar on particles jittered by U(-jitter, jitter) dp (the two end particles stay
    at 0 and L), mass = rho x the particle's Voronoi length; the rest as the scene's build.
    Returns the scene's build dict (``taichi_sph.scenes.wave_bar_1d.build``'s keys)."""
    from taichi_sph.metrics import trapezoid_weights
    from taichi_sph.scenes.wave_bar_1d import build
    n = cfg.n_particles
    x = np.linspace(0.0, cfg.length, n)
    rng = np.random.default_rng(seed)
    x[1:-1] += rng.uniform(-jitter, jitter, n - 2) * cfg.dp
    wts = trapezoid_weights(x)
    wts[0] *= 2.0
    wts[-1] *= 2.0                                   # = dp on a regular lattice, as the scene
    return build(cfg, x=x, lengths=wts)


def run_bar(cfg, m):
    """Advance a (jittered or regular) bar to t_end; eta of each probe against the analytic
    velocity at the probe's own position, and max |v|."""
    from taichi_sph.metrics import eta
    from taichi_sph.reference import bar_analytic
    from taichi_sph.scenes.wave_bar_1d import load_history
    dt, n_steps = m["dt"], m["n_steps"]
    tn = np.arange(n_steps + 2) * dt
    load = load_history(tn, cfg)
    zeros = np.zeros_like(load)
    s = m["solver"]
    s.advance(0, n_steps, dt, load, zeros, zeros)
    nrec = n_steps // m["record_every"] + 1
    tp = np.arange(nrec) * dt * m["record_every"]
    rec = s.probe_records(nrec)[0]
    out = {"vmax": float(s.vmax[None]), "finite": bool(np.isfinite(rec).all())}
    for p, (name, i) in enumerate(m["probes"].items()):
        xa = float(m["x"][i])
        va = bar_analytic.velocity(xa, tp, cfg.youngs_modulus, cfg.density, cfg.length,
                                   cfg.sigma0, cfg.load, cfg.ramp_time)
        out[f"eta_{name}"] = eta(tp, va, tp, rec[:, p]) if out["finite"] else float("inf")
    return out


def case_jitter(out: Path, quick: bool):
    from taichi_sph.config import WaveBarConfig
    from taichi_sph.scenes.wave_bar_1d import build
    seeds = [0] if quick else [0, 1, 2, 3, 4]
    rows = []
    for method in ("sph", "cspm"):
        cfg = WaveBarConfig(method=method, t_end=20.0 if not quick else 10.0,
                            frame_times=(10.0,))
        r = run_bar(cfg, build(cfg))
        rows.append(dict(method=method, jitter=0.0, seed=-1, **r))
        for seed in seeds:
            r = run_bar(cfg, jittered_bar(cfg, 0.2, seed))
            rows.append(dict(method=method, jitter=0.2, seed=seed, **r))
    for r in rows:
        print(f"[5] {json.dumps({k: round(v, 6) if isinstance(v, float) else v for k, v in r.items()})}",
              flush=True)
    write_csv(out / "hard_jitter.csv", rows)
    return rows


# ============================================================================ case 6
def case_long_shaking(out: Path, quick: bool):
    """Energy balance of the slope over the whole record + free vibration."""
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.materials import lame_from_vs
    from taichi_sph.scenes import slope_collapse as sc
    if quick:
        cfg = SlopeConfig(dp=1.0, render=False, t_end=3.0, t_settle=0.5, frame_dt=10.0,
                          render_dt=0.01)
    else:
        cfg = SlopeConfig(dp=1.0, render=False, arias_window=False, t_after=20.0,
                          frame_dt=100.0, render_dt=0.01)
    motion = sc.shaking_motion(cfg)
    x_lat, mat = sc.particles(cfg)
    n = len(x_lat)
    el = [lame_from_vs(cfg.vs_foundation, cfg.density, cfg.nu), lame_from_vs(cfg.vs_slope, cfg.density, cfg.nu)]
    G = np.where(mat == 0, el[0]["G"], el[1]["G"])
    lam = np.where(mat == 0, el[0]["lam"], el[1]["lam"])
    m = cfg.density * cfg.dp ** 2
    vol = cfg.dp ** 2
    rec = {"t": [], "ke": [], "se": [], "pe": [], "power": []}

    def on_frame(t, snap):
        v = snap["v"].astype(float)
        x = snap["x"].astype(float)
        ke = 0.5 * m * float((v ** 2).sum())
        se = vol * float(strain_energy_density(snap["stress"], snap["stress_zz"], G, lam).sum())
        pe = m * cfg.gravity * float(x[:, 1].sum())
        ag = float(motion.at(t)) * 1.0
        rec["t"].append(t)
        rec["ke"].append(ke)
        rec["se"].append(se)
        rec["pe"].append(pe)
        rec["power"].append(-m * ag * float(v[:, 0].sum()))

    t0 = time.perf_counter()
    res = sc.simulate(cfg, RunOptions(progress=False), on_frame=on_frame, motion=motion)
    wall = time.perf_counter() - t0
    t = np.asarray(rec["t"])
    E = np.asarray(rec["ke"]) + np.asarray(rec["se"]) + np.asarray(rec["pe"])
    P = np.asarray(rec["power"])
    W = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])
    dE = E - E[0]
    excess = dE - W
    Wabs = np.concatenate([[0.0], np.cumsum(0.5 * (np.abs(P[1:]) + np.abs(P[:-1])) * np.diff(t))])
    rows = [dict(t=float(a), ke=float(b), se=float(c), pe=float(d), dE=float(e), work=float(f),
                 excess=float(g)) for a, b, c, d, e, f, g in
            zip(t, rec["ke"], rec["se"], rec["pe"], dE, W, excess)][::10]
    write_csv(out / "hard_long_shaking.csv", rows)
    summary = dict(t_end=float(t[-1]), n_particles=res["n_particles"], n_steps=res["n_steps"],
                   dt=res["dt"], wall_s=wall, work_end=float(W[-1]), work_max=float(W.max()),
                   abs_work_end=float(Wabs[-1]), dE_end=float(dE[-1]),
                   max_excess=float(excess.max()), t_max_excess=float(t[int(np.argmax(excess))]),
                   max_excess_over_abs_work=float(excess.max() / max(Wabs[-1], 1e-30)),
                   ke_end=float(rec["ke"][-1]), ke_max=float(max(rec["ke"])),
                   crest_disp_end=float(np.linalg.norm(res["hist"]["crest_disp"][-1])))
    write_csv(out / "hard_long_shaking_summary.csv", [summary])
    print(f"[6] {json.dumps({k: round(v, 5) if isinstance(v, float) else v for k, v in summary.items()})}",
          flush=True)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    ax.plot(t, dE / 1e6, label="E(t) - E(0) (KE + strain + gravity)")
    ax.plot(t, W / 1e6, label="input work W(t)")
    ax.plot(t, excess / 1e6, label="E - E0 - W (<= 0: dissipated)")
    ax.axvline(motion.duration, color="k", ls=":", lw=0.8)
    ax.set_xlabel("t into shaking [s]")
    ax.set_ylabel("MJ/m")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Slope dp={cfg.dp:g} m: energy vs input work")
    fig.tight_layout()
    fig.savefig(out / "hard_long_shaking.png")
    plt.close(fig)
    return summary


# ============================================================================ case 7
def precision_worker(case: int, precision: str, npz: str, quick: bool):
    """One Case (1, 2 or 3) in one precision; writes the probe history to ``npz``."""
    from taichi_sph import backend
    from taichi_sph.config import Ground2DConfig, RunOptions, WaveBarConfig
    backend.init("cpu", threads=int(os.environ.get("HARD_THREADS", "2")), precision=precision)
    t0 = time.perf_counter()
    extra = {}
    if case == 1:
        from taichi_sph.scenes.wave_bar_1d import simulate
        cfg = WaveBarConfig(t_end=20.0, frame_times=(20.0,))
        res = simulate(cfg, RunOptions(precision=precision))
        p = res["probes"]["right_end"]
    elif case == 2:
        from taichi_sph.config import SoilColumnConfig
        from taichi_sph.scenes.soil_column_1d import simulate
        cfg = SoilColumnConfig(t_end=10.0 if quick else None)
        res = simulate(cfg, RunOptions(precision=precision))
        p = res["probes"]["surface"]
        extra["alpha"] = res["viscosity_alpha"]
    else:
        from taichi_sph.scenes.ground_2d import simulate
        cfg = Ground2DConfig(dp=1.0 if quick else 0.5, t_end=5.0 if quick else None)
        res = simulate(cfg, RunOptions(precision=precision))
        p = res["probes"]["B"]
    np.savez(npz, t=np.asarray(p["t"], float), v=np.asarray(p["v"], float),
             wall=time.perf_counter() - t0, **{k: np.asarray(v) for k, v in extra.items()})
    return 0


def precision_pair(case: int, tmp: Path, quick: bool, timeout=1800):
    """Run ``case`` in f64 and f32 subprocesses; eta of the f32 velocity against the f64."""
    from taichi_sph.metrics import eta
    got = {}
    for prec in ("f64", "f32"):
        npz = tmp / f"hard_precision_case{case}_{prec}.npz"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker-precision", str(case),
               "--precision", prec, "--worker-npz", str(npz)] + (["--quick"] if quick else [])
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=timeout)
        if r.returncode != 0:
            raise RuntimeError(f"precision worker case {case} {prec} failed:\n{r.stderr[-3000:]}")
        got[prec] = dict(np.load(npz))
    a, b = got["f64"], got["f32"]
    e = eta(a["t"], a["v"], b["t"], b["v"])
    row = dict(case=case, eta=float(e), n_samples=len(a["t"]), peak_v=float(np.abs(a["v"]).max()),
               wall_f64=float(a["wall"]), wall_f32=float(b["wall"]))
    if "alpha" in a:
        row["alpha_f64"] = float(a["alpha"])
        row["alpha_f32"] = float(b["alpha"])
    return row


def case_precision(out: Path, quick: bool):
    rows = []
    for case in (1, 2, 3):
        row = precision_pair(case, out, quick)
        rows.append(row)
        print(f"[7] {json.dumps({k: (float(f'{v:.4g}') if isinstance(v, float) else v) for k, v in row.items()})}",
              flush=True)
    write_csv(out / "hard_precision.csv", rows)
    return rows


# ============================================================================ main
CASES = {1: case_incompressible, 2: case_granular, 3: case_tension, 4: case_timestep,
         5: case_jitter, 6: case_long_shaking, 7: case_precision}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smoke-sized runs")
    p.add_argument("--cases", default="1,2,3,4,5,6,7")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--precision", default="f64")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--worker-precision", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--worker-npz", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker_precision is not None:
        return precision_worker(a.worker_precision, a.precision, a.worker_npz, a.quick)
    from taichi_sph import backend
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ["HARD_THREADS"] = str(a.threads)
    cases = [int(c) for c in a.cases.split(",") if c.strip()]
    if any(c != 7 for c in cases):
        backend.init("cpu", threads=a.threads, precision=a.precision)
    for c in cases:
        t0 = time.perf_counter()
        CASES[c](out, a.quick)
        print(f"case {c} done in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
