r"""Limit-equilibrium slope stability on circular slip surfaces (independent reference).

NumPy/SciPy (and ``matplotlib.path`` for point-in-polygon) only; nothing from the SPH code is
imported, so a factor of safety or a yield acceleration from here is a check on the SPH run.

Geometry
--------
A :class:`Section` is a ground-surface polyline ``y_s(x)`` (x strictly increasing), a rigid base
at ``y = base_y`` below it, and soils looked up by ``soil_at(x, y)``. A trial slip circle has
centre ``(xc, yc)`` and radius ``R``; only its lower arc ``y_c(x) = yc - sqrt(R^2 - (x - xc)^2)``
is used. The sliding mass is the soil above the arc between its first entry ``x_l`` and last exit
``x_r`` through the surface. A circle is *admissible* when both are crossings of the lower arc
with the surface strictly inside the section (no exit through a side, none through the upper half
of the circle: the arc's ends at centre height must be out of the ground) and the arc stays on or
above ``base_y`` (tangency allowed). Where the arc leaves the ground and re-enters it, both parts
turn together about the centre; the air between carries nothing.

Conventions worth knowing when comparing with charts: the whole below-ground part of the arc is
the slip surface, so a "toe circle" whose arc would continue under the ground in front of the toe
(Taylor's steep-slope circles) is analysed with that ground included; a phi = 0 vertical cut
then needs ``H ~ 4.2 c / gamma`` for F = 1 instead of Taylor's ``3.83 c / gamma``. There is no
tension cut-off or tension crack: on steep cohesive slopes Bishop's critical circle may end
vertically at the crest with tensile normal forces near the top.

Slices
------
The mass is cut into ``n_slices`` vertical slices of equal width, further cut at every surface
vertex and every crossing of arc and surface, so that each slice lies wholly in soil or in air.
For slice ``i`` (width ``b_i``, midpoint ``x_i``, base point ``y_b,i = y_c(x_i)``):

* area ``A_i`` is exact (piecewise-linear surface minus the circular segment, in closed form);
  the weight is ``W_i = A_i <gamma>_i`` with ``<gamma>_i`` the mean of ``gamma`` over ``n_v``
  points up the midpoint column (one soil: ``W_i = gamma A_i`` exactly), and the centroid height
  ``y_g,i`` the gamma-weighted mean height of that column;
* ``c_i``, ``phi_i`` are those of the soil at the base midpoint ``(x_i, y_b,i)``; pore
  pressure is zero;
* the base angle ``alpha_i`` is measured in the frame where the mass moves to ``+s`` (``s = +1``
  moving to ``+x``, ``s = -1`` moving to ``-x``)::

      sin(alpha_i) = -s (x_i - xc) / R,      cos(alpha_i) = (yc - y_b,i) / R,

  so ``alpha > 0`` under the crest (driving) and ``alpha < 0`` near the toe, for left- and
  right-facing slopes alike. ``s`` is the sense in which gravity turns the mass,
  ``s = -sign(sum W_i (x_i - xc))`` (or given as ``direction``).

Pseudo-static load (sign convention)
------------------------------------
``k_h >= 0`` is the horizontal seismic coefficient in g: each slice carries a horizontal force
``k_h W_i`` pointing *downslope* (direction ``s``, destabilising; the inertial force of a ground
acceleration ``k_h g`` pointing upslope), applied at the slice centroid ``(x_i, y_g,i)``. Its
moment about the circle centre has the arm ``yc - y_g,i``.

Simplified Bishop (moment about the centre, vertical force equilibrium per slice)::

    F = sum[(c_i b_i + W_i tan(phi_i)) / m_i] / sum[W_i sin(alpha_i) + k_h W_i (yc - y_g,i) / R]
    m_i = cos(alpha_i) + sin(alpha_i) tan(phi_i) / F

solved for its fixed point (Newton steps on ``F - G(F)``). For ``phi = 0`` it is exact moment
equilibrium,
``F = c R L_arc / M_driving``. Circles with ``m_i <= 0`` anywhere, or ``m_i < m_alpha_min`` on a
slice with ``alpha_i < 0`` (Whitman & Bailey 1967), are rejected.

Spencer (1967): all interslice resultants are parallel, inclined at ``theta``. In the frame where
the mass moves to ``+s`` the net interslice force on slice ``i`` is ``Q_i (cos theta, sin theta)``;
force equilibrium of the slice with ``S_i = (c_i l_i + N_i tan phi_i) / F``, ``l_i = b_i / cos
alpha_i``, gives::

    Q_i = (A_i / F - D_i) / (cos(alpha_i + theta) + sin(alpha_i + theta) tan(phi_i) / F)
    A_i = c_i l_i + W_i (cos alpha_i - k_h sin alpha_i) tan phi_i
    D_i = W_i (sin alpha_i + k_h cos alpha_i)

and ``(F, theta)`` solve force equilibrium ``sum Q_i = 0`` and moment equilibrium about the centre
``sum Q_i cos(alpha_i + theta) + k_h sum W_i (y_g,i - y_b,i) / R = 0`` (the second term is the
seismic force's offset from the base midpoint). ``theta > 0`` means the thrust a slice receives
from its upslope neighbour points upward. The same rejection rule applies to the Spencer
denominators (with ``alpha_i + theta`` in place of ``alpha_i``). The pair is found by a Powell
hybrid solve from Bishop's F and ``theta = 0``, else by a scan over theta
with Brent on ``F_moment(theta) - F_force(theta)``; if the two curves never meet (strong tension
near the crest) Spencer has no solution and the circle is rejected.

Search and yield acceleration
-----------------------------
:func:`critical_circle` evaluates a grid of centres and radii at once (all circles and slices
vectorised), then refines the best few distinct circles with Nelder-Mead (restarted until it
stops improving); radii that would cut the base are projected onto tangency.
:func:`yield_acceleration` finds ``k_y`` with ``min_circles F(k_y) = 1`` by Brent's method, each
evaluation a full search seeded with the previous critical circle.
:func:`level_ground_yield` gives, in closed form, the coefficients at which the far field of a
slope model (a laterally infinite level ground on the rigid base) itself yields and fails.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import optimize

__all__ = [
    "Soil", "Section", "InadmissibleCircle", "homogeneous_slope", "layered_section",
    "polygon_section", "mirror_section", "bishop_fos", "spencer_fos", "critical_circle",
    "yield_acceleration", "level_ground_yield",
]


class InadmissibleCircle(ValueError):
    """A trial circle that the method cannot (or may not) evaluate; the message says why."""


# ------------------------------------------------------------------------------------------
# Input
# ------------------------------------------------------------------------------------------

def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a real number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}={value!r} must be finite")
    return v


@dataclass(frozen=True)
class Soil:
    """A Mohr-Coulomb soil: ``name``, cohesion ``c`` [Pa], friction angle ``phi_deg`` [deg]
    (``0 <= phi_deg < 90``), unit weight ``gamma`` [N/m^3] (> 0)."""

    name: str
    c: float
    phi_deg: float
    gamma: float

    def __post_init__(self):
        if not isinstance(self.name, str):
            raise ValueError(f"Soil name={self.name!r} must be a string")
        c = _finite("Soil c", self.c)
        phi = _finite("Soil phi_deg", self.phi_deg)
        gamma = _finite("Soil gamma", self.gamma)
        if c < 0:
            raise ValueError(f"Soil {self.name!r}: c={c} Pa must be >= 0")
        if not 0.0 <= phi < 90.0:
            raise ValueError(f"Soil {self.name!r}: phi_deg={phi} must lie in [0, 90)")
        if gamma <= 0:
            raise ValueError(f"Soil {self.name!r}: gamma={gamma} N/m^3 must be > 0")
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "phi_deg", phi)
        object.__setattr__(self, "gamma", gamma)


@dataclass(frozen=True, eq=False)
class Section:
    """A 2D cross-section (plane strain, per metre run).

    ``surface``: ``(m, 2)`` ground-surface polyline [m], ``m >= 2``, x strictly increasing.
    ``soils``: tuple of :class:`Soil`. ``soil_at(x, y)``: integer array (index into ``soils``) for
    arrays ``x, y`` of points inside the body. ``base_y``: rigid base [m], at or below the lowest
    surface point; slip circles may touch it but not pass below it. Compared by identity
    (``eq=False``: it holds an array and a function).
    """

    surface: np.ndarray
    soils: tuple
    soil_at: Callable
    base_y: float

    def __post_init__(self):
        try:
            s = np.array(self.surface, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("Section surface must be an (m, 2) array of numbers") from None
        if s.ndim != 2 or s.shape[1] != 2:
            raise ValueError(f"Section surface must have shape (m, 2), got {s.shape}")
        if s.shape[0] < 2:
            raise ValueError(f"Section surface needs at least 2 points, got {s.shape[0]}")
        if not np.all(np.isfinite(s)):
            raise ValueError("Section surface has non-finite coordinates")
        dx = np.diff(s[:, 0])
        if np.any(dx <= 0):
            i = int(np.argmax(dx <= 0))
            raise ValueError(f"Section surface x must be strictly increasing: point {i + 1} "
                             f"(x={s[i + 1, 0]}) does not lie right of point {i} (x={s[i, 0]})")
        s.setflags(write=False)
        object.__setattr__(self, "surface", s)
        soils = tuple(self.soils) if not isinstance(self.soils, Soil) else (self.soils,)
        if not soils or not all(isinstance(o, Soil) for o in soils):
            raise ValueError("Section soils must be a non-empty tuple of Soil")
        object.__setattr__(self, "soils", soils)
        if not callable(self.soil_at):
            raise ValueError("Section soil_at must be callable as soil_at(x, y) -> int array")
        base = _finite("Section base_y", self.base_y)
        if base > s[:, 1].min():
            raise ValueError(f"Section base_y={base} lies above the lowest surface point "
                             f"(y={s[:, 1].min()})")
        object.__setattr__(self, "base_y", base)
        # probe soil_at inside the body: a clear message now beats an IndexError mid-search
        px = np.linspace(s[0, 0], s[-1, 0], 41)[1:-1]
        py = base + 0.5 * (np.interp(px, s[:, 0], s[:, 1]) - base)
        _soil_index(self, px, py)


def _soil_index(section, x, y):
    """``soil_at`` with its answer checked (shape, integer, in range)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    idx = np.asarray(section.soil_at(x, y))
    if idx.shape != x.shape:
        raise ValueError(f"Section soil_at returned shape {idx.shape} for points of shape {x.shape}")
    if idx.size and not np.issubdtype(idx.dtype, np.integer):
        if not np.all(idx == np.round(idx)):
            raise ValueError("Section soil_at must return integer soil indices")
        idx = idx.astype(np.int64)
    bad = (idx < 0) | (idx >= len(section.soils))
    if np.any(bad):
        j = np.flatnonzero(bad.ravel())[0]
        raise ValueError(f"Section soil_at gave index {idx.ravel()[j]} at (x={x.ravel()[j]:.6g}, "
                         f"y={y.ravel()[j]:.6g}); valid indices are 0..{len(section.soils) - 1}")
    return idx


