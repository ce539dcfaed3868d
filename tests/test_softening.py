"""The regularised softening law: ``MohrCoulomb.update_soft`` (the strength interpolated by the
degree of softening), ``NonlocalSoftening`` (the over-nonlocal plastic strain averaged through a
background grid of quadratic B-splines) and its use in ``Solid2D(softening=...)``.

References used here, all computed independently of the code under test:

* the element law against plain ``MohrCoulomb`` materials with the interpolated constants and
  ``yield_function_numpy`` (eigvalsh);
* the averaging operator against a dense NumPy evaluation of the module docstring's formula,
  w(x_i, x_j) = sum_I N_I(x_i) N_I(x_j), with N the symmetric quadratic B-spline
  N(r) = 3/4 - r^2 (|r| < 1/2), (3/2 - |r|)^2 / 2 (1/2 <= |r| < 3/2), 0 beyond, written out here
  (only the grid's placement, ``lo_np`` and ``dx``, is read from the object);
* the band width of a sheared strip against the physical expectation: no length in the law -> a
  band of a few particle spacings; a material length ell -> a band of the order of ell whatever
  the spacing.
"""
import math

import numpy as np
import pytest
import taichi as ti

# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


def bspline2(r):
    """Quadratic B-spline N(r) (support |r| < 1.5), NumPy, vectorised."""
    a = np.abs(r)
    return np.where(a < 0.5, 0.75 - a * a, np.where(a < 1.5, 0.5 * (1.5 - a) ** 2, 0.0))


def dense_average(soft, x_eval, x_src, vol, eps):
    """eps_bar(x_eval) = sum_IJ N_IJ(x_eval) num_IJ / sum_IJ N_IJ(x_eval) den_IJ with
    num_IJ = sum_j N_IJ(x_j) V_j eps_j, den_IJ = sum_j N_IJ(x_j) V_j, N_IJ(x) = N(X - I) N(Y - J)
    in grid units X = (x - lo) / dx: the docstring's operator on the whole node lattice, dense.
    Returns (eps_bar, den_at_eval)."""
    gx, gy = soft.shape

    def N(x):
        X = (np.asarray(x, float) - soft.lo_np) / soft.dx
        return bspline2(X[:, 0:1] - np.arange(gx)[None, :]), \
            bspline2(X[:, 1:2] - np.arange(gy)[None, :])
    sx, sy = N(x_src)
    num = (sx * (vol * eps)[:, None]).T @ sy
    den = (sx * vol[:, None]).T @ sy
    ex, ey = N(x_eval)
    n = ((ex @ num) * ey).sum(1)
    d = ((ex @ den) * ey).sum(1)
    return n / d, d


@ti.kernel
def _update_soft_kernel(mat: ti.template(), sigma: ti.types.ndarray(), deps: ti.types.ndarray(),
                        G: float, lam: float, soft: float, out_s: ti.types.ndarray(),
                        out_e: ti.types.ndarray(), out_y: ti.types.ndarray()):
    for n in range(sigma.shape[0]):
        s = ti.Matrix.zero(float, 3, 3)
        d = ti.Matrix.zero(float, 3, 3)
        for i, j in ti.static(ti.ndrange(3, 3)):
            s[i, j] = sigma[n, i, j]
            d[i, j] = deps[n, i, j]
        s_new, e_p, y_new = mat.update_soft(s, d, G, lam, 0, soft)
        for i, j in ti.static(ti.ndrange(3, 3)):
            out_s[n, i, j] = s_new[i, j]
            out_e[n, i, j] = e_p[i, j]
        out_y[n] = y_new


def update_soft_numpy(mat, sigma, deps, G, lam, soft):
    sigma = np.ascontiguousarray(sigma, dtype=np.float64)
    deps = np.ascontiguousarray(deps, dtype=np.float64)
    out_s, out_e = np.zeros_like(sigma), np.zeros_like(sigma)
    out_y = np.zeros(len(sigma), np.int32)
    _update_soft_kernel(mat, sigma, deps, G, lam, soft, out_s, out_e, out_y)
    return out_s, out_e, out_y


