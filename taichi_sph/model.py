"""Model files: a 2D earth structure described in TOML (regions of materials on a rigid or a
compliant base, between roller or free-field sides).

``taichi-sph run MODEL.toml`` runs one, ``taichi-sph check MODEL.toml`` validates it and draws it,
``taichi-sph fos|yield-acc MODEL.toml`` take it too. The format (every key, its unit and default)
is in the README's "Model files" section; :func:`load` reads a file into a :class:`Model`,
checking every key, type, range and the regions' geometry, and raises one
:class:`~taichi_sph.errors.ConfigError` naming the file, the table and key or the region.

Geometry: each ``[[region]]`` is a simple polygon (x, y in m, at least three vertices, not
self-intersecting); regions may touch (share edges) but not overlap. The particles fill the
regions on the ``dp`` lattice anchored at the lower-left corner of their bounding box; a lattice
point on an edge shared by two regions belongs to the region listed first. The lowest lattice row
is the base (rigid: it moves with the input; compliant: the dashpot row of an elastic half-space
once the section has settled), the particles on the box's left and right columns are rollers
(horizontal velocity = the base's) or, with free-field sides, coupled to a free-field column once
the section has settled. Polygons are handled with shapely (GEOS): validity
with the reason and the point where it fails, overlaps with their area and a point inside both,
lattice membership and the vertical extent of the ground over each column (for the geostatic
start), all exact predicates that hand-written point-in-polygon code would have to reproduce.

The start is geostatic under the overburden of each column (sigma_v = -g times the integral of
rho over the ground above, air gaps carrying nothing; sigma_h = K0 sigma_v, K0 = nu / (1 - nu)
of the particle's material).
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path

import numpy as np

from .errors import ConfigError

MATERIAL_MODELS = ("mohr-coulomb", "elastic")
SOFTENING = ("none", "paper", "nonlocal")
WINDOWS = ("arias", "whole")
#: [base] types: the lowest row moves with the input, or Lysmer-Kuhlemeyer dashpots of an elastic
#: half-space (vs, density, poisson) with outcrop input
BASES = ("rigid", "compliant")
#: [sides] types: rollers (the side columns follow the base horizontally), free-field columns, or
#: mirror images (a laterally repeating ground; fixed particles only)
SIDES = ("roller", "free-field", "mirror")
#: [model] particles: Lagrangian (they move with the material: slopes, collapse) or fixed on their
#: lattice (small strain, the paper's Cases 1-3: level grounds and wave propagation)
PARTICLES = ("lagrangian", "fixed")
TABLES = ("model", "material", "region", "wall", "base", "sides", "motion", "analysis",
          "output", "numerics")
#: [analysis] type: shaking (settle, the record, after) or collapse (released under gravity
#: alone at t = 0 in a container of [[wall]] regions: the granular column)
ANALYSES = ("shaking", "collapse")
#: [numerics] keys of a collapse: GranularCollapseConfig fields
COLLAPSE_NUMERICS = ("cfl", "viscosity_alpha", "viscosity_nu", "viscosity_beta",
                     "viscosity_receding", "art_stress", "capture", "capture_eps", "repulsion",
                     "base_friction", "open_packing", "k0", "gravity", "energy_dt", "rest_ratio",
                     "rest_hold", "rest_min_t")

#: [numerics] keys: SlopeConfig fields a model may set (the numerical parameters of the run)
NUMERICS = ("cfl", "capture_eps", "capture_relative", "capture_stress", "kinematics",
            "viscosity_alpha",
            "viscosity_beta", "art_stress", "jaumann", "rebuild_every", "sort_every", "skin",
            "pair_lists", "softening_length", "softening_strain", "nonlocal_m", "gravity",
            "settle_damping")
#: [numerics] keys of a fixed-particle ground: Ground2DConfig fields
GROUND_NUMERICS = ("cfl", "viscosity_alpha", "viscosity_beta", "momentum", "laplacian_alpha",
                   "dispersion", "hyper_alpha", "dispersion_plastic", "balance", "gravity")


@dataclasses.dataclass(frozen=True)
class Material:
    name: str
    model: str = "mohr-coulomb"
    density: float = 1900.0
    vs: float | None = None
    youngs_modulus: float | None = None
    nu: float = 0.3
    cohesion: float = 0.0
    phi: float = 0.0
    psi: float | None = None
    softening: str = "none"
    cohesion_residual: float | None = None
    phi_residual: float | None = None
    psi_residual: float | None = None

    def strength_key(self):
        """What makes two materials the same strength for the solver."""
        if self.model == "elastic":
            return ("elastic",)
        return (self.cohesion, self.phi, self.psi, self.softening,
                self.cohesion_residual if self.softening != "none" else None,
                self.phi_residual if self.softening != "none" else None,
                self.psi_residual if self.softening != "none" else None)

    def lame(self):
        """dict(G, lam, vp) in Pa, Pa, m/s."""
        from .materials import lame_from_vs
        from .materials.elastic import lame_from_E_nu
        if self.vs is not None:
            el = lame_from_vs(self.vs, self.density, self.nu)
            return dict(G=el["G"], lam=el["lam"], vp=el["vp"])
        lam, G = lame_from_E_nu(self.youngs_modulus, self.nu)
        return dict(G=G, lam=lam, vp=math.sqrt((lam + 2 * G) / self.density))

    def reduced(self, F: float) -> "Material":
        """Peak strength divided by F (c / F, tan phi / F), no softening."""
        if self.model == "elastic":
            return self
        phi = math.degrees(math.atan(math.tan(math.radians(self.phi)) / F))
        return dataclasses.replace(self, cohesion=self.cohesion / F, phi=phi, psi=None,
                                   softening="none", cohesion_residual=None, phi_residual=None,
                                   psi_residual=None)

    def peak(self) -> "Material":
        return self if self.model == "elastic" else dataclasses.replace(
            self, softening="none", cohesion_residual=None, phi_residual=None,
            psi_residual=None)


@dataclasses.dataclass(frozen=True)
class Region:
    name: str
    material: str
    polygon: tuple


@dataclasses.dataclass(frozen=True)
class Wall:
    """A rigid container part of a collapse (fixed particles): its polygon and the unit
    ``normal`` it faces the material with (the direction its contact pushes)."""
    name: str
    polygon: tuple
    normal: tuple


@dataclasses.dataclass(frozen=True)
class Probe:
    name: str
    x: float
    y: float


@dataclasses.dataclass(frozen=True)
class Model:
    """A model file's content (see the module doc); ``source`` is the file it came from."""
    name: str
    dp: float
    kh: float
    method: str
    materials: tuple
    regions: tuple
    probes: tuple = ()
    base: str = "rigid"
    base_vs: float | None = None
    base_density: float | None = None
    base_poisson: float = 0.3
    base_input: str = "within"
    sides: str = "roller"
    motion: str | None = None
    motion_format: str = "auto"
    motion_units: str | None = None
    motion_dt: float | None = None
    pga: float | None = None
    window: str = "arias"
    t_end: float | None = None
    settle: float = 1.0
    after: float = 1.0
    damping: float = 0.2
    frame_dt: float = 0.25
    render_dt: float = 0.05
    render: bool = True
    field: str = "plastic_strain"
    numerics: tuple = ()
    particles: str = "lagrangian"
    analysis: str = "shaking"
    walls: tuple = ()
    stop_at_rest: bool = False
    source: str = "<model>"

    def material(self, name) -> Material:
        return next(m for m in self.materials if m.name == name)

    def with_materials(self, fn) -> "Model":
        return dataclasses.replace(self, materials=tuple(fn(m) for m in self.materials))

    def slope_config(self, **over):
        """The run's numerical settings as a SlopeConfig. Of its geometry only ``length`` is
        read (the structure's width: the stability criterion's noise floor); the slope fields
        keep their defaults where they fit the width, else a placeholder that does."""
        from .config import SlopeConfig
        if self.analysis == "collapse":
            raise ConfigError(f"{self.source}: [analysis] type = 'collapse' (released under "
                              f"gravity in a container) is not a shaken section: fos, "
                              f"yield-acc and sweeps take shaking models")
        if self.particles == "fixed":
            raise ConfigError(f"{self.source}: particles = 'fixed' (a level ground on its "
                              f"lattice) cannot slide: fos, yield-acc and sweeps take Lagrangian "
                              f"sections (particles = 'lagrangian', the default)")
        soft = {m.softening for m in self.materials if m.model != "elastic"}
        law = "nonlocal" if "nonlocal" in soft else "paper" if "paper" in soft else "none"
        xs = [p[0] for r in self.regions for p in r.polygon]
        kw = dict(method=self.method, dp=self.dp, kh=self.kh, length=max(xs) - min(xs),
                  softening=law, damping=self.damping, motion=self.motion,
                  motion_format=self.motion_format, motion_units=self.motion_units,
                  motion_dt=self.motion_dt, pga=self.pga, arias_window=self.window == "arias",
                  t_settle=self.settle, t_after=self.after, t_end=self.t_end,
                  frame_dt=self.frame_dt, render_dt=self.render_dt, render=self.render,
                  field=self.field)
        d = SlopeConfig()
        if d.crest_x > kw["length"]:
            kw.update(toe_x=0.25 * kw["length"], face_angle=89.0)
        kw.update(dict(self.numerics))
        kw.update(over)
        return SlopeConfig(**kw)


