"""The paper's Case 3: 2D plane-strain elasto-plastic (Mohr-Coulomb) ground under earthquake.

A 20 m x 10 m ground on a regular particle lattice (fixed particles, small strain, as the paper's
Cases 1-3), bottom row moving with the base (relative frame: the base acceleration enters as a
body force), side columns with vertical velocity fixed and horizontal free (the paper's choice),
the top row stress-free, viscous damping -c v (c = 0.2 1/s), geostatic initial stress. Probe ``B``
is the surface particle at mid-width (the paper's Point B). The frames' ``displacement`` is the integral of the velocity
relative to the base (the particles themselves stay on their lattice).

Sites (``profile``, ``input``): a soil-profile TOML (the soil column's format) makes the ground
horizontally layered (its depth the profile's, each lattice row its layer's, an interface row
the harmonic mean of G, the overburden integrated layer by layer; a layer's own ``cohesion`` and
``phi`` through a material set). Its ``[base]`` is rigid (``input = within``: the record is the
base's motion) or elastic: with ``input = outcrop`` the bottom row becomes the Lysmer-Kuhlemeyer
dashpot row (``taichi_sph.compliant_base``), the frame moves with the outcrop, and
the run is compared with the exact 1D column (``eta_exact``) when elastic and undamped.

Boundaries (``boundary``). ``mirror`` (default): image particles within one support beyond each
roller side, copied every step from the real particle they mirror (``solid2d.wall_ghosts``):
the antisymmetric image (horizontal velocity and shear stress even, vertical velocity and normal
stresses odd about the at-rest state), i.e. the side of a laterally repeating ground under
horizontal shaking. The side columns then have a full kernel support, a laterally uniform ground
stays exactly uniform, and the paper's difference form of the momentum equation (eq. 2.10 on the
stress) is used. With CSPM (``dispersion='auto'``) a compact-stencil dispersion correction is
added (``solid2d.Solid2D._setup_dispersion``: fourth-order shear waves along the lattice axes,
off where a Mohr-Coulomb particle has yielded unless ``dispersion_plastic``) with its
grid-scale viscosity against the growing modes of the truncated base and surface rows;
without it (``dispersion='none'``, and SPH) a weak Laplacian viscosity (alpha = 0.01) does that
at kh = 2.5. ``paper``: truncated supports at the sides too, with
the values assigned on the boundary particles alone; there the difference form grows within a
second and the energy-dual symmetric form is used, but the half-kernel side columns ring apart
from the rest (benchmarks/README.md, Case 3).

Note on kh: the paper writes "kh = 1.25 dp" for this case. Under its own convention (kh = support
radius / dp) that would leave a particle about four neighbours, so it is read as h = 1.25 dp,
i.e. kh = 2.5, the default here. At kh = 2.9 the plain difference form diverges: the elastic
ground is stable there with the correction, the Mohr-Coulomb one only with
``dispersion_plastic`` (see :func:`divergence_hint`).
"""
import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from ..config import Ground2DConfig, RunOptions
from ..driver import SceneBase
from ..errors import ConfigError
from ..runner import Progress, add_backend_args, check_finite, cli_main
from .common import every, load_motion, step_plan

SCENE = "ground_2d"


@dataclasses.dataclass(frozen=True)
class Site:
    """What the ground stands on and is made of: ``profile`` (a SoilProfile, None for the
    uniform ground of the configuration), its ``height`` [m], and ``dashpot`` = (Z_s, Z_p)
    [Pa s/m] of a compliant base with outcrop input (None: a rigid base)."""
    height: float
    profile: object = None
    dashpot: tuple | None = None


def load_site(cfg: Ground2DConfig) -> Site:
    """Read and check the profile of a layered ground (or take the uniform one)."""
    if cfg.profile is None:
        return Site(cfg.height)
    from ..soil_profile import load_profile
    return site_of(cfg, load_profile(cfg.profile), cfg.profile)