@ti.kernel
def _nonlocal_kernel(soft: ti.template(), x: ti.types.ndarray(), vol: ti.types.ndarray(),
                     eps: ti.types.ndarray(), n_spread: ti.i32, bar: ti.types.ndarray(),
                     deg: ti.types.ndarray(), hat: ti.types.ndarray()):
    """As the solver uses it: clear the grid, spread the first n_spread particles in a serial
    loop (particle order), then gather at every particle (parallel)."""
    soft.clear()
    ti.loop_config(serialize=True)
    for i in range(n_spread):
        soft.spread(ti.Vector([x[i, 0], x[i, 1]]), vol[i], eps[i])
    for i in range(x.shape[0]):
        xi = ti.Vector([x[i, 0], x[i, 1]])
        bar[i] = soft.average(xi, eps[i])
        s, e = soft.degree(xi, eps[i])
        deg[i] = s
        hat[i] = e


def nonlocal_numpy(soft, x, vol, eps, n_spread=None):
    n = len(x)
    n_spread = n if n_spread is None else n_spread
    bar, deg, hat = np.zeros(n), np.zeros(n), np.zeros(n)
    c = np.ascontiguousarray
    _nonlocal_kernel(soft, c(x, np.float64), c(vol, np.float64), c(eps, np.float64), n_spread,
                     bar, deg, hat)
    return bar, deg, hat


def lattice(nx, ny, dp, origin=(0.0, 0.0)):
    X, Y = np.meshgrid(origin[0] + np.arange(nx) * dp, origin[1] + np.arange(ny) * dp,
                       indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], 1)


# ----------------------------------------------------------------------------------------------
# 1. the element law
# ----------------------------------------------------------------------------------------------

# the paper's Case 4 strengths: c = 60 kPa, phi = 20 deg peak; 30 kPa, 10 deg residual
C_P, PHI_P, C_R, PHI_R = 60e3, 20.0, 30e3, 10.0
G_EL, LAM_EL = 19e6, 76e6 / 3.0     # vs 100 m/s, rho 1900, nu 0.4 (the paper's Case 3 soil)


