"""The paper's Case 4: earthquake-induced collapse of an earth slope (Lagrangian CSPM).

Particles move; the neighbour grid is rebuilt and the kernels and CSPM matrices recomputed every
step; Jaumann stress rate; Mohr-Coulomb with the paper's strength drop after first yield; new
boundary particles at cracks captured every step by |psi_i| h >= eps (eqs. 3.6-3.7) and made
stress-free. Frames stream to HDF5 (+ XDMF for ParaView) and, rendered offscreen, to
``renders/slope_collapse.mp4``.

Boundaries: the foundation's bottom row moves with the base (fixed in the relative frame); the
foundation's left and right sides and the slope's right side are constrained horizontally
(rollers: horizontal velocity = the base's, vertical free). Every other boundary particle is
stress-free.

Start: geostatic stress under the local overburden (sigma_v = -rho g depth below the surface
above, sigma_h = K0 sigma_v), then ``t_settle`` seconds of gravity with strong damping, then the
shaking (the Kobe Nishi-Akashi record scaled to 0.82 g, the JMA Kobe PGA, over its 5-95 % Arias
window), then ``t_after`` seconds more.
"""
import argparse
import dataclasses
import functools
import math
import time
from pathlib import Path

import numpy as np

from ..config import RunOptions, SlopeConfig
from ..driver import SceneBase
from ..errors import NeighbourError
from ..runner import Progress, add_backend_args, check_finite, cli_main
from .common import load_motion, step_plan

SCENE = "slope_collapse"


def surface_y(cfg: SlopeConfig, x):
    """Height of the free surface above x (foundation top, slope face, plateau)."""
    x = np.asarray(x, float)
    t = math.tan(math.radians(cfg.face_angle))
    face = cfg.foundation_height + (x - cfg.toe_x) * t
    top = cfg.foundation_height + cfg.slope_height
    return np.where(x < cfg.toe_x, cfg.foundation_height, np.minimum(face, top))