def site_of(cfg: Ground2DConfig, pr, src: str) -> Site:
    """The site of a layered ground from its profile ``pr`` (read from ``src``), checked
    against the configuration (its spacing and input)."""
    for k, ly in enumerate(pr.layers, 1):
        if ly.damping:
            raise ConfigError(f"{src}: layers[{k}].damping = {ly.damping:g}: the 2D ground's "
                              f"damping is the mass-proportional --damping [1/s]; set the "
                              f"layer's damping ratio to 0")
    H = pr.depth
    n_int = H / cfg.dp
    if abs(n_int - round(n_int)) > 1e-6 * max(1.0, n_int) or round(n_int) < 2:
        raise ConfigError(f"dp = {cfg.dp:g} m must divide the profile's depth H = {H:g} m "
                          f"({src}) into whole intervals (at least 2)")
    base = pr.base
    if cfg.input == "outcrop" and base.type != "elastic":
        raise ConfigError(f"{src}: input = 'outcrop' needs an elastic base ([base] type = "
                          f"'elastic' with vs and density); on a rigid base the motion is the "
                          f"base's own: use input = 'within'")
    if base.type == "elastic" and base.damping:
        raise ConfigError(f"{src}: base.damping = {base.damping:g}: a damped half-space is not "
                          f"modelled by the Lysmer-Kuhlemeyer dashpots; set it to 0")
    dashpot = None
    if cfg.input == "outcrop":
        dashpot = (base.density * base.vs, base.density * base.vp)
    return Site(H, pr, dashpot)


def layer_strengths(cfg: Ground2DConfig, site: Site) -> list:
    """(cohesion [Pa], phi [deg]) per layer of a Mohr-Coulomb ground: a profile layer's own
    strength where it gives one, else the configuration's (one entry without a profile)."""
    if site.profile is None:
        return [(cfg.cohesion, cfg.phi)]
    return [(ly.cohesion, ly.phi) if ly.cohesion is not None else (cfg.cohesion, cfg.phi)
            for ly in site.profile.layers]


def lattice(cfg: Ground2DConfig, height: float | None = None):
    height = cfg.height if height is None else height
    nx = int(round(cfg.width / cfg.dp)) + 1
    ny = int(round(height / cfg.dp)) + 1
    X, Y = np.meshgrid(np.arange(nx) * cfg.dp, np.arange(ny) * cfg.dp, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1), nx, ny


def properties(cfg: Ground2DConfig, site: Site, y: np.ndarray) -> dict:
    """Per particle (at heights ``y`` above the base, on the lattice rows): rho, G, nu, and the
    vertical geostatic stress sigma_v [Pa]. A layered ground takes the soil column's rows
    (an interface row: harmonic mean of G, mean of rho and nu) and integrates the overburden
    layer by layer."""
    depth = site.height - y
    if site.profile is None:
        from ..materials import lame_from_vs
        n = len(y)
        rho = np.full(n, cfg.density)
        G = lame_from_vs(cfg.vs, cfg.density, cfg.nu)["G"]
        return dict(rho=rho, G=np.full(n, G), nu=np.full(n, cfg.nu),
                    sv=-rho * cfg.gravity * np.maximum(depth, 0.0))
    from .soil_column_1d import column_lattice
    pr = site.profile
    rows = column_lattice(pr, cfg.dp)
    j = np.clip(np.rint(y / cfg.dp).astype(int), 0, rows["n"] - 1)
    z = np.concatenate(([0.0], pr.bottoms))
    over = np.concatenate(([0.0], np.cumsum([ly.density * ly.thickness for ly in pr.layers])))
    sv = -cfg.gravity * np.interp(np.clip(depth, 0.0, pr.depth), z, over)
    return dict(rho=rows["rho"][j], G=rows["G"][j], nu=rows["nu"][j], sv=sv)


