"""Validated configuration of the hard cases' own scene: the granular column collapse.

Kept apart from :mod:`taichi_sph.config` (same helpers, same rules: frozen, validated on
construction, ``from_dict`` rejects unknown keys naming the closest valid one).
"""
from __future__ import annotations

import dataclasses
import math

from .config import METHODS, _Config, _choice, _count, _divides, _flag, _in_range, _nonneg, _positive
from .errors import ConfigError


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
        if self.viscosity_nu is not None:
            _positive("viscosity_nu", self.viscosity_nu)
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
