"""Cohesionless granular column collapse (Bui et al. 2008, aluminium bars), Lagrangian CSPM.

A 0.2 m wide, 0.1 m high column (aspect ratio a = H0 / L0 = 0.5) of a cohesionless
Mohr-Coulomb material (phi = 19.8 deg, c = 0, rho = 2650 kg/m^3, E = 0.84 MPa, nu = 0.3)
stands against a rigid wall on its LEFT (fixed particles at x < 0) on a rough floor (fixed
particles below y = 0: no slip). At t = 0 the gate on its RIGHT face (x = 0.2 m) is removed
and the column collapses towards +x under gravity, no other input (the slope scene's solver:
Lagrangian neighbour rebuild every step, Jaumann stress rate, exact Mohr-Coulomb return,
free-surface capture by |psi| h >= eps with stress-free boundary particles).

Initial stress: geostatic, sigma_v = -rho g (H0 - y), sigma_h = sigma_zz = K0 sigma_v with
Jaky's K0 = 1 - sin phi (inside the yield surface; nu / (1 - nu) is not).

Wall and floor particles are fixed (v = 0: no slip, a rough floor). Their stress is assigned
explicitly after every step as the kernel-weighted mean of the stress of the moving particles
within their support (zero where none is): the boundary then carries the stress of the material
on it. Left to the solver, a fixed particle integrates its own stress from the strain rate its
moving neighbours give it and, never moving, keeps it: the floor under the first surge stays
compressed (several kPa) after the flow has thinned to a layer of stress-free particles, and its
pressure holds that layer floating two spacings above the floor.

The contact carries Coulomb friction with the basal friction angle ``base_friction`` (default
phi: sliding on a rough floor is no easier than shearing the material; see
:func:`taichi_sph.walls._contact`).
Without it a particle whose own stress has gone to the Mohr-Coulomb apex (zero: 10-18 % of the
moving particles at a time in the flow at dp 5 mm) rests on the floor's pressure but slides on
it without friction, and the deposit's front ran out as a one-particle layer.

Viscosity: the flowing grains carry a Newtonian viscosity fixed in physical units,
``viscosity_nu`` (default 5e-4 m^2/s, the linearised rate-dependent part of the mu(I)
rheology for 1-1.5 mm grains under a 1-2 cm flowing layer; see GranularCollapseConfig), as
Monaghan's pair term on approaching and separating pairs with alpha = 8 nu / (Vp h). With the
numerical viscosity instead (``viscosity_alpha``, relative to h, approaching pairs only) the
dissipation vanishes with h, and the run-out grew with every refinement ((L_f - L0)/L0 = 0.71
/ 0.95 / 1.20 at dp 10 / 5 / 2.5 mm) and 1 / 4 front particles ended cut off from the
deposit at dp 5 / 2.5 mm.

Open grains (``open_packing``, optional): a particle that the Mohr-Coulomb return puts at the
stress-free apex while it expands by more than the elastic unloading of its mean stress is open
by that excess volumetric strain (its grains out of contact) and stays stress-free, however it
is strained, until compaction has taken the excess back (``Solid2D``; a granular material
carries no stress looser than its loosest packing, as in Dunatunga & Kamrin's 2015 continuum
model of granular flow). Off by default: the spreading is integrated from the SPH velocity
divergence, which next to the floor and at coarse dp counts particles still in contact open.

Measured: kinetic energy over time, the potential-energy drop, the time it comes to rest
(KE < ``rest_ratio`` of the potential drop), run-out L_f (the deposit's front, from the wall),
final height H_f (its top), the undisturbed flat top (the length of the initial top surface
that moved less than dp/2), and "thrown-out" particles (a column particle cut off from the main body,
i.e. not linked to it by a chain of pairs closer than the kernel support 2h, or one outside
the floor/wall box). The run-out is compared with the
planar column-collapse laws, see :func:`scaling_laws`.

Divergence: a moving particle faster than the P-wave speed (20.6 m/s here; free fall from the
column's top reaches 1.4 m/s) stops the run with SimulationDiverged before a frame is written.
"""

