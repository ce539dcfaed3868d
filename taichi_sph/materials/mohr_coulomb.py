r"""Mohr-Coulomb elasto-perfect plasticity with an exact return in principal stress space.

Conventions: tension positive; principal stresses sorted sigma_1 >= sigma_2 >= sigma_3
(sigma_1 most tensile); the yield function is

    f = (sigma_1 - sigma_3) + (sigma_1 + sigma_3) sin(phi) - 2 c cos(phi)
      = (1 + sin phi) sigma_1 - (1 - sin phi) sigma_3 - 2 c cos phi,

with plastic potential g of the same form with the dilation angle psi (associated: psi = phi, as
in the paper's Cases 3-4).

Return mapping (after Clausen, Damkilde & Andersen, "Efficient return algorithms for associated
plasticity with multiple yield planes", IJNME 2006, and the non-associated extension, Comput.
Struct. 2007). In the sorted sextant the active plane is A: f_A = a_A . sigma - 2 c cos phi with
a_A = (1 + s, 0, -(1 - s)); its neighbours across the two edges are B (sigma_1 <-> sigma_2) and C
(sigma_2 <-> sigma_3). With D = lam 1 1^T + 2 G I the elastic stiffness in principal space and
r_X = D b_X (b_X = dg_X / dsigma) the plastic corrector directions:

- plane:  sigma = sigma_B - f_A / (a_A . r_A) r_A
- edge 1 (sigma_1 = sigma_2, line P1 + t l1, l1 = (1 - s, 1 - s, 1 + s)): sigma_B - sigma lies in
  span(r_A, r_B), so t = n.(sigma_B - P1) / (n . l1) with n = r_A x r_B
- edge 2 (sigma_2 = sigma_3, line P2 + t l2, l2 = (1 - s, 1 + s, 1 + s)): likewise with r_A, r_C
- apex: sigma = (c cot phi) (1, 1, 1)

The region is chosen before any return, by the boundary planes: plane I through edge 1 spanned by
(l1, r_A) and plane II through edge 2 spanned by (l2, r_A); the trial stress is in the plane region
iff it lies on the face side of both. Otherwise it returns to an edge unless the edge parameter t
passes the apex (the boundary planes through the apex spanned by (r_A, r_B) and (r_A, r_C)), in
which case it returns to the apex. The returned principal stresses are rotated back with the trial
eigenvectors (isotropy keeps the principal directions).

The plastic strain increment is deps_p = D^-1 (sigma_trial - sigma) (in the trial principal frame,
rotated back), i.e. dlambda * b_A on the plane and a non-negative combination of the active planes'
b at an edge.

Not implemented: a tension cut-off (Rankine planes sigma_i <= sigma_t). Combined with the six
Mohr-Coulomb planes it adds three more return regions (tension plane, MC/tension edges and corner)
and is left out; the apex return already caps the mean tension at c cot(phi).
"""

import math

import numpy as np
import taichi as ti

from ..errors import ConfigError
from .elastic import _NumpyUpdate, elastic_compliance_principal, hooke_increment, lame_from_E_nu

REGION_ELASTIC = 0
REGION_PLANE = 1
REGION_EDGE_12 = 2   # sigma_1 = sigma_2 (triaxial compression meridian, tension positive)
REGION_EDGE_23 = 3   # sigma_2 = sigma_3 (triaxial extension meridian)
REGION_APEX = 4
REGION_NAMES = {REGION_ELASTIC: "elastic", REGION_PLANE: "plane", REGION_EDGE_12: "edge s1=s2",
                REGION_EDGE_23: "edge s2=s3", REGION_APEX: "apex"}

JACOBI_SWEEPS = 6  # cyclic Jacobi on a 3x3 converges quadratically; 6 sweeps reach f64 round-off


# ----------------------------------------------------------------------------------------------
# principal decompositions
# ----------------------------------------------------------------------------------------------

