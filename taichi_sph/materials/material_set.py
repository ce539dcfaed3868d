"""Several materials in one solid: Mohr-Coulomb strengths (and elastic regions) looked up by
each particle's material id.

:class:`~taichi_sph.materials.mohr_coulomb.MohrCoulomb` holds one strength as compile-time
constants of its ``ti.func``; a model with regions of different strength needs them at run time.
:class:`MaterialSet` keeps, per material id, the peak and residual c, sin/cos phi and sin psi in a
small Taichi field and runs the same return mapping (the plane-strain closed form) with the
looked-up values. A material of the set is one of:

* ``None``: linear elastic (no return: the trial stress stands);
* a :class:`MohrCoulomb` without softening, or with the paper's law (peak until the first yield,
  the residual from that step on, as :meth:`MohrCoulomb.update`);
* a :class:`MohrCoulomb` marked ``nonlocal`` (its strength interpolated linearly from peak to
  residual by the degree of softening the solver's regularised law computes, as
  :meth:`MohrCoulomb.update_soft`).

A solid of one strength keeps using :class:`MohrCoulomb` itself (its constants compiled in): the
set is for models whose regions differ.
"""
import math

import numpy as np
import taichi as ti

from ..errors import ConfigError
from .elastic import hooke_increment
from .mohr_coulomb import (REGION_ELASTIC, MohrCoulomb, _mc_return_decomposed,
                           mc_yield_principal, principal_plane_strain,
                           principal_values_plane_strain)

MODE_ELASTIC, MODE_PEAK, MODE_PAPER, MODE_NONLOCAL = 0, 1, 2, 3

#: the columns of MaterialSet.table
COLUMNS = ("mode", "c", "sin_phi", "cos_phi", "sin_psi", "c_r", "sin_phi_r", "cos_phi_r",
           "sin_psi_r", "phi", "phi_r", "psi", "psi_r")


@ti.data_oriented
class MaterialSet:
    """Materials by id: ``materials[k]`` is ``None`` (elastic) or a ``MohrCoulomb`` (plane
    strain); ``nonlocal_ids``: the ids whose softening follows the solver's regularised law
    (the others with a residual strength follow the paper's law)."""

    has_plasticity = True

    def __init__(self, materials, nonlocal_ids=()):
        if not materials:
            raise ConfigError("a material set needs at least one material")
        rows = []
        for k, m in enumerate(materials):
            if m is None:
                rows.append([MODE_ELASTIC] + [0.0] * (len(COLUMNS) - 1))
                continue
            if not isinstance(m, MohrCoulomb):
                raise ConfigError(f"material {k}: a MaterialSet holds MohrCoulomb or None (elastic), "
                                  f"got {m!r}")
            r = math.radians
            psi_r = m.psi_residual_deg
            mode = MODE_NONLOCAL if k in nonlocal_ids else (MODE_PAPER if m.softening else MODE_PEAK)
            rows.append([mode, m.c, m.sin_phi, m.cos_phi, m.sin_psi, m.c_residual, m.sin_phi_r,
                         m.cos_phi_r, m.sin_psi_r, r(m.phi_deg), r(m.phi_residual_deg),
                         r(m.psi_deg), r(psi_r)])
        self.materials = list(materials)
        self.rows = np.asarray(rows, float)
        self.n_materials = len(rows)
        self.has_nonlocal = bool((self.rows[:, 0] == MODE_NONLOCAL).any())
        self.has_plasticity = bool((self.rows[:, 0] != MODE_ELASTIC).any())
        # read by Solid2D: cohesionless checks (open_packing) look at c
        self.c = float(self.rows[:, 1].max())
        self.c_residual = float(self.rows[:, 5].max())
        self.table = ti.field(float, shape=(self.n_materials, len(COLUMNS)))
        self.table.from_numpy(self.rows.astype(self.table.to_numpy().dtype))

    @ti.func
    def update_m(self, m, sigma, deps, G, lam, yielded, soft):
        """(sigma_new, deps_p, yielded_new) for material id ``m``; ``soft`` is the degree of
        softening in [0, 1] (read by the nonlocal materials only)."""
        trial = sigma + hooke_increment(deps, G, lam)
        mode = ti.cast(self.table[m, 0], ti.i32)
        c, sp, cp, spsi = self.table[m, 1], self.table[m, 2], self.table[m, 3], self.table[m, 4]
        y_new = yielded
        sig = trial
        deps_p = ti.Matrix.zero(float, 3, 3)
        if mode != MODE_ELASTIC:
            vals = principal_values_plane_strain(trial)
            if mode == MODE_PAPER:
                if yielded != 0 or mc_yield_principal(vals, c, sp, cp) > 0.0:
                    y_new = 1
                    c, sp, cp = self.table[m, 5], self.table[m, 6], self.table[m, 7]
                    spsi = self.table[m, 8]
            elif mode == MODE_NONLOCAL:
                c = c + (self.table[m, 5] - c) * soft
                phi = self.table[m, 9] + (self.table[m, 10] - self.table[m, 9]) * soft
                psi = self.table[m, 11] + (self.table[m, 12] - self.table[m, 11]) * soft
                sp, cp, spsi = ti.sin(phi), ti.cos(phi), ti.sin(psi)
            if mc_yield_principal(vals, c, sp, cp) > 0.0:
                vals2, Q2 = principal_plane_strain(trial)
                region = REGION_ELASTIC
                sig, deps_p, region = _mc_return_decomposed(trial, vals2, Q2, G, lam, c, sp, cp,
                                                            spsi)
                if region != REGION_ELASTIC:
                    y_new = 1
        return sig, deps_p, y_new

    def __repr__(self):
        return f"MaterialSet({self.materials!r}, nonlocal={self.has_nonlocal})"
