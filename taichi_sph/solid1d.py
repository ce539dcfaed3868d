"""The 1D linear wave system of the paper's Cases 1 and 2, on fixed (Eulerian) particles.

    rho dv/dt = d(sigma)/dx + rho b(t) + rho nu d2v/dx2          (eqs. 3.1 / 3.3)
    d(sigma)/dt = M dv/dx                                          (eqs. 3.2 / 3.4)

M is Young's modulus E for the bar (uniaxial strain as the paper states it) and the shear modulus
G for the soil column. Derivatives are SPH (eq. 2.5) or CSPM (eqs. 2.8-2.10) by the baked gradient
weights of :class:`~taichi_sph.operators.Operators`; the neighbour lists are built once (the
particles do not move) and no plasticity or rebuild code is compiled in.

Boundary values are assigned explicitly on the end particles, as the paper does:

- ``left="fixed"``: v_0 = 0 (the bar's clamped end; the rigid base of the column in the frame
  moving with the base).
- ``left="dashpot"``: a compliant elastic half-space (Lysmer / Joyner-Chen): the base particle's
  stress is assigned sigma_0 = Z (v_0 - v_in(t)), Z = rho_b V_b and v_in the outcrop velocity
  (twice the incident wave); the half-space radiates the down-going wave.
- the last particle carries an imposed stress ``load[n]`` (sigma(t) on the bar, 0 at the free
  surface of the column).

Stability. The CSPM operator is not antisymmetric near the ends and, with explicit boundary
values, the semi-discrete system has a few growing modes for kh >= 2.5 (eigenvalues with positive
real part, see ``benchmarks/stability_eigen.py``). A weak artificial viscosity nu d2v/dx2 with
nu = alpha c h (Brookshaw's SPH Laplacian, symmetric, so purely dissipative) moves every
eigenvalue into the left half plane; with the default alpha = 0.05 it also reduces the dispersion
error of both methods, so accuracy does not suffer (see the tests).

Material damping (optional, Rayleigh, as the FEM reference's ``C = a M + b K`` per layer):
per-particle coefficients ``damping_alpha`` a_i (1/s) and ``damping_beta`` b_i (s) add

    rho dv/dt += -rho a v + d(sigma_v)/dx,   sigma_v = b M dv/dx    (Kelvin-Voigt stress)

i.e. the mass-proportional part damps the velocity of the solver's frame (relative to the base
for a rigid base, absolute with a dashpot), the stiffness-proportional part is a viscous stress
assigned zero on the loaded (free-surface) particle and on a dashpot base, whose assigned stress
is the whole traction. Both are explicit; :func:`stable_dt_damped` gives the step they allow.
Without them (the default) nothing of this is compiled in.

Time integration: symplectic (semi-implicit) Euler, the paper's explicit scheme: v first from
sigma^n, then sigma from v^{n+1}. Many steps run inside one kernel launch (the system is small;
the outer loop over steps is serial).
"""
import numpy as np
import taichi as ti

from .particles import FLAG_FIXED