import argparse
import math
import time
from pathlib import Path

import numpy as np

from ..config import GranularCollapseConfig, RunOptions
from ..driver import SceneBase
from ..runner import Progress, add_backend_args, check_finite, cli_main
from .common import check_particles

SCENE = "granular_collapse"


# ------------------------------------------------------------------------------------ geometry
def particles(cfg: GranularCollapseConfig):
    """Positions (N, 2), fixed mask, column mask; column particles first."""
    dp = cfg.dp
    nx = int(round(cfg.width / dp))
    ny = int(round(cfg.height / dp))
    X, Y = np.meshgrid((np.arange(nx) + 0.5) * dp, (np.arange(ny) + 0.5) * dp, indexing="ij")
    col = np.stack([X.ravel(), Y.ravel()], 1)
    # floor: rows below y = 0 from the wall's outer face to floor_length
    nfx = int(round(cfg.floor_length / dp)) + cfg.wall_cols
    fx = (np.arange(nfx) - cfg.wall_cols + 0.5) * dp
    fy = -(np.arange(cfg.floor_rows) + 0.5) * dp
    FX, FY = np.meshgrid(fx, fy, indexing="ij")
    floor = np.stack([FX.ravel(), FY.ravel()], 1)
    # wall: columns at x < 0 from y = 0 to wall_height
    nwy = int(round(cfg.wall_height / dp))
    WX, WY = np.meshgrid(-(np.arange(cfg.wall_cols) + 0.5) * dp, (np.arange(nwy) + 0.5) * dp,
                         indexing="ij")
    wall = np.stack([WX.ravel(), WY.ravel()], 1)
    x = np.vstack([col, floor, wall])
    fixed = np.zeros(len(x), bool)
    fixed[len(col):] = True
    return x, fixed, len(col)


def domain(cfg: GranularCollapseConfig):
    """The neighbour-grid box (lo, hi): the floor and wall plus a margin of 2 supports above."""
    h = 0.5 * cfg.kh * cfg.dp
    pad = 2 * h + cfg.dp
    lo = [-(cfg.wall_cols + 1) * cfg.dp - pad, -(cfg.floor_rows + 1) * cfg.dp - pad]
    hi = [cfg.floor_length + pad, max(cfg.wall_height, 2.0 * cfg.height) + pad]
    return lo, hi


def initial_stress(cfg: GranularCollapseConfig, x, depth=None):
    """Geostatic stress of the column, continued into the wall and the floor beneath it
    (``depth`` [m] below the ground's surface per particle; None: the column's top minus y)."""
    from ..solid2d import geostatic_stress
    n = len(x)
    depth = cfg.height - x[:, 1] if depth is None else depth
    s = geostatic_stress(depth, np.full(n, cfg.density), np.zeros(n), cfg.gravity)
    k0 = cfg.k0_used
    s[:, 0, 0] = k0 * s[:, 1, 1]
    s[:, 2, 2] = k0 * s[:, 1, 1]
    beyond = x[:, 0] > cfg.width
    s[beyond] = 0.0
    return s


