"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the paper's crack (free-surface) capture,
eqs. 3.6-3.7. A particle whose boundary vector psi_i = -sum_j V_j grad_i W_ij has
|psi_i| h >= ``eps`` is a boundary particle (FLAG_BOUNDARY, re-decided every time the
neighbour geometry is), and its stress is assigned zero where nothing else is prescribed on
it. ``eps`` is absolute here; :func:`taichi_sph.kernels.capture_threshold` turns a threshold
relative to a straight lattice edge's |psi| h (the slope's default) into it.

What a captured particle's stress is (``stress``, compile-time):

- ``"zero"`` (the paper's): assigned zero.
- ``"kept"``: it keeps its own stress, and its gradients (of velocity, and the momentum's
  P_i = sigma_i L_i^T) are plain SPH's (L_i = I). On the truncated support of a surface
  particle plain SPH's symmetric momentum form pushes back on a stress with a normal component
  (the kernel sum -psi_i sigma_i) and not on one along the surface (psi_i . sigma_i = 0 for
  sigma = s t t^T with t normal to psi): the surface carries no traction, weakly, and keeps the
  stress along it. A stress-free surface particle is held only by its neighbours' stress; on a
  stair-stepped face flatter than about 50 deg every face particle is a lattice corner and
  captured, and the stress-free skin slides down the face under gravity whatever its strength
  (``benchmarks/capture_skin.py``; benchmarks/README.md, "The face's skin under the capture").
"""
import taichi as ti

from .config import CAPTURE_STRESSES
from .particles import FLAG_BOUNDARY


@ti.data_oriented
class CrackCapture:
    def __init__(self, solver, eps: float, stress: str = "zero"):
        if stress not in CAPTURE_STRESSES:
            from .errors import ConfigError
            raise ConfigError(f"capture_stress must be one of {', '.join(CAPTURE_STRESSES)}, "
                              f"got {stress!r}")
        self.s = solver
        self.eps = float(eps)
        self.kept = stress == "kept"

    @ti.func
    def classify(self, i, psi):
        """Flag particle i a boundary particle where |psi| h >= eps, else clear the flag."""
        if psi.norm() * self.s.h >= self.eps:
            self.s.ps.flags[i] |= FLAG_BOUNDARY
        else:
            self.s.ps.flags[i] &= ~FLAG_BOUNDARY