def _homogeneous_soil_at(x, y):
    return np.zeros(np.shape(x), dtype=np.int64)


def homogeneous_slope(*, length, foundation_height, toe_x, face_angle_deg, slope_height, c,
                      phi_deg, gamma, base_y=0.0, name="soil"):
    """The package's slope scene as a :class:`Section` (one soil).

    Foundation from x = 0 to ``length``, ground at ``y = foundation_height`` left of ``toe_x``, a
    face rising at ``face_angle_deg`` from ``(toe_x, foundation_height)`` by ``slope_height``,
    then a plateau to ``x = length``. This slope faces LEFT (downslope is -x); use
    :func:`mirror_section` for the right-facing one.
    """
    length = _finite("length", length)
    fh = _finite("foundation_height", foundation_height)
    toe_x = _finite("toe_x", toe_x)
    ang = _finite("face_angle_deg", face_angle_deg)
    h = _finite("slope_height", slope_height)
    base_y = _finite("base_y", base_y)
    if length <= 0:
        raise ValueError(f"length={length} must be > 0")
    if not 0.0 < ang < 90.0:
        raise ValueError(f"face_angle_deg={ang} must lie in (0, 90) (the surface x must increase)")
    if h <= 0:
        raise ValueError(f"slope_height={h} must be > 0")
    if not 0.0 < toe_x < length:
        raise ValueError(f"toe_x={toe_x} must lie inside (0, length={length})")
    crest_x = toe_x + h / math.tan(math.radians(ang))
    if crest_x > length:
        raise ValueError(f"the crest (x={crest_x:.6g}) lies beyond length={length}")
    if fh < base_y:
        raise ValueError(f"foundation_height={fh} lies below base_y={base_y}")
    pts = [(0.0, fh), (toe_x, fh), (crest_x, fh + h)]
    if crest_x < length:
        pts.append((length, fh + h))
    soil = Soil(name, c, phi_deg, gamma)
    return Section(np.array(pts), (soil,), _homogeneous_soil_at, base_y)