def _trial_states(seed=7, n=80):
    """Plane-strain stresses (sigma_xz = sigma_yz = 0, so both decompositions apply) and strain
    increments, from inside every surface to well past every surface (compression 20-200 kPa)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(20e3, 200e3, n)
    sig = np.zeros((n, 3, 3))
    sig[:, 0, 0], sig[:, 1, 1], sig[:, 2, 2] = -p, -p * rng.uniform(0.5, 1.5, n), -0.7 * p
    sxy = rng.uniform(-30e3, 30e3, n)
    sig[:, 0, 1] = sig[:, 1, 0] = sxy
    d = np.zeros((n, 3, 3))
    # shear strain up to 1e-2 (G gamma up to 190 kPa: well past the peak) and some volume change
    g = rng.uniform(-1e-2, 1e-2, n)
    d[:, 0, 1] = d[:, 1, 0] = 0.5 * g
    d[:, 0, 0] = rng.uniform(-2e-3, 1e-3, n)
    d[:, 1, 1] = rng.uniform(-2e-3, 1e-3, n)
    return sig, d


@pytest.mark.slow
@pytest.mark.parametrize("decomposition", ["plane_strain", "auto"])
def test_given_soft_0_half_1_when_update_soft_then_peak_mid_and_residual_mohr_coulomb(ti64, decomposition):
    from taichi_sph.materials import MohrCoulomb, yield_function_numpy
    mat = MohrCoulomb(C_P, PHI_P, c_residual=C_R, phi_residual_deg=PHI_R,
                      decomposition=decomposition)
    sig, d = _trial_states()
    scale = 200e3
    trial = sig + LAM_EL * np.trace(d, axis1=1, axis2=2)[:, None, None] * np.eye(3) + 2 * G_EL * d
    c_mid, phi_mid = 0.5 * (C_P + C_R), 0.5 * (PHI_P + PHI_R)
    for soft, (c, phi) in ((0.0, (C_P, PHI_P)), (1.0, (C_R, PHI_R)), (0.5, (c_mid, phi_mid))):
        s, e, y = update_soft_numpy(mat, sig, d, G_EL, LAM_EL, soft)
        # the reference: a Mohr-Coulomb without softening at (c, phi), associated like mat
        ref = MohrCoulomb(c, phi, decomposition=decomposition)
        rs, re, ry = ref.update_numpy(sig, d, G_EL, LAM_EL)
        # update_soft takes sin/cos of the interpolated angle in the kernel, the reference in
        # Python: the same numbers to a few ulp, hence round-off (1e-12 of the stress scale)
        np.testing.assert_allclose(s, rs, rtol=0, atol=1e-12 * scale, err_msg=f"soft={soft}")
        np.testing.assert_allclose(e, re, rtol=0, atol=1e-12 * scale / G_EL, err_msg=f"soft={soft}")
        assert np.array_equal(y, ry), soft
        f_trial = yield_function_numpy(trial, c, phi)
        plastic = f_trial > 1e-9 * scale
        # the set exercises both branches at each strength
        assert 5 <= plastic.sum() <= len(sig) - 5, (soft, plastic.sum())
        assert np.all(y[plastic] == 1) and np.all(y[f_trial < -1e-9 * scale] == 0)
        # plastic: back on the surface of (c, phi); elastic: the trial stress, untouched
        f = yield_function_numpy(s, c, phi)
        assert np.abs(f[plastic]).max() <= 1e-9 * scale, soft
        assert np.abs(e[plastic]).max() > 0.0
        el = f_trial < -1e-9 * scale
        np.testing.assert_allclose(s[el], trial[el], rtol=0, atol=1e-12 * scale)
        assert np.all(e[el] == 0.0)
    # the mid surface lies strictly between: a stress on it is outside the residual surface and
    # inside the peak one (so soft = 0.5 is not either end in disguise)
    s, _, _ = update_soft_numpy(mat, sig, d, G_EL, LAM_EL, 0.5)
    on_mid = np.abs(yield_function_numpy(s, c_mid, phi_mid)) <= 1e-9 * scale
    assert on_mid.sum() >= 5
    assert np.all(yield_function_numpy(s[on_mid], C_R, PHI_R) > 0)
    assert np.all(yield_function_numpy(s[on_mid], C_P, PHI_P) < 0)


def test_given_psi_residual_0_when_update_soft_then_associated_at_peak_and_no_dilation_softened(ti64):
    """``psi_residual_deg = 0``: the dilation angle goes from psi = phi (associated) at the peak
    to 0 at the residual strength, as the friction angle goes to its residual value. Fully
    softened, a plastic step changes no volume (trace of the plastic strain increment 0) and is
    the non-associated Mohr-Coulomb of the residual strength; at the peak it is the associated
    one, which dilates."""
    from taichi_sph.errors import ConfigError
    from taichi_sph.materials import MohrCoulomb
    mat = MohrCoulomb(C_P, PHI_P, c_residual=C_R, phi_residual_deg=PHI_R,
                      decomposition="plane_strain", psi_residual_deg=0.0)
    assert mat.psi_residual_deg == 0.0 and mat.psi_deg == PHI_P
    sig, d = _trial_states()
    scale = 200e3
    for soft, ref in ((1.0, MohrCoulomb(C_R, PHI_R, psi_deg=0.0, decomposition="plane_strain")),
                      (0.0, MohrCoulomb(C_P, PHI_P, decomposition="plane_strain"))):
        s, e, y = update_soft_numpy(mat, sig, d, G_EL, LAM_EL, soft)
        rs, re, ry = ref.update_numpy(sig, d, G_EL, LAM_EL)
        np.testing.assert_allclose(s, rs, rtol=0, atol=1e-12 * scale, err_msg=f"soft={soft}")
        np.testing.assert_allclose(e, re, rtol=0, atol=1e-12 * scale / G_EL, err_msg=f"soft={soft}")
        plastic = y == 1
        assert plastic.sum() >= 5
        vol = np.trace(e, axis1=1, axis2=2)[plastic]
        if soft == 1.0:
            assert np.abs(vol).max() <= 1e-12 * np.abs(e[plastic]).max()
        else:
            assert vol.min() > 0.0              # associated: every plastic step dilates
    with pytest.raises(ConfigError, match="psi_residual_deg=12.0 must not exceed"):
        MohrCoulomb(C_P, PHI_P, c_residual=C_R, phi_residual_deg=PHI_R, psi_residual_deg=12.0)


def test_given_the_slope_defaults_then_the_regularised_law_softens_the_dilation_to_0(ti64):
    """The main job's material: associated at the peak, no dilation at the residual strength
    (the regularised law's own residual dilation); the paper's law keeps the paper's associated
    flow; a given dilation_residual is taken as given."""
    import types
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes.slope_collapse import slope_material
    grid = types.SimpleNamespace(lo=np.zeros(2), hi=np.array([45.0, 18.0]))
    for kw, psi, psi_r in (({}, 20.0, 0.0), ({"softening": "paper"}, 20.0, 10.0),
                           ({"dilation_residual": 5.0}, 20.0, 5.0),
                           ({"dilation": 0.0, "softening": "paper"}, 0.0, 0.0)):
        mat, _ = slope_material(SlopeConfig(**kw), grid)
        assert (mat.psi_deg, mat.psi_residual_deg) == (psi, psi_r), kw


# ----------------------------------------------------------------------------------------------
# 2. the averaging operator
# ----------------------------------------------------------------------------------------------

def test_given_a_constant_field_when_averaged_then_the_constant_everywhere_edges_included(ti64):
    """Partition of unity of the normalised average: a constant plastic strain on a jittered
    block with unequal volumes comes back as that constant at every particle, the free edges and
    corners included (each node's sum divides out), and eps_hat = 2 c - c = c."""
    from taichi_sph.materials.softening import NonlocalSoftening
    rng = np.random.default_rng(3)
    dp = 0.1
    x = lattice(20, 12, dp) + rng.uniform(-0.3, 0.3, (240, 2)) * dp
    vol = dp * dp * rng.uniform(0.5, 1.5, len(x))
    soft = NonlocalSoftening(0.3, x.min(0), x.max(0), m=2.0, strain_residual=0.1)
    c = 0.0371
    bar, deg, hat = nonlocal_numpy(soft, x, vol, np.full(len(x), c))
    np.testing.assert_allclose(bar, c, rtol=1e-14, atol=0)
    np.testing.assert_allclose(hat, c, rtol=1e-13, atol=0)
    np.testing.assert_allclose(deg, c / 0.1, rtol=1e-13, atol=0)


def test_given_a_linear_field_when_averaged_then_reproduced_in_the_interior_to_round_off(ti64):
    """Quadratic B-splines reproduce linear functions. On a lattice whose spacing divides the
    grid's (dx = ell / 2 = 2 dp here) every node sees dx/dp sub-lattices, each a partition of
    unity with the exact first moment, so num_I / den_I = a + b . x_I and the gather returns
    a + b . x_i, wherever all nodes within 1.5 dx of x_i have a full support of particles: 1.5 ell
    inside the block. Near the edges the normalised average is not linear (a one-sided mean),
    and the dense NumPy reference agrees with the kernel there too."""
    from taichi_sph.materials.softening import NonlocalSoftening
    dp, ell = 0.1, 0.4
    x = lattice(26, 24, dp, origin=(0.0137, -0.0421))
    vol = np.full(len(x), dp * dp)
    a, b = 0.05, np.array([0.02, -0.013])
    eps = a + x @ b
    # a box edge off the lattice, so the grid's nodes are not aligned with the particles
    soft = NonlocalSoftening(ell, x.min(0) - np.array([0.037, 0.071]), x.max(0))
    off = (x[0] - soft.lo_np) / soft.dx
    assert np.all(np.abs(off - np.round(off)) > 0.1)
    bar, _, _ = nonlocal_numpy(soft, x, vol, eps)
    lo, hi = x.min(0) + 1.5 * ell + 1e-9, x.max(0) - 1.5 * ell - 1e-9
    inner = np.all((x >= lo) & (x <= hi), axis=1)
    assert inner.sum() >= 100
    np.testing.assert_allclose(bar[inner], eps[inner], rtol=0, atol=1e-14)
    ref, _ = dense_average(soft, x, x, vol, eps)
    np.testing.assert_allclose(bar, ref, rtol=1e-13, atol=0)
    # near the edge the one-sided mean is pulled inwards: measurably not the linear field
    assert np.abs(bar[~inner] - eps[~inner]).max() > 1e-4


def test_given_the_weight_then_symmetric_zero_beyond_one_and_a_half_ell_and_the_dense_formula(ti64):
    """w(x_i, x_j) = sum_I N_I(x_i) N_I(x_j): symmetric; along an axis it is 0 once the two
    points are 3 dx = 1.5 ell apart (no node within 1.5 dx of both), and > 0 when closer than
    2 dx = ell along both axes (an open interval of length > dx always holds a node)."""
    from taichi_sph.materials.softening import NonlocalSoftening
    ell = 0.5
    soft = NonlocalSoftening(ell, [0.0, 0.0], [4.0, 4.0])
    rng = np.random.default_rng(11)
    xi = rng.uniform(1.2, 2.8, (400, 2))
    d = rng.uniform(-2.0, 2.0, (400, 2)) * ell
    xj = xi + d
    w = np.array([soft.weight_np(a, b) for a, b in zip(xi, xj)])
    wt = np.array([soft.weight_np(b, a) for a, b in zip(xi, xj)])
    np.testing.assert_allclose(w, wt, rtol=1e-14, atol=0)
    far = np.any(np.abs(d) >= 1.5 * ell, axis=1)
    near = np.all(np.abs(d) < ell, axis=1)
    assert far.sum() > 50 and near.sum() > 50
    assert np.all(w[far] == 0.0)
    assert np.all(w[near] > 0.0) and np.all(w >= 0.0)
    # the reach is up to 1.5 ell: two points 1.45 ell apart either side of a node (x = 2.0 is
    # one: lo_np = -2 dx) share it
    assert (2.0 - soft.lo_np[0]) / soft.dx == pytest.approx(round((2.0 - soft.lo_np[0]) / soft.dx))
    assert soft.weight_np([2.0 - 0.725 * ell, 2.0], [2.0 + 0.725 * ell, 2.0]) > 0.0
    # the dense formula of the docstring, pair by pair
    gx, gy = soft.shape

    def Nv(p):
        X = (np.asarray(p) - soft.lo_np) / soft.dx
        return bspline2(X[0] - np.arange(gx)), bspline2(X[1] - np.arange(gy))
    for a, b, wab in list(zip(xi, xj, w))[:60]:
        ax, ay = Nv(a)
        bx, by = Nv(b)
        assert wab == pytest.approx((ax @ bx) * (ay @ by), rel=1e-13, abs=1e-300)


@pytest.mark.parametrize("m", [2.0, 3.0])
def test_given_a_peaked_field_when_degree_then_over_nonlocal_clamped_and_capped(ti64, m):
    """eps_hat = max(0, m eps_bar + (1 - m) eps_local) (m = 2: 2 eps_bar - eps_local) and
    s = min(eps_hat / eps_r, 1), with eps_bar the dense NumPy average; a spike (local > m/(m-1)
    of its average) is clamped to 0 and a broad strong zone saturates at s = 1. Where nothing
    was spread (a particle farther than 1.5 ell from every spread one) the average is the
    particle's own value."""
    from taichi_sph.materials.softening import NonlocalSoftening
    rng = np.random.default_rng(5)
    dp, ell, er = 0.1, 0.3, 0.05
    x = lattice(24, 14, dp) + rng.uniform(-0.2, 0.2, (336, 2)) * dp
    vol = dp * dp * rng.uniform(0.8, 1.2, len(x))
    eps = 0.12 * np.exp(-((x[:, 0] - 0.7) ** 2 + (x[:, 1] - 0.6) ** 2) / (2 * 0.25 ** 2))
    eps += rng.uniform(0.0, 0.004, len(x))
    spike = int(np.argmin(np.hypot(x[:, 0] - 1.9, x[:, 1] - 0.7)))
    eps[spike] = 0.2
    lonely = np.array([[x[:, 0].max() + 2.0 * ell, 0.5]])        # beyond every spread particle
    xa = np.vstack([x, lonely])
    va = np.append(vol, dp * dp)
    ea = np.append(eps, 0.0123)
    soft = NonlocalSoftening(ell, xa.min(0), xa.max(0), m=m, strain_residual=er)
    bar, deg, hat = nonlocal_numpy(soft, xa, va, ea, n_spread=len(x))
    ref, _ = dense_average(soft, x, x, vol, eps)
    np.testing.assert_allclose(bar[:-1], ref, rtol=1e-12, atol=0)
    hat_ref = np.maximum(0.0, m * ref + (1.0 - m) * eps)
    np.testing.assert_allclose(hat[:-1], hat_ref, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(deg[:-1], np.minimum(hat_ref / er, 1.0), rtol=1e-12, atol=1e-15)
    assert hat[spike] == 0.0                       # clamped
    assert (deg[:-1] == 1.0).sum() >= 5            # saturated
    assert ((deg[:-1] > 0.05) & (deg[:-1] < 0.95)).sum() >= 5
    assert bar[-1] == 0.0123 and hat[-1] == pytest.approx(0.0123, rel=1e-14)


# ----------------------------------------------------------------------------------------------
# 3. a sheared strip: the band width
# ----------------------------------------------------------------------------------------------

RHO, G_STRIP, NU_STRIP = 1900.0, 10e6, 0.3
H_STRIP, W_STRIP = 1.2, 3.0       # soil height and width [m]
C_PEAK, C_RES = 50e3, 10e3        # phi = 0 (Tresca): no pressure dependence, no dilation
ELL = 0.4                         # 4 dp at the coarse spacing
EPS_R = 0.02
U_TOP, T_LOAD = 0.05, 0.3         # top displacement [m] over T_LOAD [s]


@ti.kernel
def _drive_top(x: ti.template(), v: ti.template(), top: ti.template(), n_top: ti.i32, V: float,
               dt: float):
    """The top rows move at (V, 0): pass 2 zeroed the fixed particles' velocity, the next pass 1
    must see V again."""
    for k in range(n_top):
        i = top[k]
        v[i] = ti.Vector([V, 0.0])
        x[i] += dt * ti.Vector([V, 0.0])


class ShearStrip:
    """A strip H_STRIP x W_STRIP of particles at spacing dp between three fixed rows below
    (y <= 0) and three driven rows above (y >= H): at kh = 2.5 the support 2h = 2.5 dp spans two
    rows, so every soil particle has a full neighbourhood. Sides free. No gravity.

    Mohr-Coulomb c 50 -> 10 kPa, phi = 0; G = 10 MPa, nu = 0.3 (vs = 72.5 m/s, vp = 136 m/s);
    dt = 0.5 dp / vp (the slope's cfl; 0.3 gives the same widths to 1 %).
    The top moves by U_TOP = 0.05 m in T_LOAD = 0.3 s (the velocity ramped over 0.03 s): the
    strip's first shear period is 2 H / vs = 0.033 s, so the loading spans nine of them, and
    the artificial viscosity (alpha 0.1, as the slope) with a small damping (2 /s) keeps it
    near quasi-static. The damping acts on the absolute velocity: the moving upper block
    drags at most rho c V H = 0.8 kPa more shear onto the top than onto the band (8 % of c_r);
    a much larger damping biases the band towards the driven top (10 /s moved it up 0.1-0.2 m
    in a trial; 5 /s gave the same widths as 2 /s).

    Trigger, at mid-height in the middle of the strip: with the paper law a 0.4 m long piece
    of the mid row starts yielded (its only weaker state is the residual one); with the nonlocal
    law a Gaussian spot (0.2 m both ways) of initial plastic strain 0.1 eps_r at its centre (a
    few per cent weaker once averaged). Both are far from the columns where the band is
    measured (0.4-0.8 m either side of the middle): the band has run there from the trigger.
    """

    def __init__(self, dp, law, kh=2.5, cfl=0.5, damping=2.0):
        from taichi_sph.materials import MohrCoulomb
        from taichi_sph.materials.softening import NonlocalSoftening
        from taichi_sph.neighbours import NeighbourGrid
        from taichi_sph.operators import Operators
        from taichi_sph.particles import FLAG_FIXED, ParticleState
        from taichi_sph.solid2d import Solid2D
        self.dp, self.law = dp, law
        ny, nx = int(round(H_STRIP / dp)), int(round(W_STRIP / dp)) + 1
        X, Y = np.meshgrid(np.arange(nx) * dp, np.arange(-2, ny + 3) * dp, indexing="ij")
        x = np.stack([X.ravel(), Y.ravel()], 1)
        n = len(x)
        top = x[:, 1] > H_STRIP - 0.5 * dp
        fixed = (x[:, 1] < 0.5 * dp) | top
        flags = np.where(fixed, FLAG_FIXED, 0).astype(np.int32)
        ps = ParticleState(2, n, with_stress=False)
        ps.from_numpy(x=x, mass=np.full(n, RHO * dp * dp), rho=np.full(n, RHO), flags=flags)
        lo, hi = x.min(0) - 1.0, x.max(0) + 1.0
        grid = NeighbourGrid(2, n, lo, hi, 0.5 * kh * dp, kernel_values=False, dp=dp)
        grid.build(ps.x)
        ops = Operators(ps, grid, "cspm")
        ops.bake()
        mat = MohrCoulomb(C_PEAK, 0.0, c_residual=C_RES, decomposition="plane_strain")
        soft = NonlocalSoftening(ELL, lo, hi, m=2.0, strain_residual=EPS_R) \
            if law == "nonlocal" else None
        lam = 2 * G_STRIP * NU_STRIP / (1 - 2 * NU_STRIP)
        s = Solid2D(ps, grid, ops, mat, G=np.full(n, G_STRIP), lam=np.full(n, lam),
                    lagrangian=True, jaumann=True, damping=damping, gravity=0.0, av_alpha=0.1,
                    dp=dp, softening=soft, pair_lists=False)
        s.remember_x0()
        mid_row = np.abs(x[:, 1] - 0.5 * H_STRIP) < 1e-6 * dp
        if law == "nonlocal":
            e0 = 0.1 * EPS_R * np.exp(-0.5 * (((x[:, 1] - 0.5 * H_STRIP) / 0.2) ** 2 +
                                              ((x[:, 0] - 0.5 * W_STRIP) / 0.2) ** 2))
            s.eps_p.from_numpy(np.where(fixed, 0.0, e0))
        else:
            y = np.zeros(n, np.int32)
            y[mid_row & (np.abs(x[:, 0] - 0.5 * W_STRIP) < 0.2 + 1e-9)] = 1
            s.yielded.from_numpy(y)
        self.eps0 = s.eps_p.to_numpy().copy()
        idx = np.flatnonzero(top).astype(np.int32)
        self.top = ti.field(ti.i32, shape=len(idx))
        self.top.from_numpy(idx)
        self.n_top = len(idx)
        self.x, self.n, self.solver, self.soft = x, n, s, soft
        self.dt = cfl * dp / math.sqrt((lam + 2 * G_STRIP) / RHO)
        self.n_steps = int(math.ceil(T_LOAD / self.dt))
        self.k = 0

    def velocity(self, t):
        return U_TOP / T_LOAD * min(1.0, t / (0.1 * T_LOAD))

    def advance(self, steps, before_last=None):
        """``steps`` steps; ``before_last(self, x_end, eps_end)``, if given, is called before
        the last one with the positions and plastic strains at the end of the one before (what
        its pass 2 spread, before the driver moved the top rows on)."""
        s, ps = self.solver, self.solver.ps
        end = None
        for q in range(steps):
            if self.k == 0:
                _drive_top(ps.x, ps.v, self.top, self.n_top, self.velocity(0.0), 0.0)
            if before_last is not None and q == steps - 1:
                before_last(self, *end)
            s.step(self.dt)
            self.k += 1
            if before_last is not None and q == steps - 2:
                end = (ps.x.to_numpy(), s.eps_p.to_numpy())
            _drive_top(ps.x, ps.v, self.top, self.n_top, self.velocity(self.k * self.dt), self.dt)
        return s.snapshot()

    def band_width(self, snap, inner=0.4, outer=0.8):
        """The full width at half maximum of the plastic strain gained, over the height, on the
        mean profile of the columns inner..outer m either side of the middle (rows by their
        initial height; linear interpolation between rows). Returns (width, centre, max)."""
        x0, dp = self.x, self.dp
        e = snap["plastic_strain"] - self.eps0
        ax = np.abs(x0[:, 0] - 0.5 * W_STRIP)
        cols = (ax > inner + 1e-9) & (ax < outer + 1e-9)
        rows = np.round(x0[:, 1] / dp).astype(int)
        js = np.unique(rows[cols])
        prof = np.array([e[cols & (rows == j)].mean() for j in js])
        y = js * dp
        k = int(prof.argmax())
        half = 0.5 * prof[k]
        i = k
        while i > 0 and prof[i - 1] > half:
            i -= 1
        j = k
        while j < len(prof) - 1 and prof[j + 1] > half:
            j += 1
        assert 0 < i and j < len(prof) - 1, "the band reaches the fixed rows"
        lo = y[i - 1] + (half - prof[i - 1]) / (prof[i] - prof[i - 1]) * dp
        hi = y[j] + (prof[j] - half) / (prof[j] - prof[j + 1]) * dp
        return hi - lo, 0.5 * (hi + lo), prof[k]


@pytest.fixture(scope="module")
def strip_runs(ti64):
    """The four strips (both laws, dp 0.1 and 0.05 m): their band widths; for the nonlocal one at
    dp 0.1 also its final snapshot and, at its last step, the state the step started from."""
    widths, seen = {}, {}

    def before_last(st, x_end, eps_end):
        seen.update(x_start=st.solver.ps.x.to_numpy(), x_spread=x_end, eps_spread=eps_end,
                    eps_now=st.solver.eps_p.to_numpy(), n=st.n, dp=st.dp, soft=st.soft,
                    eps0=st.eps0)

    for law in ("paper", "nonlocal"):
        for dp in (0.1, 0.05):
            strip = ShearStrip(dp, law)
            hook = before_last if (law, dp) == ("nonlocal", 0.1) else None
            snap = strip.advance(strip.n_steps, before_last=hook)
            assert np.isfinite(snap["x"]).all()
            widths[law, dp] = strip.band_width(snap)
            if hook is not None:
                seen["snap"] = snap
    return dict(widths=widths, **seen)


@pytest.fixture(scope="module")
def strip_bands(strip_runs):
    return strip_runs["widths"]


@pytest.mark.slow
def test_given_the_paper_law_when_a_strip_is_sheared_then_the_band_is_a_few_spacings(strip_bands):
    """No length in the law: the band is as narrow as the particles allow, 1-3 dp, so its
    width in metres halves when dp halves (measured: 0.195 m at dp 0.1, 0.099 m at 0.05)."""
    w = {dp: strip_bands["paper", dp] for dp in (0.1, 0.05)}
    for dp, (width, centre, peak) in w.items():
        assert 0.5 * dp <= width <= 3.0 * dp, (dp, w)
        assert abs(centre - 0.5 * H_STRIP) < 0.25 * H_STRIP, (dp, w)   # at the trigger
        assert peak > 2.0 * C_RES / G_STRIP, (dp, w)                   # well past yield
    ratio = w[0.05][0] / w[0.1][0]
    assert 0.5 * 0.7 <= ratio <= 0.5 * 1.3, w


@pytest.mark.slow
def test_given_the_nonlocal_law_when_a_strip_is_sheared_then_the_band_width_is_set_by_ell(strip_bands):
    """A material length: the band is of the order of ell = 0.4 m at both spacings, and its
    width does not follow dp (measured: 0.43 m at dp 0.1, 0.41 m at 0.05; the band softened
    through, its plastic strain about 3 eps_r)."""
    w = {dp: strip_bands["nonlocal", dp] for dp in (0.1, 0.05)}
    for dp, (width, centre, peak) in w.items():
        assert 0.3 * ELL <= width <= 3.0 * ELL, (dp, w)
        assert width < 0.5 * H_STRIP, (dp, w)          # a band, not the strip shearing as a whole
        assert abs(centre - 0.5 * H_STRIP) < 0.25 * H_STRIP, (dp, w)
        assert peak >= 2.0 * EPS_R, (dp, w)             # softened to the residual strength
    assert abs(w[0.05][0] / w[0.1][0] - 1.0) <= 0.3, w


# ----------------------------------------------------------------------------------------------
# 4. the solver: determinism and the wiring of the nonlocal variable
# ----------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_given_two_identical_nonlocal_runs_then_bitwise_the_same_positions(strip_runs):
    """The spreading runs serially in particle order: a second, freshly built run of the
    nonlocal strip at dp 0.1 (the band formed, the softening variable nonzero) ends bitwise
    where the first did: positions, velocities, stresses, plastic strain and eps_hat."""
    a = strip_runs["snap"]
    strip = ShearStrip(0.1, "nonlocal")
    b = strip.advance(strip.n_steps)
    assert (a["plastic_strain"] - strip.eps0).max() > EPS_R        # it yielded, and far
    assert a["softening"].max() > EPS_R
    assert np.abs(a["displacement"]).max() > 0.5 * U_TOP
    for k in ("x", "v", "stress", "plastic_strain", "softening"):
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.slow
def test_given_a_step_then_eps_hat_is_the_average_spread_at_the_previous_end_positions(strip_runs):
    """The one-step lag of the module docstring: the eps_hat a step's pass 1 uses (the snapshot's
    ``softening``) is max(0, 2 eps_bar - eps_p,i) at the position the particle starts the step
    from, with eps_bar the average of the plastic strains after the previous step, spread at the
    positions the particles had moved to by then (the dense NumPy reference; the top rows were
    moved once more by the driver in between, so both position sets enter)."""
    r = strip_runs
    assert not np.array_equal(r["x_start"], r["x_spread"])       # the top rows moved on
    assert np.array_equal(r["eps_now"], r["eps_spread"])          # nothing else changed eps_p
    vol = np.full(r["n"], r["dp"] ** 2)
    bar, _ = dense_average(r["soft"], r["x_start"], r["x_spread"], vol, r["eps_spread"])
    hat_ref = np.maximum(0.0, 2.0 * bar - r["eps_spread"])
    assert hat_ref.max() > EPS_R
    np.testing.assert_allclose(r["snap"]["softening"], hat_ref, rtol=1e-12, atol=1e-15)


def test_given_a_point_far_outside_the_box_then_its_weights_stay_the_edge_nodes(ti64):
    """A particle beyond the softening grid's box takes its edge nodes' B-spline weights
    (each in [0, 1], summing to 1), not extrapolated ones."""
    from taichi_sph.materials.softening import NonlocalSoftening
    soft = NonlocalSoftening(0.4, [0.0, 0.0], [2.0, 2.0])
    far = np.array([1.0, -1.0])
    edge = np.array([1.0, soft.lo_np[1] + 0.5 * soft.dx])     # on the first node row's centre
    assert soft.weight_np(far, far) == pytest.approx(soft.weight_np(edge, edge))
    assert 0.0 < soft.weight_np(far, far) <= 1.0