# ------------------------------------------------------------------------------ reading

def _closest(key, allowed):
    near = difflib.get_close_matches(key, list(allowed), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


class _Table:
    """One TOML table being read: every key taken is checked; what is left over is unknown."""

    def __init__(self, src, where, data):
        if not isinstance(data, dict):
            raise ConfigError(f"{src}: {where} must be a table, got {type(data).__name__}")
        self.src, self.where, self.data, self.taken = src, where, data, set()

    def err(self, key, msg):
        return ConfigError(f"{self.src}: {self.where}.{key}: {msg}")

    def get(self, key, kind, default=None, *, check=None):
        self.taken.add(key)
        if key not in self.data:
            return default
        v = self.data[key]
        if kind is float:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.err(key, f"must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise self.err(key, f"must be finite, got {v!r}")
        elif kind is int:
            if isinstance(v, bool) or not isinstance(v, int):
                raise self.err(key, f"must be an integer, got {v!r}")
        elif kind is bool:
            if not isinstance(v, bool):
                raise self.err(key, f"must be true or false, got {v!r}")
        elif kind is str:
            if not isinstance(v, str):
                raise self.err(key, f"must be a string, got {v!r}")
        if check is not None:
            msg = check(v)
            if msg:
                raise self.err(key, msg)
        return v

    def done(self, extra=()):
        allowed = self.taken | set(extra)
        for k in self.data:
            if k not in allowed:
                raise ConfigError(f"{self.src}: {self.where}: unknown key {k!r}"
                                  f"{_closest(k, allowed)}")


def _pos(v):
    return None if v > 0 else f"must be > 0, got {v:g}"


def _nonneg(v):
    return None if v >= 0 else f"must be >= 0, got {v:g}"


def _angle(v):
    return None if 0.0 <= v < 90.0 else f"must be in [0, 90) degrees, got {v:g}"


def _one_of(choices):
    return lambda v: None if v in choices else \
        f"must be one of {', '.join(repr(c) for c in choices)}, got {v!r}{_closest(v, choices)}"


def _read_material(src, k, raw):
    t = _Table(src, f"material[{k}]", raw)
    name = t.get("name", str)
    if not name:
        raise t.err("name", "every material needs a name")
    t.where = f"material {name!r}"
    model = t.get("model", str, "mohr-coulomb", check=_one_of(MATERIAL_MODELS))
    density = t.get("density", float, None, check=_pos)
    if density is None:
        raise t.err("density", "missing (kg/m^3)")
    vs = t.get("vs", float, None, check=_pos)
    E = t.get("youngs_modulus", float, None, check=_pos)
    if (vs is None) == (E is None):
        raise t.err("vs", "give exactly one of vs (m/s) and youngs_modulus (Pa)")
    nu = t.get("nu", float, 0.3, check=lambda v: None if 0.0 <= v < 0.5
               else f"must be in [0, 0.5), got {v:g}")
    kw = dict(name=name, model=model, density=density, vs=vs, youngs_modulus=E, nu=nu)
    if model == "mohr-coulomb":
        c = t.get("cohesion", float, 0.0, check=_nonneg)
        phi = t.get("phi", float, 0.0, check=_angle)
        if c == 0.0 and phi == 0.0:
            raise t.err("cohesion", "cohesion and phi cannot both be zero (no shear strength)")
        psi = t.get("psi", float, None, check=_angle)
        if psi is not None and psi > phi:
            raise t.err("psi", f"the dilation angle must not exceed phi = {phi:g}, got {psi:g}")
        soft = t.get("softening", str, "none", check=_one_of(SOFTENING))
        cr = t.get("cohesion_residual", float, None, check=_nonneg)
        pr = t.get("phi_residual", float, None, check=_angle)
        psr = t.get("psi_residual", float, None, check=_angle)
        if soft == "none":
            for key, v in (("cohesion_residual", cr), ("phi_residual", pr),
                           ("psi_residual", psr)):
                if v is not None:
                    raise t.err(key, 'a residual strength needs softening = "paper" or "nonlocal"')
        else:
            cr = c if cr is None else cr
            pr = phi if pr is None else pr
            if cr == 0.0 and pr == 0.0:
                raise t.err("cohesion_residual", "the residual cohesion and phi cannot both be zero")
            if cr > c or pr > phi:
                raise t.err("cohesion_residual", "the residual strength must not exceed the peak "
                            f"(c {cr:g} > {c:g} or phi {pr:g} > {phi:g})")
            if psr is not None and psr > pr:
                raise t.err("psi_residual", f"the residual dilation angle must not exceed "
                            f"phi_residual = {pr:g}, got {psr:g}")
            if psr is None and soft == "nonlocal":
                psr = 0.0           # the softened soil at its critical state, as the scenes
        kw.update(cohesion=c, phi=phi, psi=psi, softening=soft, cohesion_residual=cr,
                  phi_residual=pr, psi_residual=psr)
    t.done()
    return Material(**kw)


def _read_polygon(t, key):
    pts = t.get("polygon", list)
    if pts is None:
        raise t.err(key, "missing: a list of [x, y] vertices in m")
    out = []
    for j, p in enumerate(pts):
        if (not isinstance(p, list) or len(p) != 2
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c)
                       for c in p)):
            raise t.err(key, f"vertex {j} must be [x, y] in m, got {p!r}")
        out.append((float(p[0]), float(p[1])))
    if len(out) > 1 and out[0] == out[-1]:
        out = out[:-1]                          # a closing vertex repeated
    if len(out) < 3:
        raise t.err(key, f"a polygon needs at least three vertices, got {len(out)}")
    return tuple(out)


