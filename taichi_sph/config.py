"""Validated, frozen scene configurations.

Every value a user can set is a dataclass field with its unit in the docstring. Construction
validates; an invalid value raises :class:`ConfigError` naming the field. ``from_dict`` rejects
unknown keys (with the closest valid name) so a typo is never silently ignored.
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers

from .errors import ConfigError

ARCHS = ("cpu", "cuda", "vulkan", "metal", "opengl", "gpu")
PRECISIONS = ("f32", "f64")
METHODS = ("sph", "cspm")
#: what a captured boundary particle's stress is (taichi_sph/capture.py)
CAPTURE_STRESSES = ("zero", "kept")
#: a Lagrangian solid's kinematics: the particles move (large deformation) or stay at their
#: starting positions (small deformation)
KINEMATICS = ("large", "small")
#: how the motion enters a ground on a soil profile: the base's own, or a rock outcrop's
INPUTS = ("within", "outcrop")


def _real(name, value, what="a number") -> float:
    """``value`` as a finite float, or ConfigError naming the field (bools, text, complex,
    NaN, inf and integers too large for a float are refused)."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise ConfigError(f"{name} must be {what}, got {value!r}")
    try:
        v = float(value)
    except OverflowError:
        raise ConfigError(f"{name} must be {what}, got an integer too large for a float "
                          f"({len(str(abs(value)))} digits)") from None
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be {what}, got {value!r}")
    return v


def _positive(name, value):
    if _real(name, value, "a positive number") <= 0:
        raise ConfigError(f"{name} must be a positive number, got {value!r}")


def _nonneg(name, value):
    if _real(name, value, "a non-negative number") < 0:
        raise ConfigError(f"{name} must be a non-negative number, got {value!r}")


def _in_range(name, value, lo, hi, lo_open=False, hi_open=False):
    lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
    v = _real(name, value, f"a number in {lb}{lo}, {hi}{rb}")
    bad = v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi)
    if bad:
        raise ConfigError(f"{name} must be in {lb}{lo}, {hi}{rb}, got {value!r}")


def _choice(name, value, choices):
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(map(str, choices))}, got {value!r}")


def _flag(name, value):
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}")


def _count(name, value, lo=1):
    if not isinstance(value, int) or isinstance(value, bool) or value < lo:
        raise ConfigError(f"{name} must be an integer >= {lo}, got {value!r}")


def _optional_positive(name, value):
    if value is not None:
        _positive(name, value)


def _optional_text(name, value):
    if value is not None and not isinstance(value, str):
        raise ConfigError(f"{name} must be text (a file path or name) or absent, got {value!r}")


def _divides(name, length, dp, at_least=2, unit="intervals"):
    """dp divides ``length`` into a whole number (>= at_least) of ``unit``."""
    k = length / dp
    if not math.isfinite(k) or k > 1e9:
        raise ConfigError(f"dp={dp} against {name}={length} gives {k:.3g} {unit}; too many")
    if abs(k - round(k)) > 1e-6 or round(k) < at_least:
        raise ConfigError(f"dp={dp} must divide {name}={length} into at least {at_least} {unit}")


