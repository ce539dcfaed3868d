"""The paper's Case 2: a layered soil column shaken by an earthquake (section 3.2, Figures 8-9).

Vertically propagating shear waves (eqs. 3.3-3.4) in a column of depth H on fixed particles.
``x`` is measured up from the base: particle 0 sits on the base (x = 0), the last one on the
free surface (x = H, the paper's Point A), particles every dp (dp must divide H).

Materials. Each particle takes G = rho Vs^2 and rho from the profile layer at its depth. A
particle exactly on an interface between two layers (the default profile has one at 10 m
whenever dp divides 10 m) takes the *harmonic* mean of the two moduli and the *arithmetic* mean
of the densities (and of the Rayleigh coefficients): the symmetric gradient at that particle
sees the average of the strains on either side, (sigma/G_above + sigma/G_below)/2, so the
harmonic mean is what keeps d(sigma)/dt = G dv/dx consistent there, and the particle's mass
is half from each layer. The base particle belongs to the last layer, the surface one to the
first.

Base and frame.

- Rigid base (``input = within``): the frame moves with the base. The body acceleration is
  -a_g(t) (the record linearly interpolated at the step times, zero after its last sample, as
  the FEM reference does), the base particle is fixed (v = 0), the surface particle is
  stress-free. Probe ``v`` is relative to the base, probe ``a`` absolute (the solver's
  acceleration without the body force; the base probe's ``a`` is a_g itself).
- Elastic base with ``input = outcrop``: absolute frame, no body force; the base particle
  carries the Lysmer dashpot sigma_0 = Z (v_0 - v_in(t)), Z = rho_b V_b, v_in the outcrop
  velocity (the trapezoidal integral of a_g on the step times, exact for the piecewise-linear
  record). Probe ``v`` is relative to v_in (as the FEM reference's ``*_v_rel``), ``a`` absolute.
- Elastic base with ``input = within``: the motion is the base's own, so the half-space below
  does not matter and the run is exactly the rigid-base one (the FEM reference treats it so).
- A rigid base with ``input = outcrop`` is refused (the FEM reference refuses it too).

Material damping. A layer damping ratio xi > 0 is implemented as the FEM reference's Rayleigh
damping: per layer a = 2 xi w1 w2/(w1 + w2), b = 2 xi/(w1 + w2), w2 = 5 w1, w1 the first
natural circular frequency of the column on a fixed base (here exact, from the layer transfer
matrices; the FEM takes it from its mesh, a relative difference of ~1e-4). It acts on the
solver's frame velocity (relative for a rigid base, absolute with the dashpot), as in the FEM,
and the time step shrinks to what the explicit damping allows. A damped half-space
(base.damping > 0) is refused: neither the dashpot nor the FEM models it.

Stability. With explicit boundary values the CSPM operator (and SPH's at kh = 2.9) is
non-normal and, at kh = 2.5 and 2.9, has growing modes (max Re(lambda) ~ 0.5-1 1/s at dp <= 0.5
m: a plain run at dp = 0.5 m reaches |v| ~ 1e5 m/s within the record). kh = 2.0 CSPM is the
classic summation-by-parts central difference with one-sided ends and is neutral. The remedy is
the solver's artificial viscosity nu = alpha c h, but the amount is not fixed: by default
(``viscosity_alpha = None``, ``--viscosity auto``) the scene assembles this run's semi-discrete
operator (:func:`taichi_sph.solid1d.operator_matrix`, the same weights the kernel uses) and
takes the least alpha of a ladder (0, 0.001, 0.002, 0.005, ... 0.2) whose eigenvalues grow by
less than 1 % over the run. A fixed alpha cannot serve every case: the 0.05 of the bar damps the
undamped column's resonant ringing so much that CSPM at dp = 0.5 m misses eta <= 3e-2 (7e-2),
while a weak one can even destabilise the fundamental (CSPM, dp = 2 m, kh = 2.9: neutral at 0,
growing at 0.01, stable at 0.05). Above 600 particles the dense eigenvalue check is skipped and
alpha = 0.05 is used (with a warning); give ``--viscosity`` to choose.

Time step: CFL on the fastest particle, dt = cfl dp / Vs_max (or the damped limit), rounded
down to a divisor of the probe interval (the motion's dt by default) so that probes fall on
steps. After a :func:`run` the FEM reference is solved for the same column and motion, eta
(eq. 3.5) of the surface velocity is stored as the root attribute ``eta`` (and against the exact
frequency-domain solution as ``eta_exact``, undamped columns only), and the Figure 9 replica is
written beside the HDF5 file.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from ..config import RunOptions, SoilColumnConfig
from ..driver import SceneBase
from ..errors import ConfigError
from ..runner import Progress, add_backend_args, check_finite, cli_main

SCENE = "soil_column_1d"


# ------------------------------------------------------------------------------------ inputs
@dataclasses.dataclass(frozen=True)
class ColumnInputs:
    """The resolved profile and motion of a run, and the times they imply."""
    profile: object            # taichi_sph.soil_profile.SoilProfile
    motion: object             # taichi_sph.motion.GroundMotion (scaled if asked)
    t_end: float               # s, a whole number of probe intervals
    probe_dt: float            # s
    frame: str                 # "relative" (rigid / within) or "absolute" (dashpot / outcrop)


def load_inputs(cfg: SoilColumnConfig, profile=None, motion=None) -> ColumnInputs:
    """Read (or take) the profile and motion, scale the motion, check the combination."""
    from ..motion import default_motion, read_motion
    from ..soil_profile import default_profile, load_profile
    if profile is None:
        profile = default_profile() if cfg.profile is None else load_profile(cfg.profile)
    if motion is None:
        if cfg.motion is None:
            if cfg.motion_units is not None or cfg.motion_dt is not None:
                raise ConfigError("--motion-units and --motion-dt need a --motion file (the "
                                  "default NIS090 record states its own)")
            motion = default_motion()
        else:
            motion = read_motion(cfg.motion, cfg.motion_format, cfg.motion_units,
                                 cfg.motion_dt)
    if cfg.pga is not None:
        motion = motion.scaled_to_pga(cfg.pga)
    for k, ly in enumerate(profile.layers, 1):
        if ly.cohesion is not None:
            raise ConfigError(f"profile layers[{k}] has a strength (cohesion, phi): the soil "
                              f"column is linear elastic; strengths are for the 2D ground "
                              f"(scenes/ground_2d.py --profile)")
    base = profile.base
    if cfg.input == "outcrop" and base.type != "elastic":
        raise ConfigError("--input outcrop needs an elastic base (profile [base] type = "
                          "'elastic' with vs and density); on a rigid base the motion is the "
                          "base's own: use --input within")
    if base.type == "elastic" and base.damping:
        raise ConfigError(f"profile base.damping = {base.damping:g}: a damped half-space is not "
                          "modelled by the Lysmer dashpot (nor by the FEM reference); set it to 0")
    probe_dt = cfg.probe_dt if cfg.probe_dt is not None else motion.dt
    t_end = cfg.t_end if cfg.t_end is not None else motion.n * motion.dt
    n_rec = int(round(t_end / probe_dt))
    if n_rec < 1:
        raise ConfigError(f"t_end = {t_end:g} s is shorter than one probe interval "
                          f"({probe_dt:g} s)")
    frame = "absolute" if cfg.input == "outcrop" else "relative"
    return ColumnInputs(profile, motion, n_rec * probe_dt, probe_dt, frame)


def fundamental_frequency(profile) -> float:
    """First natural frequency (Hz) of the undamped column on a fixed base: the first zero of
    the base displacement per unit surface displacement, by the layer transfer matrices."""
    h = np.array([ly.thickness for ly in profile.layers])
    vs = np.array([ly.vs for ly in profile.layers])
    rho = np.array([ly.density for ly in profile.layers])

    def u_base(w):
        u, tau = 1.0, 0.0
        for hi, vi, ri in zip(h, vs, rho):
            k, g = w / vi, ri * vi * vi
            c, s = math.cos(k * hi), math.sin(k * hi)
            u, tau = c * u + s / (k * g) * tau, -k * g * s * u + c * tau
        return u

    w_hi = 2.0 * math.pi * profile.fundamental_frequency_estimate()
    ws = np.linspace(1e-6 * w_hi, 4.0 * w_hi, 4001)
    vals = np.array([u_base(w) for w in ws])
    k = int(np.argmax(np.sign(vals[1:]) != np.sign(vals[:-1])))
    from scipy.optimize import brentq
    return brentq(u_base, ws[k], ws[k + 1], xtol=1e-12) / (2.0 * math.pi)


def rayleigh_coefficients(profile):
    """(a, b) per layer as the FEM reference: C = a M + b K matched to each layer's ratio at
    w1 and w2 = 5 w1. Zeros (and no frequency solve) when every ratio is zero."""
    xi = np.array([ly.damping for ly in profile.layers], dtype=float)
    if not np.any(xi > 0):
        return np.zeros_like(xi), np.zeros_like(xi), None
    f1 = fundamental_frequency(profile)
    w1, w2 = 2 * math.pi * f1, 10 * math.pi * f1
    return 2 * xi * w1 * w2 / (w1 + w2), 2 * xi / (w1 + w2), f1


def column_lattice(profile, dp: float) -> dict:
    """Particle positions (x up from the base) and per-particle rho, G, nu, Vs, Rayleigh a, b
    (an interface node: harmonic mean of G, mean of rho, nu, a and b)."""
    H = profile.depth
    n_int = H / dp
    if abs(n_int - round(n_int)) > 1e-6 * max(1.0, n_int) or round(n_int) < 2:
        m = max(2, round(n_int))
        raise ConfigError(f"dp = {dp:g} m must divide the column depth H = {H:g} m into whole "
                          f"intervals (at least 2); e.g. dp = {H / m:.6g} m")
    n = int(round(n_int)) + 1
    x = np.linspace(0.0, H, n)
    depth = np.clip(H - x, 0.0, H)
    ra, rb, f1 = rayleigh_coefficients(profile)
    G_l = np.array([ly.shear_modulus for ly in profile.layers])
    rho_l = np.array([ly.density for ly in profile.layers])
    nu_l = np.array([ly.poisson for ly in profile.layers])
    idx = np.asarray(profile.layer_index_at(depth))
    rho, G, a, b = rho_l[idx].copy(), G_l[idx].copy(), ra[idx].copy(), rb[idx].copy()
    nu = nu_l[idx].copy()
    interfaces = profile.bottoms[:-1]
    on_iface = np.zeros(n, bool)
    tol = 1e-9 * H
    for k, zi in enumerate(interfaces):                 # layer k above, k + 1 below
        hit = np.abs(depth - zi) <= tol
        on_iface |= hit
        G[hit] = 2.0 / (1.0 / G_l[k] + 1.0 / G_l[k + 1])     # harmonic: consistent strain
        rho[hit] = 0.5 * (rho_l[k] + rho_l[k + 1])             # half the mass from each side
        nu[hit] = 0.5 * (nu_l[k] + nu_l[k + 1])
        a[hit] = 0.5 * (ra[k] + ra[k + 1])
        b[hit] = 0.5 * (rb[k] + rb[k + 1])
    return dict(x=x, depth=depth, rho=rho, G=G, nu=nu, vs=np.sqrt(G / rho), ray_a=a, ray_b=b,
                f1=f1, on_interface=on_iface, n=n)


def input_tables(inputs: ColumnInputs, dt: float, n_steps: int) -> dict:
    """a_g, body, v_in at the step times t_n = n dt, n = 0 .. n_steps + 1."""
    mo = inputs.motion
    tn = np.arange(n_steps + 2) * dt
    n_ext = max(mo.n, int(math.ceil(tn[-1] / mo.dt)) + 2)
    acc_ext = np.zeros(n_ext)
    acc_ext[:mo.n] = mo.acc                       # zero after the last sample (as the FEM)
    a_g = np.interp(tn, np.arange(n_ext) * mo.dt, acc_ext)
    v_g = np.concatenate(([0.0], np.cumsum(0.5 * dt * (a_g[1:] + a_g[:-1]))))
    if inputs.frame == "relative":
        return dict(t=tn, a_g=a_g, v_g=v_g, body=-a_g, vin=np.zeros_like(tn))
    return dict(t=tn, a_g=a_g, v_g=v_g, body=np.zeros_like(tn), vin=v_g)


# ------------------------------------------------------------------------------------ build
def build(cfg: SoilColumnConfig, inputs: ColumnInputs):
    """Particles, neighbour lists, operators and the solver (after backend.init)."""
    from ..neighbours import NeighbourGrid
    from ..operators import Operators
    from ..particles import FLAG_DASHPOT, FLAG_FIXED, FLAG_STRESS_FREE, ParticleState
    from ..solid1d import Wave1D, stable_dt_damped

    lat = column_lattice(inputs.profile, cfg.dp)
    n, x, H = lat["n"], lat["x"], inputs.profile.depth
    dashpot = inputs.frame == "absolute"
    ps = ParticleState(1, n, with_stress=True)
    flags = np.zeros(n, np.int32)
    flags[0] = FLAG_DASHPOT if dashpot else FLAG_FIXED
    flags[-1] = FLAG_STRESS_FREE
    ps.from_numpy(x=x[:, None], mass=lat["rho"] * cfg.dp, rho=lat["rho"], flags=flags)
    h = 0.5 * cfg.kh * cfg.dp
    grid = NeighbourGrid(1, n, [-cfg.dp], [H + cfg.dp], h)
    grid.build(ps.x)
    ops = Operators(ps, grid, cfg.method)
    ops.bake()
    c_max = float(lat["vs"].max())
    w = 2.0 * c_max / cfg.dp
    gamma = float(np.max(lat["ray_a"] + lat["ray_b"] * w * w))
    dt_lim = stable_dt_damped(cfg.dp, c_max, cfg.cfl, gamma)
    record_every = max(1, math.ceil(inputs.probe_dt / dt_lim - 1e-9))
    dt = inputs.probe_dt / record_every
    n_rec = int(round(inputs.t_end / inputs.probe_dt))
    n_steps = n_rec * record_every
    probes = {"surface": n - 1, "base": 0}
    Z = (inputs.profile.base.impedance if dashpot else 0.0) or 0.0
    damped = bool(np.any(lat["ray_a"] > 0) or np.any(lat["ray_b"] > 0))
    left = "dashpot" if dashpot else "fixed"
    kw = dict(left=left, dashpot_impedance=Z, damping_alpha=lat["ray_a"] if damped else None,
              damping_beta=lat["ray_b"] if damped else None)
    alpha, visc = choose_viscosity(cfg, ps, ops, lat["G"], inputs.t_end, kw)
    solver = Wave1D(ps, ops, lat["G"], viscosity_alpha=alpha, probes=probes,
                    record_every=record_every, n_records=n_rec + 1, **kw)
    return dict(ps=ps, grid=grid, ops=ops, solver=solver, lattice=lat, x=x, dt=dt,
                n_steps=n_steps, n_records=n_rec + 1, record_every=record_every, probes=probes,
                viscosity_alpha=alpha, viscosity=visc)


#: Above this many particles ``viscosity_alpha = None`` (auto) does not run the dense
#: eigenvalue check (a 2N x 2N matrix) and falls back to FALLBACK_VISCOSITY.
AUTO_VISCOSITY_MAX_PARTICLES = 600
FALLBACK_VISCOSITY = 0.05


def choose_viscosity(cfg, ps, ops, modulus, t_end, kw):
    """The artificial viscosity alpha of this run and how it was chosen.

    A number in the config is used as given (its max Re(lambda) is still reported when the
    column is small enough). None ("auto"): the least alpha of the ladder
    (:func:`taichi_sph.solid1d.least_stable_viscosity`) whose operator has no mode growing by
    more than 1 % over the run."""
    from ..solid1d import least_stable_viscosity, operator_matrix
    small = ps.n <= AUTO_VISCOSITY_MAX_PARTICLES
    if cfg.viscosity_alpha is not None:
        info = dict(source="given", max_growth_rate=None, ladder=[])
        if small:
            A0, L, _, _ = operator_matrix(ps, ops, modulus, parts=True, **kw)
            info["max_growth_rate"] = float(np.linalg.eigvals(
                A0 + cfg.viscosity_alpha * L).real.max())
        return float(cfg.viscosity_alpha), info
    if not small:
        import warnings
        warnings.warn(f"{ps.n} particles: too many for the automatic viscosity's eigenvalue "
                      f"check (> {AUTO_VISCOSITY_MAX_PARTICLES}); using alpha = "
                      f"{FALLBACK_VISCOSITY} (give --viscosity to choose)", stacklevel=2)
        return FALLBACK_VISCOSITY, dict(source="fallback", max_growth_rate=None, ladder=[])
    A0, L, _, _ = operator_matrix(ps, ops, modulus, parts=True, **kw)
    alpha, rate, ladder = least_stable_viscosity(A0, L, t_end)
    if alpha is None:
        raise ConfigError(f"no artificial viscosity up to alpha = {ladder[-1][0]:g} removes the "
                          f"growing modes of this column (max Re(lambda) = {rate:.3g} 1/s); "
                          "try another kh or dp, or give --viscosity")
    return alpha, dict(source="auto", max_growth_rate=rate, ladder=ladder)


def _frame_steps(cfg, inputs, dt, n_steps):
    T = inputs.t_end
    times = cfg.frame_times if cfg.frame_times is not None else tuple(
        np.linspace(0.0, T, 5))
    steps = set()
    for t in times:
        if t > T + 1e-9:
            raise ConfigError(f"frame time {t:g} s is after the end of the run ({T:g} s)")
        steps.add(min(n_steps, int(round(t / dt))))
    return sorted(steps)


def simulate(cfg: SoilColumnConfig, opts: RunOptions | None = None, writer=None,
             progress: bool = False, profile=None, motion=None, inputs: ColumnInputs | None = None,
             checkpoint_every: float | None = None, resume=None) -> dict:
    """Run the column (backend already initialised); returns frames, probes and timings as
    NumPy (frames also streamed to ``writer``). ``profile``/``motion`` override the config's
    files (objects of :mod:`taichi_sph.soil_profile` / :mod:`taichi_sph.motion`).

    The steps run in launches of many steps (a tenth of the run, a hundredth with
    ``progress``, and up to each frame); between launches the run keeps its full state in
    ``writer``'s file every ``checkpoint_every`` seconds of wall time, and stops on
    SIGTERM/SIGINT (under :class:`taichi_sph.runner.stop_on_signals`) with a checkpoint;
    ``resume``: (arrays, scalars, meta) of a checkpoint to continue from
    (:func:`taichi_sph.io.checkpoint.read`). A resumed run's ``frames`` hold the frames from
    the checkpoint on (the file holds them all)."""
    import taichi as ti
    from ..io import checkpoint as _ckpt
    from ..runner import run_1d_launches
    if inputs is None:
        inputs = load_inputs(cfg, profile, motion)
    t_build = time.perf_counter()
    m = build(cfg, inputs)
    ps, solver, dt, n_steps = m["ps"], m["solver"], m["dt"], m["n_steps"]
    objs = dict(ps=ps, grid=m["grid"], ops=m["ops"], solver=solver)
    tab = input_tables(inputs, dt, n_steps)
    load = np.zeros_like(tab["t"])                  # stress-free surface
    t0 = time.perf_counter()
    solver.advance(0, 0, dt, load, tab["body"], tab["vin"])      # compile, timed apart
    ti.sync()
    compile_s = time.perf_counter() - t_build
    frame_steps = _frame_steps(cfg, inputs, dt, n_steps)
    frames = {"t": [], "x": [], "v": [], "stress": []}
    done, written = 0, [0]
    if resume is not None:
        _, meta = _ckpt.restore(objs, resume, ps.n, dt)
        done, written[0] = int(meta["loop"]["step"]), int(meta["loop"]["n_frames"])
    start = done

    def save_checkpoint(step):
        if writer is not None:
            _ckpt.keep(writer, objs, ps.n, dt, dict(step=step, n_frames=written[0]))

    def grab(step):
        st = ps.to_numpy("x", "v", "stress")
        st["stress"] = st["stress"].reshape(ps.n, 1, 1).astype(float)
        st["x"], st["v"] = st["x"].reshape(ps.n, 1).astype(float), st["v"].reshape(ps.n, 1).astype(float)
        check_finite("velocity", st["v"], step, step * dt)
        frames["t"].append(step * dt)
        for k in ("x", "v", "stress"):
            frames[k].append(st[k])
        if writer is not None:
            writer.write_frame(step * dt, x=st["x"], v=st["v"], stress=st["stress"])
            written[0] += 1

    prog = Progress(inputs.t_end, ps.n, enabled=progress, desc=SCENE)
    chunk = max(1, n_steps // (100 if progress else 10))     # launches between checks
    done, stopped, wall = run_1d_launches(
        solver, ps, lambda n0, n: solver.advance(n0, n, dt, load, tab["body"], tab["vin"]),
        n_steps=n_steps, chunk=chunk, frame_steps=frame_steps, grab=grab, progress=prog, dt=dt,
        start=start, resume=resume, checkpoint=save_checkpoint, checkpoint_every=checkpoint_every)
    prog.close()
    del t0

    every = m["record_every"]
    nrec = min(m["n_records"], done // every + 1)    # the records of the steps done
    rec_steps = np.arange(nrec) * every
    tp = rec_steps * dt
    rec_v, rec_a = solver.probe_records(nrec)
    vin = tab["vin"][rec_steps]
    probes = {}
    for p, (name, idx) in enumerate(m["probes"].items()):
        v = rec_v[:, p] - vin                       # relative to the input's velocity
        a = rec_a[:, p].copy()
        if name == "base" and inputs.frame == "relative":
            v = np.zeros(nrec)
            a = tab["a_g"][rec_steps].copy()        # the fixed base moves with the ground
        probes[name] = dict(t=tp, v=v[:, None], a=a[:, None], x=[float(m["x"][idx])])
    out = {k: np.asarray(v) for k, v in frames.items()}
    return dict(frames=out, probes=probes, dt=dt, n_steps=done, steps_run=done - start,
                wall_s=wall, stopped=stopped,
                compile_s=compile_s, n_particles=ps.n, vmax=float(solver.vmax[None]),
                x=m["x"], lattice=m["lattice"], inputs=inputs, record_every=every,
                viscosity_alpha=m["viscosity_alpha"], viscosity=m["viscosity"],
                input_v=tab["v_g"][rec_steps], frame=inputs.frame)


# ------------------------------------------------------------------------------------ reference
def fem_reference(inputs: ColumnInputs, **kw) -> dict:
    """The FEM reference (taichi_sph.reference.column_fem) for the same column and motion."""
    from ..reference.column_fem import solve_column_fem
    pr, mo = inputs.profile, inputs.motion
    lay = pr.layers
    base = pr.base
    return solve_column_fem(
        [ly.thickness for ly in lay], [ly.vs for ly in lay], [ly.density for ly in lay],
        [ly.damping for ly in lay], mo.t, mo.acc, base=base.type,
        base_vs=base.vs, base_density=base.density,
        input="outcrop" if inputs.frame == "absolute" else "within", t_end=inputs.t_end, **kw)


def exact_reference(inputs: ColumnInputs) -> dict | None:
    """The exact frequency-domain solution (taichi_sph.reference.column_freq) of the same
    column, or None when a layer is damped (its hysteretic damping is not the FEM's and the
    SPH's Rayleigh damping, so it is no reference for them)."""
    from ..reference.column_freq import solve_column_freq
    pr, mo = inputs.profile, inputs.motion
    lay = pr.layers
    if any(ly.damping > 0 for ly in lay):
        return None
    absolute = inputs.frame == "absolute"
    return solve_column_freq(
        [ly.thickness for ly in lay], [ly.vs for ly in lay], [ly.density for ly in lay],
        [0.0] * len(lay), mo.t, mo.acc, base="elastic" if absolute else "rigid",
        base_vs=pr.base.vs, base_density=pr.base.density,
        input="outcrop" if absolute else "within", t_end=inputs.t_end)


def surface_eta(res: dict, fem: dict) -> float:
    """eta (eq. 3.5) of the SPH surface velocity against the FEM's over [0, T]."""
    from ..metrics import eta
    p = res["probes"]["surface"]
    return eta(fem["t"], fem["surface_v_rel"], p["t"], p["v"][:, 0], t_end=res["inputs"].t_end)


# ------------------------------------------------------------------------------------ run
class ColumnRun(SceneBase):
    """The soil column's run as a :class:`taichi_sph.driver.Scene`: ``OUT/soil_column_1d.h5``,
    the FEM reference's eta (and the exact solution's where it applies) stored in it, and the
    Figure 9 replica PNG beside it."""

    scene = name = SCENE
    dim = 1
    restart = True
    frame_fields = {"stress": ((1, 1), np.float64)}

    def __init__(self, cfg: SoilColumnConfig):
        self.cfg = cfg
        self.inputs = load_inputs(cfg)              # bad files fail before the backend starts
        self.lat = column_lattice(self.inputs.profile, cfg.dp)
        self.method, self.dp, self.kh, self.n_particles = cfg.method, cfg.dp, cfg.kh, self.lat["n"]
        self.static = {"density": self.lat["rho"], "shear_modulus": self.lat["G"],
                       "depth": self.lat["depth"]}

    def record(self, opts):
        return {"scene": self.cfg.to_dict(), "run": opts.to_dict(),
                "profile": self.inputs.profile.to_dict(), "motion": self.inputs.motion.summary()}

    def start_attrs(self):
        inputs, mo = self.inputs, self.inputs.motion
        return dict(velocity_frame=inputs.frame, base=inputs.profile.base.type,
                    input=self.cfg.input, motion_name=mo.name, motion_pga_g=mo.pga_g,
                    t_end=inputs.t_end)

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        return simulate(self.cfg, opts, writer=writer, progress=opts.progress, inputs=self.inputs,
                        checkpoint_every=checkpoint_every, resume=resume)

    def run_attrs(self, res):
        from ..metrics import peak_abs
        if res["stopped"] is not None:              # the references cover the whole record
            return {}
        fem = fem_reference(self.inputs)
        res["fem"] = fem
        res["eta"] = surface_eta(res, fem)
        res["fem_peak_v"] = peak_abs(fem["surface_v_rel"])
        exact = exact_reference(self.inputs)
        res["eta_exact"] = float("nan") if exact is None else surface_eta(res, exact)
        vs = res["viscosity"]
        return dict(viscosity_alpha=res["viscosity_alpha"], viscosity_source=vs["source"],
                    max_growth_rate=(vs["max_growth_rate"] if vs["max_growth_rate"] is not None
                                     else float("nan")),
                    eta=res["eta"], eta_reference="column_fem surface_v_rel over [0, t_end]",
                    eta_exact=res["eta_exact"], peak_v=res["vmax"],
                    fem_peak_surface_v=res["fem_peak_v"])

    def finish(self, res, out):
        res["png"] = None if res["stopped"] is not None else \
            plot(res, self.cfg, res["fem"], out / f"{SCENE}.png")


def run(cfg: SoilColumnConfig, opts: RunOptions, checkpoint_every=None, resume=None) -> dict:
    """Run :class:`ColumnRun` through :func:`taichi_sph.driver.drive` (``checkpoint_every``,
    ``resume``: as :func:`taichi_sph.scenes.slope_collapse.run`)."""
    from ..driver import drive
    return drive(ColumnRun(cfg), opts, checkpoint_every=checkpoint_every, resume=resume)


def plot(res, cfg: SoilColumnConfig, fem: dict, png: Path) -> Path:
    """Figure 9 replica: surface (Point A) velocity, SPH/CSPM against FEM, eta in the title."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    p = res["probes"]["surface"]
    inputs = res["inputs"]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), dpi=120, sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(fem["t"], fem["surface_v_rel"], "-", color="k", lw=1.2, label="FEM")
    ax.plot(p["t"], p["v"][:, 0], "--", color="tab:red", lw=1.0,
            label=f"{cfg.method.upper()} dp={cfg.dp:g} m, kh={cfg.kh:g}")
    rel = "relative to the base" if inputs.frame == "relative" else "relative to the outcrop input"
    ax.set_ylabel(f"surface velocity [m/s]\n({rel})")
    ax.set_title(f"Case 2: {inputs.profile.name} column, {inputs.motion.name} "
                 f"(PGA {inputs.motion.pga_g:.3g} g), {inputs.profile.base.type} base — "
                 f"eta = {res['eta']:.3e}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax2.plot(inputs.motion.t, inputs.motion.acc, color="tab:gray", lw=0.6)
    ax2.set_ylabel("input a [m/s²]")
    ax2.set_xlabel("t [s]")
    ax2.set_xlim(0, inputs.t_end)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png)
    plt.close(fig)
    return png


# ------------------------------------------------------------------------------------ CLI
#: the flags' help (everything else about a flag comes from its SoilColumnConfig field)
HELP = {"method": "sph or cspm", "kh": "support radius / dp (h = kh dp / 2)",
        "dp": "particle spacing [m]; must divide H",
        "t_end": "end time [s] (default: whole record)", "cfl": "time step / (dp / Vs_max)",
        "frame_times": "comma-separated snapshot times [s] (default 0, T/4, T/2, 3T/4, T)",
        "probe_dt": "probe sampling interval [s] (default: the record's)",
        "profile": "soil profile TOML (default: the paper's)",
        "motion": "ground-motion file (default: NIS090, Kobe 1995)",
        "motion_format": "auto, at2, smc, knet, jma, two-column, one-column",
        "motion_units": "g, gal or m/s2 (files that do not say)",
        "motion_dt": "sampling step [s] (one-column)",
        "pga": "scale the record to this PGA [g]",
        "input": "within (motion of the base itself) or outcrop (elastic base only)"}


def parser() -> argparse.ArgumentParser:
    from ..runner import add_config_arg, add_field_flags
    p = argparse.ArgumentParser(
        prog="soil_column_1d", description=__doc__.splitlines()[0] + " Default: the paper's "
        "two-layer 20 m column on a rigid base under the Kobe 1995 Nishi-Akashi NIS090 record, "
        "unscaled (PGA 0.503 g), whole record (40.96 s).")
    add_field_flags(p, SoilColumnConfig, help=HELP, skip=("viscosity_alpha",))
    p.add_argument("--viscosity", default="auto",
                   help="artificial viscosity alpha (nu = alpha c h; 0 = off); 'auto' (default): "
                        "the least alpha of a ladder for which the eigenvalues of this column's "
                        "operator show no growing mode")
    add_config_arg(p)
    add_backend_args(p, "renders/soil_column_1d")
    return p


def _parse_viscosity(text):
    if text is None or str(text).strip().lower() == "auto":
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--viscosity must be 'auto' or a number, got {text!r}") from None


def _parse_times(text):
    if text is None:
        return None
    try:
        return tuple(float(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ConfigError(f"--frame-times must be comma-separated numbers, got {text!r}") from None


def _main(argv=None):
    from ..runner import scene_command
    # flags whose dest is not their field's name; every other dest is a field name
    flags = {"viscosity": ("viscosity_alpha", _parse_viscosity),
             "frame_times": ("frame_times", _parse_times)}
    res, cfg, opts, resume, code = scene_command(parser(), argv, SoilColumnConfig, SCENE, run,
                                                 flags)
    if code is not None:
        return code
    ps = res["n_particles"] * res["steps_run"] / max(res["wall_s"], 1e-9)
    print(f"{SCENE}: {res['n_particles']} particles, {res['n_steps']} steps of dt={res['dt']:.4g} s "
          f"to t={res['inputs'].t_end:g} s; compile {res['compile_s']:.2f} s, run "
          f"{res['wall_s']:.2f} s ({ps:.3g} particle-steps/s"
          + (f", resumed at step {res['n_steps'] - res['steps_run']})" if resume else ")"))
    v = res["viscosity"]
    gr = "" if v["max_growth_rate"] is None else f", max Re(lambda) {v['max_growth_rate']:.3g} 1/s"
    print(f"artificial viscosity alpha = {res['viscosity_alpha']:g} ({v['source']}{gr})")
    print(f"eta (eq. 3.5, surface velocity vs FEM) = {res['eta']:.4e} (vs the exact "
          f"frequency-domain solution {res['eta_exact']:.4e}); peak |v| {res['vmax']:.4g} "
          f"m/s (FEM surface {res['fem_peak_v']:.4g} m/s)")
    print(f"wrote {res['path']} and {res['png']}")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
