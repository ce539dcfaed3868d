"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the momentum equation's stress term, in one
of two forms (compile-time).

``difference`` (the paper's eq. 2.10 applied to sigma): rho_i a_i gets
sum_j V_j (sigma_j - sigma_i) L_i grad_i W_ij. ``symmetric``:
sum_j V_j (sigma_i L_i + sigma_j L_j) grad_i W_ij = sum_j P_j grad_i W_ij - sigma_i L_i psi_i
with P_j = V_j sigma_j L_j (kept per particle by :meth:`finish`, the i-part added by
:meth:`own`): the operator that is exactly energy-dual to the CSPM strain rate
L_i sum_j V_j (v_j - v_i) (x) grad_i W_ij, so the semi-discrete system conserves energy for any
particle set and boundary, where the difference form has growing modes at boundaries (a 2D
lattice with free or roller edges blows up in a fraction of a second). In the interior (full
support, psi_i = 0) both forms coincide; the natural boundary condition is traction-free.

The part owns P; the solver's sweeps call :meth:`pair` per neighbour and :meth:`own` once."""
import taichi as ti

from .errors import ConfigError

FORMS = ("symmetric", "difference")


@ti.data_oriented
class MomentumForm:
    def __init__(self, solver, form: str):
        if form not in FORMS:
            raise ConfigError(f"momentum must be symmetric or difference, got {form!r}")
        self.s = solver
        self.form = form
        self.P = ti.Matrix.field(2, 2, float, shape=solver.n)   # V_i sigma_i L_i (symmetric)

    @ti.func
    def pair(self, i, j, dwk):
        """Neighbour j's term of rho_i times the stress part of particle i's acceleration."""
        f = ti.Vector.zero(float, 2)
        if ti.static(self.form == "difference"):
            f = self.s.vol_of(j) * ((self.s.s2(j) - self.s.s2(i)) @ (self.s.L[i] @ dwk))
        else:
            f = self.P[j] @ dwk
        return f

    @ti.func
    def own(self, i):
        """Particle i's own term (symmetric: -sigma_i L_i psi_i; difference: none)."""
        f = ti.Vector.zero(float, 2)
        if ti.static(self.form == "symmetric"):
            f = -(self.s.s2(i) @ (self.s.L[i] @ self.s.psi[i]))
        return f

    @ti.func
    def finish(self, i, s2):
        """After particle i's stress ``s2`` (in-plane block) is final: P_i (symmetric)."""
        if ti.static(self.form == "symmetric"):
            self.P[i] = self.s.vol_of(i) * (s2 @ self.s.L[i])