@ti.data_oriented
class Wave1D:
    def __init__(self, ps, ops, modulus, *, left: str = "fixed", dashpot_impedance: float = 0.0,
                 viscosity_alpha: float = 0.05, probes: dict | None = None, record_every: int = 1,
                 n_records: int = 1, damping_alpha=None, damping_beta=None):
        assert ps.dim == 1
        self.ps, self.ops, self.grid = ps, ops, ops.grid
        self.n = ps.n
        self.left = left
        self.h = ops.grid.h
        self.M = ti.field(float, shape=self.n)
        self.c = ti.field(float, shape=self.n)
        self.acc = ti.field(float, shape=self.n)       # absolute acceleration (minus body force)
        self.M.from_numpy(np.asarray(modulus, dtype=float).astype(self.M.to_numpy().dtype))
        rho = ps.rho.to_numpy()
        self.c.from_numpy(np.sqrt(np.asarray(modulus, float) / rho).astype(rho.dtype))
        self.alpha = float(viscosity_alpha)
        self.Z = float(dashpot_impedance)
        self.probe_names = list((probes or {}).keys())
        idx = list((probes or {}).values()) or [0]
        self.n_probes = len(idx)
        self.probe_idx = ti.field(ti.i32, shape=self.n_probes)
        self.probe_idx.from_numpy(np.asarray(idx, dtype=np.int32))
        self.record_every = int(record_every)
        self.n_records = int(n_records)
        self.rec_v = ti.field(float, shape=(self.n_records, self.n_probes))
        self.rec_a = ti.field(float, shape=(self.n_records, self.n_probes))
        self.vmax = ti.field(float, shape=())
        a = np.zeros(self.n) if damping_alpha is None else np.broadcast_to(
            np.asarray(damping_alpha, float), (self.n,))
        b = np.zeros(self.n) if damping_beta is None else np.broadcast_to(
            np.asarray(damping_beta, float), (self.n,))
        if np.any(a < 0) or np.any(b < 0):
            raise ValueError("damping coefficients must be non-negative")
        self.mass_damped = bool(np.any(a > 0))
        self.kelvin_voigt = bool(np.any(b > 0))
        if self.mass_damped:
            self.ray_a = ti.field(float, shape=self.n)
            self.ray_a.from_numpy(a.astype(rho.dtype))
        if self.kelvin_voigt:
            self.ray_b = ti.field(float, shape=self.n)
            self.ray_b.from_numpy(b.astype(rho.dtype))
            self.sig_v = ti.field(float, shape=self.n)

    def probe_records(self, n: int | None = None) -> tuple:
        """The probes' records so far: (v, a) float arrays (n, n_probes), the first ``n``
        records (None: all kept)."""
        n = self.n_records if n is None else min(int(n), self.n_records)
        return (self.rec_v.to_numpy()[:n].astype(float), self.rec_a.to_numpy()[:n].astype(float))

    @ti.func
    def laplacian_v(self, i):
        """Brookshaw: 2 sum_j V_j (v_i - v_j) (x_ij . grad W_ij) / (r^2 + 0.01 h^2), nu_ij = alpha h c_ij."""
        lap = 0.0
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            xij = self.ps.x[i][0] - self.ps.x[j][0]
            nu = self.alpha * self.h * 0.5 * (self.c[i] + self.c[j])
            lap += 2.0 * nu * self.ps.vol[j] * (self.ps.v[i][0] - self.ps.v[j][0]) * xij * \
                self.grid.dw[i, k][0] / (xij * xij + 0.01 * self.h * self.h)
        return lap

    @ti.func
    def dsig_dx(self, i):
        d = 0.0
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            d += (self.ps.stress[j][0, 0] - self.ps.stress[i][0, 0]) * self.ops.gw[i, k][0]
        return d

    @ti.func
    def dsigv_dx(self, i):
        d = 0.0
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            d += (self.sig_v[j] - self.sig_v[i]) * self.ops.gw[i, k][0]
        return d

    @ti.func
    def dv_dx(self, i):
        d = 0.0
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            d += (self.ps.v[j][0] - self.ps.v[i][0]) * self.ops.gw[i, k][0]
        return d

    @ti.kernel
    def advance(self, n0: ti.i32, nsteps: ti.i32, dt: float, load: ti.types.ndarray(),
                body: ti.types.ndarray(), vin: ti.types.ndarray()):
        """Steps n0 .. n0+nsteps-1. ``load[n]``: stress on the last particle at t_n; ``body[n]``:
        body acceleration; ``vin[n]``: outcrop velocity for the dashpot."""
        last = self.n - 1
        ti.loop_config(serialize=True)
        for s in range(nsteps):
            n = n0 + s
            self.ps.stress[last][0, 0] = load[n]
            if ti.static(self.left == "dashpot"):
                self.ps.stress[0][0, 0] = self.Z * (self.ps.v[0][0] - vin[n])
            if ti.static(self.kelvin_voigt):
                for i in range(self.n):
                    self.sig_v[i] = self.ray_b[i] * self.M[i] * self.dv_dx(i)
                self.sig_v[last] = 0.0
                if ti.static(self.left == "dashpot"):
                    self.sig_v[0] = 0.0
            for i in range(self.n):
                a = self.dsig_dx(i) / self.ps.rho[i]
                if ti.static(self.alpha > 0.0):
                    a += self.laplacian_v(i)
                if ti.static(self.kelvin_voigt):
                    a += self.dsigv_dx(i) / self.ps.rho[i]
                if ti.static(self.mass_damped):
                    a -= self.ray_a[i] * self.ps.v[i][0]
                self.acc[i] = a
            for i in range(self.n):
                self.ps.v[i][0] += dt * (self.acc[i] + body[n])
                if self.ps.flags[i] & FLAG_FIXED:
                    self.ps.v[i][0] = 0.0
            for i in range(self.n):
                self.ps.stress[i][0, 0] += dt * self.M[i] * self.dv_dx(i)
            self.ps.stress[last][0, 0] = load[n + 1]
            m = n + 1
            if m % self.record_every == 0:
                r = m // self.record_every
                if r < self.n_records:
                    for p in range(self.n_probes):
                        q = self.probe_idx[p]
                        self.rec_v[r, p] = self.ps.v[q][0]
                        self.rec_a[r, p] = self.acc[q]
            for i in range(self.n):
                ti.atomic_max(self.vmax[None], ti.abs(self.ps.v[i][0]))


