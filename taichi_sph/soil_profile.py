"""Horizontally layered soil profiles, read from TOML.

A profile lists its layers from the surface down, and the base beneath them::

    name = "default"

    [[layers]]
    name = "upper sand"   # optional label
    thickness = 10.0      # m
    vs = 150.0            # shear-wave velocity, m/s
    density = 2000.0      # kg/m3
    poisson = 0.40        # optional, default 0.40 (the paper's value for all layers)
    damping = 0.0         # optional damping ratio, default 0
    cohesion = 20e3       # optional Mohr-Coulomb strength, Pa and deg, both or neither (the
    phi = 30.0            #   2D ground reads them; the linear soil column refuses them)
    top = 0.0             # optional explicit depths (m, down from the surface);
    bottom = 10.0         #   checked against the thicknesses: no gap, no overlap

    [[layers]]
    ...

    [base]                # optional; default: a rigid base
    type = "rigid"        # or "elastic", which needs vs and density (damping and poisson
                          #   optional; poisson sets the 2D ground's normal dashpot)

Depth is measured downwards from the surface (z = 0). Every key is checked: an unknown key,
a missing or non-positive thickness, vs or density, a Poisson's ratio outside (0, 0.5), a
damping ratio outside [0, 1), no layers, an unknown base type, an elastic base without vs or
density, values for a rigid base, or explicit ``top``/``bottom`` depths that leave a gap or
an overlap, each raise :class:`~taichi_sph.errors.ConfigError` naming the source and the
field, e.g. ``profile.toml: layers[2].vs is missing``. Layers are numbered from 1 in these
messages, in the order of their ``[[layers]]`` blocks. A ``thickness`` may be left out when
both ``top`` and ``bottom`` are given.
"""
from __future__ import annotations

import difflib
import math
import numbers
import sys
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ConfigError

__all__ = ["Layer", "Base", "SoilProfile", "load_profile", "profile_from_dict",
           "profile_from_toml", "default_profile", "DEFAULT_POISSON", "BASE_TYPES"]

#: Poisson's ratio of a layer that does not give one (the paper uses 0.40 for all layers).
DEFAULT_POISSON = 0.40
#: Base types a profile may name.
BASE_TYPES = ("rigid", "elastic")

_TOP_KEYS = ("name", "layers", "base")
_LAYER_KEYS = ("name", "thickness", "vs", "density", "poisson", "damping", "top", "bottom",
               "cohesion", "phi")