def build(cfg: GranularCollapseConfig, geometry: dict | None = None):
    """The solver and what a run needs. ``geometry`` (a model file's collapse,
    :func:`taichi_sph.model.collapse_config`): the particles ``x`` (the material's first),
    ``fixed``, the walls' ``normal``, ``n_col``, the geostatic ``depth`` and the grid box
    ``lo``, ``hi``; None: the scene's column, floor and wall from ``cfg``."""
    from ..materials import MohrCoulomb, lame_from_E_nu
    from ..neighbours import NeighbourGrid
    from ..operators import Operators
    from ..particles import FLAG_FIXED, ParticleState
    from ..solid2d import Solid2D, stable_dt

    if geometry is None:
        x, fixed, n_col = particles(cfg)
        lo, hi = domain(cfg)
        depth = None
    else:
        x, fixed, n_col = geometry["x"], geometry["fixed"], geometry["n_col"]
        lo, hi, depth = geometry["lo"], geometry["hi"], geometry["depth"]
    n = len(x)
    check_particles(x, lo, hi, cfg.dp, material=fixed.astype(int), what=SCENE)
    flags = np.where(fixed, FLAG_FIXED, 0).astype(np.int32)
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, mass=np.full(n, cfg.density * cfg.dp ** 2), rho=np.full(n, cfg.density),
                  flags=flags, material=fixed.astype(np.int32))
    h = 0.5 * cfg.kh * cfg.dp
    grid = NeighbourGrid(2, n, lo, hi, h, dp=cfg.dp)
    grid.build(ps.x)
    ops = Operators(ps, grid, cfg.method, weights=False)     # Solid2D builds its own A_i
    G, lam = lame_from_E_nu(cfg.youngs_modulus, cfg.nu)
    vp = math.sqrt((lam + 2 * G) / cfg.density)
    material = MohrCoulomb(cfg.cohesion, cfg.phi, psi_deg=cfg.dilation,
                           decomposition="plane_strain")
    dt = stable_dt(cfg.dp, vp, cfg.cfl)
    alpha = cfg.viscosity_alpha_used(vp, h)
    if geometry is None:
        nrm = np.zeros((n, 2))
        nrm[fixed & (x[:, 1] < 0), 1] = 1.0          # floor: up
        nrm[fixed & (x[:, 1] >= 0), 0] = 1.0         # wall: towards +x
    else:
        nrm = np.asarray(geometry["normal"], float)
    walls = dict(normal=nrm, r0=cfg.dp, D=cfg.repulsion * cfg.gravity * cfg.height,
                 mu=math.tan(math.radians(cfg.base_friction_used)))
    solver = Solid2D(ps, grid, ops, material, G=np.full(n, G), lam=np.full(n, lam),
                     lagrangian=True, jaumann=True, damping=cfg.damping, gravity=cfg.gravity,
                     av_alpha=alpha, av_beta=cfg.viscosity_beta,
                     av_receding=cfg.viscosity_receding_used,
                     art_stress=cfg.art_stress, capture=cfg.capture, capture_eps=cfg.capture_eps,
                     motion_acc=None, dp=cfg.dp, open_packing=cfg.open_packing, walls=walls)
    solver.set_stress(initial_stress(cfg, x, depth))
    solver.remember_x0()
    solver.walls.mirror_stress()
    m = dict(ps=ps, grid=grid, ops=ops, solver=solver, x=x, fixed=fixed, n_col=n_col, dt=dt,
             n=n, vp=vp, G=G, lam=lam, alpha=alpha)
    return m


# ------------------------------------------------------------------------------------ measures
def kinetic_energy(v, mass, moving):
    """J/m (per unit thickness)."""
    return float(0.5 * np.sum(mass[moving] * np.sum(v[moving] ** 2, axis=1)))


def potential_energy(x, mass, moving, g):
    return float(np.sum(mass[moving] * g * x[moving, 1]))


