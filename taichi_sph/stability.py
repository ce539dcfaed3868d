"""Slope stability from the SPH run itself: factor of safety by strength reduction and the
pseudo-static yield acceleration, each bracketed by bisection, beside the limit-equilibrium
reference (:mod:`taichi_sph.reference.limit_equilibrium`, which never imports the SPH code).

Strength reduction: the peak strength is divided by F (c / F, tan(phi) / F; no softening, as
the classical method), applied from the geostatic start under gravity alone with strong damping
(``settle_damping``), for ``t_end`` seconds.

Yield acceleration: the peak strength, ``t_settle`` s of gravity, then a horizontal body force
k g toward downslope (the slope faces -x: a base acceleration of +k g in the solver's moving
frame), ramped over ``ramp`` s and held; k_y is the smallest k at which the slope fails. The
sides are rollers (``sides = "roller"``, the default: horizontal displacement held at the
base's, the standard fixities of a pseudo-static finite-element analysis, and the limit-
equilibrium analysis's held surroundings) or free-field columns (``"free-field"``,
:mod:`taichi_sph.free_field`, taking over from the rollers when the ramp starts). Under a
horizontal body force the level ground far from the slope is in simple shear, its horizontal
displacement growing with height, which rollers forbid: the ground pulls on the roller column
of the side the slope faces away from, yields in extension at its top, and at fine spacings
creeps on through the hold (measured on the paper's slope at dp 0.25 m, k = 0.25 g: the body's
RMS displacement grew by a quarter over the hold, the plastic strain growing within 4 m of
that side, and the criterion read it as failure). Free-field columns let the far field shear
(the creep is gone: the body's RMS displacement constant to 1e-6 m over the same hold), but
they stay elastic and hold the at-rest traction, so once the far field yields (from about
0.36 g at the base of the paper's slope, K0 state) the side particles slip past them. Neither
is the limit-equilibrium picture (the ground around the sliding mass rigid); benchmarks/
README.md, "The sides under the body force", has k_y with both. Strength reduction keeps the
rollers: under gravity alone the far field has no lateral strain, which rollers hold exactly.

The free surface (both analyses): the boundary capture's particles keep their stress
(``capture_stress = "kept"``, :data:`CAPTURE_STRESS`, unless the configuration names it), where
the main job's default makes them stress-free (``"zero"``, the paper's). A stress-free surface
particle is held only by its neighbours' stress, so the skin of a face flatter than about 50 deg
(every particle there a captured lattice corner) slides down it under gravity whatever the
strength: on models/cut_slope.toml at F = 1 the skin moves 0.3 m in 8 s at dp 1 m with the
cohesion as shipped and 0.28 m with three times it, and the criterion reads it as failure at
every F (benchmarks/capture_skin.py). With the stress kept the same face stands to 1 mm, and on
the paper's slope the factor of safety and k_y come closer to limit equilibrium (benchmarks/
README.md, "The face's skin under the capture").

The kinematics (both analyses): small deformation (``kinematics = "small"``,
:data:`KINEMATICS`, unless the configuration names it): the particles stay at their starting
positions and integrate their displacements, so the kernels, the neighbours and the captured
surface are those of the starting geometry, as in strength reduction by finite elements or
differences (Griffiths & Lane 1999; Dawson, Roth & Drescher 1999), where a mechanism that forms
goes on moving. With the particles moving (``"large"``, the main job's) a slide that forms
changes the geometry it stands on and may stop: on the shipped examples the cut's slide at
F = 2.6 and the embankment's spreading from F = 1.3 slow down within the 8 s window, which the
criterion reads as standing, so the bisection had no answer (benchmarks/README.md, "The
shipped examples under strength reduction").

The criterion (the same for both): the slope *fails* when it keeps moving: when the body's RMS
displacement D(t) = sqrt(mean_i |u_i|^2) grows over the second half of the window by at least
what it reached in the first quarter (``motion_ratio`` = (D(T) - D(T/2)) / D(T/4) >= 1). A slope
that stands settles early (elastically and by the first yielding) and then comes to rest, so the
ratio goes to 0 (measured 0.07-0.2 well inside the critical strength, rising toward 1 as the
creep near it slows down less); steady sliding gives 2 (any rate), and a slide that slows as its geometry changes
stays near 1.3 (measured). The ratio has no displacement, speed or time in it, so it is not
tuned to one slope's size; 1 sits between the two behaviours. A ratio of successive increments
(convergent or not) was tried first: it calls a large slide that decelerates under the damping
"standing" (crest 0.97 m at F = 2.2). Increments below ``NOISE_FLOOR`` times the domain length
(the round-off of the positions) count as no motion. The RMS over the whole body is used because
a surface particle that ravels off the crest and stops would otherwise decide. The measured ratio
is written beside each run (``fos.json``, ``yield_acc.json``), so a reader sees how clear each
decision was.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from .errors import ConfigError

#: increments of the RMS displacement below this fraction of the domain length are no motion
NOISE_FLOOR = 1e-6

#: the sides of a pseudo-static run (see the module's docstring)
SIDES = ("roller", "free-field")

#: a captured surface particle's stress in both analyses (SlopeConfig.capture_stress; see the
#: module's docstring), unless the configuration names it
CAPTURE_STRESS = "kept"

#: the kinematics of both analyses (SlopeConfig.kinematics; see the module's docstring), unless
#: the configuration names it
KINEMATICS = "small"

#: the analyses' own settings, each applied unless the configuration names the field
ANALYSIS = {"capture_stress": CAPTURE_STRESS, "kinematics": KINEMATICS}


def motion_ratio(t, u, floor=0.0):
    """(u(T) - u(T/2)) / (u(T/4) - u(0)) of a displacement history over the window [0, T]
    (times from its start): 0 when the growth is below ``floor``, inf when only the first
    quarter's is."""
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    T0, T1 = t[0], t[-1]
    a, b, c = np.interp([T0 + 0.25 * (T1 - T0), T0 + 0.5 * (T1 - T0), T1], t, u)
    early, late = abs(a - u[0]), abs(c - b)
    if late <= floor:
        return 0.0
    return math.inf if early <= floor else late / early


