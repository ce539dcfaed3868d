"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the pair viscosities of its momentum sweep.

- Monaghan's artificial viscosity (``alpha``, ``beta``): m_j Pi_ij grad W_ij with
  Pi_ij = (-alpha c_ij mu_ij - beta mu_ij |mu_ij|) / rho_ij, mu_ij = h v_ij . x_ij /
  (|x_ij|^2 + 0.01 h^2), on approaching pairs only (its shock-capturing switch) unless
  ``receding`` (a linear pair viscosity on separating pairs too, e.g. the granular column's
  physical viscosity); -beta mu |mu| is Monaghan's +beta mu^2 where mu < 0 (to the last bit)
  and stays dissipative for separating pairs.
- A Laplacian viscosity nu lap(v), nu = ``lap_alpha`` c h (the fixed-particle ground's weak
  damping of the grid-scale modes without the dispersion correction).

Each is compiled only where its coefficient is > 0 (the solver's sweeps test that with
``ti.static``)."""
import taichi as ti


@ti.data_oriented
class PairViscosity:
    def __init__(self, solver, alpha: float, beta: float, receding: bool, lap_alpha: float):
        self.s = solver
        self.alpha, self.beta = float(alpha), float(beta)
        self.receding = bool(receding)
        self.lap_alpha = float(lap_alpha)

    @ti.func
    def laplacian_pair(self, xi, vi, cpi, j, dwk):
        """Pair j's share of the Laplacian viscosity nu lap(v), nu = lap_alpha c h."""
        xij = xi - self.s.ps.x[j]
        nu = self.lap_alpha * self.s.h * 0.5 * (cpi + self.s.cp[j])
        return 2.0 * nu * self.s.vol_of(j) * xij.dot(dwk) / \
            (xij.norm_sqr() + 0.01 * self.s.h * self.s.h) * (vi - self.s.ps.v[j])

    @ti.func
    def monaghan_pair(self, xi, vi, cpi, rhoi, j, dwk):
        """m_j Pi_ij grad W_ij of Monaghan's viscosity (see the module doc)."""
        xij = xi - self.s.ps.x[j]
        vx = (vi - self.s.ps.v[j]).dot(xij)
        if ti.static(not self.receding):
            vx = ti.min(vx, 0.0)
        mu = self.s.h * vx / (xij.norm_sqr() + 0.01 * self.s.h * self.s.h)
        cbar = 0.5 * (cpi + self.s.cp[j])
        rbar = 0.5 * (rhoi + self.s.rho_of(j))
        pi_ij = (-self.alpha * cbar * mu - self.beta * mu * ti.abs(mu)) / rbar
        return self.s.mass_of(j) * pi_ij * dwk