def build(cfg: Ground2DConfig, motion, site: Site | None = None, energy: bool = False,
          probes: dict | None = None):
    """The solver and what a run needs; ``energy``: with the solver's energy accounting
    (``solid2d.Solid2D.energy``, compiled only then); ``probes``: {name: (x, y)} [m], each
    the particle nearest to it (None: ``B`` at the surface middle, and ``L``, ``R`` 2 m
    inside the sides with boundary ``paper``)."""
    from ..materials import LinearElastic, MohrCoulomb
    from ..neighbours import NeighbourGrid
    from ..operators import Operators
    from ..particles import FLAG_DASHPOT, FLAG_FIXED, FLAG_ROLLER_Y, FLAG_STRESS_FREE, ParticleState
    from ..solid2d import Solid2D, dispersion_beta, k0_stress, stable_dt, wall_ghosts

    site = site or load_site(cfg)
    height = site.height
    x, nx, ny = lattice(cfg, height)
    n_real = len(x)
    eps = 1e-9
    flags = np.zeros(n_real, np.int32)
    bottom = x[:, 1] < eps
    top = x[:, 1] > height - eps
    side = (x[:, 0] < eps) | (x[:, 0] > cfg.width - eps)
    flags[top] |= FLAG_STRESS_FREE
    ff_sides = cfg.sides == "free-field"
    if not ff_sides:                # free-field sides: coupled to their columns instead
        flags[side] |= FLAG_ROLLER_Y
    if site.dashpot is None:
        flags[bottom] = FLAG_FIXED
    else:                           # the corners keep their roller (v_y = 0 at a mirror side)
        flags[bottom] = FLAG_DASHPOT | (flags[bottom] & FLAG_ROLLER_Y)
    if probes is None:
        probe_b = int(np.argmin(np.abs(x[:, 0] - cfg.width / 2) + np.where(top, 0.0, 1e9)))
        probes = {"B": probe_b}
        if cfg.boundary == "paper":     # the surface 2 m inside each side: is the far field free?
            for name, xs in (("L", 2.0), ("R", cfg.width - 2.0)):
                probes[name] = int(np.argmin(np.abs(x[:, 0] - xs) + np.where(top, 0.0, 1e9)))
    else:
        probes = {name: int(np.argmin(np.hypot(x[:, 0] - px, x[:, 1] - py)))
                  for name, (px, py) in probes.items()}
        probe_b = next(iter(probes.values()))
    ghosts = None
    if cfg.boundary == "mirror":      # images beyond both roller sides, after the real particles
        xg, ghosts = wall_ghosts(x, [(0, 0.0), (0, cfg.width)], cfg.kh * cfg.dp)
        x = np.concatenate([x, xg])
        flags = np.concatenate([flags, flags[ghosts["src"]] & FLAG_STRESS_FREE])
    n = len(x)
    pp = properties(cfg, site, x[:, 1])
    G = pp["G"]
    lam = 2.0 * G * pp["nu"] / (1.0 - 2.0 * pp["nu"])
    vp = float(np.sqrt((lam + 2.0 * G) / pp["rho"]).max())
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, mass=pp["rho"] * cfg.dp ** 2, rho=pp["rho"], flags=flags)
    h = 0.5 * cfg.kh * cfg.dp
    pad = 2 * h + cfg.dp
    grid = NeighbourGrid(2, n, [-pad, -pad], [cfg.width + pad, height + pad], h, dp=cfg.dp)
    grid.build(ps.x)
    ops = Operators(ps, grid, cfg.method, weights=False)     # Solid2D builds its own A_i
    mat_id = np.zeros(n, np.int32)
    if cfg.material == "elastic":
        mat = LinearElastic()
    else:
        strengths = layer_strengths(cfg, site)
        if len(set(strengths)) == 1:
            mat = MohrCoulomb(*strengths[0], decomposition="plane_strain")
        else:                       # layers of their own strength: looked up by layer index
            from ..materials.material_set import MaterialSet
            mat = MaterialSet([MohrCoulomb(c, phi, decomposition="plane_strain")
                               for c, phi in strengths])
            mat_id = np.asarray(site.profile.layer_index_at(
                np.clip(height - x[:, 1], 0.0, height)), np.int32)
        if mat_id.any():
            ps.material.from_numpy(mat_id)
    free_field = None
    if ff_sides:
        from ..free_field import FreeField, side_columns
        free_field = FreeField(side_columns(x, cfg.dp), G, pp["rho"], cfg.dp, n,
                               base_zs=None if site.dashpot is None else site.dashpot[0])
    dt_cfl = stable_dt(cfg.dp, vp, cfg.cfl)
    dt, rec_every = step_plan(dt_cfl, motion.dt)
    t_end = cfg.t_end if cfg.t_end is not None else motion.duration
    n_steps = int(round(t_end / dt))
    solver = Solid2D(ps, grid, ops, mat, G=G, lam=lam,
                     damping=cfg.damping, gravity=cfg.gravity, av_alpha=cfg.viscosity_alpha,
                     av_beta=cfg.viscosity_beta, motion_acc=motion.acc, motion_dt=motion.dt,
                     dp=cfg.dp, probes=probes, record_every=rec_every,
                     n_records=n_steps // rec_every + 1, ghosts=ghosts,
                     momentum=momentum_of(cfg), lap_alpha=laplacian_of(cfg),
                     dispersion_beta=dispersion_beta(cfg.kh) if dispersion_of(cfg) else 0.0,
                     hyper_alpha=hyper_of(cfg), dispersion_gate=not dispersion_plastic_of(cfg),
                     base_dashpot=site.dashpot, free_field=free_field, energy=energy)
    balance = None
    if cfg.geostatic:
        solver.set_stress(k0_stress(pp["sv"], pp["nu"]))
        solver.hold_base()             # the symmetric form's at-rest base traction (dashpots)
        if cfg.balance == "on":
            solver.equilibrate(-1.0)   # every particle (interior ones get ~0, see tests)
            balance = balance_forces(solver.balancing_forces()[:n_real], x[:n_real], cfg)
    if ff_sides:                       # the side columns' at-rest reaction, then the coupling
        solver.release_sides()
    solver.remember_x0()
    return dict(ps=ps, grid=grid, ops=ops, solver=solver, x=x[:n_real], dt=dt, n_steps=n_steps,
                rec_every=rec_every, probe_b=probe_b, probes=probes, t_end=t_end, n=n_real, vp=vp,
                balance=balance, site=site)