def deposit_measures(cfg: GranularCollapseConfig, x, x0, n_col):
    """Run-out, final height, undisturbed top and thrown-out particles of the column's particles
    ``x[:n_col]`` (initial ``x0``). Lengths [m]; the particle extent dp/2 is added to the
    extreme centres so an undisturbed column measures exactly width x height."""
    from scipy.spatial import cKDTree
    dp = cfg.dp
    link = cfg.kh * dp          # the kernel support 2h: beyond it particles no longer interact
    xc = np.asarray(x[:n_col], float)
    x0c = np.asarray(x0[:n_col], float)
    tree = cKDTree(xc)
    pairs = tree.query_pairs(link, output_type="ndarray")
    deg = np.bincount(pairs.ravel(), minlength=n_col) if len(pairs) else np.zeros(n_col, int)
    # connected components of the contact graph (pairs within the support); the main body is
    # the largest
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    if len(pairs):
        A = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_col, n_col))
        ncomp, lab = connected_components(A, directed=False)
    else:
        ncomp, lab = n_col, np.arange(n_col)
    main = lab == np.argmax(np.bincount(lab))
    lo, hi = domain(cfg)
    outside = (xc[:, 0] < -0.25 * dp) | (xc[:, 1] < -0.25 * dp) | (xc[:, 0] > cfg.floor_length) | \
        (xc[:, 1] > cfg.height + 0.5 * dp)
    thrown = (~main) | (deg == 0) | outside
    body = xc[main]
    runout = float(body[:, 0].max() + 0.5 * dp)
    height = float(body[:, 1].max() + 0.5 * dp)
    # height profile at the wall (x < dp) and the undisturbed top
    at_wall = body[body[:, 0] < 2 * dp]
    h_wall = float(at_wall[:, 1].max() + 0.5 * dp) if len(at_wall) else 0.0
    disp = np.linalg.norm(xc - x0c, axis=1)
    top = x0c[:, 1] > cfg.height - dp
    still = top & (disp < 0.5 * dp)
    # the flat top: contiguous from the wall
    xs = np.sort(x0c[top, 0])
    still_x = set(np.round(x0c[still, 0] / dp).astype(int).tolist())
    flat = 0.0
    for xv in xs:
        if int(round(xv / dp)) in still_x:
            flat = xv + 0.5 * dp
        else:
            break
    # the undisturbed core: column particles that never yielded... approximated by a small
    # displacement (< dp / 2) at the end
    core = float((disp < 0.5 * dp).mean())
    return dict(runout=runout, height=height, height_at_wall=h_wall, flat_top=float(flat),
                n_thrown=int(thrown.sum()), n_outside=int(outside.sum()),
                n_components=int(ncomp), core_fraction=core, min_neighbours=int(deg.min()) if n_col else 0,
                thrown_idx=np.flatnonzero(thrown))


def scaling_laws(a: float) -> dict:
    """Published planar (2D / quasi-2D) column-collapse laws for the normalised run-out
    (L_f - L_0) / L_0 and final height H_f / H_0 at aspect ratio a = H_0 / L_0:

    - Lube, Huppert, Sparks & Freundt (2005), Phys. Rev. E 72, 041301, "Collapses of
      two-dimensional granular columns": (L_f - L_0)/L_0 = 1.2 a for a < 1.8 (and 1.9 a^(2/3)
      for a > 2.8); H_f / H_0 = 1 for a < 1.15 (the top of the column is left undisturbed).
    - Lajeunesse, Monnier & Homsy (2005), Phys. Fluids 17, 103302, quasi-2D channel:
      (L_f - L_0)/L_0 = a for a < 3 (linear regime).
    - Nguyen, Bui, Fukagawa et al. (2015, arXiv:1512.05180), true-2D aluminium rods (the
      material of Bui et al. 2008): H_f / H_0 = 1 for a < 0.65 and (L_f - L_0)/L_0 = 3.25 a^0.96
      for 0.65 < a < 1.5 (given here extrapolated to a, flagged out of range below 0.65).
    """
    return {
        "lube2005": dict(runout=1.2 * a if a < 1.8 else 1.9 * a ** (2.0 / 3.0),
                         height=1.0 if a < 1.15 else float("nan"), valid=a < 1.8 or a > 2.8),
        "lajeunesse2005": dict(runout=a if a < 3 else float("nan"), height=float("nan"),
                               valid=a < 3),
        "nguyen2015": dict(runout=3.25 * a ** 0.96, height=1.0 if a < 0.65 else float("nan"),
                           valid=0.65 < a < 1.5),
    }


# ------------------------------------------------------------------------------------ run loop
FIELDS = {"stress": ((2, 2), np.float64), "plastic_strain": ((), np.float64),
          "boundary": ((), np.int8), "displacement": ((2,), np.float64)}