def stable_dt_damped(dp: float, c_max: float, cfl: float, gamma_max: float = 0.0) -> float:
    """Time step with explicit damping: cfl times the critical step of symplectic Euler on the
    damped mode v' = -w^2 u - gamma v, which is stable for w^2 dt^2 + 2 gamma dt <= 4, i.e.
    dt <= (sqrt(gamma^2 + 4 w^2) - gamma) / w^2, taken at w = 2 c_max / dp with the damping rate
    gamma_max = max_i (a_i + b_i w^2) of that mode. Equals :func:`stable_dt` when gamma_max = 0."""
    w = 2.0 * c_max / dp
    g = float(gamma_max)
    return cfl * (np.sqrt(g * g + 4.0 * w * w) - g) / (w * w)


def stable_dt(dp: float, c_max: float, cfl: float) -> float:
    """CFL time step dt = cfl * dp / c_max (symplectic Euler on this system is stable for
    omega_max dt < 2 and omega_max is about c_max / dp for the cubic spline)."""
    return cfl * dp / c_max


# ------------------------------------------------------------------------------------------
# The semi-discrete operator as a matrix (NumPy), for the eigenvalue analysis of stability
# ------------------------------------------------------------------------------------------
def operator_matrix(ps, ops, modulus, *, left: str = "fixed", dashpot_impedance: float = 0.0,
                    viscosity_alpha: float = 0.0, damping_alpha=None, damping_beta=None,
                    parts: bool = False):
    """The matrix A of the homogeneous semi-discrete system dz/dt = A z that :class:`Wave1D`
    integrates (no load, no body force, no input), built from the same baked gradient weights.

    Unknowns z = (v_free, sigma_free): the velocities except a fixed base particle's (v_0 = 0),
    the stresses except the loaded last particle's (sigma_{N-1} = 0) and, with a dashpot, the
    base particle's (sigma_0 = Z v_0, substituted). With ``parts=True`` returns
    ``(A0, Lb, iv, isg)``: the operator without artificial viscosity and the artificial-viscosity
    block per unit alpha (A = A0 + alpha * Lb in the v-v block), so a ladder of alphas costs one
    assembly.
    """
    n = ps.n
    cnt = ops.grid.count.to_numpy()
    nbr = ops.grid.nbr.to_numpy()
    gw = ops.gw.to_numpy()[..., 0].astype(float)
    dwk = ops.grid.dw.to_numpy()[..., 0].astype(float)
    x = ps.x.to_numpy()[:, 0].astype(float)
    vol = ps.vol.to_numpy().astype(float)
    rho = ps.rho.to_numpy().astype(float)
    M = np.broadcast_to(np.asarray(modulus, float), (n,))
    c = np.sqrt(M / rho)
    h = float(ops.grid.h)
    D = np.zeros((n, n))
    Lb = np.zeros((n, n))
    for i in range(n):
        for k in range(cnt[i]):
            j = nbr[i, k]
            D[i, j] += gw[i, k]
            D[i, i] -= gw[i, k]
            xij = x[i] - x[j]
            f = 2.0 * h * 0.5 * (c[i] + c[j]) * vol[j] * xij * dwk[i, k] / (xij * xij + 0.01 * h * h)
            Lb[i, i] += f
            Lb[i, j] -= f
    Vv = np.zeros((n, n))                       # v-v block without artificial viscosity
    if damping_beta is not None and np.any(np.asarray(damping_beta) > 0):
        Bm = (np.broadcast_to(np.asarray(damping_beta, float), (n,)) * M)[:, None] * D
        Bm[n - 1] = 0.0
        if left == "dashpot":
            Bm[0] = 0.0
        Vv += (D @ Bm) / rho[:, None]
    if damping_alpha is not None:
        Vv -= np.diag(np.broadcast_to(np.asarray(damping_alpha, float), (n,)))
    Dv = D / rho[:, None]
    Ds = M[:, None] * D
    if left == "dashpot":
        iv, isg = np.arange(0, n), np.arange(1, n - 1)
        Vv[:, 0] += Dv[:, 0] * float(dashpot_impedance)      # sigma_0 = Z v_0
    else:
        iv, isg = np.arange(1, n), np.arange(0, n - 1)
    A0 = np.block([[Vv[np.ix_(iv, iv)], Dv[np.ix_(iv, isg)]],
                   [Ds[np.ix_(isg, iv)], np.zeros((isg.size, isg.size))]])
    L = np.zeros_like(A0)
    L[:iv.size, :iv.size] = Lb[np.ix_(iv, iv)]
    if parts:
        return A0, L, iv, isg
    return A0 + float(viscosity_alpha) * L