def particles(cfg: SlopeConfig):
    """Regular lattice of the foundation (material 0) and the slope (material 1)."""
    nx = int(round(cfg.length / cfg.dp)) + 1
    ny = int(round((cfg.foundation_height + cfg.slope_height) / cfg.dp)) + 1
    X, Y = np.meshgrid(np.arange(nx) * cfg.dp, np.arange(ny) * cfg.dp, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    keep = x[:, 1] <= surface_y(cfg, x[:, 0]) + 1e-9
    x = x[keep]
    mat = (x[:, 1] > cfg.foundation_height + 1e-9).astype(np.int32)
    return x, mat


@dataclasses.dataclass
class Structure:
    """What a 2D earth structure hands the solver: the particles (x, material id, constraint
    flags, mass, density), their elastic constants and Poisson's ratio, the depth of the
    geostatic start (``rho g depth`` is the overburden), the named probes (particle indices;
    the first is the headline's), the neighbour grid's box, and ``law(grid)`` -> (material,
    softening) for the solver. ``region`` names each particle's region for output."""
    x: np.ndarray
    mat: np.ndarray
    flags: np.ndarray
    mass: np.ndarray
    rho: np.ndarray
    G: np.ndarray
    lam: np.ndarray
    nu: np.ndarray
    depth: np.ndarray
    vp: float
    probes: dict
    lo: list
    hi: list
    law: object
    region: np.ndarray | None = None
    #: (Z_s, Z_p) [Pa s/m] of a compliant base under outcrop input: the fixed bottom row
    #: settles as a rigid base and becomes the dashpot row when the shaking starts
    dashpot: tuple | None = None
    #: free-field columns at the two sides: the particle indices of each side column, bottom
    #: up (``free_field.side_columns``; None: rollers). The rollers hold the settling, then
    #: the columns take over when the shaking starts
    sides: tuple | None = None


def slope_structure(cfg: SlopeConfig) -> Structure:
    """The paper's slope: the lattice of :func:`particles`, rollers on the sides, the bottom
    row fixed, two materials (foundation 0, slope 1) of one strength, the crest probe."""
    from ..materials import lame_from_vs
    from ..particles import FLAG_FIXED, FLAG_ROLLER_X
    x, mat = particles(cfg)
    n = len(x)
    e = 1e-9
    flags = np.zeros(n, np.int32)
    flags[(x[:, 0] < e) | (x[:, 0] > cfg.length - e)] |= FLAG_ROLLER_X
    flags[x[:, 1] < e] = FLAG_FIXED
    h = 0.5 * cfg.kh * cfg.dp
    top = cfg.foundation_height + cfg.slope_height
    pad = 4 * cfg.dp + 2 * h
    el = [lame_from_vs(cfg.vs_foundation, cfg.density, cfg.nu), lame_from_vs(cfg.vs_slope, cfg.density, cfg.nu)]
    crest = int(np.argmin(np.hypot(x[:, 0] - cfg.crest_x, x[:, 1] - top)))
    return Structure(x=x, mat=mat, flags=flags, mass=np.full(n, cfg.density * cfg.dp ** 2),
                     rho=np.full(n, cfg.density), G=np.where(mat == 0, el[0]["G"], el[1]["G"]),
                     lam=np.where(mat == 0, el[0]["lam"], el[1]["lam"]), nu=np.full(n, cfg.nu),
                     depth=surface_y(cfg, x[:, 0]) - x[:, 1], vp=max(el[0]["vp"], el[1]["vp"]),
                     probes={"crest": crest}, lo=[-pad, -pad],
                     hi=[cfg.length + pad, top + 0.5 * top + pad],
                     law=lambda grid: slope_material(cfg, grid))


def build(cfg: SlopeConfig, motion, uniform_constants: bool = True, structure=None):
    """The solver of ``structure`` (default: the paper's slope of ``cfg``) with ``cfg``'s
    numerical settings, at its geostatic start."""
    from ..kernels import capture_threshold
    from ..neighbours import NeighbourGrid
    from ..operators import Operators
    from ..particles import ParticleState
    from ..solid2d import Solid2D, geostatic_stress, stable_dt

    st = structure if structure is not None else slope_structure(cfg)
    x, mat = st.x, st.mat
    n = len(x)
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, mass=st.mass, rho=st.rho, flags=st.flags, material=mat)
    h = 0.5 * cfg.kh * cfg.dp
    # W_ij itself is read only by the artificial stress; the step needs only its gradient
    grid = NeighbourGrid(2, n, st.lo, st.hi, h, kernel_values=cfg.art_stress > 0, dp=cfg.dp)
    grid.build(ps.x)
    ops = Operators(ps, grid, cfg.method, weights=False)     # Solid2D builds its own A_i
    material, softening = st.law(grid)
    vp = st.vp
    dt, rec_every = step_plan(stable_dt(cfg.dp, vp, cfg.cfl), motion.dt)
    crest = next(iter(st.probes.values()))
    shake = cfg.t_end if cfg.t_end is not None else motion.duration + cfg.t_after
    n_rec = int(shake / motion.dt) + 2
    solver = Solid2D(ps, grid, ops, material, G=st.G, lam=st.lam,
                     lagrangian=cfg.kinematics == "large", jaumann=cfg.jaumann,
                     damping=cfg.damping, gravity=cfg.gravity, av_alpha=cfg.viscosity_alpha,
                     av_beta=cfg.viscosity_beta, art_stress=cfg.art_stress, capture=True,
                     capture_eps=capture_threshold(cfg.capture_eps, cfg.kh, cfg.capture_relative),
                     capture_stress=cfg.capture_stress, motion_acc=motion.acc,
                     motion_dt=motion.dt, softening=softening,
                     dp=cfg.dp, probes=st.probes, record_every=rec_every, n_records=n_rec,
                     sort_every=cfg.sort_every, skin=cfg.skin,
                     pair_lists=cfg.pair_lists or cfg.art_stress > 0 or cfg.rebuild_every > 1,
                     uniform_constants=uniform_constants, base_dashpot=st.dashpot,
                     free_field=free_field_of(st, cfg, n))
    solver.rebuild_every = cfg.rebuild_every
    solver.set_stress(geostatic_stress(st.depth, st.rho, st.nu, cfg.gravity))
    solver.remember_x0()
    return dict(ps=ps, grid=grid, ops=ops, solver=solver, x=x, mat=mat, dt=dt, rec_every=rec_every,
                crest=crest, shake=shake, n=n, n_rec=n_rec, vp=vp, probes=st.probes,
                dashpot=st.dashpot)