def simulate(cfg: GranularCollapseConfig, opts: RunOptions | None = None, writer=None,
             progress: bool = False, geometry: dict | None = None, checkpoint_every=None,
             resume=None) -> dict:
    """Collapse the column (backend already initialised; ``geometry`` as :func:`build`).
    Returns the energy history, the final snapshot and the deposit measures; frames are
    streamed to ``writer``. ``checkpoint_every`` [s of wall time]: keep the full state (and the
    energy history) in ``writer``'s file that often and when a signal stops the run;
    ``resume``: (arrays, scalars, meta) of a checkpoint to continue from."""
    t0 = time.perf_counter()
    m = build(cfg, geometry)
    s, ps, dt = m["solver"], m["ps"], m["dt"]
    mass = ps.mass.to_numpy().astype(float)
    moving = ~m["fixed"]
    x0 = m["x"]
    pe0 = potential_energy(x0, mass, moving, cfg.gravity)
    n_steps = int(round(cfg.t_end / dt))
    fr_every = max(1, int(round(cfg.frame_dt / dt)))
    en_every = max(1, int(round(cfg.energy_dt / dt)))
    hold_steps = max(1, int(round(cfg.rest_hold / dt)))
    hist = {"t": [], "ke": [], "pe_drop": [], "front": [], "vmax": []}
    n_frames = 0

    def frame(step):
        nonlocal n_frames
        snap = s.snapshot()
        tt = step * dt
        check_finite("position", snap["x"], step, tt)
        check_finite("velocity", snap["v"], step, tt, limit=m["vp"])
        if writer is not None:
            writer.write_frame(tt, **{k: snap[k] for k in ("x", "v", *FIELDS)})
            n_frames += 1
        return snap

    def energy(step):
        x = ps.x.to_numpy().astype(float)
        v = ps.v.to_numpy().astype(float)
        tt = step * dt
        check_finite("velocity", v, step, tt, limit=m["vp"])
        hist["t"].append(tt)
        hist["ke"].append(kinetic_energy(v, mass, moving))
        hist["pe_drop"].append(pe0 - potential_energy(x, mass, moving, cfg.gravity))
        hist["front"].append(float(x[moving, 0].max() + 0.5 * cfg.dp))
        hist["vmax"].append(float(np.sqrt((v[moving] ** 2).sum(1)).max()))

    rest = dict(since=None, t=None)
    objs = s.state_objects()
    start = 0
    if resume is not None:
        from ..io import checkpoint as _ckpt
        arrays, meta = _ckpt.restore(objs, resume, m["n"], dt)
        for key in hist:
            hist[key] = list(arrays[f"loop.hist_{key}"])
        loop = meta["loop"]
        start, n_frames = int(loop["k"]), int(loop["n_frames"])
        rest.update(since=loop["rest_since"], t=loop["t_rest"])

    def save_checkpoint(k, extra):
        if writer is None:
            return
        from ..io import checkpoint as _ckpt
        _ckpt.keep(writer, objs, m["n"], dt,
                   dict(k=k, n_frames=n_frames - int(extra), rest_since=rest["since"],
                        t_rest=rest["t"]),
                   {f"hist_{key}": np.asarray(v, float) for key, v in hist.items()})

    def after_step(k):
        """The energies every energy_dt and at the end; at rest (KE below rest_ratio of the
        potential-energy drop so far, from rest_min_t) for rest_hold: the end, with
        stop_at_rest."""
        if k % en_every == 0 or k == n_steps:
            energy(k)
            tt = k * dt
            drop = hist["pe_drop"][-1]
            if drop > 0 and hist["ke"][-1] < cfg.rest_ratio * drop and tt >= cfg.rest_min_t:
                if rest["since"] is None:
                    rest.update(since=k, t=tt)
            else:
                rest.update(since=None, t=None)
            return cfg.stop_at_rest and rest["since"] is not None and \
                k - rest["since"] >= hold_steps
        return False

    from ..runner import step_loop
    if resume is None:
        frame(0)
        energy(0)
    prog = Progress(cfg.t_end, m["n"], enabled=progress, desc=SCENE)
    lp = step_loop(s, dt, n_steps, frame=frame, frame_every=fr_every, t_start=t0,
                   after_step=after_step, progress=prog, start=start,
                   checkpoint=save_checkpoint, checkpoint_every=checkpoint_every)
    prog.close()
    k, stopped, stopped_early = lp["n_steps"], lp["stopped"], lp["ended_early"]
    compile_s, wall = lp["compile_s"], lp["wall_s"]
    rest_since, t_rest = rest["since"], rest["t"]
    final = s.snapshot()
    meas = deposit_measures(cfg, final["x"], x0, m["n_col"])
    h = {key: np.asarray(v) for key, v in hist.items()}
    ke0max = float(h["ke"].max())
    return dict(hist=h, final=final, measures=meas, dt=dt, n_steps=k, wall_s=wall,
                compile_s=compile_s, n_particles=m["n"], n_column=m["n_col"], x0=x0,
                fixed=m["fixed"], mass=mass, t_rest=t_rest, at_rest=rest_since is not None,
                stopped_early=stopped_early, ke_peak=ke0max, n_frames=n_frames,
                stopped=None if stopped is None else dict(signal=stopped, step=k, t=k * dt),
                pe_drop=float(h["pe_drop"][-1]), vp=m["vp"],
                n_fallback=int(m["ops"].n_fallback[None]), repulsion_steps=s.walls.n_repulsion_steps,
                viscosity_alpha=m["alpha"], viscosity_nu=cfg.viscosity_nu_used)