def balance_forces(f_eq, x, cfg: Ground2DConfig) -> dict:
    """The balancing forces' size in g: the largest over all particles, on the surface row,
    and in the interior (two spacings or more from every edge)."""
    a = np.linalg.norm(np.asarray(f_eq, float), axis=1) / (cfg.gravity or 1.0)
    top = x[:, 1] > x[:, 1].max() - 0.5 * cfg.dp
    lo, hi = x.min(axis=0) + 1.5 * cfg.dp, x.max(axis=0) - 1.5 * cfg.dp
    inner = np.all((x > lo) & (x < hi), axis=1)
    return dict(max_g=float(a.max()), surface_max_g=float(a[top].max()),
                interior_max_g=float(a[inner].max()) if inner.any() else 0.0)


def momentum_of(cfg: Ground2DConfig) -> str:
    if cfg.momentum != "auto":
        return cfg.momentum
    return "difference" if cfg.boundary == "mirror" else "symmetric"


def divergence_hint(cfg: Ground2DConfig):
    """What to try when the run diverges (None: the generic advice, lower the time step)."""
    if momentum_of(cfg) == "difference" and cfg.kh > 2.6 and dispersion_of(cfg) and \
            cfg.material == "mohr-coulomb" and not dispersion_plastic_of(cfg):
        return (f"with kh = {cfg.kh:g} the yielded zone, where the dispersion correction's "
                f"stiffness is off (it is an elastic-wave correction), runs the plain difference "
                f"form, which has a growing mode there (measured at kh = 2.9): use kh <= 2.5, or "
                f"--dispersion-plastic on (the correction kept on yielded particles, the default "
                f"above kh 2.6: stable at kh = 2.9, but it smooths the localisation)")
    if momentum_of(cfg) == "difference" and cfg.kh > 2.6 and not dispersion_of(cfg):
        return (f"with kh = {cfg.kh:g} the plain difference form has a growing mode on the row "
                f"above the fixed base that no time step or Laplacian viscosity removes "
                f"(measured at kh = 2.9): use the compact-stencil correction (--dispersion auto, "
                f"the default with CSPM), kh <= 2.5, or --momentum symmetric (stable, far less "
                f"accurate)")
    return None