def free_field_of(st: Structure, cfg: SlopeConfig, n: int):
    """The structure's free-field columns (taichi_sph.free_field), or None."""
    if st.sides is None:
        return None
    from ..free_field import FreeField
    return FreeField(st.sides, st.G, st.rho, cfg.dp, n,
                     base_zs=None if st.dashpot is None else st.dashpot[0])


def slope_material(cfg: SlopeConfig, grid):
    """The Mohr-Coulomb material of the softening law ``cfg.softening`` and, for the nonlocal
    law, its :class:`~taichi_sph.materials.softening.NonlocalSoftening` on the grid's box."""
    from ..materials import MohrCoulomb
    from ..materials.softening import NonlocalSoftening
    if cfg.softening == "none":
        return MohrCoulomb(cfg.cohesion, cfg.phi, psi_deg=cfg.dilation,
                           decomposition="plane_strain"), None
    material = MohrCoulomb(cfg.cohesion, cfg.phi, psi_deg=cfg.dilation,
                           psi_residual_deg=cfg.residual_dilation(),
                           c_residual=cfg.cohesion_residual,
                           phi_residual_deg=cfg.phi_residual, decomposition="plane_strain")
    if cfg.softening == "paper" or not material.softening:
        return material, None
    return material, NonlocalSoftening(cfg.softening_length, grid.lo, grid.hi, m=cfg.nonlocal_m,
                                       strain_residual=cfg.softening_strain)


def shaking_motion(cfg: SlopeConfig):
    m = load_motion(cfg.motion, cfg.motion_format, cfg.motion_units, cfg.motion_dt, cfg.pga)
    if cfg.arias_window:
        t5, t95 = m.significant_duration(0.05, 0.95)
        m = m.window(t5, t95)
    return m


