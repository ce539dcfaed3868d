"""A part of :class:`~taichi_sph.solid2d.Solid2D`: Gray, Monaghan & Swift's (2001) artificial
stress against the tensile instability of SPH solids.

Each particle's tensile principal stresses sigma_d > 0 give R_d = -eps sigma_d / rho^2 in the
same principal axes (``update``, after the stress); a pair adds m_j f_ij^4 (R_i + R_j) grad W_ij
to the momentum equation, f_ij = W(r_ij) / W(dp) (``pair``). ``eps`` = 0: nothing compiled
(the solver's sweeps test ``eps > 0`` with ``ti.static``)."""
import taichi as ti

from .kernels import w_np


@ti.data_oriented
class ArtificialStress:
    def __init__(self, solver, eps: float):
        self.s = solver
        self.eps = float(eps)
        self.w_dp = float(w_np(solver.dp, solver.h, 2))   # W(dp), the pair factor's scale
        self.r = ti.Matrix.field(2, 2, float, shape=solver.n)

    @ti.func
    def update(self, i, s2):
        """R_i from the in-plane stress block ``s2`` of particle i."""
        # closed-form principal stresses of the in-plane block (robust when they coincide)
        m = 0.5 * (s2[0, 0] + s2[1, 1])
        rad = ti.sqrt(0.25 * (s2[0, 0] - s2[1, 1]) ** 2 + s2[0, 1] ** 2)
        th = 0.5 * ti.atan2(2.0 * s2[0, 1], s2[0, 0] - s2[1, 1])
        c, sn = ti.cos(th), ti.sin(th)
        Q = ti.Matrix([[c, -sn], [sn, c]])
        eig = ti.Vector([m + rad, m - rad])
        r = ti.Vector.zero(float, 2)
        rho2 = self.s.rho_of(i) * self.s.rho_of(i)
        for d in ti.static(range(2)):
            if eig[d] > 0.0:
                r[d] = -self.eps * eig[d] / rho2
        self.r[i] = Q @ ti.Matrix([[r[0], 0.0], [0.0, r[1]]]) @ Q.transpose()

    @ti.func
    def pair(self, i, j, k, dwk):
        """Pair (i, j) = neighbour k of i: m_j f_ij^4 (R_i + R_j) grad W_ij."""
        fij = self.s.grid.w[i, k] / self.w_dp
        f4 = fij * fij * fij * fij
        return self.s.mass_of(j) * f4 * ((self.r[i] + self.r[j]) @ dwk)