def dispersion_of(cfg: Ground2DConfig) -> bool:
    """Whether the compact-stencil dispersion correction is on (``auto``: CSPM with the
    difference form)."""
    if cfg.dispersion != "auto":
        return cfg.dispersion == "compact"
    return cfg.method == "cspm" and momentum_of(cfg) == "difference"


def dispersion_plastic_of(cfg: Ground2DConfig) -> bool:
    """Whether the correction's stiffness stays on yielded particles (``auto``: where kh > 2.6,
    since the plain difference form that runs there otherwise grows at kh 2.9)."""
    if cfg.dispersion_plastic != "auto":
        return cfg.dispersion_plastic == "on"
    return cfg.kh > 2.6


def hyper_of(cfg: Ground2DConfig) -> float:
    if not dispersion_of(cfg):
        return 0.0
    return 0.02 if cfg.hyper_alpha is None else float(cfg.hyper_alpha)


def scheme_of(cfg: Ground2DConfig) -> str:
    """One line naming the discretisation a configuration runs (printed by the scene)."""
    from ..solid2d import dispersion_beta
    parts = [cfg.method.upper(), f"kh {cfg.kh:g}", f"{momentum_of(cfg)} form",
             "free-field sides (truncated supports)" if cfg.sides == "free-field"
             else f"{cfg.boundary} sides"]
    if dispersion_of(cfg):
        where = "all particles" if cfg.material == "elastic" or dispersion_plastic_of(cfg) \
            else "unyielded particles"
        parts.append(f"dispersion correction beta {dispersion_beta(cfg.kh):.3f} on {where}, "
                     f"grid viscosity {hyper_of(cfg):g}")
    lap = laplacian_of(cfg)
    if lap > 0:
        parts.append(f"Laplacian viscosity {lap:g}")
    return ", ".join(parts)


def laplacian_of(cfg: Ground2DConfig) -> float:
    if cfg.laplacian_alpha is not None:
        return float(cfg.laplacian_alpha)
    if dispersion_of(cfg):
        return 0.0          # the correction's velocity twin damps the grid-scale modes instead
    return 0.01 if cfg.boundary == "mirror" else 0.0


def simulate(cfg: Ground2DConfig, opts: RunOptions, writer=None, progress=False, motion=None,
             site: Site | None = None, probes: dict | None = None, origin=(0.0, 0.0),
             checkpoint_every=None, resume=None):
    """Run the ground (``probes`` as :func:`build`); the frames' positions are written shifted
    by ``origin`` [m] (the section's lower-left corner; the solver's lattice starts at 0).
    ``checkpoint_every`` [s of wall time]: keep the full state in ``writer``'s file that often
    (and when a signal stops the run); ``resume``: (arrays, scalars, meta) of a checkpoint to
    continue from (:func:`taichi_sph.io.checkpoint.read`)."""
    motion = motion or load_motion(cfg.motion, cfg.motion_format, cfg.motion_units, cfg.motion_dt, cfg.pga)
    t0 = time.perf_counter()
    m = build(cfg, motion, site, probes=probes)
    shift = np.asarray(origin, float)
    solver, dt, n_steps = m["solver"], m["dt"], m["n_steps"]
    fr_every = every(cfg.frame_dt, dt)
    frames = []
    written = [0]
    objs = solver.state_objects()
    start = 0
    if resume is not None:
        from ..io import checkpoint as _ckpt
        _, meta = _ckpt.restore(objs, resume, m["n"], dt)
        start, written[0] = int(meta["loop"]["k"]), int(meta["loop"]["n_frames"])

    def save_checkpoint(k, extra):
        if writer is None:
            return
        from ..io import checkpoint as _ckpt
        _ckpt.keep(writer, objs, m["n"], dt, dict(k=k, n_frames=written[0] - int(extra)))

    hint = divergence_hint(cfg)

    def grab(step):
        snap = solver.snapshot()          # the real particles only, not the side images
        check_finite("velocity", snap["v"], step, step * dt, limit=m["vp"],   # beyond a P wave
                     hint=hint)
        frames.append((step * dt, snap))
        if writer is not None:
            out = {k: snap[k] for k in writer_fields(cfg)}
            if shift.any():
                out["x"] = out["x"] + shift
            writer.write_frame(step * dt, **out)
            written[0] += 1

    from ..runner import step_loop
    if resume is None:
        grab(0)
    prog = Progress(m["t_end"], m["n"], enabled=progress, desc=SCENE)
    lp = step_loop(solver, dt, n_steps, frame=grab, frame_every=fr_every, t_start=t0,
                   progress=prog, start=start, checkpoint=save_checkpoint,
                   checkpoint_every=checkpoint_every)
    prog.close()
    n_steps, stopped, compile_s, wall = lp["n_steps"], lp["stopped"], lp["compile_s"], lp["wall_s"]
    nrec = n_steps // m["rec_every"] + 1
    tp = np.arange(nrec) * dt * m["rec_every"]
    rv, ra = solver.probe_records(nrec)
    probes = {name: dict(t=tp, v=rv[:, k], a=ra[:, k],
                         x=(m["x"][i] + shift).tolist())
              for k, (name, i) in enumerate(m["probes"].items())}
    return dict(frames=frames, probes=probes, dt=dt, n_steps=n_steps, wall_s=wall, origin=shift,
                steps_run=n_steps - start,
                stopped=None if stopped is None else dict(signal=stopped, step=n_steps,
                                                          t=n_steps * dt),
                compile_s=compile_s, n_particles=m["n"], motion=motion, x0=m["x"],
                balance=m["balance"], site=m["site"])


