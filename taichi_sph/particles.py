"""ParticleState: the particle struct-of-arrays as Taichi fields, sized once.

Fields (all of capacity ``n``):

- ``x``, ``v``: position and velocity, ``ti.Vector(dim)`` [m], [m/s]
- ``mass`` [kg] (per unit area in 2D, per unit cross-section in 1D), ``rho`` [kg/m^3],
  ``vol`` = mass / rho [m^dim]
- ``stress``: Cauchy stress, ``ti.Matrix(dim, dim)`` [Pa], tension positive (when with_stress)
- ``stress_zz``: the out-of-plane normal stress of plane strain [Pa] (when plane_strain)
- ``flags``: bit set of ``FLAG_*`` (fixed, roller, free surface, captured boundary, ...)
- ``material``: material id (int)
- extra fields by name, e.g. ``plastic_strain``, given as (shape, dtype)
"""
from __future__ import annotations

import numpy as np
import taichi as ti

from .errors import ConfigError

# flag bits
FLAG_FIXED = 1            # velocity prescribed (moves with the base)
FLAG_ROLLER_X = 2         # horizontal velocity prescribed, vertical free
FLAG_ROLLER_Y = 4         # vertical velocity prescribed, horizontal free
FLAG_STRESS_FREE = 8      # free-surface particle: stress assigned explicitly (zero)
FLAG_TRACTION = 16        # stress assigned explicitly from a load history
FLAG_BOUNDARY = 32        # captured boundary particle (|psi| >= eps, eq. 3.6)
FLAG_DASHPOT = 64         # compliant-base particle (Lysmer dashpot)
FLAG_FREEFIELD = 128      # side particle coupled to a free-field column


class ParticleState:
    """Taichi SoA fields for ``n`` particles in ``dim`` dimensions."""

    def __init__(self, dim: int, n: int, *, with_stress: bool = True, plane_strain: bool = False,
                 extra: dict | None = None):
        if dim not in (1, 2, 3):
            raise ConfigError(f"dim must be 1, 2 or 3, got {dim}")
        if n < 1:
            raise ConfigError(f"a scene needs at least one particle, got n={n}")
        self.dim, self.n = dim, int(n)
        self.x = ti.Vector.field(dim, float, shape=n)
        self.v = ti.Vector.field(dim, float, shape=n)
        self.mass = ti.field(float, shape=n)
        self.rho = ti.field(float, shape=n)
        self.vol = ti.field(float, shape=n)
        self.flags = ti.field(ti.i32, shape=n)
        self.material = ti.field(ti.i32, shape=n)
        self.with_stress, self.plane_strain = with_stress, plane_strain
        self.stress = ti.Matrix.field(dim, dim, float, shape=n) if with_stress else None
        self.stress_zz = ti.field(float, shape=n) if plane_strain else None
        self.extra = {}
        for name, (shape, dtype) in (extra or {}).items():
            if shape == ():
                f = ti.field(dtype, shape=n)
            elif len(shape) == 1:
                f = ti.Vector.field(shape[0], dtype, shape=n)
            else:
                f = ti.Matrix.field(shape[0], shape[1], dtype, shape=n)
            self.extra[name] = f
            setattr(self, name, f)

    def field(self, name: str):
        f = getattr(self, name, None)
        if f is None:
            raise KeyError(f"ParticleState has no field {name!r}")
        return f

    def from_numpy(self, **arrays) -> None:
        """Load named fields from NumPy arrays (shape-checked); sets vol = mass/rho if given."""
        for name, arr in arrays.items():
            f = self.field(name)
            arr = np.asarray(arr)
            ref = f.to_numpy()
            want = ref.shape
            if arr.shape != want:
                if name in ("x", "v") and self.dim == 1 and arr.shape == (self.n,):
                    arr = arr[:, None]
                else:
                    raise ConfigError(f"particle field {name!r} needs shape {want}, got {arr.shape}")
            f.from_numpy(np.ascontiguousarray(arr, dtype=ref.dtype))
        if "mass" in arrays and "rho" in arrays and "vol" not in arrays:
            self.vol.from_numpy((np.asarray(arrays["mass"], float) / np.asarray(arrays["rho"], float))
                                .astype(self.vol.to_numpy().dtype))

    def to_numpy(self, *names) -> dict:
        return {name: self.field(name).to_numpy() for name in names}