def max_growth_rate(A) -> float:
    """max Re(lambda) over the eigenvalues of A (1/s): > 0 means a growing mode."""
    return float(np.linalg.eigvals(A).real.max())


#: Artificial-viscosity ladder of :func:`least_stable_viscosity`, weakest first.
VISCOSITY_LADDER = (0.0, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)


def least_stable_viscosity(A0, L, t_end: float, ladder=VISCOSITY_LADDER, amplification=0.01):
    """The first alpha of ``ladder`` for which no eigenvalue of A0 + alpha L grows by more than
    a factor exp(amplification) over ``t_end`` (max Re(lambda) <= amplification / t_end, with a
    round-off floor of 1e-10 |lambda|_max). Returns ``(alpha, max_re, rates)`` with the max
    Re(lambda) of every rung tried; ``alpha`` is None if no rung is stable.

    Why a ladder and not one alpha: the undamped operator is non-normal, so a symmetric,
    dissipative term does not always move every eigenvalue left; a weak one can even push the
    fundamental mode into the right half-plane (e.g. CSPM, dp = 2 m, kh = 2.9 on the default
    column: stable at alpha = 0, growing at 0.01, stable again at 0.05). The eigenvalues of the
    actual operator decide, and the least viscosity that passes keeps the numerical damping of
    the physical modes as small as it can be."""
    rates = []
    for a in ladder:
        lam = np.linalg.eigvals(A0 + a * L)
        r = float(lam.real.max())
        rates.append((float(a), r))
        tol = max(amplification / float(t_end), 1e-10 * float(np.abs(lam).max()))
        if r <= tol:
            return float(a), r, rates
    return None, rates[-1][1], rates
