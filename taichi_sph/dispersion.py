"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the compact-stencil dispersion correction of
fixed-particle solids and its grid-scale viscosity.

a_i += beta G_i / rho_i (C(u)_i - (div grad u)_i), with u the displacement, C the compact
(nearest-neighbour, 5-point on a lattice) Laplacian and div grad u the same CSPM
divergence-of-gradient the stress goes through. Both are consistent approximations of the
Laplacian, so the term is O(dp^2) for smooth fields; ``beta`` (see
:func:`~taichi_sph.solid2d.dispersion_beta`) cancels the leading (k dp)^2 dispersion of the
collocated first-derivative pair along the lattice axes, and the term gives the odd-even
(zero-energy) pattern the stiffness the wide stencil does not. A particle without a nearest
neighbour on one side (the free surface) counts the opposite one twice (zero normal derivative,
the traction-free condition of a laterally uniform layer).

With a plastic material the term is off on particles that have yielded (``gate``, the default;
compile-time): it is an elastic-wave correction, and on the total displacement of a yielding
zone its elastic O(dp^2) stiffness resists localisation (measured on the Case 3 ground: the
bottom-corner concentration and the bands smoothed away, eta against the FEM stuck at 1e-2
from dp 0.5 m on).

``hyper`` (alpha_h, needs beta > 0): the same operator pair on the velocity as a viscosity,
a_i += alpha_h h c_p,i (C(v)_i - (div grad v)_i): O(dp^2 k^4), so it leaves the resolved waves
alone and damps the grid-scale modes the difference form lets grow at truncated rows.

The part owns grad u (integrated in pass 1, :meth:`record`), grad v and the compact weights;
the solver's sweeps call :meth:`own`, :meth:`pair` and :meth:`terms`. beta = 0: nothing
compiled (the sweeps test ``beta > 0`` with ``ti.static``)."""
import taichi as ti

from .errors import ConfigError
from .particles import FLAG_DASHPOT


@ti.data_oriented
class DispersionCorrection:
    def __init__(self, solver, beta: float, hyper: float, gate: bool = True):
        self.s = solver
        self.beta = float(beta)
        self.hyper = float(hyper)
        self.gate = bool(gate)
        if self.hyper < 0.0 or (self.hyper > 0.0 and self.beta <= 0.0):
            raise ConfigError(f"hyper_alpha={hyper!r} must be >= 0, and > 0 only with the "
                              f"dispersion correction on")
        if self.beta < 0.0:
            raise ConfigError(f"dispersion_beta must be >= 0, got {beta!r}")
        on = self.beta > 0.0
        if on and solver.lagrangian:
            raise ConfigError("the dispersion correction is for fixed-particle (Case 3) solids "
                              "only: it works on the displacement of a fixed lattice")
        if on and solver.momentum != "difference":
            raise ConfigError("the dispersion correction needs momentum='difference' (it "
                              "corrects that operator)")
        n = solver.n if on else 1
        slots = solver.grid.max_neighbours + 1
        self.Gu = ti.Matrix.field(2, 2, float, shape=n)      # grad u, integrated
        self.Gv = ti.Matrix.field(2, 2, float, shape=n if self.hyper > 0.0 else 1)
        self.cw = ti.field(float, shape=(n, slots if on else 1))
        if on:
            from .solid2d import compact_weights
            ps, grid = solver.ps, solver.grid
            self.cw.from_numpy(compact_weights(ps.x.to_numpy().astype(float),
                                               grid.nbr.to_numpy(), grid.count.to_numpy(),
                                               solver.dp, solver.n_own)
                               .astype(ps.rho.to_numpy().dtype))

    @ti.func
    def record(self, i, dt, L2):
        """Pass 1: particle i's velocity gradient ``L2`` this step (grad u += dt L2)."""
        if ti.static(self.beta > 0.0):
            self.Gu[i] += dt * L2
        if ti.static(self.hyper > 0.0):
            self.Gv[i] = L2

    @ti.func
    def surface_grad(self, g, i):
        """A gradient (of u or v) as the momentum equation sees it at particle i: zero where
        the stress is assigned zero (the free surface), as sigma is."""
        out = g
        if self.s.stress_zeroed(i):
            out = ti.Matrix.zero(float, 2, 2)
        return out

    @ti.func
    def compact_minus_wide(self, i, k, j, ldw, dval, dgrad):
        """Pair k (particle j) of C(f)_i - (div grad f)_i, the correction's operator pair, from
        f_j - f_i, (grad f)_j - (grad f)_i and L_i grad_i W_ij."""
        return self.cw[i, k] * dval - self.s.vol_of(j) * (dgrad @ ldw)

    @ti.func
    def own(self, i):
        """(u_i, grad u_i, grad v_i) as the sweep's pair terms read them."""
        ui = ti.Vector.zero(float, 2)
        gui = ti.Matrix.zero(float, 2, 2)
        gvi = ti.Matrix.zero(float, 2, 2)
        if ti.static(self.beta > 0.0):
            ui, gui = self.s.u[i], self.surface_grad(self.Gu[i], i)
        if ti.static(self.hyper > 0.0):
            gvi = self.surface_grad(self.Gv[i], i)
        return ui, gui, gvi

    @ti.func
    def pair(self, i, k, j, dwk, ui, gui, vi, gvi, corr_u, corr_v):
        """Neighbour k (particle j) of i added to the sums C(u) - div grad u (``corr_u``) and
        C(v) - div grad v (``corr_v``); returns them."""
        ldw = self.s.L[i] @ dwk
        corr_u += self.compact_minus_wide(i, k, j, ldw, self.s.u[j] - ui,
                                          self.surface_grad(self.Gu[j], j) - gui)
        if ti.static(self.hyper > 0.0):
            corr_v += self.compact_minus_wide(i, k, j, ldw, self.s.ps.v[j] - vi,
                                              self.surface_grad(self.Gv[j], j) - gvi)
        return corr_u, corr_v

    @ti.func
    def terms(self, i, corr_u, corr_v, gui, gvi, rhoi, cpi):
        """Particle i's two accelerations from the finished sums: the stiffness term
        beta G_i / rho_i (C(u) - div grad u) (off where the particle has yielded, with
        ``gate``) and the grid-scale viscosity alpha_h h c_p (C(v) - div grad v). On the
        compliant base's dashpot row the missing neighbour below is not mirrored (the row
        carries a traction, so its normal derivative is not zero) but taken from the row's own
        vertical gradient, f_below = f_above - 2 dp df/dy: the compact sum less (2/dp) df/dy."""
        corr = ti.Vector.zero(float, 2)
        visc = ti.Vector.zero(float, 2)
        if ti.static(self.beta > 0.0):
            on = 1.0
            if ti.static(self.s.plastic and self.gate):
                on = 1.0 - ti.cast(self.s.yielded[i] != 0, float)
            if ti.static(self.s.base.on):
                if self.s.ps.flags[i] & FLAG_DASHPOT:
                    corr_u -= (2.0 / self.s.dp) * ti.Vector([gui[0, 1], gui[1, 1]])
                    corr_v -= (2.0 / self.s.dp) * ti.Vector([gvi[0, 1], gvi[1, 1]])
            corr = on * self.beta * self.s.G[i] / rhoi * corr_u
        if ti.static(self.hyper > 0.0):
            visc = self.hyper * self.s.h * cpi * corr_v
        return corr, visc
