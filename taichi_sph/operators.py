"""SPH and CSPM operators on the cached neighbour lists of a :class:`NeighbourGrid`.

With V_j = m_j / rho_j and grad_i W_ij cached per pair:

- SPH value (eq. 2.4):       f_i = sum_j V_j f_j W_ij
- SPH gradient (eq. 2.5):    grad f_i = sum_j V_j (f_j - f_i) grad_i W_ij
- CSPM value (eq. 2.7):      f_i = sum_j V_j f_j W_ij / sum_j V_j W_ij
- CSPM gradient (2.8-2.10):  A_i^{ba} f_{,a} = F_i^b with
                             A_i^{ba} = sum_j V_j (x_j^a - x_i^a) d_b W_ij,
                             F_i^b = sum_j V_j (f_j - f_i) d_b W_ij,
  i.e. grad f_i = L_i sum_j V_j (f_j - f_i) grad_i W_ij with L_i = A_i^{-1} (the full dim x dim
  system, solved per particle). CSPM reproduces linear fields exactly.
- Boundary vector (eq. 3.7): psi_i = -sum_j V_j grad_i W_ij

Both gradients are stored in one form, the *gradient weights*
``gw[i, k] = V_j L_i grad_i W_ij`` (L_i = I for SPH), baked once per neighbour rebuild, so that
every pass of a step is a plain weighted difference:

    grad f_i = sum_k gw[i,k] (f_j - f_i),   (grad v)_i = sum_k (v_j - v_i) (x) gw[i,k],
    (div sigma)_i = sum_k (sigma_j - sigma_i) . gw[i,k]

Where A_i is near-singular (|det A_i| < ``det_min``: a particle with too few neighbours, e.g.
one thrown off the free surface) L_i falls back to the identity (plain SPH) for that particle;
``n_fallback`` counts them.
"""
import taichi as ti

METHODS = ("sph", "cspm")