def fails(t, u, floor=0.0) -> tuple[bool, float]:
    """(the slope fails, the motion ratio): it fails when the ratio is >= 1."""
    r = motion_ratio(t, u, floor)
    return r >= 1.0, r


def reduced(cfg, F: float):
    """The slope's config with its peak strength divided by F and no softening."""
    phi = math.degrees(math.atan(math.tan(math.radians(cfg.phi)) / F))
    psi = None if cfg.dilation is None else min(cfg.dilation, phi)
    return dataclasses.replace(cfg, cohesion=cfg.cohesion / F, phi=phi, softening="none",
                               cohesion_residual=cfg.cohesion / F, phi_residual=phi,
                               dilation=psi)


def lem_section(cfg):
    """The slope's limit-equilibrium section (peak strength)."""
    from .reference import limit_equilibrium as lem
    return lem.homogeneous_slope(length=cfg.length, foundation_height=cfg.foundation_height,
                                 toe_x=cfg.toe_x, face_angle_deg=cfg.face_angle,
                                 slope_height=cfg.slope_height, c=cfg.cohesion, phi_deg=cfg.phi,
                                 gamma=cfg.density * cfg.gravity, base_y=0.0)


def _crest_history(res):
    return res["hist"]["t"], np.linalg.norm(res["hist"]["crest_disp"], axis=1)


class _BodyMonitor:
    """The body's RMS displacement sqrt(mean_i |u_i|^2) at each frame: the motion of the
    sliding mass, which a single surface particle ravelling off the crest does not decide.
    ``also``: a callable on_frame(t, snap) called after it (None: none)."""

    def __init__(self, also=None):
        self.t, self.d = [], []
        self.also = also

    def __call__(self, t, snap):
        u = snap["displacement"]
        self.t.append(t)
        self.d.append(float(np.sqrt((u * u).sum(axis=1).mean())))
        if self.also is not None:
            self.also(t, snap)

    def history(self):
        return np.asarray(self.t), np.asarray(self.d)


def _model_case(model, cfg, over, materials):
    """(cfg, structure) of a model file's run with its materials mapped by ``materials``. A
    compliant base stays rigid and free-field sides stay rollers here: the analyses are static
    (gravity, a constant horizontal body force), which dashpots would not resist."""
    from .scenes import model_2d
    m = model.with_materials(materials)
    c = dataclasses.replace(cfg, **over)
    return c, dataclasses.replace(model_2d.structure(m, c), dashpot=None, sides=None)