def _times(name, values, t_end):
    """A sequence of finite times in [0, t_end] (t_end None: no upper bound), as floats."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ConfigError(f"{name} must be a list of times [s], got {values!r}")
    out = []
    for v in values:
        t = _real(name, v, "a list of finite times [s]")
        if t < 0 or (t_end is not None and t > t_end + 1e-12):
            raise ConfigError(f"{name}: {t} is outside [0, t_end={t_end}]")
        out.append(t)
    return tuple(out)


def _motion_fields(cfg):
    """The motion file, format, units and dt fields shared by the shaken scenes."""
    from .motion import FORMATS, canonical_units
    _optional_text("motion", cfg.motion)
    _choice("motion_format", cfg.motion_format, ("auto",) + tuple(FORMATS))
    if cfg.motion_units is not None:
        if not isinstance(cfg.motion_units, str):
            raise ConfigError(f"motion_units must be g, gal or m/s2, got {cfg.motion_units!r}")
        canonical_units(cfg.motion_units)          # raises ConfigError naming the units
    _optional_positive("motion_dt", cfg.motion_dt)


class _Config:
    """Mixin: dict round trip and unknown-key rejection."""

    @classmethod
    def from_dict(cls, d: dict, source: str = "config"):
        if not isinstance(d, dict):
            raise ConfigError(f"{source}: a config must be a table (dict) of field = value, "
                              f"got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        for k in d:
            if not isinstance(k, str) or k not in names:
                close = difflib.get_close_matches(k, names, n=1) if isinstance(k, str) else []
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(f"{source}: unknown key {k!r}{hint}")
        try:
            return cls(**d)
        except ConfigError as e:
            raise ConfigError(f"{source}: {e}") from None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, default=str)


@dataclasses.dataclass(frozen=True)
class RunOptions(_Config):
    """Backend and output options common to every scene.

    arch: Taichi backend; threads: CPU threads (None = all); precision: f32 or f64;
    out: output folder; progress: show a progress bar.
    """
    arch: str = "cpu"
    threads: int | None = None
    precision: str = "f64"
    out: str = "renders"
    progress: bool = True

    def __post_init__(self):
        _choice("arch", self.arch, ARCHS)
        _choice("precision", self.precision, PRECISIONS)
        if self.threads is not None:
            _count("threads", self.threads)
        _optional_text("out", self.out)
        if self.out is None:
            raise ConfigError("out must be a folder path")
        _flag("progress", self.progress)


@dataclasses.dataclass(frozen=True)
class WaveBarConfig(_Config):
    """The paper's Case 1: a 1D elastic bar, left end fixed, stress sigma(t) on the right end.

    method: sph or cspm; dp: particle spacing [m]; kh: support radius / dp (h = kh dp / 2);
    length [m]; youngs_modulus E [Pa]; density [kg/m^3]; load: step or ramp;
    sigma0: load amplitude [Pa]; ramp_time [s]; t_end [s]; frame_times [s];
    cfl: time step over dp / c; viscosity_alpha: artificial viscosity nu = alpha c h (0 = off);
    probe_dt: probe sampling interval [s].
    """
    method: str = "cspm"
    dp: float = 0.02
    kh: float = 2.0
    length: float = 4.0
    youngs_modulus: float = 100.0
    density: float = 1000.0
    load: str = "ramp"
    sigma0: float = 1.0
    ramp_time: float = 2.0
    t_end: float = 20.0
    frame_times: tuple = (10.0, 20.0)
    cfl: float = 0.5
    viscosity_alpha: float = 0.05
    probe_dt: float = 0.05

    def __post_init__(self):
        _choice("method", self.method, METHODS)
        _positive("dp", self.dp)
        _in_range("kh", self.kh, 1.0, 4.0)
        _positive("length", self.length)
        _positive("youngs_modulus", self.youngs_modulus)
        _positive("density", self.density)
        _choice("load", self.load, ("step", "ramp"))
        _real("sigma0", self.sigma0, "a finite number")
        _positive("ramp_time", self.ramp_time)
        _positive("t_end", self.t_end)
        _in_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        _nonneg("viscosity_alpha", self.viscosity_alpha)
        _positive("probe_dt", self.probe_dt)
        object.__setattr__(self, "frame_times", _times("frame_times", self.frame_times, self.t_end))
        _divides("length", self.length, self.dp)

    @property
    def wave_speed(self) -> float:
        return math.sqrt(self.youngs_modulus / self.density)

    @property
    def n_particles(self) -> int:
        return int(round(self.length / self.dp)) + 1


@dataclasses.dataclass(frozen=True)
class Ground2DConfig(_Config):
    """The paper's Case 3: a 20 m x 10 m plane-strain ground shaken at its base.

    method: sph or cspm; dp [m]; kh: support radius / dp (the paper's "kh = 1.25 dp" is read as
    h = 1.25 dp, i.e. kh = 2.5: see the docs); width, height [m]; vs [m/s]; density [kg/m^3];
    nu: Poisson's ratio; material: elastic or mohr-coulomb; phi [deg]; cohesion [Pa];
    damping: viscous damping c [1/s] (the paper's 0.2); gravity [m/s^2]; motion: a motion file
    (None = the packaged Kobe Nishi-Akashi record); motion_format, motion_units, motion_dt as for
    the soil column; pga: scale the motion to this PGA [g] (None = as recorded); t_end [s]
    (None = the whole record); cfl: dt over dp / Vp; frame_dt: frame interval [s];
    viscosity_alpha, viscosity_beta: Monaghan artificial viscosity (0 = off); geostatic: start
    from the geostatic stress (sigma_h = K0 sigma_v, K0 = nu / (1 - nu)). balance (with geostatic):
    "on" adds to every particle the constant force that makes that stress an exact discrete
    equilibrium with gravity (round-off with CSPM, up to 0.5 g on SPH's surface row; the run
    reports its largest value as ``balance_max_g``), "off" adds none, so the at-rest state is the
    discretisation's own.
    boundary: ``mirror`` (default: antisymmetric image particles beyond the roller sides, so the
    side columns have a full kernel support) or ``paper`` (truncated supports, the values
    assigned on the boundary particles only); momentum: ``difference`` (the paper's eq. 2.10
    applied to the stress), ``symmetric`` (the energy-dual form, stable with truncated supports)
    or ``auto`` (difference with mirror, symmetric with paper); laplacian_alpha: Laplacian
    viscosity nu = alpha c h (None: 0 with the dispersion correction, else 0.01 with mirror and 0
    with paper); dispersion: ``compact`` (the compact-stencil correction of the difference
    form's dispersion, ``solid2d.Solid2D._setup_dispersion``; CSPM with the difference form
    only), ``none``, or ``auto`` (compact where it applies: CSPM with the difference form);
    hyper_alpha: the weight of its velocity twin, a viscosity acting on the grid-scale modes
    only (None: 0.02 with the correction); dispersion_plastic: the correction's stiffness term
    on yielded particles too, ``on``, ``off`` or ``auto`` (on where kh > 2.6, where the yielded
    zone is unstable without it; off otherwise, since there it resists localisation).
    profile: a soil-profile TOML (the soil column's format) for a horizontally layered ground:
    its layers (top down) replace height, vs, density and nu, its ``[base]`` is rigid or
    elastic; input: ``within`` (the motion is the base's own: a rigid base) or ``outcrop``
    (the motion of a rock outcrop, entering through the Lysmer-Kuhlemeyer dashpots of the
    profile's elastic base; see ``taichi_sph.compliant_base``).
    sides (with boundary ``paper``): ``roller`` (the side columns' vertical velocity held, the
    paper's choice) or ``free-field`` (each side column coupled to a 1D free-field column of the
    same layers on the same base, ``taichi_sph.free_field``). With boundary ``paper`` the run
    also records probes ``L`` and ``R`` on the surface 2 m inside each side.
    """
    method: str = "cspm"
    dp: float = 0.5
    kh: float = 2.5
    width: float = 20.0
    height: float = 10.0
    vs: float = 100.0
    density: float = 1900.0
    nu: float = 0.40
    material: str = "mohr-coulomb"
    phi: float = 30.0
    cohesion: float = 120e3
    damping: float = 0.2
    gravity: float = 9.80665
    motion: str | None = None
    motion_format: str = "auto"
    motion_units: str | None = None
    motion_dt: float | None = None
    pga: float | None = None
    t_end: float | None = None
    cfl: float = 0.3
    frame_dt: float = 1.0
    viscosity_alpha: float = 0.0
    viscosity_beta: float = 0.0
    geostatic: bool = True
    balance: str = "on"
    boundary: str = "mirror"
    momentum: str = "auto"
    laplacian_alpha: float | None = None
    dispersion: str = "auto"
    hyper_alpha: float | None = None
    dispersion_plastic: str = "auto"
    profile: str | None = None
    input: str = "within"
    sides: str = "roller"

    def __post_init__(self):
        _choice("method", self.method, METHODS)
        _positive("dp", self.dp)
        _in_range("kh", self.kh, 1.0, 4.0)
        _optional_text("profile", self.profile)
        _choice("input", self.input, INPUTS)
        _choice("sides", self.sides, ("roller", "free-field"))
        if self.sides == "free-field" and self.boundary == "mirror":
            raise ConfigError("sides = 'free-field' needs boundary = 'paper': the mirror "
                              "ground's sides are the images of a laterally repeating ground, "
                              "which is already its own free field")
        if self.input == "outcrop" and self.profile is None:
            raise ConfigError("input = 'outcrop' needs a compliant base: give a profile whose "
                              "[base] is type = 'elastic' (with vs and density); the ground "
                              "without one stands on a rigid base, where the motion is the "
                              "base's own (input = 'within')")
        _choice("boundary", self.boundary, ("mirror", "paper"))
        _choice("momentum", self.momentum, ("auto", "difference", "symmetric"))
        _choice("dispersion", self.dispersion, ("auto", "none", "compact"))
        if self.dispersion == "compact" and (self.momentum == "symmetric" or
                                             (self.momentum == "auto" and self.boundary == "paper")):
            raise ConfigError("dispersion='compact' corrects the difference form: use it with "
                              "momentum='difference' (the default with boundary='mirror')")
        if self.dispersion == "compact" and self.method != "cspm":
            raise ConfigError("dispersion='compact' corrects CSPM's consistent operator: use it "
                              "with method='cspm'")
        if self.hyper_alpha is not None:
            _nonneg("hyper_alpha", self.hyper_alpha)
            if self.hyper_alpha > 0.0 and self.dispersion == "none":
                raise ConfigError("hyper_alpha > 0 needs the dispersion correction "
                                  "(dispersion='compact' or 'auto')")
        if self.laplacian_alpha is not None:
            _nonneg("laplacian_alpha", self.laplacian_alpha)
        for name in ("width", "height", "vs", "density", "frame_dt"):
            _positive(name, getattr(self, name))
        _in_range("nu", self.nu, 0.0, 0.5, hi_open=True)
        _choice("material", self.material, ("elastic", "mohr-coulomb"))
        _in_range("phi", self.phi, 0.0, 89.0)
        _nonneg("cohesion", self.cohesion)
        _nonneg("damping", self.damping)
        _nonneg("gravity", self.gravity)
        _in_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        _nonneg("viscosity_alpha", self.viscosity_alpha)
        _nonneg("viscosity_beta", self.viscosity_beta)
        _optional_positive("pga", self.pga)
        _optional_positive("t_end", self.t_end)
        _motion_fields(self)
        _flag("geostatic", self.geostatic)
        _choice("balance", self.balance, ("on", "off"))
        _choice("dispersion_plastic", self.dispersion_plastic, ("auto", "on", "off"))
        for name, length in (("width", self.width), ("height", self.height)):
            if name == "height" and self.profile is not None:
                continue                    # the profile's depth, checked when it is read
            _divides(name, length, self.dp)


@dataclasses.dataclass(frozen=True)
class SlopeConfig(_Config):
    """The paper's Case 4: an earth slope shaken to collapse (Lagrangian CSPM).

    Geometry (ours, to the paper's numbers; its Figure 13 is not in our copy): foundation
    x in [0, length] m, y in [0, foundation_height]; slope toe at ``toe_x``, face at
    ``face_angle`` deg rising ``slope_height`` m to the crest, plateau to x = length.
    vs_slope, vs_foundation [m/s]; density [kg/m^3]; nu; cohesion, phi [Pa, deg] before yield;
    cohesion_residual, phi_residual: the residual strength; dilation: the dilation angle psi
    [deg] of the plastic flow at peak strength (None, the paper's: associated, psi = phi;
    0: no plastic volume change); dilation_residual: the dilation angle at the residual
    strength, to which it softens with the strength (None, the default: the law's own, 0 for
    the regularised law -- its residual state is the soil's critical state, which flows at
    constant volume -- and the paper's associated psi = phi_residual for ``paper``; see
    :meth:`residual_dilation` and docs/numerics.md "The flow rule"); softening: how the
    strength goes
    from peak to residual: ``nonlocal`` (the default: the regularised law of
    :mod:`taichi_sph.materials.softening`, linear in the over-nonlocal equivalent plastic strain
    averaged over ``softening_length`` [m], residual at ``softening_strain``, over-nonlocal factor
    ``nonlocal_m``), ``paper`` (the paper's Case 4 law: residual on the first yield, no length)
    or ``none`` (no softening: the peak strength throughout);
    damping c [1/s]; pga [g] (the Kobe Nishi-Akashi record scaled to the JMA Kobe PGA 0.82 g by
    default; None = as recorded); arias_window: shake over the 5-95 % Arias window;
    t_settle: gravity settling before shaking [s] (with damping settle_damping [1/s]);
    ky_g: the yield acceleration [g] for the Newmark estimates of summary.json (None: the
    limit-equilibrium reference's, peak strength); t_after: free motion after the shaking [s]; t_end: overrides the shaking duration [s];
    cfl: dt over dp / Vp_max (0.5: stable to 0.9 in our runs, and the crest displacement moves
    by a few per cent between 0.3 and 0.9, less than between neighbouring runs; see
    benchmarks/README.md); frame_dt: HDF5 frame interval [s]; render_dt: video frame interval [s];
    capture_eps: boundary capture threshold (eq. 3.6) on |psi| h relative to its value on a
    straight lattice edge for the kernel in use (``capture_relative``, the default: 0.9 captures
    every straight edge and corner, and no interior row, at kh 2.0-2.9, with a 10 % margin; 0.7
    captures the outer layer of a stair-stepped face too, but stress-free, that layer has no
    strength and a 60 deg face then creeps under gravity at peak strength; see
    ``kernels.edge_psi_h`` and benchmarks/README.md) or on |psi| h itself
    (``capture_relative = false``, the paper's form: its 0.5 is 0.87 of the edge value at kh 2.5
    and 0.99 at kh 2.0); capture_stress: a captured particle's stress, ``zero`` (the paper's)
    or ``kept`` (its own, with plain SPH's gradients there: a weakly traction-free surface that
    keeps the stress along it; see taichi_sph/capture.py); kinematics: ``large`` (the default:
    the particles move, neighbours, kernels and the capture follow them) or ``small`` (the
    particles stay where the run starts and integrate their displacement, the kernels and
    neighbours those of the starting geometry: small-deformation analysis, as strength
    reduction by finite elements or differences is made; see taichi_sph/stability.py);
    viscosity_alpha/beta:
    Monaghan artificial viscosity; art_stress: Gray-Monaghan artificial stress epsilon;
    jaumann: Jaumann stress rate; rebuild_every: neighbour rebuild interval (1 = every step);
    sort_every: steps between re-sorting the particles into cell order for memory locality
    (0 = never, the default: the lattice starts in cell order and the slide moves in blocks, so
    on the default slope sorting costs more than it gains; results are the same up to summation
    order); skin: the Verlet skin of the
    candidate lists as a fraction of the support 2h (the grid is binned again only when a
    particle has moved skin/2; the neighbours, kernels and CSPM matrices are recomputed exactly
    every step either way; 0 = bin every step); pair_lists: keep each step's neighbour
    lists with W and grad W per pair (False, the default: nothing is stored per pair and the
    force sweep evaluates grad W again from the candidates, faster here; they are kept anyway
    where something reads them: art_stress > 0 or rebuild_every > 1).
    """
    method: str = "cspm"
    dp: float = 0.25
    kh: float = 2.5
    length: float = 45.0
    foundation_height: float = 6.0
    toe_x: float = 14.0
    face_angle: float = 60.0
    slope_height: float = 12.0
    vs_slope: float = 200.0
    vs_foundation: float = 400.0
    density: float = 1900.0
    nu: float = 0.35
    cohesion: float = 60e3
    phi: float = 20.0
    cohesion_residual: float = 30e3
    phi_residual: float = 10.0
    dilation: float | None = None
    dilation_residual: float | None = None
    softening: str = "nonlocal"
    softening_length: float = 1.0
    softening_strain: float = 0.1
    nonlocal_m: float = 2.0
    ky_g: float | None = None
    damping: float = 0.2
    gravity: float = 9.80665
    motion: str | None = None
    motion_format: str = "auto"
    motion_units: str | None = None
    motion_dt: float | None = None
    pga: float | None = 0.82
    arias_window: bool = True
    t_settle: float = 1.0
    settle_damping: float = 5.0
    t_after: float = 1.0
    t_end: float | None = None
    cfl: float = 0.5
    frame_dt: float = 0.25
    render_dt: float = 0.05
    capture_eps: float = 0.9
    capture_relative: bool = True
    capture_stress: str = "zero"
    kinematics: str = "large"
    viscosity_alpha: float = 0.1
    viscosity_beta: float = 0.0
    art_stress: float = 0.0
    jaumann: bool = True
    rebuild_every: int = 1
    sort_every: int = 0
    skin: float = 0.2
    pair_lists: bool = False
    field: str = "plastic_strain"
    renderer: str = "pyvista"
    render: bool = True

    def residual_dilation(self) -> float | None:
        """The dilation angle at the residual strength [deg] the material takes (None:
        associated): ``dilation_residual`` where given, else 0 with the regularised law and
        the peak's rule (associated unless ``dilation``) with the paper's."""
        if self.dilation_residual is not None:
            return float(self.dilation_residual)
        return 0.0 if self.softening == "nonlocal" else self.dilation

    def __post_init__(self):
        _choice("method", self.method, METHODS)
        _positive("dp", self.dp)
        _in_range("kh", self.kh, 1.0, 4.0)
        for name in ("length", "foundation_height", "slope_height", "vs_slope", "vs_foundation",
                     "density", "frame_dt", "render_dt"):
            _positive(name, getattr(self, name))
        _in_range("face_angle", self.face_angle, 1.0, 90.0)
        _in_range("nu", self.nu, 0.0, 0.5, hi_open=True)
        for name in ("cohesion", "cohesion_residual", "damping", "settle_damping", "t_settle",
                     "t_after", "viscosity_alpha", "viscosity_beta", "art_stress", "gravity"):
            _nonneg(name, getattr(self, name))
        for name in ("phi", "phi_residual"):
            _in_range(name, getattr(self, name), 0.0, 89.0)
        if self.dilation is not None:
            _in_range("dilation", self.dilation, 0.0, 89.0)
            if self.dilation > self.phi:
                raise ConfigError(f"dilation={self.dilation} must not exceed the friction angle "
                                  f"({self.phi} deg)")
        if self.dilation_residual is not None:
            _in_range("dilation_residual", self.dilation_residual, 0.0, 89.0)
        psi_r = self.residual_dilation()
        if self.softening != "none" and psi_r is not None and psi_r > self.phi_residual:
            what = "dilation_residual" if self.dilation_residual is not None else "dilation"
            raise ConfigError(f"{what}={psi_r} must not exceed the residual friction angle "
                              f"phi_residual ({self.phi_residual} deg)")
        _in_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        _positive("capture_eps", self.capture_eps)
        _choice("capture_stress", self.capture_stress, CAPTURE_STRESSES)
        _choice("kinematics", self.kinematics, KINEMATICS)
        _optional_positive("pga", self.pga)
        _optional_positive("t_end", self.t_end)
        _count("rebuild_every", self.rebuild_every)
        _count("sort_every", self.sort_every, lo=0)
        _nonneg("skin", self.skin)
        _choice("renderer", self.renderer, ("pyvista", "ggui"))
        _motion_fields(self)
        _real("toe_x", self.toe_x)
        _choice("softening", self.softening, ("nonlocal", "paper", "none"))
        _positive("softening_length", self.softening_length)
        _positive("softening_strain", self.softening_strain)
        _in_range("nonlocal_m", self.nonlocal_m, 1.0, 10.0)
        _optional_positive("ky_g", self.ky_g)
        for name in ("arias_window", "jaumann", "render", "pair_lists", "capture_relative"):
            _flag(name, getattr(self, name))
        if not isinstance(self.field, str) or not self.field:
            raise ConfigError(f"field must be the name of a particle field, got {self.field!r}")
        if self.length / self.dp > 1e5 or (self.foundation_height + self.slope_height) / self.dp > 1e5:
            raise ConfigError(f"dp={self.dp} is too small for a {self.length} m slope")
        if not 0 < self.toe_x < self.length:
            raise ConfigError(f"toe_x={self.toe_x} must lie inside (0, length={self.length})")
        crest = self.toe_x + self.slope_height / math.tan(math.radians(self.face_angle))
        if crest >= self.length:
            raise ConfigError(f"the crest (x={crest:.2f} m) falls beyond length={self.length}")

    @property
    def crest_x(self) -> float:
        return self.toe_x + self.slope_height / math.tan(math.radians(self.face_angle))


# ------------------------------------------------------------------- Case 2: the soil column


@dataclasses.dataclass(frozen=True)
class SoilColumnConfig(_Config):
    """The paper's Case 2 (section 3.2, eqs. 3.3-3.4): vertically propagating shear waves in a
    layered soil column.

    method: sph or cspm; dp: particle spacing [m] (must divide the column depth);
    kh: support radius / dp (h = kh dp / 2); t_end: end time [s] (None: the whole record,
    n_samples * dt); cfl: time step over dp / Vs_max; viscosity_alpha: artificial viscosity
    nu = alpha c h (0 = off; None = "auto": the least alpha of
    :data:`taichi_sph.solid1d.VISCOSITY_LADDER` for which the eigenvalues of this run's
    semi-discrete operator show no growing mode);
    profile: soil profile TOML file (None: the packaged default, the paper's two layers on a
    rigid base); motion: ground-motion file (None: the packaged Kobe 1995 Nishi-Akashi NIS090,
    unscaled, PGA 0.503 g); motion_format: ``auto`` or a format of
    :data:`taichi_sph.motion.FORMATS`; motion_units: g, gal or m/s2 for files that do not
    state them; motion_dt: sampling step [s] for one-column files; pga: scale the record to
    this peak ground acceleration [g] (None: as recorded);
    input: ``within`` (the motion is the base's own; the only choice on a rigid base) or
    ``outcrop`` (the motion is the free-field outcrop of an elastic base's half-space);
    probe_dt: probe sampling interval [s] (None: the motion's dt);
    frame_times: snapshot times [s] (None: 0, T/4, T/2, 3T/4, T).
    """
    method: str = "cspm"
    dp: float = 0.1
    kh: float = 2.0
    t_end: float | None = None
    cfl: float = 0.5
    viscosity_alpha: float | None = None
    profile: str | None = None
    motion: str | None = None
    motion_format: str = "auto"
    motion_units: str | None = None
    motion_dt: float | None = None
    pga: float | None = None
    input: str = "within"
    probe_dt: float | None = None
    frame_times: tuple | None = None

    def __post_init__(self):
        _choice("method", self.method, METHODS)
        _positive("dp", self.dp)
        _in_range("kh", self.kh, 1.0, 4.0)
        _optional_positive("t_end", self.t_end)
        _in_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        if self.viscosity_alpha is not None:
            _nonneg("viscosity_alpha", self.viscosity_alpha)
        _optional_text("profile", self.profile)
        _motion_fields(self)
        _optional_positive("pga", self.pga)
        _choice("input", self.input, INPUTS)
        _optional_positive("probe_dt", self.probe_dt)
        if self.frame_times is not None:
            object.__setattr__(self, "frame_times",
                               _times("frame_times", self.frame_times, self.t_end))

    @property
    def h(self) -> float:
        return 0.5 * self.kh * self.dp


# ------------------------------------------------------------ the granular column collapse
#: The granular column's default viscosity [m^2/s] (see GranularCollapseConfig)
DEFAULT_GRANULAR_NU = 5e-4


@dataclasses.dataclass(frozen=True)
class GranularCollapseConfig(_Config):
    """Cohesionless granular column collapse (Bui, Fukagawa, Sako & Ohno 2008, the aluminium-bar
    test), plane strain, Lagrangian CSPM with the Jaumann rate and Mohr-Coulomb plasticity.

    Geometry: a column x in [0, width], y in [0, height] [m] on a rough floor (``floor_rows``
    rows of fixed particles below y = 0, from the wall to x = ``floor_length``) against a rigid
    wall on the LEFT (``wall_cols`` columns of fixed particles at x < 0, up to
    ``wall_height``); the right face (x = width) is the released gate, so the column flows
    towards +x. Particles are cell-centred: the column holds (width / dp) x (height / dp).

    Material: density [kg/m^3]; youngs_modulus E [Pa]; nu; phi: friction angle [deg];
    cohesion c [Pa] (0: cohesionless); dilation psi [deg] (0: non-associated, no dilation, as
    in Bui et al.); k0: the initial earth-pressure coefficient sigma_h / sigma_v (None: Jaky's
    1 - sin phi, which lies inside the yield surface; nu / (1 - nu) = 0.43 would be outside
    it for phi = 19.8 deg, whose active coefficient is 0.49).

    Viscosity: viscosity_nu [m^2/s]: a Newtonian viscosity of the flowing grains, fixed in
    physical units so that it does not vanish as dp is refined: Monaghan's pair term on
    approaching and separating pairs alike with alpha = 8 nu / (Vp h) (2D: nu = alpha Vp h / 8).
    The default (both it and viscosity_alpha None) is 5e-4 m^2/s: the rate-dependent part of
    the mu(I) rheology linearised, eta = (delta mu / I0) d sqrt(rho p), with Jop, Forterre &
    Pouliquen's (2006) delta mu / I0 = 0.93, grains d = 1-1.5 mm and the pressure of a 1-2 cm
    flowing layer, gives nu = eta / rho = 3-6e-4 m^2/s. viscosity_alpha instead: the numerical
    viscosity relative to h (Monaghan's alpha, 0.1 typical; it vanishes with h, and the
    run-out then grows with every refinement), approaching pairs only unless
    viscosity_receding; give one of the two, not both. viscosity_beta: Monaghan's beta.

    Numerics: method sph or cspm; dp [m]; kh: support radius / dp (h = kh dp / 2); cfl: dt over
    dp / Vp; art_stress:
    Gray-Monaghan artificial stress epsilon (0 = off); damping: viscous damping c [1/s]
    (0 = none: the column must stop by friction alone); capture: make the captured free-surface
    particles stress-free (eqs. 3.6-3.7) with threshold capture_eps on |psi| h (off by default:
    the symmetric momentum form is traction-free at a free surface by itself, and a thin layer of
    stress-free particles has nothing to hold it on the floor); repulsion: strength of
    Monaghan's (1994) boundary force against penetrating the floor and wall, D = repulsion g H0
    (0 = off; its range is dp); base_friction: the Coulomb friction angle [deg] of the floor and
    wall contact (None: phi, a rough floor; 0: off, the contact then resists sliding only
    through the stress of the particle on it); open_packing: grains that a cohesionless
    return has spread apart at zero stress stay stress-free until compaction has taken the
    spreading back (``Solid2D(open_packing=True)``; c = 0 only; off by default: the spreading
    is integrated from the SPH velocity divergence, which next to the floor and at dp = 1 cm
    leaves particles in contact counted open); gravity [m/s^2].

    Run: t_end [s]; frame_dt: HDF5 frame interval [s]; energy_dt: kinetic-energy sampling
    interval [s]; rest_ratio: "at rest" when the kinetic energy is below rest_ratio times the
    potential-energy drop so far; stop_at_rest: end the run once at rest for ``rest_hold``
    seconds (after t >= ``rest_min_t``); png: draw the final deposit.
    """
    method: str = "cspm"
    dp: float = 0.005
    kh: float = 2.5
    width: float = 0.2
    height: float = 0.1
    floor_length: float = 0.6
    floor_rows: int = 3
    wall_cols: int = 3
    wall_height: float = 0.15
    density: float = 2650.0
    youngs_modulus: float = 0.84e6
    nu: float = 0.3
    phi: float = 19.8
    cohesion: float = 0.0
    dilation: float = 0.0
    k0: float | None = None
    cfl: float = 0.3
    viscosity_alpha: float | None = None
    viscosity_nu: float | None = None
    viscosity_beta: float = 0.0
    viscosity_receding: bool = False
    art_stress: float = 0.0
    damping: float = 0.0
    capture: bool = False
    repulsion: float = 2.0
    base_friction: float | None = None
    capture_eps: float = 0.5
    open_packing: bool = False
    gravity: float = 9.80665
    t_end: float = 1.0
    frame_dt: float = 0.05
    energy_dt: float = 0.002
    rest_ratio: float = 1e-4
    stop_at_rest: bool = False
    rest_hold: float = 0.05
    rest_min_t: float = 0.2
    png: bool = True

    def __post_init__(self):
        _choice("method", self.method, METHODS)
        _positive("dp", self.dp)
        _in_range("kh", self.kh, 1.0, 4.0)
        for name in ("width", "height", "floor_length", "wall_height", "density",
                     "youngs_modulus", "t_end", "frame_dt", "energy_dt", "rest_ratio"):
            _positive(name, getattr(self, name))
        for name in ("floor_rows", "wall_cols"):
            _count(name, getattr(self, name))
        _in_range("nu", self.nu, 0.0, 0.5, hi_open=True)
        _in_range("phi", self.phi, 0.0, 89.0)
        _nonneg("cohesion", self.cohesion)
        if self.cohesion == 0 and self.phi == 0:
            raise ConfigError("cohesion and phi cannot both be zero (no shear strength)")
        _in_range("dilation", self.dilation, 0.0, 89.0)
        if self.base_friction is not None:
            _in_range("base_friction", self.base_friction, 0.0, 89.0)
        if self.open_packing and self.cohesion != 0:
            raise ConfigError(f"open_packing is for a cohesionless material: cohesion="
                              f"{self.cohesion} must be 0")
        if self.dilation > self.phi:
            raise ConfigError(f"dilation={self.dilation} must not exceed phi={self.phi}")
        if self.k0 is not None:
            _in_range("k0", self.k0, 0.0, 1.0, lo_open=True)
        _in_range("cfl", self.cfl, 0.0, 1.0, lo_open=True)
        for name in ("viscosity_beta", "art_stress", "damping", "gravity",
                     "rest_hold", "rest_min_t", "repulsion"):
            _nonneg(name, getattr(self, name))
        if self.viscosity_alpha is not None and self.viscosity_nu is not None:
            raise ConfigError(f"give viscosity_nu (a physical viscosity, m^2/s) or "
                              f"viscosity_alpha (relative to h), not both: got "
                              f"viscosity_nu={self.viscosity_nu}, "
                              f"viscosity_alpha={self.viscosity_alpha}")
        if self.viscosity_alpha is not None:
            _nonneg("viscosity_alpha", self.viscosity_alpha)
        _optional_positive("viscosity_nu", self.viscosity_nu)
        _positive("capture_eps", self.capture_eps)
        for name in ("stop_at_rest", "png", "capture", "viscosity_receding", "open_packing"):
            _flag(name, getattr(self, name))
        for name, length in (("width", self.width), ("height", self.height)):
            _divides(name, length, self.dp, unit="particles")
        if (self.floor_length + self.wall_height) / self.dp > 1e5:
            raise ConfigError(f"dp={self.dp} is too small for a {self.floor_length} m floor")
        if self.floor_length <= self.width:
            raise ConfigError(f"floor_length={self.floor_length} must exceed the column "
                              f"width={self.width} (the deposit runs out onto it)")
        if self.wall_height < self.height:
            raise ConfigError(f"wall_height={self.wall_height} must be at least the column "
                              f"height={self.height}")

    @property
    def aspect_ratio(self) -> float:
        """a = H0 / L0 (height over released length)."""
        return self.height / self.width

    @property
    def base_friction_used(self) -> float:
        """The floor and wall friction angle [deg]: ``base_friction``, or phi when None."""
        return self.phi if self.base_friction is None else float(self.base_friction)

    @property
    def viscosity_nu_used(self) -> float | None:
        """The physical viscosity [m^2/s], or None where viscosity_alpha is given."""
        if self.viscosity_alpha is not None:
            return None
        return DEFAULT_GRANULAR_NU if self.viscosity_nu is None else float(self.viscosity_nu)

    def viscosity_alpha_used(self, vp: float, h: float) -> float:
        """Monaghan's alpha for a P-wave speed vp and smoothing length h: 8 nu / (vp h) for
        the physical viscosity, else viscosity_alpha."""
        nu = self.viscosity_nu_used
        return float(self.viscosity_alpha) if nu is None else 8.0 * nu / (vp * h)

    @property
    def viscosity_receding_used(self) -> bool:
        """The physical viscosity acts on separating pairs too (a Newtonian viscosity)."""
        return True if self.viscosity_nu_used is not None else bool(self.viscosity_receding)

    @property
    def k0_used(self) -> float:
        return self.k0 if self.k0 is not None else 1.0 - math.sin(math.radians(self.phi))
