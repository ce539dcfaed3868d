"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the paper's crack (free-surface) capture,
eqs. 3.6-3.7. A particle whose boundary vector psi_i = -sum_j V_j grad_i W_ij has
|psi_i| h >= ``eps`` is a boundary particle (FLAG_BOUNDARY, re-decided every time the
neighbour geometry is), and its stress is assigned zero where nothing else is prescribed on
it. ``eps`` is absolute here; :func:`taichi_sph.kernels.capture_threshold` turns a threshold
relative to a straight lattice edge's |psi| h (the slope's default) into it."""
import taichi as ti

from .particles import FLAG_BOUNDARY


@ti.data_oriented
class CrackCapture:
    def __init__(self, solver, eps: float):
        self.s = solver
        self.eps = float(eps)

    @ti.func
    def classify(self, i, psi):
        """Flag particle i a boundary particle where |psi| h >= eps, else clear the flag."""
        if psi.norm() * self.s.h >= self.eps:
            self.s.ps.flags[i] |= FLAG_BOUNDARY
        else:
            self.s.ps.flags[i] &= ~FLAG_BOUNDARY