def load(path) -> Model:
    """Read and check a model file (see the module doc and the README's reference)."""
    src = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise ConfigError(f"{src}: cannot read the model file: {e.strerror or e}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise ConfigError(f"{src}:{line}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{src}: not valid TOML: {e}") from None
    return from_dict(data, src, base=Path(path).resolve().parent)


def from_dict(data: dict, src="<model>", base: Path | None = None) -> Model:
    """A :class:`Model` from the parsed TOML (relative motion paths taken from ``base``)."""
    from .config import METHODS
    top = _Table(src, "model file", data)
    for key in data:
        if key not in TABLES:
            raise ConfigError(f"{src}: unknown table [{key}]{_closest(key, TABLES)}")
    top.taken = set(data)
    if "model" not in data:
        raise ConfigError(f"{src}: [model] is missing (name, dp, kh, method)")
    m = _Table(src, "[model]", data["model"])
    kw = dict(source=src)
    kw["name"] = m.get("name", str, Path(src).stem if src != "<model>" else "model")
    if not kw["name"] or any(c in kw["name"] for c in "/\\"):
        raise m.err("name", f"must be a plain file name, got {kw['name']!r}")
    kw["dp"] = m.get("dp", float, None, check=_pos)
    if kw["dp"] is None:
        raise m.err("dp", "missing: the particle spacing in m")
    kw["kh"] = m.get("kh", float, 2.5, check=lambda v: None if 1.0 <= v <= 4.0
                     else f"must be in [1, 4], got {v:g}")
    kw["method"] = m.get("method", str, "cspm", check=_one_of(METHODS))
    kw["particles"] = m.get("particles", str, "lagrangian", check=_one_of(PARTICLES))
    m.done()
    fixed = kw["particles"] == "fixed"
    an = data.get("analysis", {})
    kind = an.get("type", "shaking") if isinstance(an, dict) else "shaking"
    if kind not in ANALYSES:
        raise ConfigError(f"{src}: [analysis].type: must be one of "
                          f"{', '.join(repr(c) for c in ANALYSES)}, got {kind!r}"
                          f"{_closest(str(kind), ANALYSES)}")
    collapse = kind == "collapse"
    kw["analysis"] = kind
    if collapse:
        if fixed:
            raise m.err("particles", "a collapse moves its particles: 'lagrangian' (the default)")
        for tb in ("base", "sides", "motion"):
            if tb in data:
                raise ConfigError(f"{src}: [{tb}]: not used with [analysis] type = 'collapse' "
                                  f"(released under gravity alone; its container is the "
                                  f"[[wall]] regions)")
        if not isinstance(data.get("wall"), list) or not data["wall"]:
            raise ConfigError(f"{src}: [analysis] type = 'collapse' needs at least one [[wall]] "
                              f"(a polygon of fixed particles with its normal)")
    elif "wall" in data:
        raise ConfigError(f"{src}: [[wall]]: only with [analysis] type = 'collapse' (a shaken "
                          f"section stands on its [base])")

    mats = data.get("material")
    if not isinstance(mats, list) or not mats:
        raise ConfigError(f"{src}: at least one [[material]] is needed")
    materials = [_read_material(src, k, r) for k, r in enumerate(mats)]
    names = [mt.name for mt in materials]
    for nm in names:
        if names.count(nm) > 1:
            raise ConfigError(f"{src}: material {nm!r} is defined twice")
    kw["materials"] = tuple(materials)

    regs = data.get("region")
    if not isinstance(regs, list) or not regs:
        raise ConfigError(f"{src}: at least one [[region]] is needed")
    regions = []
    for k, r in enumerate(regs):
        t = _Table(src, f"region[{k}]", r)
        nm = t.get("name", str, f"region {k}")
        t.where = f"region {nm!r}"
        mat = t.get("material", str)
        if mat is None:
            raise t.err("material", "missing: the name of a [[material]]")
        if mat not in names:
            raise t.err("material", f"no material named {mat!r}{_closest(mat, names)}")
        poly = _read_polygon(t, "polygon")
        t.done()
        regions.append(Region(nm, mat, poly))
    kw["regions"] = tuple(regions)
    walls = []
    for k, r in enumerate(data.get("wall", []) if collapse else []):
        t = _Table(src, f"wall[{k}]", r)
        nm = t.get("name", str, f"wall {k}")
        t.where = f"wall {nm!r}"
        poly = _read_polygon(t, "polygon")
        nrm = t.get("normal", list)
        if nrm is None or len(nrm) != 2 or any(isinstance(c, bool) or not isinstance(
                c, (int, float)) or not math.isfinite(c) for c in nrm) or math.hypot(*nrm) == 0:
            raise t.err("normal", f"must be [nx, ny], the direction the wall faces the material "
                                  f"(not zero), got {nrm!r}")
        L = math.hypot(*nrm)
        t.done()
        walls.append(Wall(nm, poly, (nrm[0] / L, nrm[1] / L)))
    kw["walls"] = tuple(walls)

    if "base" in data:
        t = _Table(src, "[base]", data["base"])
        kind = t.get("type", str, "rigid", check=_one_of(BASES))
        kw["base"] = kind
        inp = t.get("input", str, "outcrop" if kind == "compliant" else "within",
                    check=_one_of(("within", "outcrop")))
        if kind == "rigid":
            if inp == "outcrop":
                raise t.err("input", "'outcrop' needs a compliant base (type = 'compliant' with "
                                     "vs and density): on a rigid base the motion is the base's "
                                     "own ('within')")
            for key in ("vs", "density", "poisson"):
                if key in data["base"]:
                    raise t.err(key, "only with type = 'compliant' (a rigid base has no "
                                     "properties)")
            t.done()
        else:
            for key in ("vs", "density"):
                v = t.get(key, float, check=_pos)
                if v is None:
                    raise t.err(key, "missing: a compliant base needs the half-space's vs [m/s] "
                                     "and density [kg/m^3]")
                kw[f"base_{key}"] = v
            kw["base_poisson"] = t.get("poisson", float, 0.3,
                                       check=lambda v: None if 0.0 < v < 0.5 else
                                       f"must be in (0, 0.5), got {v:g}")
            t.done()
        kw["base_input"] = inp
    if "sides" in data:
        t = _Table(src, "[sides]", data["sides"])
        kw["sides"] = t.get("type", str, "mirror" if fixed else "roller", check=_one_of(SIDES))
        if kw["sides"] == "mirror" and not fixed:
            raise t.err("type", "'mirror' (a laterally repeating ground) needs particles = "
                                "'fixed' in [model]")
        t.done()
    elif fixed:
        kw["sides"] = "mirror"
    if "motion" in data:
        t = _Table(src, "[motion]", data["motion"])
        f = t.get("file", str)
        if f is not None:
            p = Path(f)
            if not p.is_absolute() and base is not None:
                p = base / p
            if not p.is_file():
                raise t.err("file", f"no such file: {p}")
            kw["motion"] = str(p)
        kw["motion_format"] = t.get("format", str, "auto")
        kw["motion_units"] = t.get("units", str)
        kw["motion_dt"] = t.get("dt", float, None, check=_pos)
        kw["pga"] = t.get("pga", float, None, check=_pos)
        kw["window"] = t.get("window", str, "arias", check=_one_of(WINDOWS))
        kw["t_end"] = t.get("t_end", float, None, check=_pos)
        t.done()
    if "analysis" in data:
        t = _Table(src, "[analysis]", data["analysis"])
        t.get("type", str)
        if collapse:
            for key in ("settle", "after"):
                if key in data["analysis"]:
                    raise t.err(key, "not used with type = 'collapse' (released at t = 0 from "
                                     "its geostatic state)")
            kw["t_end"] = t.get("t_end", float, 1.0, check=_pos)
            kw["stop_at_rest"] = t.get("stop_at_rest", bool, False)
        for key in ("settle", "after"):
            if fixed and key in data["analysis"]:
                raise t.err(key, "not used with particles = 'fixed' (the ground starts in its "
                                 "geostatic state and the run ends with the record or t_end)")
        kw["settle"] = t.get("settle", float, 1.0, check=_nonneg)
        kw["after"] = t.get("after", float, 1.0, check=_nonneg)
        kw["damping"] = t.get("damping", float, 0.0 if collapse else 0.2, check=_nonneg)
        t.done()
    elif collapse:
        kw.update(t_end=1.0, damping=0.0)
    probes = []
    if "output" in data:
        t = _Table(src, "[output]", data["output"])
        kw["frame_dt"] = t.get("frame_dt", float, 0.25, check=_pos)
        kw["render_dt"] = t.get("render_dt", float, 0.05, check=_pos)
        kw["render"] = t.get("render", bool, True)
        kw["field"] = t.get("field", str, "plastic_strain",
                            check=_one_of(("plastic_strain", "displacement", "softening", "v")))
        for k, pr in enumerate(t.get("probe", list, [])):
            pt = _Table(src, f"[[output.probe]] {k}", pr)
            pn = pt.get("name", str, f"probe{k}")
            pt.where = f"probe {pn!r}"
            x = pt.get("x", float)
            y = pt.get("y", float)
            if x is None or y is None:
                raise pt.err("x" if x is None else "y", "missing (m)")
            pt.done()
            if pn == "input" or pn in [q.name for q in probes]:
                raise pt.err("name", "probe names must be unique and not 'input' (the base's "
                             "record)")
            probes.append(Probe(pn, x, y))
        t.done()
    kw["probes"] = tuple(probes)
    if "numerics" in data:
        t = _Table(src, "[numerics]", data["numerics"])
        from .config import GranularCollapseConfig, Ground2DConfig, SlopeConfig
        types = {f.name: str(f.type) for f in dataclasses.fields(
            GranularCollapseConfig if collapse else Ground2DConfig if fixed else SlopeConfig)}
        nums = []
        for key in COLLAPSE_NUMERICS if collapse else GROUND_NUMERICS if fixed else NUMERICS:
            kind = {"int": int, "bool": bool, "str": str}.get(types[key], float)
            v = t.get(key, kind)
            if v is not None:
                nums.append((key, v))
        t.done()
        kw["numerics"] = tuple(nums)
    model = Model(**kw)
    check_geometry(model)
    check_settings(model)
    return model


def check_settings(model: Model):
    """The numerical settings' own ranges (and a fixed-particle ground's layers)."""
    if model.particles == "fixed":
        ground_config(model)
        return
    if model.analysis == "collapse":
        collapse_config(model)
        return
    try:
        model.slope_config()
    except ConfigError as e:
        raise ConfigError(f"{model.source}: [numerics]/[analysis]: {e}") from None


# ------------------------------------------------------------------------------ geometry

def _polygons(model):
    from shapely.geometry import Polygon
    return [Polygon(r.polygon) for r in model.regions]


def _wall_polygons(model):
    from shapely.geometry import Polygon
    return [Polygon(w.polygon) for w in model.walls]


def check_geometry(model: Model):
    """Polygons simple, regions not overlapping, each holding a particle, probes in the ground."""
    import shapely
    from shapely.validation import explain_validity
    src = model.source
    polys = _polygons(model) + _wall_polygons(model)
    parts = [("region", r.name) for r in model.regions] + [("wall", w.name) for w in model.walls]
    for (what, name), p in zip(parts, polys):
        if not p.is_valid:
            why = explain_validity(p)
            raise ConfigError(f"{src}: {what} {name!r}: the polygon is not simple: {why}")
        if p.area <= 0:
            raise ConfigError(f"{src}: {what} {name!r}: the polygon has no area")
    scale = max(max(abs(c) for c in p.bounds) for p in polys) or 1.0
    for a in range(len(polys)):
        for b in range(a + 1, len(polys)):
            inter = polys[a].intersection(polys[b])
            if inter.area > 1e-9 * scale ** 2:
                q = inter.representative_point()
                kinds = "regions" if parts[a][0] == parts[b][0] == "region" else \
                    "walls" if parts[a][0] == parts[b][0] else f"{parts[a][0]} and {parts[b][0]}"
                raise ConfigError(f"{src}: {kinds} {parts[a][1]!r} and {parts[b][1]!r} overlap "
                                  f"({inter.area:.4g} m^2), e.g. at ({q.x:.4g}, {q.y:.4g})")
    lat = lattice(model)
    owner = _owners(model, lat, polys)
    for k, (what, name) in enumerate(parts):
        if not (owner == k).any():
            raise ConfigError(f"{src}: {what} {name!r} holds no particle at dp = {model.dp:g} m "
                              f"(thinner than the spacing): refine dp or widen it")
    polys = polys[:len(model.regions)]
    union = shapely.union_all(polys)
    for pr in model.probes:
        if not shapely.dwithin(union, shapely.Point(pr.x, pr.y), 1e-9 * scale):
            raise ConfigError(f"{src}: probe {pr.name!r} at ({pr.x:g}, {pr.y:g}) is outside "
                              f"every region")


def lattice(model: Model):
    """The dp lattice over the regions' bounding box, x-major (N, 2); a collapse's: the
    centres (k + 1/2) dp of the dp grid's cells (the grid anchored at x = 0, y = 0) over the
    regions' and walls' box."""
    if model.analysis == "collapse":
        xs = [p[0] for r in (*model.regions, *model.walls) for p in r.polygon]
        ys = [p[1] for r in (*model.regions, *model.walls) for p in r.polygon]
        dp = model.dp
        kx = np.arange(math.floor(min(xs) / dp + 1e-9), math.ceil(max(xs) / dp - 1e-9))
        ky = np.arange(math.floor(min(ys) / dp + 1e-9), math.ceil(max(ys) / dp - 1e-9))
        X, Y = np.meshgrid((kx + 0.5) * dp, (ky + 0.5) * dp, indexing="ij")
        return np.stack([X.ravel(), Y.ravel()], axis=1)
    xs = [p[0] for r in model.regions for p in r.polygon]
    ys = [p[1] for r in model.regions for p in r.polygon]
    x0, y0 = min(xs), min(ys)
    nx = int(round((max(xs) - x0) / model.dp)) + 1
    ny = int(round((max(ys) - y0) / model.dp)) + 1
    X, Y = np.meshgrid(x0 + np.arange(nx) * model.dp, y0 + np.arange(ny) * model.dp, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], axis=1)