def layered_section(surface, layers, base_y):
    """A section of horizontal layers. ``layers``: list of ``(y_top, Soil)`` from the top down;
    ``y_top`` of the first may be ``None`` (the ground surface), the others strictly decreasing.
    A point belongs to the lowest layer whose top is at or above it."""
    layers = list(layers)
    if not layers:
        raise ValueError("layered_section layers must not be empty")
    tops = []
    for k, item in enumerate(layers):
        try:
            top, soil = item
        except (TypeError, ValueError):
            raise ValueError(f"layers[{k}] must be a pair (y_top or None, Soil)") from None
        if not isinstance(soil, Soil):
            raise ValueError(f"layers[{k}] soil must be a Soil, got {type(soil).__name__}")
        if k == 0:
            continue
        if top is None:
            raise ValueError(f"layers[{k}] y_top is None; only the first layer may omit it")
        tops.append(_finite(f"layers[{k}] y_top", top))
    if np.any(np.diff(tops) >= 0):
        raise ValueError(f"layer tops must strictly decrease from the top down, got {tops}")
    neg_tops = -np.asarray(tops, float)  # increasing

    def soil_at(x, y):
        # number of lower-layer tops at or above y = index of the layer holding y
        return np.searchsorted(neg_tops, -np.asarray(y, float), side="right").astype(np.int64)

    return Section(surface, tuple(s for _, s in layers), soil_at, base_y)