def run_reduced(cfg, opts, F: float, t_end: float, model=None, on_frame=None):
    """One gravity run at strength reduction F: (failed, ratio, final |u|, t, u). ``model``: a
    model file's structure (every material's peak strength reduced), else the slope of cfg;
    ``on_frame(t, snap)``: called at each frame (e.g. to keep the fields)."""
    from .motion import GroundMotion
    from .scenes.slope_collapse import simulate
    over = dict(t_settle=0.0, t_end=t_end, pga=None, damping=cfg.settle_damping, render=False)
    st = None
    if model is None:
        c = dataclasses.replace(reduced(cfg, F), **over)
    else:
        c, st = _model_case(model, cfg, dict(over, softening="none"), lambda m: m.reduced(F))
    quiet = GroundMotion(acc=np.zeros(int(t_end / 0.01) + 3), dt=0.01, name="none")
    mon = _BodyMonitor(on_frame)
    res = simulate(c, opts, motion=quiet, on_frame=mon, structure=st)
    t, d = mon.history()
    f, r = fails(t, d, NOISE_FLOOR * cfg.length)
    return f, r, float(np.linalg.norm(res["hist"]["crest_disp"][-1])), t, d


def run_pseudo_static(cfg, opts, k: float, ramp: float, hold: float, model=None, downslope=-1,
                      sides="roller", on_frame=None):
    """One run with a horizontal body force k g toward downslope (``downslope`` -1: -x, the
    paper's slope; the base then accelerates by +k g in the solver's frame): (failed, ratio,
    |u|, t, u). ``model``: a model file's structure at its peak strengths. ``sides``:
    ``roller`` or ``free-field`` (columns that shear with the far field, from the ramp's
    start); ``on_frame(t, snap)``: called at each frame."""
    from .motion import GroundMotion
    from .scenes.slope_collapse import simulate, slope_structure
    if sides not in SIDES:
        raise ConfigError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")
    over = dict(t_end=ramp + hold, pga=None, damping=cfg.settle_damping, render=False)
    st = None
    if model is None:
        c = dataclasses.replace(cfg, softening="none", cohesion_residual=cfg.cohesion,
                                phi_residual=cfg.phi, **over)
    else:
        c, st = _model_case(model, cfg, dict(over, softening="none"), lambda m: m.peak())
    if sides == "free-field" and (model is None or model.sides != "mirror"):
        from .free_field import side_columns
        st = slope_structure(c) if st is None else st
        st = dataclasses.replace(st, sides=tuple(side_columns(st.x, c.dp)))
    dt = 0.01
    tt = np.arange(int((ramp + hold) / dt) + 3) * dt
    a0 = -downslope * k * cfg.gravity
    acc = a0 * np.minimum(tt / ramp, 1.0) if ramp > 0 else np.full_like(tt, a0)
    mon = _BodyMonitor(on_frame)
    res = simulate(c, opts, motion=GroundMotion(acc=acc, dt=dt, name=f"k={k:g}"), on_frame=mon,
                   structure=st)
    t, d = mon.history()
    sel = t >= ramp - 1e-9                       # judged over the hold only
    f, r = fails(t[sel], d[sel], NOISE_FLOOR * cfg.length)
    return f, r, float(np.linalg.norm(res["hist"]["crest_disp"][-1])), t, d