class CollapseRun(SceneBase):
    """The granular collapse's run as a :class:`taichi_sph.driver.Scene`: ``OUT/NAME.h5`` and
    the deposit PNG (``geometry`` as :func:`build`; a model file's ``config`` is stored beside
    the scene's)."""

    scene = SCENE
    dim = 2
    restart = True
    frame_fields = FIELDS

    def __init__(self, cfg: GranularCollapseConfig, *, geometry: dict | None = None,
                 name: str = SCENE, config: dict | None = None):
        self.cfg, self.geometry, self.name, self.config = cfg, geometry, name, config
        self.method, self.dp, self.kh = cfg.method, cfg.dp, cfg.kh
        x, fixed, n_col = particles(cfg) if geometry is None else \
            (geometry["x"], geometry["fixed"], geometry["n_col"])
        self.n_particles = len(x)
        self.static = {"fixed": fixed.astype(np.int8)}

    def record(self, opts):
        return {"scene": self.cfg.to_dict(), "run": opts.to_dict(), **(self.config or {})}

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        res = simulate(self.cfg, opts, writer=writer, progress=opts.progress,
                       geometry=self.geometry, checkpoint_every=checkpoint_every, resume=resume)
        h = res["hist"]
        res["probes"] = {"front": dict(t=h["t"], v=np.stack([h["front"], 0 * h["front"]], 1))}
        return res

    def run_attrs(self, res):
        h, me = res["hist"], res["measures"]
        return dict(runout=me["runout"], final_height=me["height"], flat_top=me["flat_top"],
                    n_thrown=me["n_thrown"], t_rest=res["t_rest"] if res["t_rest"] is not None
                    else float("nan"), ke_final=float(h["ke"][-1]), pe_drop=res["pe_drop"],
                    viscosity_alpha=res["viscosity_alpha"],
                    viscosity_nu=res["viscosity_nu"] if res["viscosity_nu"] is not None
                    else float("nan"))

    def finish(self, res, out):
        res["png"] = plot_deposit(res, self.cfg, out / f"{self.name}.png") \
            if self.cfg.png and res["stopped"] is None else None


def run(cfg: GranularCollapseConfig, opts: RunOptions, *, geometry: dict | None = None,
        name: str = SCENE, config: dict | None = None, checkpoint_every=None,
        resume=None) -> dict:
    """Run :class:`CollapseRun` through :func:`taichi_sph.driver.drive`. Restart
    (``checkpoint_every``, ``resume``: a run file with a checkpoint) as
    :func:`taichi_sph.scenes.ground_2d.run`."""
    from ..driver import drive
    return drive(CollapseRun(cfg, geometry=geometry, name=name, config=config), opts,
                 checkpoint_every=checkpoint_every, resume=resume)