def polygon_section(surface, regions, base_y):
    """A section whose soils fill polygons. ``regions``: list of ``(polygon (k, 2), Soil)``; a
    point takes the first region that contains it (boundaries included, to 1e-9 of the
    section's size). Every point of the body must lie in some region."""
    from matplotlib.path import Path

    regions = list(regions)
    if not regions:
        raise ValueError("polygon_section regions must not be empty")
    paths, soils = [], []
    for k, item in enumerate(regions):
        try:
            poly, soil = item
        except (TypeError, ValueError):
            raise ValueError(f"regions[{k}] must be a pair (polygon, Soil)") from None
        p = np.asarray(poly, float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3 or not np.all(np.isfinite(p)):
            raise ValueError(f"regions[{k}] polygon must be a finite (k>=3, 2) array")
        if not isinstance(soil, Soil):
            raise ValueError(f"regions[{k}] soil must be a Soil, got {type(soil).__name__}")
        paths.append(Path(p))
        soils.append(soil)
    s = np.asarray(surface, float)
    size = float(np.ptp(s[:, 0]) + np.ptp(s[:, 1]) + 1.0) if s.ndim == 2 and s.size else 1.0
    eps = 1e-9 * size

    def soil_at(x, y):
        x = np.asarray(x, float)
        pts = np.column_stack([x.ravel(), np.asarray(y, float).ravel()])
        out = np.full(pts.shape[0], -1, dtype=np.int64)
        for k, path in enumerate(paths):
            free = out < 0
            if not free.any():
                break
            q = pts[free]
            # the sign of radius that grows a path depends on its orientation: try both
            inside = path.contains_points(q, radius=eps) | path.contains_points(q, radius=-eps)
            idx = np.flatnonzero(free)[inside]
            out[idx] = k
        return out.reshape(x.shape)

    return Section(surface, tuple(soils), soil_at, base_y)


def mirror_section(section, x_axis=None):
    """The section mirrored about the vertical line ``x = x_axis`` (default: the middle of its
    x range); a left-facing slope becomes right-facing with the same soils."""
    s = section.surface
    x_axis = 0.5 * (s[0, 0] + s[-1, 0]) if x_axis is None else _finite("x_axis", x_axis)
    surf = np.column_stack([2 * x_axis - s[::-1, 0], s[::-1, 1]])
    inner = section.soil_at

    def soil_at(x, y):
        return inner(2 * x_axis - np.asarray(x, float), y)

    return Section(surf, section.soils, soil_at, section.base_y)


# ------------------------------------------------------------------------------------------
# Geometry of many circles at once
# ------------------------------------------------------------------------------------------

_OK, _NO_CUT, _BASE, _NO_DRIVE, _M_ALPHA, _NO_CONV, _TINY = range(7)
_REASONS = {
    _NO_CUT: "the circle does not cut the ground surface in exactly two points inside the "
             "section (lower arc, one sliding mass)",
    _BASE: "the circle passes below base_y",
    _NO_DRIVE: "nothing drives the sliding mass in the given direction",
    _M_ALPHA: "m_alpha is below m_alpha_min (or not positive) on some slice",
    _NO_CONV: "the factor-of-safety iteration did not converge",
    _TINY: "the sliding mass is negligibly small",
}


class _Geom:
    """Arrays derived once from a section."""

    def __init__(self, section):
        s = section.surface
        self.section = section
        self.sx = np.ascontiguousarray(s[:, 0])
        self.sy = np.ascontiguousarray(s[:, 1])
        self.base_y = section.base_y
        self.x0, self.x1 = self.sx[0], self.sx[-1]
        self.ymin, self.ymax = self.sy.min(), self.sy.max()
        self.scale = float(max(self.x1 - self.x0, self.ymax - self.base_y))
        seg = np.diff(self.sx) * 0.5 * (self.sy[1:] + self.sy[:-1])
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.c = np.array([o.c for o in section.soils])
        self.tphi = np.tan(np.radians([o.phi_deg for o in section.soils]))
        self.gamma = np.array([o.gamma for o in section.soils])
        self.single = len(section.soils) == 1

    def ys(self, x):
        return np.interp(x, self.sx, self.sy)

    def surface_integral(self, x):
        """Integral of y_s from x0 to x (exact for the polyline)."""
        i = np.clip(np.searchsorted(self.sx, x, side="right") - 1, 0, len(self.sx) - 2)
        return self.cum[i] + (x - self.sx[i]) * 0.5 * (self.sy[i] + self.ys(x))


def _arc_integral(x, xc, yc, R):
    """Antiderivative of the lower arc yc - sqrt(R^2 - (x - xc)^2)."""
    u = np.clip(x - xc, -R, R)
    r = np.sqrt(np.maximum(R * R - u * u, 0.0))
    return yc * x - 0.5 * (u * r + R * R * np.arcsin(np.clip(u / R, -1.0, 1.0)))


def _exits(g, xc, yc, R):
    """Entry and exit of many circles: (xl, xr, code, crossings (C, 2K)) with xl the first and
    xr the last crossing of the lower arc with the surface around the soil it cuts."""
    tol = 1e-9 * g.scale
    sx0, sy0 = g.sx[:-1], g.sy[:-1]
    dx, dy = np.diff(g.sx), np.diff(g.sy)
    ox = sx0[None, :] - xc[:, None]
    oy = sy0[None, :] - yc[:, None]
    a = dx * dx + dy * dy
    bq = 2.0 * (dx * ox + dy * oy)
    cq = ox * ox + oy * oy - (R * R)[:, None]
    disc = bq * bq - 4.0 * a * cq
    sq = np.sqrt(np.maximum(disc, 0.0))
    xa = np.maximum(g.x0, xc - R)
    xb = np.minimum(g.x1, xc + R)
    crossings = []
    for t in ((-bq - sq) / (2 * a), (-bq + sq) / (2 * a)):
        ok = (disc >= 0) & (t >= -1e-12) & (t <= 1 + 1e-12)
        ok &= sy0 + t * dy <= yc[:, None] + tol            # on the lower arc
        crossings.append(np.where(ok, np.clip(sx0 + t * dx, xa[:, None], xb[:, None]),
                                  xb[:, None]))
    cross = np.concatenate(crossings, axis=1)
    pts = np.sort(np.concatenate([xa[:, None], cross, xb[:, None]], axis=1), axis=1)
    left, right = pts[:, :-1], pts[:, 1:]
    mid = 0.5 * (left + right)
    arc = yc[:, None] - np.sqrt(np.maximum(R[:, None] ** 2 - (mid - xc[:, None]) ** 2, 0.0))
    soil = (g.ys(mid) - arc > tol) & (right - left > tol)   # intervals where the arc is in soil
    n_int = soil.shape[1]
    any_soil = soil.any(axis=1)
    i_first = np.argmax(soil, axis=1)
    i_last = n_int - 1 - np.argmax(soil[:, ::-1], axis=1)
    r1 = np.arange(soil.shape[0])
    xl = left[r1, i_first]
    xr = right[r1, i_last]
    # the arc must enter and leave through the surface: no soil at the section's sides or at
    # the ends of the lower arc (that would be an exit through the upper half)
    ends = np.stack([xa, xb], axis=1)
    arc_ends = yc[:, None] - np.sqrt(np.maximum(R[:, None] ** 2 - (ends - xc[:, None]) ** 2, 0.0))
    soil_at_ends = (g.ys(ends) - arc_ends > tol).any(axis=1)
    ok = (xb > xa) & any_soil & ~soil_at_ends
    code = np.where(ok, _OK, _NO_CUT)
    inside = (xl <= xc) & (xc <= xr)                    # the arc's lowest point is in the mass
    low = np.where(inside, yc - R, np.inf)
    code = np.where((code == _OK) & (low < g.base_y - tol), _BASE, code)
    code = np.where((code == _OK) & (xr - xl < 1e-6 * g.scale), _TINY, code)
    return xl, xr, code, cross


def _slices(g, xc, yc, R, n_slices, n_v, direction):
    """Slice arrays for circles (C,) -> dict of (C, n') arrays and a (C,) code.

    ``n_slices`` equal slices between entry and exit, further cut at every surface vertex and
    every crossing of the arc with the surface, so that each slice lies wholly in soil or wholly
    in air (where a circle leaves the ground and re-enters it; such slices carry nothing). The
    extra cuts are padded to a fixed count with zero-width slices, which also carry nothing.
    """
    xc = np.atleast_1d(np.asarray(xc, float))
    yc = np.atleast_1d(np.asarray(yc, float))
    R = np.atleast_1d(np.asarray(R, float))
    xl, xr, code, cross = _exits(g, xc, yc, R)
    ok = code == _OK
    # harmless placeholders for rejected circles keep the arrays rectangular
    xl = np.where(ok, xl, xc - 0.5 * R)
    xr = np.where(ok, xr, xc + 0.5 * R)
    t = np.linspace(0.0, 1.0, n_slices + 1)
    even = xl[:, None] + (xr - xl)[:, None] * t[None, :]
    extra = np.concatenate([cross, np.broadcast_to(g.sx, (xc.size, g.sx.size))], axis=1)
    extra = np.clip(extra, xl[:, None], xr[:, None])
    edges = np.sort(np.concatenate([even, extra], axis=1), axis=1)
    b = np.diff(edges, axis=1)
    xm = 0.5 * (edges[:, 1:] + edges[:, :-1])
    Rc, xcc, ycc = R[:, None], xc[:, None], yc[:, None]
    yb = ycc - np.sqrt(np.maximum(Rc * Rc - (xm - xcc) ** 2, 0.0))
    prim = g.surface_integral(edges) - _arc_integral(edges, xcc, ycc, Rc)
    area = np.maximum(np.diff(prim, axis=1), 0.0)
    top = g.ys(xm)
    h = np.maximum(top - yb, 0.0)
    soil = (h > 0) & (b > 0)
    area = np.where(soil, area, 0.0)
    if g.single:
        W = g.gamma[0] * area
        yg = yb + 0.5 * h
        c = np.where(soil, g.c[0], 0.0)
        tphi = np.where(soil, g.tphi[0], 0.0)
    else:
        frac = (np.arange(n_v) + 0.5) / n_v
        ycol = yb[..., None] + h[..., None] * frac
        xcol = np.broadcast_to(xm[..., None], ycol.shape)
        # soils are looked up in the ground only: a rejected circle's placeholder slices and
        # slices in the air may lie outside every region of a polygon section
        live = soil & ok[:, None]
        kcol = np.zeros(ycol.shape, np.int64)
        kcol[live] = _soil_index(g.section, xcol[live], ycol[live])
        gam = g.gamma[kcol]
        W = area * gam.mean(axis=-1)
        yg = (gam * ycol).sum(axis=-1) / gam.sum(axis=-1)
        kb = np.zeros(xm.shape, np.int64)
        kb[live] = _soil_index(g.section, xm[live], yb[live])
        c = np.where(soil, g.c[kb], 0.0)
        tphi = np.where(soil, g.tphi[kb], 0.0)
    moment_x = (W * (xm - xcc)).sum(axis=1)
    if direction is None:
        s = np.where(moment_x > 0, -1.0, 1.0)
    else:
        s = np.full(xc.shape, float(direction))
    code = np.where(ok & ~(W.sum(axis=1) > 1e-12 * g.gamma.max() * g.scale ** 2), _TINY, code)
    sin_a = -s[:, None] * (xm - xcc) / Rc
    cos_a = (ycc - yb) / Rc
    return dict(b=b, xm=xm, yb=yb, yg=yg, W=W, c=c, tphi=tphi, sin_a=sin_a, cos_a=cos_a,
                soil=soil, R=R, xc=xc, yc=yc, s=s, code=code)


def _direction_arg(direction):
    if direction is None:
        return None
    if direction in ("left", -1, -1.0):
        return -1.0
    if direction in ("right", 1, 1.0):
        return 1.0
    raise ValueError(f"direction={direction!r} must be None, 'left' (-1) or 'right' (+1)")


# ------------------------------------------------------------------------------------------
# Simplified Bishop
# ------------------------------------------------------------------------------------------

def _bishop(sl, k_h, m_alpha_min, tol=1e-10, max_iter=200):
    """Simplified Bishop for many circles; returns (F, code) with F = nan where rejected."""
    W, sin_a, cos_a, tphi = sl["W"], sl["sin_a"], sl["cos_a"], sl["tphi"]
    R = sl["R"][:, None]
    drive = (W * sin_a).sum(axis=1) + k_h * (W * (sl["yc"][:, None] - sl["yg"]) / R).sum(axis=1)
    code = sl["code"].copy()
    code = np.where((code == _OK) & ~(drive > 0), _NO_DRIVE, code)
    live = code == _OK
    drive = np.where(live, drive, 1.0)
    num = sl["c"] * sl["b"] + W * tphi
    F = np.ones(W.shape[0])
    # start from the ordinary method of slices (a lower bound, usually close)
    with np.errstate(divide="ignore", invalid="ignore"):
        F0 = (sl["c"] * sl["b"] / cos_a + W * cos_a * tphi).sum(axis=1) / drive
    F = np.where(np.isfinite(F0) & (F0 > 0), F0, 1.0)
    conv = np.zeros(F.shape, bool)
    st = sin_a * tphi
    for _ in range(max_iter):
        # F = G(F): Newton on F - G(F) (G' is small and smooth), a plain fixed-point step
        # wherever Newton would not help
        m = np.maximum(cos_a + st / F[:, None], 1e-6)
        q = num / m
        G = q.sum(axis=1) / drive
        dG = (q * st / m).sum(axis=1) / (drive * F * F)
        F_new = np.where(dG < 0.9, F - (F - G) / (1.0 - dG), G)
        F_new = np.where(np.isfinite(F_new) & (F_new > 0), F_new, np.maximum(G, 1e-6))
        conv = np.abs(F_new - F) <= tol * F_new
        F = F_new
        if conv.all() or (conv | ~live).all():
            break
    code = np.where(live & ~conv, _NO_CONV, code)
    m = cos_a + sin_a * tphi / F[:, None]
    bad_m = np.any(sl["soil"] & ((m <= 0) | ((sin_a < 0) & (m < m_alpha_min))), axis=1)
    code = np.where((code == _OK) & bad_m, _M_ALPHA, code)
    return np.where(code == _OK, F, np.nan), code


def bishop_fos(section, xc, yc, R, k_h=0.0, n_slices=50, direction=None, *, m_alpha_min=0.2,
               n_v=16):
    """Simplified-Bishop factor of safety of the circle ``(xc, yc, R)``.

    ``k_h`` [g]: horizontal pseudo-static coefficient, force ``k_h W`` per slice toward the
    downslope side at its centroid. ``direction``: ``None`` (the sense gravity drives the mass),
    ``'left'``/-1 or ``'right'``/+1. ``n_v``: points per column for the weight of a
    multi-material slice. Raises :class:`InadmissibleCircle` (a ``ValueError``) with the reason
    for a circle that cannot be evaluated.
    """
    g = _Geom(section)
    sl = _slices(g, xc, yc, R, int(n_slices), int(n_v), _direction_arg(direction))
    F, code = _bishop(sl, float(k_h), float(m_alpha_min))
    if code[0] != _OK:
        raise InadmissibleCircle(f"circle (xc={xc}, yc={yc}, R={R}): {_REASONS[int(code[0])]}")
    return float(F[0])


# ------------------------------------------------------------------------------------------
# Spencer
# ------------------------------------------------------------------------------------------

def _spencer_parts(sl, k_h):
    on = sl["soil"][0]          # slices in air or of zero width carry nothing: leave them out
    W, sin_a, cos_a, tphi = sl["W"][0][on], sl["sin_a"][0][on], sl["cos_a"][0][on], sl["tphi"][0][on]
    alpha = np.arctan2(sin_a, cos_a)
    l = sl["b"][0][on] / cos_a
    A = sl["c"][0][on] * l + W * (cos_a - k_h * sin_a) * tphi
    D = W * (sin_a + k_h * cos_a)
    Mk = k_h * (W * (sl["yg"][0][on] - sl["yb"][0][on])).sum() / sl["R"][0]
    return alpha, tphi, A, D, Mk, W.sum()


def _spencer_residual(v, alpha, tphi, A, D, Mk, Wsum):
    F, th = v
    m = np.cos(alpha + th) + np.sin(alpha + th) * tphi / F
    Q = (A / F - D) / m
    return np.array([Q.sum() / Wsum, ((Q * np.cos(alpha + th)).sum() + Mk) / Wsum])


def _spencer_fixed(theta, alpha, tphi, A, D, Mk, F0, tol=1e-11, max_iter=100):
    """For each theta (T,), F from force equilibrium and from moment equilibrium (fixed points)."""
    th = np.atleast_1d(theta)[:, None]
    ca, sa = np.cos(alpha + th), np.sin(alpha + th)
    out = []
    for moment in (False, True):
        F = np.full(th.shape[0], F0)
        for _ in range(max_iter):
            m = ca + sa * tphi / F[:, None]
            m = np.where(np.abs(m) < 1e-9, 1e-9, m)
            if moment:
                Fn = (A * ca / m).sum(axis=1) / ((D * ca / m).sum(axis=1) - Mk)
            else:
                Fn = (A / m).sum(axis=1) / (D / m).sum(axis=1)
            Fn = np.where(np.isfinite(Fn) & (Fn > 0), Fn, np.nan)
            done = np.abs(Fn - F) <= tol * np.abs(Fn)
            F = Fn
            if np.all(done | np.isnan(F)):
                break
        else:
            F = np.where(done, F, np.nan)
        out.append(F)
    return out[0], out[1]


def _spencer_valid(F, th, alpha, tphi, m_alpha_min):
    m = np.cos(alpha + th) + np.sin(alpha + th) * tphi / F
    return bool(np.isfinite(F) and F > 0 and np.all(m > 0)
                and not np.any((np.sin(alpha + th) < 0) & (m < m_alpha_min)))


def _spencer(sl, k_h, m_alpha_min, F0, theta0=0.0):
    """(F, theta [rad], code) for one circle."""
    code = int(sl["code"][0])
    if code != _OK:
        return math.nan, math.nan, code
    parts = _spencer_parts(sl, k_h)
    alpha, tphi = parts[0], parts[1]
    # fast path: Powell's hybrid method on both equations from (F0, theta0)
    sol = optimize.root(_spencer_residual, x0=[F0, theta0], args=parts, method="hybr",
                        options={"xtol": 1e-12, "maxfev": 30})
    if sol.success:
        F, th = float(sol.x[0]), float(sol.x[1])
        if abs(th) < 0.5 * math.pi and _spencer_valid(F, th, alpha, tphi, m_alpha_min) \
                and np.max(np.abs(_spencer_residual(sol.x, *parts))) < 1e-9:
            return F, th, _OK
    # robust path: scan theta, then Brent on F_moment(theta) - F_force(theta)
    thetas = np.radians(np.linspace(-60.0, 60.0, 25))
    Ff, Fm = _spencer_fixed(thetas, *parts[:5], F0=F0)
    diff = Fm - Ff
    ok = np.isfinite(diff)
    cands = [i for i in range(len(thetas) - 1)
             if ok[i] and ok[i + 1] and np.sign(diff[i]) != np.sign(diff[i + 1])]
    if not cands:
        return math.nan, math.nan, _NO_CONV
    i = min(cands, key=lambda j: abs(thetas[j] - theta0))

    def gap(t):
        a, b = _spencer_fixed(t, *parts[:5], F0=F0)
        return float(b[0] - a[0])

    try:
        th = optimize.brentq(gap, thetas[i], thetas[i + 1], xtol=1e-12)
    except ValueError:
        return math.nan, math.nan, _NO_CONV
    F = float(_spencer_fixed(th, *parts[:5], F0=F0)[1][0])
    if not _spencer_valid(F, th, alpha, tphi, m_alpha_min):
        return math.nan, math.nan, _M_ALPHA
    return F, th, _OK


def spencer_fos(section, xc, yc, R, k_h=0.0, n_slices=50, direction=None, *, m_alpha_min=0.2,
                n_v=16):
    """Spencer's factor of safety of the circle ``(xc, yc, R)``: ``(F, theta_deg)``, ``theta``
    the interslice-force inclination (positive: the thrust from the upslope neighbour points
    upward). Arguments as :func:`bishop_fos`; raises :class:`InadmissibleCircle`."""
    g = _Geom(section)
    sl = _slices(g, xc, yc, R, int(n_slices), int(n_v), _direction_arg(direction))
    Fb, code = _bishop(sl, float(k_h), 0.0)   # a starting value only: no m_alpha rule here
    if code[0] != _OK:
        raise InadmissibleCircle(f"circle (xc={xc}, yc={yc}, R={R}): {_REASONS[int(code[0])]}")
    F, th, code = _spencer(sl, float(k_h), float(m_alpha_min), float(Fb[0]))
    if code != _OK:
        raise InadmissibleCircle(f"circle (xc={xc}, yc={yc}, R={R}): {_REASONS[code]}")
    return F, math.degrees(th)


# ------------------------------------------------------------------------------------------
# Search
# ------------------------------------------------------------------------------------------


def _bishop_k_unity(sl, m_alpha_min):
    """Per circle, the ``k_h`` at which Bishop's F is exactly 1 (nan where rejected): with F = 1
    the Bishop equation is linear in ``k_h``."""
    W, sin_a, cos_a, tphi = sl["W"], sl["sin_a"], sl["cos_a"], sl["tphi"]
    m = cos_a + sin_a * tphi
    resist = ((sl["c"] * sl["b"] + W * tphi) / np.where(m > 0, m, 1.0)).sum(axis=1)
    arm = (W * (sl["yc"][:, None] - sl["yg"]) / sl["R"][:, None]).sum(axis=1)
    k = (resist - (W * sin_a).sum(axis=1)) / np.where(arm > 0, arm, 1.0)
    bad_m = np.any(sl["soil"] & ((m <= 0) | ((sin_a < 0) & (m < m_alpha_min))), axis=1)
    ok = (sl["code"] == _OK) & (arm > 0) & ~bad_m
    return np.where(ok, k, np.nan)


class _Evaluator:
    """One objective over circles for one section: ``kind`` "bishop" or "spencer" (FoS at
    ``k_h``) or "k_unity" (Bishop's k_h at F = 1). Radii that would cut the base are projected
    onto tangency with it. Counts evaluated circles."""

    def __init__(self, g, kind, k_h, n_slices, n_v, direction, m_alpha_min):
        self.g, self.kind, self.k_h = g, kind, k_h
        self.n_slices, self.n_v, self.direction = n_slices, n_v, direction
        self.m_alpha_min = m_alpha_min
        self.n_evaluated = 0
        self.theta = 0.0

    def _sl(self, xc, yc, R):
        self.n_evaluated += np.size(xc)
        return _slices(self.g, xc, yc, R, self.n_slices, self.n_v, self.direction)

    def many(self, xc, yc, R):
        """Bishop FoS (or k at F = 1) of many circles, and the radii used."""
        R = np.minimum(R, yc - self.g.base_y)
        sl = self._sl(xc, yc, R)
        if self.kind == "k_unity":
            return _bishop_k_unity(sl, self.m_alpha_min), R
        return _bishop(sl, self.k_h, self.m_alpha_min)[0], R

    def one(self, v):
        xc, yc, R = (float(t) for t in v)
        if not (R > 0 and yc - self.g.base_y > 0):
            return math.nan, R
        R = min(R, yc - self.g.base_y)
        sl = self._sl(xc, yc, R)
        if self.kind == "k_unity":
            return float(_bishop_k_unity(sl, self.m_alpha_min)[0]), R
        if self.kind == "bishop":
            return float(_bishop(sl, self.k_h, self.m_alpha_min)[0][0]), R
        Fb, code = _bishop(sl, self.k_h, 0.0)
        if code[0] != _OK:
            return math.nan, R
        # always from theta = 0: where two roots lie close (near the edge of solvability) the
        # answer must not depend on the circles evaluated before
        F, th, code = _spencer(sl, self.k_h, self.m_alpha_min, float(Fb[0]), 0.0)
        if code == _OK:
            self.theta = th
        return F, R


def _grid(g, shape):
    nx, ny, nr = (int(n) for n in shape)
    h = g.ymax - g.base_y
    xs = np.linspace(g.x0, g.x1, nx)
    ys = np.linspace(g.ymin + 0.05 * h, g.ymax + 2.0 * h, ny)
    X, Y, T = np.meshgrid(xs, ys, np.linspace(0.0, 1.0, nr), indexing="ij")
    r_lo = np.maximum(Y - g.ymax, 0.02 * h)
    r_hi = Y - g.base_y
    Rg = r_lo + (r_hi - r_lo) * T
    steps = np.array([xs[1] - xs[0] if nx > 1 else 0.1 * g.scale,
                      ys[1] - ys[0] if ny > 1 else 0.1 * h,
                      h / max(nr - 1, 1)])
    return X.ravel(), Y.ravel(), Rg.ravel(), steps


def _search(ev, grid, n_starts, start, xatol, fatol, max_seed_tries=80, max_restarts=4,
            stall=40):
    """Grid (vectorised Bishop or k) -> the best distinct seeds -> Nelder-Mead from each.
    Returns (value, (xc, yc, R)) of the minimum."""
    g = ev.g
    X, Y, Rg, steps = _grid(g, grid)
    Vg, Rg = ev.many(X, Y, Rg)
    order = np.argsort(np.where(np.isfinite(Vg), Vg, np.inf), kind="stable")
    order = order[np.isfinite(Vg[order])]
    seeds = [] if start is None else [np.array(start, float)]
    n_want = len(seeds) + int(n_starts)
    tries = 0
    for i in order:
        if len(seeds) >= n_want or tries >= max_seed_tries:
            break
        p = np.array([X[i], Y[i], Rg[i]])
        if not all(np.any(np.abs(p - q) > 1.5 * steps) for q in seeds):
            continue
        if ev.kind == "spencer":    # the grid ranks by Bishop: keep seeds Spencer can solve
            tries += 1
            if not np.isfinite(ev.one(p)[0]):
                continue
        seeds.append(p)
    if not seeds:
        raise InadmissibleCircle("no admissible circle found on the search grid")

    penalty = 1e6

    def objective(v):
        f, _ = ev.one(v)
        return f if np.isfinite(f) else penalty

    opts = dict(xatol=xatol * g.scale, fatol=fatol, maxiter=2000, maxfev=3000)

    def nelder_mead(q, size):
        simplex = np.vstack([q, q + [size * steps[0], 0, 0], q + [0, size * steps[1], 0],
                             q + [0, 0, -size * steps[2]]])
        history = []

        def stalled(intermediate_result):
            # a simplex with a vertex on a rejected circle never meets fatol: stop it once the
            # best value has not improved by fatol over the last `stall` iterations
            history.append(intermediate_result.fun)
            if len(history) > stall and history[-stall - 1] - history[-1] < fatol:
                raise StopIteration

        res = optimize.minimize(objective, q, method="Nelder-Mead", callback=stalled,
                                options=dict(initial_simplex=simplex, **opts))
        return float(res.fun), np.array(res.x, float)

    best_f, best_v = math.inf, None
    for j, p in enumerate(seeds):
        size = 0.1 if (start is not None and j == 0) else 0.5   # a given start is near a minimum
        f, v = min((objective(p), p), nelder_mead(p, size), key=lambda t: t[0])
        # restarts from the result: a simplex collapsed on a kink (a circle through a surface
        # vertex) or stretched along a flat valley stops early
        for _ in range(max_restarts):
            f2, v2 = nelder_mead(v, 0.1)
            improved = f - f2 > fatol
            if f2 < f:
                f, v = f2, v2
            if not improved:
                break
        if f < best_f:
            best_f, best_v = f, v
    if not best_f < penalty:
        raise InadmissibleCircle("the search found no admissible circle")
    return best_f, best_v


def critical_circle(section, method="bishop", k_h=0.0, *, n_slices=50, grid=(17, 13, 15),
                    n_starts=2, start=None, direction=None, m_alpha_min=0.2, n_v=16,
                    xatol=1e-4, fatol=1e-7):
    """The circle of minimum factor of safety at the pseudo-static coefficient ``k_h``.

    A grid of ``grid[0]`` x ``grid[1]`` centres (x over the section; y from just above the lowest
    surface point to two section heights above the highest) times ``grid[2]`` radii (from near
    the top surface down to tangency with ``base_y``) is evaluated with Bishop, all circles at
    once; the ``n_starts`` best distinct circles (for Spencer: the best ones Spencer can solve),
    and ``start = (xc, yc, R)`` if given, are refined with Nelder-Mead on ``method`` ("bishop"
    or "spencer"). ``xatol`` is relative to the section size, ``fatol`` absolute on F.
    Deterministic. Returns ``dict(fos, xc, yc, R, method, n_evaluated, k_h)``; Spencer adds
    ``theta_deg`` and ``fos_bishop`` (Bishop on the same circle).

    Spencer has no solution on circles whose upper part is in strong tension (steep cohesive
    slopes, where Bishop's critical circle often ends vertically at the crest); such circles are
    skipped, so there the Spencer minimum lies at the edge of the circles it can solve and may
    exceed Bishop's minimum by more than the usual few per cent.
    """
    if method not in ("bishop", "spencer"):
        raise ValueError(f"method={method!r} must be 'bishop' or 'spencer'")
    k_h = _finite("k_h", k_h)
    g = _Geom(section)
    ev = _Evaluator(g, method, k_h, int(n_slices), int(n_v), _direction_arg(direction),
                    float(m_alpha_min))
    _, (xc, yc, R) = _search(ev, grid, n_starts, start, xatol, fatol)
    F, R = ev.one((xc, yc, R))     # re-evaluated: also leaves Spencer's theta of this circle
    out = dict(fos=float(F), xc=float(xc), yc=float(yc), R=float(R), method=method,
               n_evaluated=ev.n_evaluated, k_h=k_h)
    if method == "spencer":
        out["theta_deg"] = math.degrees(ev.theta)
        ev.kind = "bishop"
        out["fos_bishop"] = ev.one((xc, yc, R))[0]   # the same circle, for comparison
    return out


def yield_acceleration(section, method="bishop", *, k_max=1.0, xtol=1e-5, **search):
    """Yield coefficient ``k_y`` [g]: the ``k_h`` at which the minimum FoS over circles is 1.

    Brent's method (``scipy.optimize.brentq``) on ``critical_circle(section, method, k_h)["fos"]
    - 1``, each search seeded with the previous critical circle (after the static search with
    one grid seed besides it); ``search`` is passed on to :func:`critical_circle`. The bracket comes from an estimate: for Bishop, F = 1 makes the
    equation linear in ``k_h``, so ``min over circles of k_h(F = 1)`` is found by one search
    (returned as ``ky_direct_g``, an independent check) and bracketed closely; for Spencer (or
    if that bracket fails) ``k_hi`` doubles from 0.05 up to ``k_max``. A slope with static
    FoS <= 1 has ``ky_g = 0``. Returns ``dict(ky_g, ky_direct_g, fos_static, fos_at_ky, xc, yc,
    R, method, n_evaluated)`` (the circle is the critical one at ``k_y``).
    """
    if method not in ("bishop", "spencer"):
        raise ValueError(f"method={method!r} must be 'bishop' or 'spencer'")
    search = dict(search)
    start = search.pop("start", None)
    keys = ("n_slices", "grid", "n_starts", "direction", "m_alpha_min", "n_v", "xatol", "fatol")
    unknown = set(search) - set(keys)
    if unknown:
        raise ValueError(f"unknown search options {sorted(unknown)}; known: {list(keys)}")
    k_max = _finite("k_max", k_max)
    state = dict(start=start, n=0)
    cache = {}

    def crit(k):
        k = float(k)
        if k not in cache:
            kw = dict(search)
            if cache:   # later searches: the previous circle plus the best grid circle
                kw["n_starts"] = min(int(search.get("n_starts", 2)), 1)
            r = critical_circle(section, method, k, start=state["start"], **kw)
            state["start"] = (r["xc"], r["yc"], r["R"])
            state["n"] += r["n_evaluated"]
            cache[k] = r
        return cache[k]

    static = crit(0.0)
    fs0 = static["fos"]
    ky_direct = math.nan
    if method == "bishop":
        ev = _Evaluator(_Geom(section), "k_unity", 0.0, int(search.get("n_slices", 50)),
                        int(search.get("n_v", 16)), _direction_arg(search.get("direction")),
                        float(search.get("m_alpha_min", 0.2)))
        ky_direct, v = _search(ev, search.get("grid", (17, 13, 15)),
                               search.get("n_starts", 2), state["start"],
                               search.get("xatol", 1e-4), 1e-9)
        state["n"] += ev.n_evaluated
        ky_direct = float(ky_direct)
    if fs0 <= 1.0:
        return dict(ky_g=0.0, ky_direct_g=ky_direct, fos_static=fs0, fos_at_ky=fs0,
                    xc=static["xc"], yc=static["yc"], R=static["R"], method=method,
                    n_evaluated=state["n"])
    k_lo, k_hi = 0.0, min(0.05, k_max)
    if 0.0 < ky_direct < k_max:
        state["start"] = tuple(v)
        d = 2e-3 * (1.0 + ky_direct)
        lo, hi = max(ky_direct - d, 0.0), min(ky_direct + d, k_max)
        if crit(hi)["fos"] < 1.0 and crit(lo)["fos"] > 1.0:
            k_lo, k_hi = lo, hi
    while crit(k_hi)["fos"] >= 1.0:
        if k_hi >= k_max:
            raise ValueError(f"the minimum FoS stays above 1 up to k_max={k_max}")
        k_lo, k_hi = k_hi, min(2.0 * k_hi, k_max)
    ky = optimize.brentq(lambda k: crit(k)["fos"] - 1.0, k_lo, k_hi, xtol=xtol)
    r = crit(ky)
    return dict(ky_g=float(ky), ky_direct_g=ky_direct, fos_static=fs0, fos_at_ky=r["fos"],
                xc=r["xc"], yc=r["yc"], R=r["R"], method=method, n_evaluated=state["n"],
                n_searches=len(cache))


def level_ground_yield(c, phi_deg, gamma, depth, k0=None) -> dict:
    """Horizontal seismic coefficients [g] of a laterally infinite level ground of one soil
    (cohesion ``c`` [Pa], friction ``phi_deg``, unit weight ``gamma`` [N/m^3], no pore pressure)
    on a rigid base ``depth`` [m] below its surface, under a uniform horizontal body force
    k_h W: the far field of a slope model whose sides are far from the slope. Equilibrium fixes
    sigma_v = gamma z and tau = k_h gamma z at depth z; each coefficient is smallest at the
    base (c >= 0), where it is taken:

    * ``translation_g`` = tan(phi) + c / (gamma H): the ground slides as a rigid block on the
      base (tau = c + sigma_v tan phi; the limit-equilibrium block, and the upper bound of the
      associated flow rule);
    * ``lower_g`` = sin(phi) + c cos(phi) / (gamma H): up to it the stress field with
      sigma_h = sigma_v is everywhere within the Mohr-Coulomb surface (a lower bound; the
      collapse coefficient of a non-dilating layer, Davis 1968);
    * ``onset_g`` (with ``k0``, the at-rest ratio sigma_h / sigma_v the ground starts from):
      the first yield, where the Mohr circle of (sigma_v, K0 sigma_v, tau) touches the surface,
      sqrt((c cos(phi) / (gamma H) + (1 + K0) / 2 sin(phi))^2 - ((1 - K0) / 2)^2) (0 when the
      at-rest state is already at yield).
    """
    c = _finite("c", c)
    phi = math.radians(_finite("phi_deg", phi_deg))
    gamma = _finite("gamma", gamma)
    depth = _finite("depth", depth)
    if c < 0 or not (0 <= phi < 0.5 * math.pi) or gamma <= 0 or depth <= 0:
        raise ValueError(f"need c >= 0, 0 <= phi < 90 deg, gamma > 0, depth > 0; got c={c}, "
                         f"phi={phi_deg}, gamma={gamma}, depth={depth}")
    s = gamma * depth
    out = dict(translation_g=math.tan(phi) + c / s,
               lower_g=math.sin(phi) + c * math.cos(phi) / s)
    if k0 is not None:
        k0 = _finite("k0", k0)
        r = c * math.cos(phi) / s + 0.5 * (1.0 + k0) * math.sin(phi)
        out["onset_g"] = math.sqrt(max(r * r - (0.5 * (1.0 - k0)) ** 2, 0.0))
    return out