def simulate(cfg: SlopeConfig, opts: RunOptions, writer=None, on_frame=None, progress=False,
             motion=None, structure=None, desc=SCENE, checkpoint_every=None, resume=None):
    """Settle, shake, write frames; returns histories and timings. ``structure``: the
    :class:`Structure` to run (default: the paper's slope of ``cfg``).

    ``checkpoint_every`` [s of wall time]: write the full state into ``writer``'s file that
    often; ``resume``: (arrays, scalars, meta) of a checkpoint to continue from. A SIGTERM or
    SIGINT (under :class:`~taichi_sph.runner.stop_on_signals`) stops the run at the end of the
    step: the frame of that moment and a checkpoint are written, and ``res["stopped"]`` says
    where (None for a run that ran to its end)."""
    motion = motion or shaking_motion(cfg)
    t0 = time.perf_counter()
    m = build(cfg, motion, structure=structure)
    s, dt = m["solver"], m["dt"]
    n_settle = int(round(cfg.t_settle / dt))
    n_shake = int(round(m["shake"] / dt))
    n_first = max(n_settle, 1)     # the first step is always a settling one (it compiles)
    total = n_first + n_shake
    fr_every = max(1, int(round(cfg.frame_dt / dt)))
    rd_every = max(1, int(round(cfg.render_dt / dt)))
    hist = {"t": [], "crest_disp": []}
    loop = dict(g=0, n_frames=0)
    objs = s.state_objects()
    if resume is None:
        # settling: gravity only (the motion starts at t = 0, so t < 0 has no input), strong damping
        s.begin_stage(-n_settle * dt, cfg.settle_damping, recording=False)
    else:
        from ..io import checkpoint
        arrays, meta = checkpoint.restore(objs, resume, m["n"], dt)
        loop.update(meta["loop"])
        hist["t"] = list(arrays["loop.hist_t"])
        hist["crest_disp"] = list(arrays["loop.hist_d"])
    n_frames = loop["n_frames"]
    render_s = 0.0

    def step(k, t0):
        try:
            s.step(dt)
        except NeighbourError as e:
            raise NeighbourError(f"at step {k}, t = {t0 + k * dt:.6g} s: {e}; the run was "
                                 f"stopped, frames written so far are kept") from None

    def emit(step, write):
        nonlocal n_frames, render_s
        snap = s.snapshot()
        tt = step * dt
        check_finite("position", snap["x"], step, tt)
        check_finite("velocity", snap["v"], step, tt, limit=m["vp"])   # faster than a P wave
        hist["t"].append(tt)
        hist["crest_disp"].append(snap["displacement"][m["crest"]].copy())
        if write and writer is not None:
            writer.write_frame(tt, x=snap["x"], v=snap["v"], stress=snap["stress"],
                               plastic_strain=snap["plastic_strain"], boundary=snap["boundary"],
                               displacement=snap["displacement"],
                               **({"softening": snap["softening"]} if "softening" in snap else {}))
            n_frames += 1
        if on_frame is not None:
            r0 = time.perf_counter()
            on_frame(tt, snap)
            render_s += time.perf_counter() - r0

    def begin_shaking():
        # displacements and probe records count from the settled state
        s.begin_stage(0.0, cfg.damping, recording=True, origin=True)
        if m["dashpot"] is not None:
            s.release_base()
        if s.has_ff:
            s.release_sides()
        emit(0, True)

    def advance(g):
        """Step g of the run (1-based): settling up to n_first, then the shaking."""
        if g <= n_first:
            if g == 1:
                s.step(dt)
            else:
                step(g, -n_settle * dt)
            if g % 500 == 0:
                prog.update(g * dt, g)
            if g == n_first:
                begin_shaking()
            return False
        k = g - n_first
        step(k, 0.0)
        w = k % fr_every == 0 or k == n_shake
        if w or k % rd_every == 0:
            emit(k, w)
            prog.update(cfg.t_settle + k * dt, n_settle + k)
        return w

    def save_checkpoint(stop_frame=False):
        if writer is None:
            return
        from ..io import checkpoint
        # a frame written where a signal stopped the run is off the frame grid: a resumed run
        # carries the frames before it only (and so ends with the uninterrupted run's frames)
        checkpoint.keep(writer, objs, m["n"], dt,
                        dict(g=loop["g"], n_frames=n_frames - int(stop_frame)),
                        dict(hist_t=np.asarray(hist["t"], float),
                             hist_d=np.asarray(hist["crest_disp"], float).reshape(-1, 2)),
                        t=(loop["g"] - n_first) * dt if loop["g"] > n_first else s.t)

    from ..runner import run_steps
    prog = Progress(cfg.t_settle + m["shake"], m["n"], enabled=progress, desc=desc)

    def advance_g(g):
        loop["g"] = g
        return advance(g), False

    def checkpoint_at(g, extra):
        loop["g"] = g
        save_checkpoint(extra)

    def on_stop(g, written):
        extra = g > n_first and not written
        if extra:
            emit(g - n_first, True)         # the state where it stopped
            hist["t"].pop()                 # (not a point of the frame grid's history)
            hist["crest_disp"].pop()
        return extra

    lp = run_steps(total, advance=advance_g, t_start=t0, start=loop["g"],
                   checkpoint=checkpoint_at if writer is not None else None,
                   checkpoint_every=checkpoint_every, on_stop=on_stop)
    prog.close()
    stopped, compile_s, wall = lp["stopped"], lp["compile_s"], lp["wall_s"]
    k_done = max(loop["g"] - n_first, 0)
    nrec = min(m["n_rec"], k_done // m["rec_every"] + 1)
    tp = np.arange(nrec) * dt * m["rec_every"]
    rv, ra = s.probe_records(nrec)
    probes = {name: dict(t=tp, v=rv[:, k], a=ra[:, k],
                         x=m["x"][idx].tolist()) for k, (name, idx) in enumerate(m["probes"].items())}
    probes["input"] = dict(t=motion.t, v=np.stack([motion.velocity(), 0 * motion.acc], 1),
                           a=np.stack([motion.acc, 0 * motion.acc], 1))
    final = s.snapshot()
    n_steps = loop["g"] - (n_first - n_settle)
    return dict(hist={k: np.asarray(v) for k, v in hist.items()}, probes=probes, final=final,
                dt=dt, n_steps=n_steps, n_settle=n_settle, wall_s=wall - render_s,
                render_s=render_s, compile_s=compile_s, n_particles=m["n"], motion=motion,
                n_frames=n_frames, mat=m["mat"], crest=m["crest"], n_bins=s.n_bins,
                mass=s.particle_array(m["ps"].mass),
                stopped=None if stopped is None else dict(
                    signal=stopped, step=n_steps, t=k_done * dt if loop["g"] > n_first
                    else -(n_first - loop["g"]) * dt))


class SlopeRun(SceneBase):
    """The slope's run as a :class:`taichi_sph.driver.Scene`: ``structure`` (default: the
    paper's slope of ``cfg``) to OUT/NAME.h5 (+ .xdmf), the MP4, snapshots at 4 and 8 s, the
    headline probe's displacement plot and summary.json (``summarize(res, motion)``, default
    :func:`summary`); ``config``: what the HDF5's config_json records as the scene (default
    ``cfg``). A resumed run's video of the rest goes to NAME_resumed.mp4 (``taichi-sph render``
    redraws the whole run from the HDF5)."""

    dim = 2
    restart = True

    def __init__(self, cfg: SlopeConfig, *, structure=None, name=SCENE, title=None,
                 summarize=None, config=None, resumed=False):
        self.cfg, self.structure, self.name, self.title = cfg, structure, name, title
        self.scene = name
        self.method, self.dp, self.kh = cfg.method, cfg.dp, cfg.kh
        self.summarize, self.config = summarize, config
        self.motion = shaking_motion(cfg)
        if structure is None:
            x, mat = particles(cfg)
            top = cfg.foundation_height + cfg.slope_height
            self.bounds = (-1.0, cfg.length + 1.0, -1.0, top + 3.0)
            self.static = {"material": mat}
        else:
            x = structure.x
            self.bounds = (x[:, 0].min() - 1.0, x[:, 0].max() + 1.0, x[:, 1].min() - 1.0,
                           x[:, 1].max() + 3.0)
            self.static = {"material": structure.mat}
            if structure.region is not None:
                self.static["region"] = structure.region
        self.n_particles = len(x)
        self.frame_fields = {"stress": ((2, 2), np.float64), "plastic_strain": ((), np.float64),
                             "boundary": ((), np.int8), "displacement": ((2,), np.float64)}
        if cfg.softening == "nonlocal":     # eps_hat, the nonlocal softening variable
            self.frame_fields["softening"] = ((), np.float64)
        self.vname = f"{name}_resumed" if resumed else name
        self.taken = set()

    def record(self, opts):
        return {"scene": self.cfg.to_dict() if self.config is None else self.config,
                "run": opts.to_dict(), "motion": self.motion.summary()}

    def outputs(self, out: Path):
        """(the MP4, the snapshots' time -> PNG)."""
        video = out.parent / f"{self.vname}.mp4" if out.name == self.name else \
            out / f"{self.vname}.mp4"
        return video, {4.0: out / f"{self.name}_t4s.png", 8.0: out / f"{self.name}_t8s.png"}

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        from ..render import make_renderer
        from ..render.pyvista_renderer import save_png
        from ..render.video import Mp4Writer
        cfg, motion = self.cfg, self.motion
        video, snaps = self.outputs(Path(opts.out))
        renderer = mp4 = None
        if cfg.render:
            renderer = make_renderer(cfg.renderer, self.bounds, (1280, 720), field=cfg.field,
                                     clim=(0.0, 0.05) if cfg.field == "plastic_strain" else None,
                                     motion_t=motion.t, motion_acc=motion.acc, dp=cfg.dp,
                                     cmap="YlOrRd",
                                     title=self.title or f"Slope collapse, {cfg.method.upper()} "
                                                         f"dp={cfg.dp:g} m")
            mp4 = Mp4Writer(video, fps=max(1, int(round(1.0 / cfg.render_dt))))

        def on_frame(t, snap):
            if renderer is None:
                return
            sc = snap.get(cfg.field)
            if sc is None:
                sc = np.linalg.norm(snap["v"], axis=1)
            img = renderer.render(snap["x"], sc, snap["boundary"].astype(bool), t, "into shaking")
            mp4.write(img)
            for ts, path in snaps.items():
                if ts not in self.taken and t >= ts - 1e-9:
                    save_png(path, img)
                    self.taken.add(ts)

        try:
            return simulate(cfg, opts, writer=writer, on_frame=on_frame, progress=opts.progress,
                            motion=motion, structure=self.structure, desc=self.name,
                            checkpoint_every=checkpoint_every, resume=resume)
        finally:
            if mp4 is not None:
                mp4.close()
            if renderer is not None:
                renderer.close()

    def run_attrs(self, res):
        return dict(render_time_s=res["render_s"])

    def finish(self, res, out):
        video, snaps = self.outputs(out)
        res["video"] = video if self.cfg.render else None
        res["snapshots"] = [p for t, p in snaps.items() if t in self.taken]
        res["crest_png"] = None
        if res["stopped"] is None:          # no plots of half a run
            probe = next(iter(res["probes"]))
            res["crest_png"] = plot_crest(res, out / f"{self.name}_{probe}.png", probe)

    def summary(self, res):
        return (self.summarize or (lambda r, mo: summary(self.cfg, r, mo)))(res, self.motion)


def run(cfg: SlopeConfig, opts: RunOptions, *, structure=None, name=SCENE, title=None,
        summarize=None, config=None, checkpoint_every=None, resume=None) -> dict:
    """Run :class:`SlopeRun` through :func:`taichi_sph.driver.drive`.

    ``checkpoint_every`` [s of wall time]: keep the full state in the HDF5 that often (and
    always when stopped by SIGTERM/SIGINT); ``resume``: that HDF5, to continue from its
    checkpoint: its frames up to the checkpoint are carried into the new file (the old one is
    kept as NAME.h5.interrupted until the resumed run ends). A stopped run returns with
    ``res["stopped"]`` set, after writing everything it has."""
    from ..driver import drive
    scene = SlopeRun(cfg, structure=structure, name=name, title=title, summarize=summarize,
                     config=config, resumed=resume is not None)
    return drive(scene, opts, checkpoint_every=checkpoint_every, resume=resume)


@functools.lru_cache(maxsize=64)
def _bishop_ky(length, foundation_height, toe_x, face_angle, slope_height, cohesion, phi,
               density, gravity):
    """Bishop's k_y of the slope (peak strength), once per section and process (an ensemble's
    runs on one section all ask for it; the circular search takes seconds)."""
    from ..reference import limit_equilibrium as lem
    from ..stability import lem_section
    cfg = SlopeConfig(length=length, foundation_height=foundation_height, toe_x=toe_x,
                      face_angle=face_angle, slope_height=slope_height, cohesion=cohesion,
                      phi=phi, density=density, gravity=gravity)
    return lem.yield_acceleration(lem_section(cfg), method="bishop")["ky_g"]


def newmark_estimates(cfg: SlopeConfig, motion, ky_g=None) -> dict:
    """Rigid-block Newmark (downslope = -x) and the Jibson (2007) and Bray & Travasarou (2007)
    medians for this run's input motion, with k_y given (``ky_g`` or ``cfg.ky_g``) or from the
    limit-equilibrium reference (simplified Bishop, peak strength)."""
    from ..reference import newmark as nm
    src = "given"
    ky = ky_g if ky_g is not None else cfg.ky_g
    if ky is None:
        ky = _bishop_ky(cfg.length, cfg.foundation_height, cfg.toe_x, cfg.face_angle,
                        cfg.slope_height, cfg.cohesion, cfg.phi, cfg.density, cfg.gravity)
        src = "limit equilibrium (simplified Bishop, peak strength)"
    acc_g = np.asarray(motion.acc) / nm.G
    # the block comes to rest after the record: pad it with quiet
    pad = np.concatenate([acc_g, np.zeros(int(10.0 / motion.dt))])
    im = nm.intensity_measures(acc_g, motion.dt)
    mag = nm.magnitude_for(Path(motion.source).name if motion.source not in ("default", "<memory>")
                           else "NIS090.AT2" if motion.source == "default" else motion.name)
    ts = nm.slope_period(cfg.slope_height, cfg.vs_slope)
    out = dict(ky_g=float(ky), ky_source=src,
               newmark_rigid_m=float(nm.rigid_block(pad, motion.dt, ky, downslope=-1)["displacement_m"]),
               record=motion.name, magnitude=mag, pga_g=im["pga_g"], pgv_m_s=im["pgv_m_s"],
               arias_m_s=im["arias_m_s"], d5_95_s=im["d5_95_s"], ts_s=ts)
    j = nm.jibson_2007(ky, pga_g=im["pga_g"], arias_m_s=im["arias_m_s"], magnitude=mag)
    out["jibson_2007_m"] = {k: float(v["median_m"]) for k, v in j.items()}
    if mag is not None:
        bt = nm.bray_travasarou_record(acc_g, motion.dt, ky, ts, mag)
        out["bray_travasarou_2007_m"] = float(bt["median_m"])
        out["bray_travasarou_2007_p_zero"] = float(bt["p_zero"])
    return out


def summary(cfg: SlopeConfig, res: dict, motion) -> dict:
    """The run's headline numbers (``OUT/summary.json``)."""
    d = res["hist"]["crest_disp"][-1]
    out = dict(scene=SCENE, crest_displacement_m=float(np.hypot(d[0], d[1])),
               crest_dx_m=float(d[0]), crest_dy_m=float(d[1]), n_particles=int(res["n_particles"]),
               dp=cfg.dp, kh=cfg.kh, method=cfg.method, softening=cfg.softening,
               softening_length_m=cfg.softening_length if cfg.softening == "nonlocal" else None,
               t_end_s=float(res["hist"]["t"][-1]), wall_time_s=round(float(res.get("total_s", res["wall_s"])), 2),
               simulation_s=round(float(res["wall_s"]), 2), compile_s=round(float(res["compile_s"]), 2))
    try:
        out.update(newmark_estimates(cfg, motion))
    except Exception as e:           # the headline numbers are written whatever the estimate does
        out["newmark_error"] = f"{type(e).__name__}: {e}"
    return out


def plot_crest(res, png, probe="crest"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h = res["hist"]
    fig, ax = plt.subplots(figsize=(8, 4), dpi=110)
    d = h["crest_disp"]
    ax.plot(h["t"], d[:, 0], label="horizontal")
    ax.plot(h["t"], d[:, 1], label="vertical")
    ax.plot(h["t"], np.linalg.norm(d, axis=1), "k--", label="|u|")
    ax.set_xlabel("time into shaking [s]")
    ax.set_ylabel(f"{probe} displacement [m]")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return png


#: the flags' help (everything else about a flag comes from its SlopeConfig field)
HELP = {
    "method": "sph or cspm", "dp": "particle spacing [m]", "kh": "support radius / dp",
    "length": "domain length [m]", "foundation_height": "foundation height [m]",
    "toe_x": "x of the slope's toe [m]", "face_angle": "slope face angle [deg]",
    "slope_height": "slope height above the foundation [m]",
    "vs_slope": "shear-wave velocity of the slope [m/s]",
    "vs_foundation": "shear-wave velocity of the foundation [m/s]",
    "density": "density [kg/m^3]", "nu": "Poisson's ratio",
    "cohesion": "peak cohesion [Pa]", "phi": "peak friction angle [deg]",
    "cohesion_residual": "residual cohesion [Pa]", "phi_residual": "residual friction angle [deg]",
    "dilation": "dilation angle [deg] (default: associated, psi = phi; 0: no plastic volume "
                "change)",
    "dilation_residual": "dilation angle at the residual strength [deg] (default: 0 with the "
                         "regularised law, its residual state being the critical state; the "
                         "paper's associated flow with --softening paper)",
    "softening": "nonlocal (regularised, with the length --softening-length; the default), "
                 "paper (residual on the first yield) or none",
    "softening_length": "the nonlocal law's material length ell [m]",
    "softening_strain": "the nonlocal equivalent plastic strain at which the residual is reached",
    "nonlocal_m": "the over-nonlocal factor m (1 = plain nonlocal average)",
    "ky_g": "yield acceleration [g] for the Newmark estimates in summary.json (default: the "
            "limit-equilibrium reference's)",
    "damping": "viscous damping during the shaking [1/s]", "gravity": "gravity [m/s^2]",
    "motion": "motion file (default: packaged Kobe NIS090)",
    "motion_format": "auto, at2, smc, knet, jma, two-column, one-column",
    "motion_units": "g, gal or m/s2 (files that do not say)",
    "motion_dt": "sampling step [s] (one-column files)",
    "pga": "target PGA [g] (0.82: JMA Kobe)",
    "arias_window": "shake with the record's 5-95 % Arias window (else the whole record)",
    "t_settle": "gravity settling before the shaking [s]",
    "settle_damping": "viscous damping of the settling [1/s]",
    "t_after": "time after the shaking [s]",
    "t_end": "shaking duration [s] (default: the Arias window + t_after)",
    "cfl": "time step over dp / Vp", "frame_dt": "HDF5 frame interval [s]",
    "render_dt": "video frame interval [s]",
    "capture_eps": "capture threshold, relative to the straight-edge |psi|h (default 0.9)",
    "capture_stress": "a captured particle's stress: zero (the paper's) or kept (with plain "
                      "SPH's gradients there)",
    "kinematics": "large (the particles move; the default) or small (they stay where the run "
                  "starts and integrate their displacement: small-deformation analysis)",
    "viscosity_alpha": "Monaghan's artificial viscosity alpha",
    "viscosity_beta": "Monaghan's artificial viscosity beta",
    "art_stress": "Gray-Monaghan artificial stress epsilon (0 = off)",
    "jaumann": "the Jaumann stress rate (--no-jaumann: none)",
    "rebuild_every": "neighbour rebuild interval in steps (1 = every step, the paper's Case 4)",
    "sort_every": "steps between sorting particles into cell order (0 = never)",
    "skin": "Verlet skin of the candidate lists, fraction of 2h (0 = bin every step)",
    "pair_lists": "keep W and grad W per neighbour pair each step (default: grad W evaluated "
                  "again in the force sweep, faster)",
    "field": "colour field of the video", "renderer": "pyvista or ggui",
    "render": "the MP4 and snapshots (--no-render: none)",
}


def parser():
    from ..runner import add_config_arg, add_field_flags
    p = argparse.ArgumentParser(prog=SCENE, description=__doc__.splitlines()[0])
    add_field_flags(p, SlopeConfig, help=HELP, skip=("capture_relative",),
                    names={"ky_g": "--ky", "viscosity_alpha": "--viscosity"})
    p.add_argument("--capture-absolute", action="store_true",
                   help="--capture-eps is on |psi|h itself (the paper's form, its 0.5)")
    add_config_arg(p)
    add_backend_args(p, "renders/slope_collapse", default_precision="f32")
    return p


#: flags whose dest is not their field's name; every other dest is a field name
FLAGS = {"capture_absolute": ("capture_relative", lambda v: not v)}


def _main(argv=None):
    from ..runner import scene_command
    res, cfg, opts, resume, code = scene_command(parser(), argv, SlopeConfig, SCENE, run, FLAGS)
    if code is not None:
        return code
    d = res["hist"]["crest_disp"][-1]
    print(f"{SCENE}: {res['n_particles']} particles, {res['n_steps']} steps of dt={res['dt']:.3g} s "
          f"({res['n_settle']} settling)")
    print(f"  compile {res['compile_s']:.1f} s, simulation {res['wall_s']:.1f} s "
          f"({res['n_particles'] * res['n_steps'] / max(res['wall_s'], 1e-9):.3g} particle-steps/s), "
          f"rendering {res['render_s']:.1f} s, total {res['total_s']:.1f} s; neighbour grid "
          f"binned {res['n_bins']} times (Verlet skin)")
    print(f"  crest displacement at the end: dx={d[0]:+.3f} m, dy={d[1]:+.3f} m; "
          f"{res['n_frames']} HDF5 frames")
    sm = res["summary"]
    if "newmark_rigid_m" in sm:
        print(f"  k_y = {sm['ky_g']:.3f} g ({sm['ky_source']}): rigid-block Newmark "
              f"{sm['newmark_rigid_m']:.3f} m for this record")
    for p in [res["path"], res["video"], *res["snapshots"], res["crest_png"], res["summary_path"]]:
        if p is not None and Path(p).exists():
            print(f"  wrote {p} ({Path(p).stat().st_size / 1e6:.1f} MB)")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