def base_of(site: Site) -> str:
    """``rigid`` or ``compliant`` (the dashpots of an elastic base under outcrop input)."""
    return "rigid" if site.dashpot is None else "compliant"


def exact_reference(cfg: Ground2DConfig, site: Site, motion, t_end: float) -> dict | None:
    """The exact frequency-domain solution of the profile's 1D column under the same motion
    (taichi_sph.reference.column_freq), for an elastic, undamped layered ground; else None.
    A laterally uniform ground (mirror sides) shaken at its base is that column."""
    if site.profile is None or cfg.material != "elastic" or cfg.damping != 0.0:
        return None
    from ..reference.column_freq import solve_column_freq
    pr = site.profile
    lay = pr.layers
    outcrop = site.dashpot is not None
    return solve_column_freq(
        [ly.thickness for ly in lay], [ly.vs for ly in lay], [ly.density for ly in lay],
        [0.0] * len(lay), motion.t, motion.acc, base="elastic" if outcrop else "rigid",
        base_vs=pr.base.vs, base_density=pr.base.density,
        input="outcrop" if outcrop else "within", t_end=t_end)


def surface_eta(res: dict, exact: dict) -> float:
    """eta (eq. 3.5) of Point B's absolute horizontal acceleration against the exact 1D
    column's surface acceleration, over the run."""
    from ..metrics import eta
    p = res["probes"]["B"]
    return eta(exact["t"], exact["surface_a_abs"], p["t"], p["a"][:, 0], t_end=res["n_steps"] * res["dt"])


def writer_fields(cfg):
    f = ["x", "v", "stress", "displacement", "boundary"]
    if cfg.material == "mohr-coulomb":
        f.append("plastic_strain")
    return f