def bisect(run, lower: float, upper: float, tol: float, what: str, log=print):
    """Bracket the critical value between a standing ``lower`` and a failing ``upper``
    (``run(x) -> (failed, ratio, u_end, t, u)``), halving until upper - lower <= 2 tol. A trial
    whose slide throws a particle out of the neighbour grid's box (``NeighbourError``) has
    failed: it is recorded as such (``left_domain``, ratio inf, no final |u|) and the bisection
    goes on; a run that diverges (``SimulationDiverged``) stops it."""
    from .errors import NeighbourError
    trials = []

    def probe(x):
        t0 = time.perf_counter()
        try:
            f, r, ue, t, u = run(x)
            note = {}
        except NeighbourError as e:
            f, r, ue, note = True, math.inf, None, dict(left_domain=str(e))
        trials.append(dict(value=x, failed=bool(f), motion_ratio=float(r), crest_u_m=ue,
                           wall_s=round(time.perf_counter() - t0, 2), **note))
        how = "a particle left the domain" if note else \
            f"motion ratio {r:.3g}, crest |u| {ue:.4g} m"
        log(f"  {what} = {x:.4f}: {'fails' if f else 'stands'} ({how}, "
            f"{trials[-1]['wall_s']:.0f} s)")
        return f
    if probe(lower):
        raise ConfigError(f"the {what} bracket does not bracket: the slope already fails at the "
                          f"lower end {what} = {lower:g} (lower it)")
    if not probe(upper):
        raise ConfigError(f"the {what} bracket does not bracket: the slope still stands at the "
                          f"upper end {what} = {upper:g} (raise it)")
    lo, hi = lower, upper
    while hi - lo > 2.0 * tol + 1e-12:
        mid = 0.5 * (lo + hi)
        if probe(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi, trials


def _plot(trials, xlabel, ref, ref_label, png, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tr = sorted(trials, key=lambda d: d["value"])
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=110)
    tr = [d for d in tr if d["crest_u_m"] is not None]     # not those that left the domain
    x = [d["value"] for d in tr]
    y = [max(d["crest_u_m"], 1e-6) for d in tr]
    ax.semilogy(x, y, "k-", lw=0.8)
    for d in tr:
        ax.semilogy(d["value"], max(d["crest_u_m"], 1e-6), "o", color="C3" if d["failed"] else "C0")
    ax.plot([], [], "o", color="C0", label="stands")
    ax.plot([], [], "o", color="C3", label="fails")
    if ref is not None:
        ax.axvline(ref, color="grey", ls="--", label=ref_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("crest |u| at the end of the run [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


def _lem(cfg, model):
    """(limit-equilibrium section, the direction given to its search, downslope direction) of
    the slope of cfg (the search finds its direction itself) or of a model."""
    if model is None:
        return lem_section(cfg), None, -1
    from .scenes import model_2d
    s = model_2d.downslope(model)
    return model_2d.lem_section(model, cfg.gravity), s, s


def with_analysis(cfg, capture_stress, kinematics=None):
    """cfg with ``capture_stress`` and ``kinematics`` (None: cfg's own)."""
    over = {k: v for k, v in (("capture_stress", capture_stress), ("kinematics", kinematics))
            if v is not None}
    return dataclasses.replace(cfg, **over) if over else cfg


def analysis_settings(named):
    """The keyword arguments (capture_stress, kinematics) of the analyses for a configuration
    that names the fields ``named``: ANALYSIS's value for each field it does not name, None
    (the configuration's own) for those it does."""
    return {k: (None if k in named else v) for k, v in ANALYSIS.items()}


def factor_of_safety(cfg, opts, out, lower=1.0, upper=3.0, tol=0.01, t_end=8.0, log=print,
                     model=None, capture_stress=CAPTURE_STRESS, kinematics=KINEMATICS):
    """Strength reduction on ``cfg`` (a SlopeConfig; with ``model``, that model file's structure
    with cfg's numerical settings), with ``capture_stress`` and ``kinematics`` (None: cfg's);
    writes OUT/fos.json and OUT/fos.png."""
    from .reference import limit_equilibrium as lem
    cfg = with_analysis(cfg, capture_stress, kinematics)
    if not (0 < lower < upper):
        raise ConfigError(f"the F bracket must satisfy 0 < lower < upper, got [{lower}, {upper}]")
    _positive_opt("t_end", t_end)
    _positive_opt("tol", tol)
    sec, d, s = _lem(cfg, model)
    bishop = lem.critical_circle(sec, method="bishop", direction=d)
    spencer = lem.critical_circle(sec, method="spencer", direction=d)
    log(f"limit equilibrium: Bishop {bishop['fos']:.3f}, Spencer {spencer['fos']:.3f}")
    t0 = time.perf_counter()
    lo, hi, trials = bisect(lambda F: run_reduced(cfg, opts, F, t_end, model), lower, upper, tol,
                            "F", log)
    fos = 0.5 * (lo + hi)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = dict(fos=fos, lower=lo, upper=hi, criterion=_criterion(f"gravity alone for {t_end:g} s "
               f"with damping {cfg.settle_damping:g} 1/s from the geostatic state"),
               capture_stress=cfg.capture_stress, kinematics=cfg.kinematics,
               lem_fos=bishop["fos"], lem_method="simplified Bishop, circular search",
               lem_spencer_fos=spencer["fos"],
               lem_circle=dict(xc=bishop["xc"], yc=bishop["yc"], R=bishop["R"]),
               dp=cfg.dp, kh=cfg.kh, method=cfg.method, t_end_s=t_end, trials=trials,
               wall_s=round(time.perf_counter() - t0, 1), config=_config(cfg, model))
    (out / "fos.json").write_text(json.dumps(doc, indent=1, default=str))
    _plot(trials, "strength reduction factor F", bishop["fos"], f"Bishop {bishop['fos']:.2f}",
          out / "fos.png", f"Strength reduction, dp = {cfg.dp:g} m: F = {fos:.2f} "
          f"[{lo:.3f}, {hi:.3f}]")
    return doc


def yield_acceleration(cfg, opts, out, lower=0.0, upper=1.0, tol=0.01, ramp=1.0, hold=6.0,
                       log=print, model=None, sides="roller", capture_stress=CAPTURE_STRESS,
                       kinematics=KINEMATICS):
    """Pseudo-static k_y (in g) on ``cfg`` (or ``model``, as :func:`factor_of_safety`) with
    ``sides`` (see :func:`run_pseudo_static`), ``capture_stress`` and ``kinematics`` (None:
    cfg's); writes OUT/yield_acc.json and OUT/yield_acc.png."""
    from .reference import limit_equilibrium as lem
    cfg = with_analysis(cfg, capture_stress, kinematics)
    if not (0 <= lower < upper):
        raise ConfigError(f"the k bracket must satisfy 0 <= lower < upper, got [{lower}, {upper}]")
    _positive_opt("hold", hold)
    _positive_opt("tol", tol)
    if ramp < 0:
        raise ConfigError(f"ramp must be >= 0 s, got {ramp}")
    if sides not in SIDES:
        raise ConfigError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")
    sec, d, s = _lem(cfg, model)
    ky = lem.yield_acceleration(sec, method="bishop", direction=d)
    log(f"limit equilibrium (Bishop): k_y = {ky['ky_g']:.4f} g")
    t0 = time.perf_counter()
    lo, hi, trials = bisect(lambda k: run_pseudo_static(cfg, opts, k, ramp, hold, model, s,
                                                        sides), lower, upper, tol, "k", log)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = dict(ky_g=0.5 * (lo + hi), lower=lo, upper=hi,
               criterion=_criterion(f"{cfg.t_settle:g} s of gravity, then k g toward downslope "
                                    f"ramped over {ramp:g} s and held {hold:g} s (judged over the "
                                    f"hold), damping {cfg.settle_damping:g} 1/s, {sides} "
                                    f"sides"),
               sides=sides, capture_stress=cfg.capture_stress, kinematics=cfg.kinematics,
               lem_ky_g=ky["ky_g"], lem_method="simplified Bishop, circular search",
               dp=cfg.dp, kh=cfg.kh, method=cfg.method, trials=trials,
               wall_s=round(time.perf_counter() - t0, 1), config=_config(cfg, model))
    (out / "yield_acc.json").write_text(json.dumps(doc, indent=1, default=str))
    _plot(trials, "horizontal pseudo-static coefficient k [g]", ky["ky_g"],
          f"Bishop k_y {ky['ky_g']:.3f} g", out / "yield_acc.png",
          f"Yield acceleration, dp = {cfg.dp:g} m: k_y = {doc['ky_g']:.3f} g [{lo:.3f}, {hi:.3f}]")
    return doc


def _config(cfg, model):
    if model is None:
        return cfg.to_dict()
    from .scenes.model_2d import model_dict
    return dict(model=model_dict(model), numerics=cfg.to_dict())


def _criterion(setup):
    return (f"fails when the body's RMS displacement grows over the second half of the window by "
            f"at least what it reached in the first quarter (motion ratio >= 1: it keeps moving); "
            f"{setup}")


def _positive_opt(name, v):
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ConfigError(f"{name} must be a positive number, got {v!r}")


# ---------------------------------------------------------------- command line

def _kind_args(p, kind):
    g = p.add_argument_group(kind)
    if kind == "fos":
        g.add_argument("--lower", type=float, default=1.0, help="F bracket: the slope stands here")
        g.add_argument("--upper", type=float, default=3.0, help="F bracket: the slope fails here")
        g.add_argument("--window", type=float, default=8.0, help="gravity run per F [s]")
    else:
        g.add_argument("--lower", type=float, default=0.0, help="k bracket [g]: stands here")
        g.add_argument("--upper", type=float, default=1.0, help="k bracket [g]: fails here")
        g.add_argument("--ramp", type=float, default=1.0, help="ramp of the body force [s]")
        g.add_argument("--hold", type=float, default=6.0, help="hold of the body force [s]")
        g.add_argument("--sides", default="roller", choices=SIDES,
                       help="the sides under the body force: roller (the default: held at the "
                            "base's displacement) or free-field (columns shearing with the far "
                            "field)")
    g.add_argument("--tol", type=float, default=0.01, help="half-width of the final bracket")


def _cli(kind, argv):
    """``taichi-sph fos|yield-acc slope_collapse|MODEL.toml [flags] [--lower L --upper U ...]``."""
    from . import backend as _backend
    from .config import RunOptions, SlopeConfig
    from .runner import config_from_args, given_dests, read_config_file
    from .scenes import slope_collapse as sc
    if not argv or argv[0].startswith("-"):
        raise ConfigError(f"usage: taichi-sph {kind} slope_collapse|MODEL.toml [flags] "
                          f"[--lower L] [--upper U] [--tol T]")
    name = kind.replace("-", "_")
    model = None
    if argv[0].endswith(".toml"):
        from . import model as mdl
        from .scenes import model_2d
        p = model_2d.parser(f"taichi-sph {kind} MODEL.toml")
        _kind_args(p, kind)
        a = p.parse_args(argv)
        model = mdl.load(a.model)
        if a.dp is not None:
            _positive_opt("--dp", a.dp)
            model = dataclasses.replace(model, dp=a.dp)
            mdl.check_geometry(model)
        cfg = model.slope_config()
        named = set(dict(model.numerics))
        out = a.out if a.out != "renders/<model name>" else f"renders/{model.name}/{name}"
        opts = RunOptions(arch=a.arch, threads=a.threads, precision=a.precision or "f32", out=out,
                          progress=False)
    elif argv[0] == "slope_collapse":
        p = sc.parser()
        p.prog = f"taichi-sph {kind} slope_collapse"
        _kind_args(p, kind)
        argv = list(argv[1:])
        if not any(x == "--out" or x.startswith("--out=") for x in argv):
            argv += ["--out", f"renders/{name}"]
        cfg, opts, a = config_from_args(p, argv, SlopeConfig, sc.FLAGS,
                                        ignore=("lower", "upper", "window", "ramp", "hold", "tol",
                                                "sides"))
        opts = dataclasses.replace(opts, progress=False)
        named = set(given_dests(p, argv)) | (
            set(read_config_file(a.config, SlopeConfig)[0]) if a.config is not None else set())
    else:
        raise ConfigError(f"{kind} works on the slope_collapse scene or a model file (.toml), "
                          f"got {argv[0]!r}")
    _backend.init(opts.arch, opts.threads, opts.precision)
    if kind == "fos":
        doc = factor_of_safety(cfg, opts, opts.out, a.lower, a.upper, a.tol, a.window, model=model,
                               **analysis_settings(named))
        print(f"FoS (strength reduction, dp {cfg.dp:g} m) = {doc['fos']:.3f} in "
              f"[{doc['lower']:.3f}, {doc['upper']:.3f}]; limit equilibrium (Bishop) "
              f"{doc['lem_fos']:.3f}; wrote {Path(opts.out) / 'fos.json'}")
    else:
        doc = yield_acceleration(cfg, opts, opts.out, a.lower, a.upper, a.tol, a.ramp, a.hold,
                                 model=model, sides=a.sides, **analysis_settings(named))
        print(f"k_y (pseudo-static, dp {cfg.dp:g} m) = {doc['ky_g']:.3f} g in "
              f"[{doc['lower']:.3f}, {doc['upper']:.3f}]; limit equilibrium (Bishop) "
              f"{doc['lem_ky_g']:.3f} g; wrote {Path(opts.out) / 'yield_acc.json'}")
    return 0


def fos_main(argv):
    return _cli("fos", argv)


def yield_acc_main(argv):
    return _cli("yield-acc", argv)