TOL = 1e-9          # m: a lattice point this close to a region belongs to it


def _owners(model, pts, polys):
    """Index of the first region holding each point (within TOL), -1 where none does."""
    import shapely
    geoms = shapely.points(pts)
    owner = np.full(len(pts), -1, np.int64)
    for k, p in enumerate(polys):
        inside = shapely.dwithin(p, geoms, TOL) & (owner < 0)
        owner[inside] = k
    return owner


def _column_intervals(polys, rhos, x, y_lo, y_hi):
    """[(y0, y1, rho)] of the ground on the vertical at x, bottom up, touching intervals of the
    same density merged."""
    from shapely.geometry import LineString
    line = LineString([(x, y_lo - 1.0), (x, y_hi + 1.0)])
    segs = []
    for p, rho in zip(polys, rhos):
        g = p.intersection(line)
        parts = getattr(g, "geoms", [g])
        for s in parts:
            if s.is_empty or s.geom_type != "LineString":
                continue
            ys = [c[1] for c in s.coords]
            segs.append([min(ys), max(ys), rho])
    segs.sort()
    out = []
    for s in segs:
        if out and abs(s[0] - out[-1][1]) <= TOL and s[2] == out[-1][2]:
            out[-1][1] = max(out[-1][1], s[1])
        else:
            out.append(s)
    return out