class GroundRun(SceneBase):
    """The 2D ground's run as a :class:`taichi_sph.driver.Scene`: OUT/NAME.h5 (+ XDMF) and
    OUT/NAME.png. A model file's ground gives its ``site``, ``motion``, ``probes`` and
    ``origin`` (see :func:`simulate`) and its own ``config`` record (stored beside the
    ground's configuration). A resumed run ends bitwise as the uninterrupted one."""

    scene = SCENE
    dim = 2
    restart = True

    def __init__(self, cfg: Ground2DConfig, *, site: Site | None = None, motion=None,
                 name: str = SCENE, probes: dict | None = None, origin=(0.0, 0.0),
                 config: dict | None = None):
        self.cfg, self.name, self.probes, self.origin, self.config = cfg, name, probes, origin, config
        self.site = site or load_site(cfg)     # a bad profile fails before the backend starts
        self.motion = motion or load_motion(cfg.motion, cfg.motion_format, cfg.motion_units,
                                            cfg.motion_dt, cfg.pga)
        self.method, self.dp, self.kh = cfg.method, cfg.dp, cfg.kh
        self.n_particles = len(lattice(cfg, self.site.height)[0])
        self.frame_fields = {"stress": ((2, 2), np.float64), "displacement": ((2,), np.float64),
                             "boundary": ((), np.int8)}
        if cfg.material == "mohr-coulomb":
            self.frame_fields["plastic_strain"] = ((), np.float64)

    def record(self, opts):
        config = {"scene": self.cfg.to_dict(), "run": opts.to_dict(),
                  "motion": self.motion.summary(), **(self.config or {})}
        if self.site.profile is not None:
            config["profile"] = self.site.profile.to_dict()
        return config

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        return simulate(self.cfg, opts, writer=writer, progress=opts.progress,
                        motion=self.motion, site=self.site, probes=self.probes,
                        origin=self.origin, checkpoint_every=checkpoint_every, resume=resume)

    def run_attrs(self, res):
        cfg, site = self.cfg, self.site
        attrs = dict(base=base_of(site), input=cfg.input, height=site.height)
        exact = None if res["stopped"] is not None else \
            exact_reference(cfg, site, self.motion, res["n_steps"] * res["dt"])
        if exact is not None and "B" in res["probes"]:
            res["exact"] = exact
            res["eta_exact"] = attrs["eta_exact"] = surface_eta(res, exact)
        if res["balance"] is not None:
            attrs.update({f"balance_{k}": v for k, v in res["balance"].items()})
        return attrs

    def finish(self, res, out):
        res["png"] = plot(res, self.cfg, out, self.name) \
            if res["stopped"] is None and res["frames"] else None


def run(cfg: Ground2DConfig, opts: RunOptions, *, site: Site | None = None, motion=None,
        name: str = SCENE, probes: dict | None = None, origin=(0.0, 0.0),
        config: dict | None = None, checkpoint_every=None, resume=None) -> dict:
    """Run :class:`GroundRun` through :func:`taichi_sph.driver.drive`.

    ``checkpoint_every`` [s of wall time]: keep the full state in the HDF5 that often (and
    always when stopped by SIGTERM/SIGINT); ``resume``: that HDF5, to continue from its
    checkpoint: its frames up to the checkpoint are carried into the new file (the old one is
    kept as NAME.h5.interrupted until the resumed run ends)."""
    from ..driver import drive
    scene = GroundRun(cfg, site=site, motion=motion, name=name, probes=probes, origin=origin,
                      config=config)
    return drive(scene, opts, checkpoint_every=checkpoint_every, resume=resume)