def plot_deposit(res, cfg: GranularCollapseConfig, png: Path) -> Path:
    """The final deposit coloured by accumulated plastic strain, with the initial column
    outline, and the kinetic-energy history (normalised by the potential-energy drop)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    f = res["final"]
    fixed = res["fixed"]
    fig, axs = plt.subplots(2, 1, figsize=(9, 7.5), dpi=110,
                            gridspec_kw=dict(height_ratios=[1.3, 1]))
    ax = axs[0]
    ax.scatter(f["x"][fixed, 0], f["x"][fixed, 1], s=4, c="0.6", marker="s", lw=0)
    ep = f.get("plastic_strain", np.zeros(len(fixed)))
    sc = ax.scatter(f["x"][~fixed, 0], f["x"][~fixed, 1], s=6, c=ep[~fixed], cmap="YlOrRd",
                    vmin=0, vmax=max(0.05, float(np.percentile(ep[~fixed], 95))), lw=0)
    ax.plot([0, cfg.width, cfg.width], [cfg.height, cfg.height, 0], "k--", lw=0.8,
            label="initial column")
    me = res["measures"]
    ax.axvline(me["runout"], color="b", lw=0.8, label=f"run-out L_f = {me['runout']:.3f} m")
    law = scaling_laws(cfg.aspect_ratio)["lube2005"]["runout"]
    ax.axvline(cfg.width * (1 + law), color="g", lw=0.8, ls=":",
               label=f"Lube et al. 2005: L_f = {cfg.width * (1 + law):.3f} m")
    fig.colorbar(sc, ax=ax, label="accumulated plastic strain")
    ax.set_aspect("equal")
    ax.set_xlim(-(cfg.wall_cols + 1) * cfg.dp, min(cfg.floor_length, max(me["runout"] * 1.2, 0.35)))
    ax.set_ylim(-(cfg.floor_rows + 1) * cfg.dp, cfg.height * 1.2)
    nu = res.get("viscosity_nu")
    visc = f"nu={nu:g} m^2/s" if nu is not None else f"alpha={res.get('viscosity_alpha', 0):g}"
    ax.set_title(f"Granular collapse a={cfg.aspect_ratio:g}, phi={cfg.phi:g} deg, "
                 f"{cfg.method.upper()} dp={cfg.dp * 1000:g} mm, {visc}\n"
                 f"t={res['n_steps'] * res['dt']:.2f} s; H_f={me['height']:.3f} m, "
                 f"{me['n_thrown']} thrown out", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    h = res["hist"]
    drop = np.maximum(h["pe_drop"], 1e-30)
    axs[1].semilogy(h["t"], np.maximum(h["ke"], 1e-30) / max(res["pe_drop"], 1e-30), label="KE / final PE drop")
    axs[1].semilogy(h["t"], np.maximum(h["ke"], 1e-30) / drop, alpha=0.6, label="KE / PE drop so far")
    axs[1].axhline(cfg.rest_ratio, color="k", ls="--", lw=0.8, label=f"rest: {cfg.rest_ratio:g}")
    axs[1].set_xlabel("t [s]")
    axs[1].set_ylabel("kinetic energy ratio")
    axs[1].set_ylim(1e-8, 10)
    axs[1].grid(alpha=0.3)
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return png


# ------------------------------------------------------------------------------------ CLI
#: the flags' help (everything else about a flag comes from its GranularCollapseConfig field)
HELP = {
    "method": "sph or cspm", "dp": "particle spacing [m] (Bui: 0.002)", "kh": "support radius / dp",
    "width": "column width L0 [m]", "height": "column height H0 [m]",
    "floor_length": "floor (and domain) length from the wall [m]",
    "floor_rows": "rows of fixed floor particles", "wall_cols": "columns of fixed wall particles",
    "wall_height": "wall height [m]", "density": "density [kg/m^3]",
    "youngs_modulus": "Young's modulus [Pa]", "nu": "Poisson's ratio",
    "phi": "friction angle [deg]", "cohesion": "cohesion [Pa]",
    "dilation": "dilation angle [deg]",
    "k0": "initial earth-pressure coefficient (default: Jaky's 1 - sin phi)",
    "cfl": "time step over dp / Vp",
    "viscosity_alpha": "instead of --viscosity-nu: the numerical viscosity, Monaghan's alpha "
                       "relative to h (it vanishes as dp is refined)",
    "viscosity_nu": "viscosity of the flowing grains [m^2/s] (default 5e-4; see "
                    "GranularCollapseConfig)",
    "viscosity_beta": "Monaghan's beta",
    "viscosity_receding": "with --viscosity: on separating pairs too (default: approaching only)",
    "art_stress": "Gray-Monaghan artificial stress epsilon (0 = off)",
    "damping": "viscous damping -c v [1/s] (default 0: the column stops by friction)",
    "capture": "make the captured free-surface particles stress-free",
    "repulsion": "strength of the floor and wall repulsion, D = repulsion g H0 (0 = off)",
    "base_friction": "floor and wall friction angle [deg] (default: phi; 0 = off)",
    "capture_eps": "capture threshold on |psi| h",
    "open_packing": "grains spread apart at zero stress stay stress-free until compacted back "
                    "(c = 0 only; default off)",
    "gravity": "gravity [m/s^2]", "t_end": "end time [s]", "frame_dt": "frame interval [s]",
    "energy_dt": "kinetic-energy sampling interval [s]",
    "rest_ratio": "at rest below this kinetic energy over the potential-energy drop",
    "stop_at_rest": "end once the column is at rest",
    "rest_hold": "how long it must stay at rest to stop [s]",
    "rest_min_t": "no rest before this time [s]", "png": "draw the final deposit",
}


def parser():
    from ..runner import add_config_arg, add_field_flags
    p = argparse.ArgumentParser(prog=SCENE, description=__doc__.splitlines()[0])
    add_field_flags(p, GranularCollapseConfig, help=HELP,
                    names={"viscosity_alpha": "--viscosity"})
    add_config_arg(p)
    add_backend_args(p, "renders/granular_collapse")
    return p


def _main(argv=None):
    from ..runner import scene_command
    res, cfg, opts, resume, code = scene_command(parser(), argv, GranularCollapseConfig, SCENE,
                                                 run)
    if code is not None:
        return code
    me = res["measures"]
    a_r = cfg.aspect_ratio
    law = scaling_laws(a_r)
    rn = (me["runout"] - cfg.width) / cfg.width
    print(f"{SCENE}: {res['n_particles']} particles ({res['n_column']} in the column), "
          f"{res['n_steps']} steps of dt={res['dt']:.3g} s; compile {res['compile_s']:.1f} s, "
          f"run {res['wall_s']:.1f} s")
    nu = res["viscosity_nu"]
    print("  viscosity: " + (f"nu = {nu:g} m^2/s (alpha = {res['viscosity_alpha']:.3g} at this dp, "
                              f"on approaching and separating pairs)" if nu is not None else
                              f"numerical, alpha = {res['viscosity_alpha']:g} relative to h")
          + ("; open grains" if cfg.open_packing else ""))
    print(f"  run-out L_f = {me['runout']:.4f} m, (L_f-L0)/L0 = {rn:.3f} "
          f"(Lube et al. 2005: {law['lube2005']['runout']:.3f}; Lajeunesse et al. 2005: "
          f"{law['lajeunesse2005']['runout']:.3f}); final height {me['height']:.4f} m "
          f"(H_f/H0 = {me['height'] / cfg.height:.3f}); flat top {me['flat_top']:.3f} m")
    ke = res["hist"]["ke"][-1]
    print(f"  KE end {ke:.3g} J/m = {ke / max(res['pe_drop'], 1e-30):.2e} of the PE drop "
          f"{res['pe_drop']:.3g} J/m; "
          + (f"at rest since t = {res['t_rest']:.3f} s; " if res['t_rest'] is not None
             else "not at rest by the end; ")
          + f"{me['n_thrown']} particles thrown out")
    for p in (res["path"], res["png"]):
        if p is not None:
            print(f"  wrote {p}")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