@ti.func
def _sort3_desc(vals, Q):
    """Sort eigenvalues descending and permute the eigenvector columns of Q alike."""
    v = vals
    q = Q
    for p in ti.static([(0, 1), (1, 2), (0, 1)]):
        i, j = ti.static(p[0], p[1])
        if v[j] > v[i]:
            tv = v[i]
            v[i] = v[j]
            v[j] = tv
            for r in ti.static(range(3)):
                tq = q[r, i]
                q[r, i] = q[r, j]
                q[r, j] = tq
    return v, q


@ti.func
def principal_plane_strain(sigma):
    """Principal decomposition of a plane-strain 3x3 stress (sigma_xz = sigma_yz = 0).

    Closed form on the in-plane 2x2 block: s = m +- r with m = (sxx + syy) / 2,
    r = sqrt(((sxx - syy) / 2)^2 + sxy^2), direction theta = atan2(sxy, (sxx - syy) / 2) / 2
    (theta = 0 when r = 0, so coincident eigenvalues are handled); sigma_zz is principal along z.
    cos and sin of theta come without trigonometry, from cos 2 theta = h / r and
    sin 2 theta = sxy / r by the half-angle formula for the larger of the two (well conditioned:
    it is >= 1/sqrt 2) and sin 2 theta = 2 sin cos for the other.
    Returns ``(vals, Q)``: vals sorted descending (3-vector), Q with the unit eigenvectors as
    columns, sigma = Q diag(vals) Q^T.
    """
    h = 0.5 * (sigma[0, 0] - sigma[1, 1])
    m = 0.5 * (sigma[0, 0] + sigma[1, 1])
    b = sigma[0, 1]
    r = ti.sqrt(h * h + b * b)
    cs = 1.0
    sn = 0.0
    if r > 0.0:
        if h >= 0.0:                    # |theta| <= pi/4: cos theta >= 1/sqrt 2
            cs = ti.sqrt(0.5 * (1.0 + h / r))
            sn = b / (2.0 * r * cs)
        else:                           # |theta| > pi/4: |sin theta| > 1/sqrt 2, same sign as b
            sn = ti.sqrt(0.5 * (1.0 - h / r))
            if b < 0.0:
                sn = -sn
            cs = b / (2.0 * r * sn)
    vals = ti.Vector([m + r, m - r, sigma[2, 2]], dt=float)
    Q = ti.Matrix([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]], dt=float)
    return _sort3_desc(vals, Q)


@ti.func
def principal_values_plane_strain(sigma):
    """The sorted principal values of :func:`principal_plane_strain` (the same arithmetic, so
    bit-identical) without the eigenvectors and their trigonometry: the elastic check of the
    return mapping needs only these."""
    h = 0.5 * (sigma[0, 0] - sigma[1, 1])
    m = 0.5 * (sigma[0, 0] + sigma[1, 1])
    b = sigma[0, 1]
    r = ti.sqrt(h * h + b * b)
    v, _ = _sort3_desc(ti.Vector([m + r, m - r, sigma[2, 2]], dt=float),
                       ti.Matrix.identity(float, 3))
    return v