def plot(res, cfg, out: Path, name: str = SCENE):
    """The first probe's (Point B's) velocity history and the plastic zone at the end of
    shaking."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pname, p = next(iter(res["probes"].items()))
    fig, axs = plt.subplots(2, 1, figsize=(9, 7), dpi=110)
    axs[0].plot(p["t"], p["v"][:, 0], lw=0.8, label=f"{cfg.method.upper()} dp={cfg.dp:g} kh={cfg.kh:g}")
    axs[0].set_xlabel("t [s]")
    frame = "outcrop" if cfg.input == "outcrop" else "base"
    axs[0].set_ylabel(f"v_x at {pname} (relative to the {frame}) [m/s]")
    axs[0].grid(alpha=0.3)
    axs[0].legend()
    t_last, snap = res["frames"][-1]
    c = snap.get("plastic_strain", np.linalg.norm(snap["v"], axis=1))
    xy = snap["x"] + res.get("origin", 0.0)
    sc = axs[1].scatter(xy[:, 0], xy[:, 1], c=c, s=6, cmap="inferno")
    fig.colorbar(sc, ax=axs[1], label="accumulated plastic strain" if "plastic_strain" in snap else "|v|")
    axs[1].set_aspect("equal")
    axs[1].set_title(f"t = {t_last:.2f} s")
    fig.tight_layout()
    png = out / f"{name}.png"
    fig.savefig(png)
    plt.close(fig)
    return png


#: the flags' help (everything else about a flag comes from its Ground2DConfig field)
HELP = {
    "method": "sph or cspm", "dp": "particle spacing [m]", "kh": "support radius / dp",
    "material": "elastic or mohr-coulomb", "phi": "friction angle [deg]",
    "cohesion": "cohesion [Pa]", "damping": "viscous damping c [1/s]",
    "nu": "Poisson's ratio", "vs": "shear-wave velocity [m/s]", "density": "density [kg/m^3]",
    "width": "ground width [m]",
    "height": "ground height [m] (a --profile gives its own depth)",
    "gravity": "gravity [m/s^2]",
    "profile": "soil-profile TOML (the soil column's format): a horizontally layered ground, "
               "its layers replacing --height, --vs, --density and --nu",
    "input": "within (the motion is the base's own; rigid base) or outcrop (a rock outcrop's "
             "motion through the dashpots of the profile's elastic base)",
    "motion": "motion file (default: packaged Kobe NIS090)",
    "motion_format": "auto, at2, smc, knet, jma, two-column, one-column",
    "motion_units": "g, gal or m/s2 (files that do not say)",
    "motion_dt": "sampling step [s] (one-column files)",
    "pga": "scale the motion to this PGA [g]", "t_end": "end time [s] (default: the record)",
    "cfl": "time step over dp / Vp", "frame_dt": "frame interval [s]",
    "viscosity_alpha": "artificial viscosity alpha", "viscosity_beta": "artificial viscosity beta",
    "geostatic": "start from the geostatic stress",
    "boundary": "mirror (image particles) or paper",
    "sides": "roller (default) or free-field (with --boundary paper): side columns coupled to "
             "1D free-field columns of the same layers and base",
    "momentum": "auto, difference or symmetric",
    "laplacian_alpha": "Laplacian viscosity alpha, nu = alpha c h (default: 0.01 with mirror, "
                       "0 with paper)",
    "dispersion": "auto (compact with CSPM and the difference form), compact or none: the "
                  "compact-stencil correction of the dispersion",
    "dispersion_plastic": "auto, on or off: the correction's stiffness on yielded particles too "
                          "(auto: on above kh 2.6, where it is needed for stability; it smooths "
                          "the localisation)",
    "hyper_alpha": "weight of the correction's grid-scale viscosity (default 0.02)",
    "balance": "on (default) or off: constant forces that make the geostatic stress an exact "
               "discrete equilibrium (round-off with CSPM, up to 0.5 g on SPH's surface row; "
               "their size is printed and kept as balance_max_g)",
}


def parser():
    from ..runner import add_config_arg, add_field_flags
    p = argparse.ArgumentParser(prog=SCENE, description=__doc__.splitlines()[0])
    add_field_flags(p, Ground2DConfig, help=HELP,
                    names={"viscosity_alpha": "--viscosity", "laplacian_alpha": "--laplacian",
                           "hyper_alpha": "--hyper"})
    add_config_arg(p)
    add_backend_args(p, "renders/ground_2d")
    return p


def _main(argv=None):
    from ..runner import scene_command
    res, cfg, opts, resume, code = scene_command(parser(), argv, Ground2DConfig, SCENE, run)
    if code is not None:
        return code
    print(f"{SCENE}: {scheme_of(cfg)}")
    print(f"{SCENE}: {res['n_particles']} particles, {res['n_steps']} steps of dt={res['dt']:.4g} s; "
          f"compile {res['compile_s']:.2f} s, run {res['wall_s']:.2f} s "
          f"({res['n_particles'] * res['steps_run'] / max(res['wall_s'], 1e-9):.3g} particle-steps/s"
          + (f", resumed at step {res['n_steps'] - res['steps_run']})" if resume else ")"))
    if res["balance"] is not None:
        b = res["balance"]
        print(f"{SCENE}: balancing forces at the geostatic start: largest {b['max_g']:.3g} g "
              f"(surface row {b['surface_max_g']:.3g} g, interior {b['interior_max_g']:.3g} g)")
    if "eta_exact" in res:
        print(f"{SCENE}: Point B surface acceleration against the exact 1D column of the "
              f"profile ({base_of(res['site'])} base): eta = {res['eta_exact']:.3g}")
    print(f"wrote {res['path']} and {res['png']}")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