def overburden_depth(model, x, rho, polys=None):
    """The depth d with rho_i g d = the weight of the ground above each particle (per unit
    area): the height of ground above it where the column above is one density equal to its own
    (then exactly surface - y), else the overburden over rho_i g."""
    polys = polys or _polygons(model)
    rhos = [model.material(r.material).density for r in model.regions]
    y_lo, y_hi = x[:, 1].min(), x[:, 1].max()
    depth = np.zeros(len(x))
    for xc in np.unique(x[:, 0]):
        iv = _column_intervals(polys, rhos, xc, y_lo, y_hi)
        sel = np.nonzero(x[:, 0] == xc)[0]
        for i in sel:
            y = x[i, 1]
            above = [s for s in iv if s[1] > y + TOL]
            if not above:
                continue
            if len(above) == 1 and above[0][2] == rho[i]:
                depth[i] = above[0][1] - y
            else:
                w = sum(s[2] * (s[1] - max(s[0], y)) for s in above)
                depth[i] = w / rho[i]
    return depth


# ------------------------------------------------------------------------------ fixed particles

def ground_config(model: Model) -> dict:
    """A fixed-particle model (``particles = "fixed"``) as the 2D ground's configuration:
    ``dict(cfg=Ground2DConfig, profile=SoilProfile or None, origin=(x0, y0), probes={name:
    (x, y)} relative to the origin)``. The section must be a rectangle of horizontal layers
    (every region a rectangle across the whole width), its width and height whole multiples of
    dp; the materials all elastic or all Mohr-Coulomb without softening or a dilation angle of
    their own (the ground's return map is associated). One region on a rigid base is the
    uniform ground of the configuration; layers, or a compliant base under outcrop input, a
    profile of the same layers (the soil column's format in memory)."""
    import shapely
    from .config import Ground2DConfig
    from .soil_profile import Base, Layer, SoilProfile
    src = model.source
    polys = _polygons(model)
    union = shapely.union_all(polys)
    x0, y0, x1, y1 = union.bounds
    scale = max(abs(c) for c in union.bounds) or 1.0
    W, H = x1 - x0, y1 - y0
    if abs(union.area - W * H) > 1e-9 * scale ** 2:
        raise ConfigError(f"{src}: particles = 'fixed' needs the regions to fill a rectangle "
                          f"(a level ground of horizontal layers): they cover {union.area:.6g} "
                          f"of its {W * H:.6g} m^2")
    layers = []
    for r, p in zip(model.regions, polys):
        bx0, by0, bx1, by1 = p.bounds
        if abs(bx0 - x0) > TOL or abs(bx1 - x1) > TOL or \
                abs(p.area - (bx1 - bx0) * (by1 - by0)) > 1e-9 * scale ** 2:
            raise ConfigError(f"{src}: region {r.name!r}: with particles = 'fixed' every region "
                              f"is a horizontal layer, a rectangle across the whole width "
                              f"(x from {x0:g} to {x1:g} m)")
        layers.append((by1, by0, r))
    layers.sort(key=lambda t: -t[0])                   # top down
    for name, L in (("width", W), ("height", H)):
        n = L / model.dp
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 2:
            raise ConfigError(f"{src}: [model].dp: with particles = 'fixed' dp = {model.dp:g} m "
                              f"must divide the ground's {name} {L:g} m into whole intervals "
                              f"(at least 2)")
    mats = [model.material(r.material) for _, _, r in layers]
    kinds = {m.model for m in mats}
    if len(kinds) > 1:
        raise ConfigError(f"{src}: with particles = 'fixed' the layers are all elastic or all "
                          f"Mohr-Coulomb, got both")
    for m in mats:
        if m.model == "mohr-coulomb" and m.softening != "none":
            raise ConfigError(f"{src}: material {m.name!r}.softening: with particles = 'fixed' "
                              f"the ground's Mohr-Coulomb law has no softening (use 'none')")
        if m.model == "mohr-coulomb" and m.psi is not None and m.psi != m.phi:
            raise ConfigError(f"{src}: material {m.name!r}.psi: with particles = 'fixed' the "
                              f"ground's flow rule is associated (psi = phi): leave psi out")

    def vs_of(m):
        return m.vs if m.vs is not None else math.sqrt(m.lame()["G"] / m.density)

    mc = "mohr-coulomb" in kinds
    outcrop = model.base == "compliant" and model.base_input == "outcrop"
    boundary, sides = ("mirror", "roller") if model.sides == "mirror" else ("paper", model.sides)
    kw = dict(method=model.method, dp=model.dp, kh=model.kh, width=W, height=H,
              material="mohr-coulomb" if mc else "elastic", damping=model.damping,
              motion=model.motion, motion_format=model.motion_format,
              motion_units=model.motion_units, motion_dt=model.motion_dt, pga=model.pga,
              t_end=model.t_end, frame_dt=model.frame_dt, boundary=boundary, sides=sides,
              input="outcrop" if outcrop else "within")
    profile = None
    if len(layers) == 1 and not outcrop:
        m = mats[0]
        kw.update(vs=vs_of(m), density=m.density, nu=m.nu)
        if mc:
            kw.update(cohesion=m.cohesion, phi=m.phi)
    else:
        try:
            lys = [Layer(thickness=top - bot, vs=vs_of(m), density=m.density, poisson=m.nu,
                         name=r.name, cohesion=m.cohesion if mc else None,
                         phi=m.phi if mc else None)
                   for (top, bot, r), m in zip(layers, mats)]
            base = Base("elastic", vs=model.base_vs, density=model.base_density,
                        poisson=model.base_poisson) if model.base == "compliant" else Base("rigid")
            profile = SoilProfile(tuple(lys), base, name=model.name)
        except ConfigError as e:
            raise ConfigError(f"{src}: {e}") from None
        kw.update(profile=src, height=H)
    kw.update(dict(model.numerics))
    try:
        cfg = Ground2DConfig(**kw)
    except ConfigError as e:
        raise ConfigError(f"{src}: [numerics]/[analysis]: {e}") from None
    probes = {p.name: (p.x - x0, p.y - y0) for p in model.probes}
    return dict(cfg=cfg, profile=profile, origin=(x0, y0), probes=probes)