@ti.data_oriented
class Operators:
    def __init__(self, ps, grid, method: str = "cspm", det_min: float = 1e-3, weights: bool = True):
        """``weights=False``: only the correction's :meth:`invert` and ``n_fallback`` (the 2D
        solver, which builds A_i and its gradients inside its own sweeps); no per-pair storage."""
        if method not in METHODS:
            from .errors import ConfigError
            raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        self.ps, self.grid, self.method = ps, grid, method
        self.dim = ps.dim
        self.det_min = det_min
        self.weights = weights
        if weights:
            self.L = ti.Matrix.field(self.dim, self.dim, float, shape=ps.n)
            self.gw = ti.Vector.field(self.dim, float, shape=(ps.n, grid.max_neighbours))
        self.n_fallback = ti.field(ti.i32, shape=())

    # ---------------------------------------------------------------- baking
    @ti.func
    def invert(self, A):
        """L = A^-1 for CSPM, I for SPH; I where |det A| < det_min (counted in n_fallback)."""
        L = ti.Matrix.identity(float, self.dim)
        if ti.static(self.method == "cspm"):
            det = A.determinant()
            if ti.abs(det) > self.det_min:
                L = A.inverse()
            else:
                ti.atomic_add(self.n_fallback[None], 1)
        return L

    @ti.func
    def geometry_pair(self, A, p, g, rij):
        """Neighbour j's share of A_i = sum_j V_j grad_i W_ij (x) (x_j - x_i) (eq. 2.8, the
        transpose of the module docstring's A^{ba}) and of psi_i = -sum_j V_j grad_i W_ij
        (eq. 3.7), with g = V_j grad_i W_ij and rij = x_i - x_j: returns (A, p) with it added.
        The one place these sums are written: this class's correction and psi, and the 2D
        solver's sweeps, which accumulate them beside their other sums."""
        return A - g.outer_product(rij), p - g

    @ti.func
    def correction(self, i):
        """L_i = A_i^{-1} (eq. 2.9) for CSPM, identity for SPH."""
        L = ti.Matrix.identity(float, self.dim)
        if ti.static(self.method == "cspm"):
            A = ti.Matrix.zero(float, self.dim, self.dim)
            p = ti.Vector.zero(float, self.dim)
            for k in range(self.grid.count[i]):
                j = self.grid.nbr[i, k]
                A, p = self.geometry_pair(A, p, self.ps.vol[j] * self.grid.dw[i, k],
                                          self.ps.x[i] - self.ps.x[j])
            L = self.invert(A)
        return L

    def bake(self):
        """Compute L_i and the gradient weights gw for the current neighbour lists."""
        if not self.weights:
            raise RuntimeError("Operators(weights=False) keeps no gradient weights to bake")
        self._bake()

    @ti.kernel
    def _bake(self):
        self.n_fallback[None] = 0
        for i in range(self.ps.n):
            L = self.correction(i)
            self.L[i] = L
            for k in range(self.grid.count[i]):
                j = self.grid.nbr[i, k]
                if ti.static(self.method == "cspm"):
                    self.gw[i, k] = self.ps.vol[j] * (L @ self.grid.dw[i, k])
                else:
                    self.gw[i, k] = self.ps.vol[j] * self.grid.dw[i, k]

    # ---------------------------------------------------------------- funcs for physics kernels
    @ti.func
    def grad_scalar(self, f: ti.template(), i):
        g = ti.Vector.zero(float, self.dim)
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            g += (f[j] - f[i]) * self.gw[i, k]
        return g

    @ti.func
    def grad_vector(self, f: ti.template(), i):
        """(grad f)_{ab} = d f_a / d x_b."""
        g = ti.Matrix.zero(float, self.dim, self.dim)
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            g += (f[j] - f[i]).outer_product(self.gw[i, k])
        return g

    @ti.func
    def div_tensor(self, s: ti.template(), i):
        """(div s)_a = d s_ab / d x_b."""
        d = ti.Vector.zero(float, self.dim)
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            d += (s[j] - s[i]) @ self.gw[i, k]
        return d

    @ti.func
    def psi(self, i):
        """psi_i = -sum_j V_j grad_i W_ij (eq. 3.7), uncorrected."""
        A = ti.Matrix.zero(float, self.dim, self.dim)
        p = ti.Vector.zero(float, self.dim)
        for k in range(self.grid.count[i]):
            j = self.grid.nbr[i, k]
            A, p = self.geometry_pair(A, p, self.ps.vol[j] * self.grid.dw[i, k],
                                      self.ps.x[i] - self.ps.x[j])
        return p

    @ti.func
    def shepard(self, i):
        """sum_j V_j W_ij (the denominator of eq. 2.7)."""
        s = 0.0
        for k in range(self.grid.count[i]):
            s += self.ps.vol[self.grid.nbr[i, k]] * self.grid.w[i, k]
        return s

    # ---------------------------------------------------------------- whole-field kernels
    @ti.kernel
    def gradient(self, f: ti.template(), out: ti.template()):
        """out_i = grad f_i with this method (bake() first)."""
        for i in range(self.ps.n):
            out[i] = self.grad_scalar(f, i)

    def interpolate(self, f, out):
        """out_i = the SPH value (eq. 2.4) or the CSPM value (eq. 2.7) of f."""
        if not self.grid.kernel_values:
            from .errors import ConfigError
            raise ConfigError("interpolation needs the kernel values W_ij: build the "
                              "NeighbourGrid with kernel_values=True")
        self._interpolate(f, out)

    @ti.kernel
    def _interpolate(self, f: ti.template(), out: ti.template()):
        """SPH value (eq. 2.4) or CSPM value (eq. 2.7)."""
        for i in range(self.ps.n):
            s = 0.0
            for k in range(self.grid.count[i]):
                j = self.grid.nbr[i, k]
                s += self.ps.vol[j] * f[j] * self.grid.w[i, k]
            if ti.static(self.method == "cspm"):
                s /= self.shepard(i)
            out[i] = s

    @ti.kernel
    def psi_field(self, out: ti.template()):
        for i in range(self.ps.n):
            out[i] = self.psi(i)