_BASE_KEYS = ("type", "vs", "density", "damping", "poisson")
# depths closer than this (relative to the profile depth) are the same depth
_DEPTH_RTOL = 1e-9


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _vp(vs: float, nu: float) -> float:
    """P-wave velocity from Vs and Poisson's ratio, m/s."""
    return vs * math.sqrt(2.0 * (1.0 - nu) / (1.0 - 2.0 * nu))


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_real(value, where: str, *, lo=None, hi=None, lo_open=True, hi_open=True) -> float:
    """A finite real within (lo, hi) (open or closed ends) or a ConfigError naming ``where``."""
    if not _is_real(value):
        raise ConfigError(f"{where} must be a number, got {_show(value)}")
    try:
        v = float(value)
    except (OverflowError, ValueError, TypeError):
        v = math.inf
    if not math.isfinite(v):
        raise ConfigError(f"{where} must be finite, got {_show(value)}")
    if lo == 0.0 and lo_open and 0.0 < v < sys.float_info.min:
        # a positive quantity given as a subnormal number is no physical value, and arithmetic
        # on it loses its precision (a depth tolerance of 1e-9 H underflows), so the profile's
        # own checks would not hold
        raise ConfigError(f"{where} must be at least {sys.float_info.min:.3g}, got "
                          f"{_show(value)}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ConfigError(f"{where} must be {'>' if lo_open else '>='} {lo:g}, got {_show(value)}")
    if hi is not None and (v >= hi if hi_open else v > hi):
        raise ConfigError(f"{where} must be {'<' if hi_open else '<='} {hi:g}, got {_show(value)}")
    return v


def _unknown_key(key, valid, where: str) -> ConfigError:
    close = difflib.get_close_matches(str(key), valid, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else f" (valid keys: {', '.join(valid)})"
    return ConfigError(f"{where}{key} is not a valid key{hint}")


# --------------------------------------------------------------------------------------
# dataclasses
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Layer:
    """One soil layer.

    thickness : m;  vs : shear-wave velocity, m/s;  density : kg/m³;
    poisson : Poisson's ratio ν in (0, 0.5);  damping : damping ratio in [0, 1);
    name : an optional label;  cohesion : Pa, phi : deg, the layer's Mohr-Coulomb strength
    (optional, both or neither; read by the 2D ground with ``material = "mohr-coulomb"``, which
    otherwise gives every layer its own configured strength; the linear soil column refuses
    them).
    """

    thickness: float
    vs: float
    density: float
    poisson: float = DEFAULT_POISSON
    damping: float = 0.0
    name: str = ""
    cohesion: float | None = None
    phi: float | None = None

    def __post_init__(self):
        w = f"layer {self.name!r}: " if self.name else "layer: "
        object.__setattr__(self, "thickness", _check_real(self.thickness, w + "thickness", lo=0.0))
        object.__setattr__(self, "vs", _check_real(self.vs, w + "vs", lo=0.0))
        object.__setattr__(self, "density", _check_real(self.density, w + "density", lo=0.0))
        object.__setattr__(self, "poisson",
                           _check_real(self.poisson, w + "poisson", lo=0.0, hi=0.5))
        object.__setattr__(self, "damping", _check_real(self.damping, w + "damping", lo=0.0,
                                                        lo_open=False, hi=1.0))
        if not isinstance(self.name, str):
            raise ConfigError(f"layer name must be a string, got {self.name!r}")

    @property
    def shear_modulus(self) -> float:
        """G = ρ Vs², Pa."""
        return self.density * self.vs ** 2

    @property
    def youngs_modulus(self) -> float:
        """E = 2G(1 + ν), Pa."""
        return 2.0 * self.shear_modulus * (1.0 + self.poisson)

    @property
    def bulk_modulus(self) -> float:
        """K = 2G(1 + ν) / (3(1 − 2ν)), Pa."""
        return self.youngs_modulus / (3.0 * (1.0 - 2.0 * self.poisson))

    @property
    def vp(self) -> float:
        """P-wave velocity Vp = Vs √(2(1 − ν)/(1 − 2ν)), m/s."""
        return _vp(self.vs, self.poisson)


@dataclass(frozen=True)
class Base:
    """What lies under the last layer: ``"rigid"``, or ``"elastic"`` with vs (m/s),
    density (kg/m³), an optional damping ratio and an optional Poisson's ratio (default
    :data:`DEFAULT_POISSON`; only the 2D ground's normal dashpot, rho V_p, reads it)."""

    type: str
    vs: float | None = None
    density: float | None = None
    damping: float = 0.0
    poisson: float = DEFAULT_POISSON

    def __post_init__(self):
        if self.type not in BASE_TYPES:
            raise ConfigError(f"base.type {self.type!r} is not known; use one of "
                              f"{', '.join(BASE_TYPES)}")
        if self.type == "elastic":
            for key in ("vs", "density"):
                if getattr(self, key) is None:
                    raise ConfigError(f"base.{key} is missing (an elastic base needs vs and "
                                      "density)")
                object.__setattr__(self, key, _check_real(getattr(self, key), f"base.{key}",
                                                          lo=0.0))
        else:
            for key in ("vs", "density"):
                if getattr(self, key) is not None:
                    raise ConfigError(f"base.{key} is only used with type = 'elastic'")
        object.__setattr__(self, "damping", _check_real(self.damping, "base.damping", lo=0.0,
                                                        lo_open=False, hi=1.0))
        if self.type == "rigid" and self.damping != 0.0:
            raise ConfigError("base.damping is only used with type = 'elastic'")
        object.__setattr__(self, "poisson", _check_real(self.poisson, "base.poisson", lo=0.0,
                                                        hi=0.5))

    @property
    def impedance(self) -> float | None:
        """ρ Vs of an elastic base, kg/(m² s); None for a rigid one."""
        return None if self.type == "rigid" else self.density * self.vs

    @property
    def vp(self) -> float | None:
        """P-wave velocity of an elastic base, m/s; None for a rigid one."""
        return None if self.type == "rigid" else _vp(self.vs, self.poisson)


@dataclass(frozen=True)
class SoilProfile:
    """Layers listed from the surface down, over a base."""

    layers: tuple
    base: Base
    name: str = "profile"

    def __post_init__(self):
        layers = tuple(self.layers)
        if not layers:
            raise ConfigError("a profile needs at least one layer")
        if not all(isinstance(layer, Layer) for layer in layers):
            raise ConfigError("SoilProfile.layers must hold Layer objects")
        if not isinstance(self.base, Base):
            raise ConfigError("SoilProfile.base must be a Base")
        if not isinstance(self.name, str):
            raise ConfigError(f"profile name must be a string, got {self.name!r}")
        object.__setattr__(self, "layers", layers)

    # --- geometry ------------------------------------------------------------------
    @property
    def bottoms(self) -> np.ndarray:
        """Depth of the bottom of each layer, m."""
        return np.cumsum([layer.thickness for layer in self.layers])

    @property
    def tops(self) -> np.ndarray:
        """Depth of the top of each layer, m (the first is 0)."""
        return np.concatenate(([0.0], self.bottoms[:-1]))

    @property
    def depth(self) -> float:
        """Total depth H of the layers, m."""
        return float(self.bottoms[-1])

    def layer_index_at(self, depth):
        """Index (0-based) of the layer holding each depth (m, down from the surface).

        A depth on an interface belongs to the layer below it, except the base depth H,
        which belongs to the last layer. Scalars give an int, arrays an int array of the
        same shape. Depths outside [0, H] raise ConfigError.
        """
        d = np.asarray(depth, dtype=np.float64)
        h = self.depth
        tol = _DEPTH_RTOL * h
        if not np.all(np.isfinite(d)):
            raise ConfigError("layer_index_at: depths must be finite")
        if d.size and (d.min() < -tol or d.max() > h + tol):
            bad = d.min() if d.min() < -tol else d.max()
            raise ConfigError(f"depth {bad:g} m is outside the profile (0 to {h:g} m)")
        idx = np.searchsorted(self.bottoms, d, side="right")
        idx = np.minimum(idx, len(self.layers) - 1)
        return int(idx) if d.ndim == 0 else idx.astype(np.int64)

    def property_at(self, depth, name: str):
        """A layer property at depth(s): any Layer field (``vs``, ``density``, ``poisson``,
        ``damping``, ``thickness``) or derived modulus (``shear_modulus``,
        ``youngs_modulus``, ``bulk_modulus``, ``vp``)."""
        valid = ("thickness", "vs", "density", "poisson", "damping",
                 "shear_modulus", "youngs_modulus", "bulk_modulus", "vp")
        if name not in valid:
            raise _unknown_key(name, valid, "property ")
        values = np.array([getattr(layer, name) for layer in self.layers])
        idx = self.layer_index_at(depth)
        out = values[idx]
        return float(out) if np.ndim(idx) == 0 else out

    # --- measures ------------------------------------------------------------------
    def travel_time(self) -> float:
        """Vertical shear-wave travel time Σ hᵢ/Vsᵢ through the layers, s."""
        return float(sum(layer.thickness / layer.vs for layer in self.layers))

    def average_vs(self) -> float:
        """Travel-time average shear-wave velocity H / Σ(hᵢ/Vsᵢ), m/s."""
        return self.depth / self.travel_time()

    def fundamental_frequency_estimate(self) -> float:
        """f₀ ≈ Vs_avg / (4H), Hz, with the travel-time average Vs (quarter-wavelength
        estimate; exact for one uniform layer on a rigid base)."""
        return self.average_vs() / (4.0 * self.depth)

    def to_dict(self) -> dict:
        """A plain dict that :func:`profile_from_dict` reads back to an equal profile."""
        layers = []
        for layer in self.layers:
            d = {"thickness": layer.thickness, "vs": layer.vs, "density": layer.density,
                 "poisson": layer.poisson, "damping": layer.damping}
            if layer.name:
                d["name"] = layer.name
            if layer.cohesion is not None:
                d.update(cohesion=layer.cohesion, phi=layer.phi)
            layers.append(d)
        base = {"type": self.base.type}
        if self.base.type == "elastic":
            base.update(vs=self.base.vs, density=self.base.density, damping=self.base.damping,
                        poisson=self.base.poisson)
        return {"name": self.name, "layers": layers, "base": base}


# --------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------
def _layer_from_dict(d, i: int, src: str):
    """(Layer, top or None, bottom or None) from the i-th (1-based) layer table."""
    where = f"{src}: layers[{i}]."
    if not isinstance(d, Mapping):
        raise ConfigError(f"{src}: layers[{i}] must be a table, got {type(d).__name__}")
    for key in d:
        if key not in _LAYER_KEYS:
            raise _unknown_key(key, _LAYER_KEYS, where)
    top = None if "top" not in d else _check_real(d["top"], where + "top", lo=0.0,
                                                  lo_open=False)
    bottom = None if "bottom" not in d else _check_real(d["bottom"], where + "bottom",
                                                        lo=0.0)
    if "thickness" in d:
        thickness = _check_real(d["thickness"], where + "thickness", lo=0.0)
        if top is not None and bottom is not None:
            tol = _DEPTH_RTOL * max(bottom, 1.0)
            if abs((bottom - top) - thickness) > tol:
                raise ConfigError(f"{where}thickness = {thickness:g} m disagrees with top = "
                                  f"{top:g} m and bottom = {bottom:g} m")
    elif top is not None and bottom is not None:
        if not bottom > top:
            raise ConfigError(f"{where}bottom ({bottom:g} m) must be below top ({top:g} m)")
        thickness = bottom - top
    else:
        raise ConfigError(f"{where}thickness is missing")
    values = {}
    for key in ("vs", "density"):
        if key not in d:
            raise ConfigError(f"{where}{key} is missing")
        values[key] = _check_real(d[key], where + key, lo=0.0)
    poisson = _check_real(d.get("poisson", DEFAULT_POISSON), where + "poisson", lo=0.0, hi=0.5)
    damping = _check_real(d.get("damping", 0.0), where + "damping", lo=0.0, lo_open=False,
                          hi=1.0)
    name = d.get("name", "")
    if not isinstance(name, str):
        raise ConfigError(f"{where}name must be a string, got {name!r}")
    strength = {}
    if ("cohesion" in d) != ("phi" in d):
        given, other = ("cohesion", "phi") if "cohesion" in d else ("phi", "cohesion")
        raise ConfigError(f"{where}{given} is given without {other}: a layer's strength needs "
                          f"both")
    if "cohesion" in d:
        strength["cohesion"] = _check_real(d["cohesion"], where + "cohesion", lo=0.0,
                                           lo_open=False)
        strength["phi"] = _check_real(d["phi"], where + "phi", lo=0.0, lo_open=False, hi=90.0)
        if strength["cohesion"] == 0.0 and strength["phi"] == 0.0:
            raise ConfigError(f"{where}cohesion and phi are both 0: the layer has no strength")
    layer = Layer(thickness=thickness, vs=values["vs"], density=values["density"],
                  poisson=poisson, damping=damping, name=name, **strength)
    return layer, top, bottom


def _base_from_dict(d, src: str) -> Base:
    where = f"{src}: base."
    if not isinstance(d, Mapping):
        raise ConfigError(f"{src}: base must be a table, got {type(d).__name__}")
    for key in d:
        if key not in _BASE_KEYS:
            raise _unknown_key(key, _BASE_KEYS, where)
    kind = d.get("type")
    if kind is None:
        raise ConfigError(f"{where}type is missing (use one of {', '.join(BASE_TYPES)})")
    if not isinstance(kind, str) or kind not in BASE_TYPES:
        close = difflib.get_close_matches(str(kind), BASE_TYPES, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"{where}type {kind!r} is not known; use one of "
                          f"{', '.join(BASE_TYPES)}{hint}")
    if kind == "elastic":
        vals = {}
        for key in ("vs", "density"):
            if key not in d:
                raise ConfigError(f"{where}{key} is missing (an elastic base needs vs and "
                                  "density)")
            vals[key] = _check_real(d[key], where + key, lo=0.0)
        damping = _check_real(d.get("damping", 0.0), where + "damping", lo=0.0,
                              lo_open=False, hi=1.0)
        poisson = _check_real(d.get("poisson", DEFAULT_POISSON), where + "poisson", lo=0.0,
                              hi=0.5)
        return Base("elastic", vs=vals["vs"], density=vals["density"], damping=damping,
                    poisson=poisson)
    for key in ("vs", "density", "damping", "poisson"):
        if key in d:
            raise ConfigError(f"{where}{key} is only used with type = 'elastic' (this base "
                              "is rigid)")
    return Base("rigid")


def profile_from_dict(d, source: str = "<dict>") -> SoilProfile:
    """Build and validate a :class:`SoilProfile` from a dict shaped like the TOML file."""
    src = str(source)
    if not isinstance(d, Mapping):
        raise ConfigError(f"{src}: a profile must be a table (dict), got {type(d).__name__}")
    for key in d:
        if key not in _TOP_KEYS:
            raise _unknown_key(key, _TOP_KEYS, f"{src}: ")
    name = d.get("name")
    if name is None:
        name = Path(src).stem if not src.startswith("<") else "profile"
    elif not isinstance(name, str):
        raise ConfigError(f"{src}: name must be a string, got {name!r}")
    raw_layers = d.get("layers")
    if raw_layers is None:
        raise ConfigError(f"{src}: layers is missing (add at least one [[layers]] table)")
    if isinstance(raw_layers, (str, bytes, Mapping)) or not hasattr(raw_layers, "__iter__"):
        raise ConfigError(f"{src}: layers must be an array of tables ([[layers]])")
    raw_layers = list(raw_layers)
    if not raw_layers:
        raise ConfigError(f"{src}: layers is empty (add at least one [[layers]] table)")
    layers, depth = [], 0.0
    prev_bottom_label = "the surface"
    for i, raw in enumerate(raw_layers, start=1):
        layer, top, bottom = _layer_from_dict(raw, i, src)
        tol = _DEPTH_RTOL * max(depth + layer.thickness, 1.0)
        label = f"layers[{i}]"
        if top is not None and abs(top - depth) > tol:
            gap = "a gap" if top > depth else "an overlap"
            raise ConfigError(
                f"{src}: {label}.top = {top:g} m leaves {gap} of {abs(top - depth):g} m with "
                f"{prev_bottom_label} (at {depth:g} m)")
        new_depth = depth + layer.thickness
        if bottom is not None and abs(bottom - new_depth) > tol:
            raise ConfigError(
                f"{src}: {label}.bottom = {bottom:g} m disagrees with its top ({depth:g} m) "
                f"plus thickness ({layer.thickness:g} m) = {new_depth:g} m")
        layers.append(layer)
        depth = new_depth
        prev_bottom_label = f"the bottom of {label}"
    base = _base_from_dict(d["base"], src) if "base" in d else Base("rigid")
    return SoilProfile(layers=tuple(layers), base=base, name=name)


def _toml_error(src: str, text: str, exc: tomllib.TOMLDecodeError) -> ConfigError:
    msg = str(exc)
    m = re.search(r"at line (\d+)", msg)
    line = m.group(1) if m else "1"
    return ConfigError(f"{src}:{line}: TOML syntax error: {msg}")


def profile_from_toml(text: str, source: str = "<toml>") -> SoilProfile:
    """Parse TOML text and build the profile (syntax errors name the line)."""
    if not isinstance(text, str):
        raise ConfigError(f"{source}: profile TOML must be text")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(str(source), text, exc) from None
    except RecursionError:
        raise ConfigError(f"{source}: the TOML is nested too deeply") from None
    return profile_from_dict(data, source=source)


def load_profile(path) -> SoilProfile:
    """Read and validate a profile TOML file."""
    src = str(path)
    try:
        raw = Path(path).read_bytes()
    except (OSError, TypeError) as exc:
        raise ConfigError(f"{src}: cannot read the profile: "
                          f"{getattr(exc, 'strerror', None) or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{src}:{line}: not UTF-8 text") from None
    return profile_from_toml(text, source=src)


def default_profile() -> SoilProfile:
    """The packaged ``default_column.toml``: 20 m in two layers (0-10 m Vs = 150 m/s,
    10-20 m Vs = 250 m/s), ρ = 2000 kg/m³, ν = 0.40, on a rigid base."""
    res = resources.files("taichi_sph") / "data" / "profiles" / "default_column.toml"
    return profile_from_toml(res.read_text(encoding="utf-8"), source="default_column.toml")