# ------------------------------------------------------------------------------ collapse

def collapse_config(model: Model) -> dict:
    """A collapse model (``[analysis] type = "collapse"``) as the granular collapse's
    configuration and particles: ``dict(cfg=GranularCollapseConfig, x, fixed, normal, n_col,
    depth, lo, hi)``. The material (one Mohr-Coulomb material without softening, in any
    number of regions) starts at x = 0, y = 0 (the floor's surface is y = 0 and the run-out is
    measured from x = 0) and flows towards +x; the walls' particles are fixed, each carrying its
    wall's normal. Particles: the regions' cells first (region by region, x-major), then each
    wall's (x-major, each axis ordered from the wall's face inwards: descending along a
    positive component of its normal); the grid box is the scene's rule on the model's
    extent."""
    from .config import GranularCollapseConfig
    src = model.source
    if model.probes:
        raise ConfigError(f"{src}: [[output.probe]]: not used with [analysis] type = "
                          f"'collapse' (it records the deposit's front and measures)")
    used = {r.material for r in model.regions}
    if len(used) > 1:
        raise ConfigError(f"{src}: a collapse takes one material, got {sorted(used)}")
    mat = model.material(next(iter(used)))
    if mat.model != "mohr-coulomb" or mat.softening != "none":
        raise ConfigError(f"{src}: material {mat.name!r}: a collapse takes a Mohr-Coulomb "
                          f"material without softening")
    dp = model.dp
    xs = [p[0] for r in model.regions for p in r.polygon]
    ys = [p[1] for r in model.regions for p in r.polygon]
    if abs(min(xs)) > TOL or abs(min(ys)) > TOL:
        raise ConfigError(f"{src}: a collapse's material starts at x = 0, y = 0 (the floor's "
                          f"surface and the origin of the run-out); its regions start at "
                          f"({min(xs):g}, {min(ys):g})")
    wx = [p[0] for w in model.walls for p in w.polygon]
    wy = [p[1] for w in model.walls for p in w.polygon]
    E = mat.youngs_modulus if mat.youngs_modulus is not None else \
        2.0 * mat.density * mat.vs ** 2 * (1.0 + mat.nu)
    kw = dict(method=model.method, dp=dp, kh=model.kh, width=max(xs), height=max(ys),
              floor_length=max(max(wx), max(xs)), wall_height=max(max(wy), max(ys)),
              floor_rows=max(1, int(round(-min(min(wy), 0.0) / dp))),
              wall_cols=max(1, int(round(-min(min(wx), 0.0) / dp))),
              density=mat.density, youngs_modulus=E, nu=mat.nu, phi=mat.phi,
              cohesion=mat.cohesion, dilation=mat.psi if mat.psi is not None else 0.0,
              damping=model.damping, t_end=model.t_end, frame_dt=model.frame_dt,
              stop_at_rest=model.stop_at_rest)
    kw.update(dict(model.numerics))
    try:
        cfg = GranularCollapseConfig(**kw)
    except ConfigError as e:
        raise ConfigError(f"{src}: {e}") from None
    polys = _polygons(model) + _wall_polygons(model)
    pts = lattice(model)
    owner = _owners(model, pts, polys)
    nreg = len(model.regions)
    order = [np.flatnonzero(owner == k) for k in range(len(polys))]
    for k, w in enumerate(model.walls):       # from the wall's face inwards, x-major
        o = order[nreg + k]
        sx, sy = (-1.0 if c > 0 else 1.0 for c in w.normal)
        order[nreg + k] = o[np.lexsort((sy * pts[o, 1], sx * pts[o, 0]))]
    x = np.concatenate([pts[o] for o in order])
    fixed = np.concatenate([np.full(len(o), k >= nreg) for k, o in enumerate(order)])
    normal = np.zeros((len(x), 2))
    at = sum(len(o) for o in order[:nreg])
    for w, o in zip(model.walls, order[nreg:]):
        normal[at:at + len(o)] = w.normal
        at += len(o)
    n_col = int((~fixed).sum())
    depth = cfg.height - x[:, 1]
    rho = np.full(len(x), mat.density)
    depth[:n_col] = overburden_depth(model, x[:n_col], rho[:n_col])
    h = 0.5 * cfg.kh * dp
    pad = 2 * h + dp
    kx0 = math.floor(min(min(wx), 0.0) / dp + 1e-9)
    ky0 = math.floor(min(min(wy), 0.0) / dp + 1e-9)
    lo = [(kx0 - 1) * dp - pad, (ky0 - 1) * dp - pad]
    hi = [cfg.floor_length + pad, max(cfg.wall_height, 2.0 * cfg.height) + pad]
    return dict(cfg=cfg, x=x, fixed=fixed, normal=normal, n_col=n_col, depth=depth, lo=lo, hi=hi)