@ti.func
def principal_sym3(sigma):
    """Principal decomposition of a general symmetric 3x3 by cyclic Jacobi rotations
    (``JACOBI_SWEEPS`` sweeps; accurate to round-off also for (nearly) coincident eigenvalues,
    unlike a closed-form cubic). Returns ``(vals, Q)`` like :func:`principal_plane_strain`."""
    A = 0.5 * (sigma + sigma.transpose())
    V = ti.Matrix.identity(float, 3)
    for _sweep in range(JACOBI_SWEEPS):
        for pq in ti.static([(0, 1), (0, 2), (1, 2)]):
            p, q = ti.static(pq[0], pq[1])
            apq = A[p, q]
            if apq != 0.0:
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (ti.abs(theta) + ti.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / ti.sqrt(t * t + 1.0)
                s = t * c
                J = ti.Matrix.identity(float, 3)
                J[p, p] = c
                J[q, q] = c
                J[p, q] = s
                J[q, p] = -s
                A = J.transpose() @ A @ J
                A[p, q] = 0.0
                A[q, p] = 0.0
                V = V @ J
    vals = ti.Vector([A[0, 0], A[1, 1], A[2, 2]], dt=float)
    return _sort3_desc(vals, V)


@ti.func
def principal(sigma):
    """Principal decomposition choosing the closed form when sigma_xz = sigma_yz = 0 (plane
    strain, 1D) and Jacobi otherwise. Returns ``(vals, Q)``."""
    vals = ti.Vector.zero(float, 3)
    Q = ti.Matrix.identity(float, 3)
    if sigma[0, 2] == 0.0 and sigma[1, 2] == 0.0 and sigma[2, 0] == 0.0 and sigma[2, 1] == 0.0:
        vals, Q = principal_plane_strain(sigma)
    else:
        vals, Q = principal_sym3(sigma)
    return vals, Q


@ti.func
def from_principal(vals, Q):
    """sigma = Q diag(vals) Q^T, symmetrised (zero couplings stay exactly zero)."""
    M = Q @ ti.Matrix([[vals[0], 0.0, 0.0], [0.0, vals[1], 0.0], [0.0, 0.0, vals[2]]],
                      dt=float) @ Q.transpose()
    return 0.5 * (M + M.transpose())


# ----------------------------------------------------------------------------------------------
# yield function and return in principal space
# ----------------------------------------------------------------------------------------------

@ti.func
def mc_yield_principal(s, c, sin_phi, cos_phi):
    """f = (1 + sin phi) s1 - (1 - sin phi) s3 - 2 c cos phi for sorted principal stresses s."""
    return (1.0 + sin_phi) * s[0] - (1.0 - sin_phi) * s[2] - 2.0 * c * cos_phi


@ti.func
def mc_yield(sigma, c, sin_phi, cos_phi):
    """Mohr-Coulomb yield function of a 3x3 stress (positive outside the elastic domain)."""
    vals, _Q = principal(sigma)
    return mc_yield_principal(vals, c, sin_phi, cos_phi)


@ti.func
def _D_principal(b, G, lam):
    """D b with D = lam 1 1^T + 2 G I (principal-space elastic stiffness)."""
    return lam * (b[0] + b[1] + b[2]) + 2.0 * G * b


@ti.func
def mc_return_principal(s, G, lam, c, sin_phi, cos_phi, sin_psi):
    """Return of sorted principal trial stresses ``s`` (3-vector). Returns ``(s_new, region)``."""
    sp = sin_phi
    f = mc_yield_principal(s, c, sp, cos_phi)
    out = s
    region = REGION_ELASTIC
    if f > 0.0:
        ccos = c * cos_phi
        aA = ti.Vector([1.0 + sp, 0.0, -(1.0 - sp)], dt=float)
        bA = ti.Vector([1.0 + sin_psi, 0.0, -(1.0 - sin_psi)], dt=float)
        bB = ti.Vector([0.0, 1.0 + sin_psi, -(1.0 - sin_psi)], dt=float)
        bC = ti.Vector([1.0 + sin_psi, -(1.0 - sin_psi), 0.0], dt=float)
        rA = _D_principal(bA, G, lam)
        rB = _D_principal(bB, G, lam)
        rC = _D_principal(bC, G, lam)
        # the two edges of the sorted face: points on them (valid for every phi) and directions
        l1 = ti.Vector([1.0 - sp, 1.0 - sp, 1.0 + sp], dt=float)        # sigma_1 = sigma_2
        l2 = ti.Vector([1.0 - sp, 1.0 + sp, 1.0 + sp], dt=float)        # sigma_2 = sigma_3
        P1 = ti.Vector([0.0, 0.0, -2.0 * ccos / (1.0 - sp)], dt=float)
        P2 = ti.Vector([2.0 * ccos / (1.0 + sp), 0.0, 0.0], dt=float)
        # boundary planes I = span(l1, rA) through P1 and II = span(l2, rA) through P2, oriented
        # so the face side is positive (from edge 1 the face lies along -e2, from edge 2 along +e2)
        nI = rA.cross(l1)
        if nI[1] > 0.0:
            nI = -nI
        nII = rA.cross(l2)
        if nII[1] < 0.0:
            nII = -nII
        pI = nI.dot(s - P1)
        pII = nII.dot(s - P2)
        if pI >= 0.0 and pII >= 0.0:
            out = s - f / aA.dot(rA) * rA
            region = REGION_PLANE
        else:
            # edge returns: (s - sigma) in span(rA, rB) resp. span(rA, rC)
            n1 = rA.cross(rB)
            t1 = n1.dot(s - P1) / n1.dot(l1)
            n2 = rA.cross(rC)
            t2 = n2.dot(s - P2) / n2.dot(l2)
            # past the apex: t1 >= c cos / (s (1 - s)), t2 >= c cos / (s (1 + s)); no apex if phi = 0
            beyond1 = sp > 0.0 and sp * (1.0 - sp) * t1 >= ccos
            beyond2 = sp > 0.0 and sp * (1.0 + sp) * t2 >= ccos
            if pI < 0.0 and not beyond1:
                out = P1 + t1 * l1
                out[1] = out[0]  # exactly on the edge
                region = REGION_EDGE_12
            elif pII < 0.0 and not beyond2:
                out = P2 + t2 * l2
                out[2] = out[1]
                region = REGION_EDGE_23
            else:
                sa = ccos / sp
                out = ti.Vector([sa, sa, sa], dt=float)
                region = REGION_APEX
    return out, region


@ti.func
def _mc_return_decomposed(sigma_trial, vals, Q, G, lam, c, sin_phi, cos_phi, sin_psi):
    sig = sigma_trial
    deps_p = ti.Matrix.zero(float, 3, 3)
    s_new, region = mc_return_principal(vals, G, lam, c, sin_phi, cos_phi, sin_psi)
    if region != REGION_ELASTIC:
        sig = from_principal(s_new, Q)
        deps_p = from_principal(elastic_compliance_principal(vals - s_new, G, lam), Q)
    return sig, deps_p, region


@ti.func
def mc_return(sigma_trial, G, lam, c, sin_phi, cos_phi, sin_psi):
    """Exact Mohr-Coulomb return mapping of a 3x3 trial stress.

    Arguments: ``sigma_trial`` (3x3, tension positive), Lame constants ``G``, ``lam``, cohesion
    ``c``, ``sin_phi``, ``cos_phi`` (friction angle), ``sin_psi`` (dilation angle; pass sin_phi
    for associated flow).
    Returns ``(sigma, deps_p, region)``: the returned stress, the 3x3 plastic strain increment
    D^-1 (sigma_trial - sigma), and the region (i32: 0 elastic, 1 plane, 2 edge sigma1 = sigma2,
    3 edge sigma2 = sigma3, 4 apex). In the elastic case ``sigma`` is ``sigma_trial`` unchanged.
    """
    vals, Q = principal(sigma_trial)
    return _mc_return_decomposed(sigma_trial, vals, Q, G, lam, c, sin_phi, cos_phi, sin_psi)


# ----------------------------------------------------------------------------------------------
# material class
# ----------------------------------------------------------------------------------------------

def _angle(name, value, upper=90.0):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number of degrees, got {value!r}") from None
    if not (0.0 <= v < upper) or not math.isfinite(v):
        raise ConfigError(f"{name} must lie in [0, {upper:g}) degrees, got {value!r}")
    return v


def _cohesion(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number (Pa), got {value!r}") from None
    if not (v >= 0.0) or not math.isfinite(v):
        raise ConfigError(f"{name} must be a non-negative cohesion in Pa, got {value!r}")
    return v


@ti.data_oriented
class MohrCoulomb(_NumpyUpdate):
    """Elasto-perfectly-plastic Mohr-Coulomb material with optional strength drop after yield.

    c [Pa], phi_deg [deg]: peak cohesion and friction angle. psi_deg: dilation angle (None =
    associated, psi = phi, in both the peak and the residual state); psi_residual_deg: the
    dilation angle at the residual strength where it differs (None: as psi_deg says; 0: no
    volume change once softened, as a soil at its critical state). c_residual, phi_residual_deg:
    the paper's Case 4 softening (c = 60 kPa, phi = 20 deg -> 30 kPa, 10 deg): once a particle
    has yielded it keeps the residual values. Either may be None (= the peak value).

    decomposition: how ``update`` finds principal stresses: "auto" (closed form when
    sigma_xz = sigma_yz = 0, Jacobi otherwise), "plane_strain" (closed form only: valid for plane
    strain and 1D, compiles much faster) or "jacobi" (general 3D).

    ``update(sigma, deps, G, lam, yielded)`` (ti.func): elastic trial sigma + D:deps, then the
    return. With ``yielded == 0`` the trial is checked against the peak surface; if it yields the
    flag becomes 1 and the trial is returned to the *residual* surface in the same step (so the
    returned stress is always admissible for the parameters the returned flag selects). With
    ``yielded == 1`` the residual surface is used. Without softening the flag is still set to 1 on
    the first plastic step (a "has yielded" record for output). Returns
    ``(sigma_new, deps_p, yielded_new)``. ``sigma`` should already carry the objective (Jaumann)
    rotation; that is the solver's job.
    """

    has_plasticity = True

    DECOMPOSITIONS = ("auto", "plane_strain", "jacobi")

    def __init__(self, c, phi_deg, psi_deg=None, c_residual=None, phi_residual_deg=None,
                 decomposition="auto", psi_residual_deg=None):
        if decomposition not in self.DECOMPOSITIONS:
            raise ConfigError(f"decomposition must be one of {', '.join(self.DECOMPOSITIONS)}, "
                              f"got {decomposition!r}")
        self.decomposition = decomposition
        self.c = _cohesion("c", c)
        self.phi_deg = _angle("phi_deg", phi_deg)
        self.associated = psi_deg is None
        self.psi_deg = self.phi_deg if psi_deg is None else _angle("psi_deg", psi_deg)
        self.c_residual = self.c if c_residual is None else _cohesion("c_residual", c_residual)
        self.phi_residual_deg = (self.phi_deg if phi_residual_deg is None
                                 else _angle("phi_residual_deg", phi_residual_deg))
        if self.c == 0.0 and self.phi_deg == 0.0:
            raise ConfigError("c and phi_deg cannot both be zero (no shear strength)")
        if self.c_residual == 0.0 and self.phi_residual_deg == 0.0:
            raise ConfigError("c_residual and phi_residual_deg cannot both be zero")
        psi_res_deg = self.phi_residual_deg if self.associated else self.psi_deg
        if psi_residual_deg is not None:
            psi_res_deg = _angle("psi_residual_deg", psi_residual_deg)
            if psi_res_deg > self.phi_residual_deg:
                raise ConfigError(f"psi_residual_deg={psi_res_deg} must not exceed "
                                  f"phi_residual_deg={self.phi_residual_deg}")
        self.psi_residual_deg = psi_res_deg
        self.psi_residual_given = psi_residual_deg is not None
        self.softening = (self.c_residual != self.c or self.phi_residual_deg != self.phi_deg)
        r = math.radians
        # compile-time constants of the ti.func below
        self.sin_phi = math.sin(r(self.phi_deg))
        self.cos_phi = math.cos(r(self.phi_deg))
        self.sin_psi = math.sin(r(self.psi_deg))
        self.sin_phi_r = math.sin(r(self.phi_residual_deg))
        self.cos_phi_r = math.cos(r(self.phi_residual_deg))
        self.sin_psi_r = math.sin(r(psi_res_deg))
        # the regularised law's interpolation (update_soft)
        self.phi_rad, self.phi_res_rad = r(self.phi_deg), r(self.phi_residual_deg)
        self.psi_rad, self.psi_res_rad = r(self.psi_deg), r(psi_res_deg)

    @ti.func
    def _trial_principal(self, trial):
        """(vals, Q) of the trial stress by ``decomposition``; with "plane_strain" the values
        only (Q = I): the eigenvectors and their trigonometry only where the trial yields."""
        vals = ti.Vector.zero(float, 3)
        Q = ti.Matrix.identity(float, 3)
        if ti.static(self.decomposition == "plane_strain"):
            vals = principal_values_plane_strain(trial)
        elif ti.static(self.decomposition == "jacobi"):
            vals, Q = principal_sym3(trial)
        else:
            vals, Q = principal(trial)
        return vals, Q

    @ti.func
    def update(self, sigma, deps, G, lam, yielded):
        """(sigma_new, deps_p, yielded_new) from the stress ``sigma``, strain increment ``deps``
        (3x3), Lame constants ``G``, ``lam`` and the per-particle flag ``yielded`` (i32)."""
        trial = sigma + hooke_increment(deps, G, lam)
        vals, Q = self._trial_principal(trial)
        y_new = yielded
        c = self.c
        sp = self.sin_phi
        cp = self.cos_phi
        spsi = self.sin_psi
        if ti.static(self.softening):
            if yielded != 0 or mc_yield_principal(vals, self.c, self.sin_phi, self.cos_phi) > 0.0:
                y_new = 1
                c = self.c_residual
                sp = self.sin_phi_r
                cp = self.cos_phi_r
                spsi = self.sin_psi_r
        sig = trial
        deps_p = ti.Matrix.zero(float, 3, 3)
        region = REGION_ELASTIC
        if ti.static(self.decomposition == "plane_strain"):
            if mc_yield_principal(vals, c, sp, cp) > 0.0:
                vals2, Q2 = principal_plane_strain(trial)
                sig, deps_p, region = _mc_return_decomposed(trial, vals2, Q2, G, lam, c, sp, cp,
                                                            spsi)
        else:
            sig, deps_p, region = _mc_return_decomposed(trial, vals, Q, G, lam, c, sp, cp, spsi)
        if ti.static(not self.softening):
            if region != REGION_ELASTIC:
                y_new = 1
        return sig, deps_p, y_new

    @ti.func
    def update_soft(self, sigma, deps, G, lam, yielded, soft):
        """Like :meth:`update`, with the strength given by the degree of softening ``soft`` in
        [0, 1] (a regularised softening law computes it, see :mod:`.softening`): c and phi
        interpolated linearly from the peak (0) to the residual (1) values, the dilation angle
        likewise (associated: psi = phi). The flag is set on the first plastic step (a record
        only; the strength does not read it)."""
        trial = sigma + hooke_increment(deps, G, lam)
        c = self.c + (self.c_residual - self.c) * soft
        phi = self.phi_rad + (self.phi_res_rad - self.phi_rad) * soft
        psi = self.psi_rad + (self.psi_res_rad - self.psi_rad) * soft
        sp, cp, spsi = ti.sin(phi), ti.cos(phi), ti.sin(psi)
        vals, Q = self._trial_principal(trial)
        y_new = yielded
        sig = trial
        deps_p = ti.Matrix.zero(float, 3, 3)
        if mc_yield_principal(vals, c, sp, cp) > 0.0:
            if ti.static(self.decomposition == "plane_strain"):
                vals, Q = principal_plane_strain(trial)
            region = REGION_ELASTIC
            sig, deps_p, region = _mc_return_decomposed(trial, vals, Q, G, lam, c, sp, cp, spsi)
            if region != REGION_ELASTIC:
                y_new = 1
        return sig, deps_p, y_new

    def __repr__(self):
        s = f"MohrCoulomb(c={self.c!r}, phi_deg={self.phi_deg!r}"
        if not self.associated:
            s += f", psi_deg={self.psi_deg!r}"
        if self.softening:
            s += f", c_residual={self.c_residual!r}, phi_residual_deg={self.phi_residual_deg!r}"
        if self.psi_residual_given:
            s += f", psi_residual_deg={self.psi_residual_deg!r}"
        if self.decomposition != "auto":
            s += f", decomposition={self.decomposition!r}"
        return s + ")"


# ----------------------------------------------------------------------------------------------
# NumPy entry points
# ----------------------------------------------------------------------------------------------

def yield_function_numpy(stress, c, phi_deg):
    """Mohr-Coulomb f of (n, 3, 3) stresses with NumPy (eigvalsh), for tests and diagnostics."""
    s = np.linalg.eigvalsh(np.asarray(stress, dtype=np.float64))
    sp, cp = math.sin(math.radians(phi_deg)), math.cos(math.radians(phi_deg))
    return (1.0 + sp) * s[..., -1] - (1.0 - sp) * s[..., 0] - 2.0 * c * cp


@ti.kernel
def _return_map_kernel(st: ti.types.ndarray(), out_s: ti.types.ndarray(),
                       out_e: ti.types.ndarray(), out_r: ti.types.ndarray(),
                       G: float, lam: float, c: float, sin_phi: float, cos_phi: float,
                       sin_psi: float):
    for n in range(st.shape[0]):
        s = ti.Matrix.zero(float, 3, 3)
        for i, j in ti.static(ti.ndrange(3, 3)):
            s[i, j] = st[n, i, j]
        sig, deps_p, region = mc_return(s, G, lam, c, sin_phi, cos_phi, sin_psi)
        for i, j in ti.static(ti.ndrange(3, 3)):
            out_s[n, i, j] = sig[i, j]
            out_e[n, i, j] = deps_p[i, j]
        out_r[n] = region


@ti.kernel
def _principal_kernel(st: ti.types.ndarray(), vals: ti.types.ndarray(), vecs: ti.types.ndarray(),
                      method: ti.i32):
    for n in range(st.shape[0]):
        s = ti.Matrix.zero(float, 3, 3)
        for i, j in ti.static(ti.ndrange(3, 3)):
            s[i, j] = st[n, i, j]
        v = ti.Vector.zero(float, 3)
        Q = ti.Matrix.identity(float, 3)
        if method == 0:
            v, Q = principal(s)
        elif method == 1:
            v, Q = principal_plane_strain(s)
        else:
            v, Q = principal_sym3(s)
        for i in ti.static(range(3)):
            vals[n, i] = v[i]
            for j in ti.static(range(3)):
                vecs[n, i, j] = Q[i, j]


def _real_dtype():
    from ..backend import current

    return np.float64 if current().precision == "f64" else np.float32


def return_map_numpy(stress_trial, E, nu, c, phi_deg, psi_deg=None):
    """Run :func:`mc_return` on ``n`` trial stresses.

    stress_trial: (n, 3, 3) array (tension positive); E [Pa], nu: elastic constants; c [Pa],
    phi_deg, psi_deg (None = associated). Needs :func:`taichi_sph.backend.init` first; computes in
    the backend's precision. Returns ``(stress (n,3,3), deps_p (n,3,3), region (n,) int32)``.
    """
    G, lam = lame_from_E_nu(E, nu)
    c = _cohesion("c", c)
    phi = _angle("phi_deg", phi_deg)
    psi = phi if psi_deg is None else _angle("psi_deg", psi_deg)
    dt = _real_dtype()
    st = np.ascontiguousarray(np.asarray(stress_trial, dtype=dt).reshape(-1, 3, 3))
    out_s = np.zeros_like(st)
    out_e = np.zeros_like(st)
    out_r = np.zeros(st.shape[0], dtype=np.int32)
    r = math.radians
    _return_map_kernel(st, out_s, out_e, out_r, G, lam, c, math.sin(r(phi)), math.cos(r(phi)),
                       math.sin(r(psi)))
    return out_s, out_e, out_r


def principal_numpy(stress, method="auto"):
    """Principal values (n, 3) sorted descending and eigenvectors (n, 3, 3) as columns, from the
    Taichi decompositions: ``method`` = "auto" (:func:`principal`), "plane_strain" or "jacobi"."""
    m = {"auto": 0, "plane_strain": 1, "jacobi": 2}
    if method not in m:
        raise ConfigError(f"method must be one of {', '.join(m)}, got {method!r}")
    dt = _real_dtype()
    st = np.ascontiguousarray(np.asarray(stress, dtype=dt).reshape(-1, 3, 3))
    vals = np.zeros((st.shape[0], 3), dtype=dt)
    vecs = np.zeros_like(st)
    _principal_kernel(st, vals, vecs, m[method])
    return vals, vecs
