"""Free-field columns at the two sides of a 2D section (the lateral boundary of FLAC, PLAXIS and
OpenSees site models).

Each side of the section has a 1D column of its own height: the material of the section's side
column of particles (row by row), the same base (rigid, or the compliant base's dashpot) and the
same input. It is solved alongside the section, one step per step, as the FEM-like lumped-mass
shear column (nodes at the particle rows; node masses from the half cells above and below, the
top node's half cell at the free surface; shear stress at mid-nodes, tau = G du/dy):

    m_k dv_k/dt = tau_{k+1/2} - tau_{k-1/2} - m_k (a_g(t) + c v_k)        (per unit area)

with tau = 0 above the top node and, at node 0, v_0 = 0 on a rigid base, or -Z_s v_0 (the
dashpot, semi-implicit) on a compliant one; in the frame of the base (rigid) or of the outcrop
(compliant), as the section. The columns stay elastic (the free field of a level site).

The section's side particles are coupled to their column's node at the same height by the
free-field traction and dashpots (Zienkiewicz et al. 1989; Itasca's free-field boundary):

    t_x = -Z_p (v_x - v_ff),   t_y = n_x tau_ff - Z_s v_y,     (plus the at-rest traction)

per unit length of the side, n_x = -1 on the left and +1 on the right, Z = rho V of the side
particle's material, applied as an external force t dp / (rho dp^2) on the particle and
integrated semi-implicitly (the section's symmetric form takes no traction from assigned stress;
see :mod:`taichi_sph.compliant_base`). The at-rest part is the reaction
that held the side particle when it was a roller (``Solid2D.release_sides``). Waves leaving the
section are absorbed by the dashpots; the far field moves as the column does, so a laterally
uniform section stays uniform up to its sides.
"""

import numpy as np
import taichi as ti

from .errors import ConfigError


@ti.data_oriented
class FreeField:
    """The two side columns. ``sides``: for each side (left, right), the particle indices of
    its column from the bottom up (consecutive rows dp apart), with ``G`` and ``rho`` of those
    particles; ``base_zs``: the dashpot Z_s of a compliant base (None: rigid); ``n``: the
    section's particle count (for the per-particle node map)."""

    def __init__(self, sides, G, rho, dp: float, n: int, base_zs: float | None = None):
        self.dp = float(dp)
        self.compliant = base_zs is not None
        self.Zb = float(base_zs or 0.0)
        heights = [len(s) for s in sides]
        if len(sides) != 2 or min(heights) < 3:
            raise ConfigError("free-field sides need a column of at least 3 particles on each "
                              f"side; got {heights}")
        self.nmax = max(heights)
        nm = self.nmax
        self.nn = ti.field(ti.i32, shape=2)
        self.m = ti.field(float, shape=(2, nm))         # node mass per unit area [kg/m^2]
        self.Gh = ti.field(float, shape=(2, nm))        # G between node k and k + 1 [Pa]
        self.v = ti.field(float, shape=(2, nm))         # node velocity (the solver's frame)
        self.tau = ti.field(float, shape=(2, nm))       # tau_{k+1/2} [Pa]
        self.node = ti.field(ti.i32, shape=n)           # s * nmax + k for a side particle, else -1
        G, rho = np.asarray(G, float), np.asarray(rho, float)
        node = np.full(n, -1, np.int32)
        m = np.zeros((2, nm))
        Gh = np.zeros((2, nm))
        for s, idx in enumerate(sides):
            idx = np.asarray(idx)
            k = len(idx)
            node[idx] = s * nm + np.arange(k)
            g, r = G[idx], rho[idx]
            Gh[s, :k - 1] = 2.0 / (1.0 / g[:-1] + 1.0 / g[1:])
            rh = 0.5 * (r[:-1] + r[1:])                      # the cells between nodes
            # node 0: the half cell above the base; the top node: the half cell below it
            m[s, :k] = 0.5 * dp * (np.concatenate(([0.0], rh)) + np.concatenate((rh, [0.0])))
        dtype = self.v.to_numpy().dtype
        self.nn.from_numpy(np.asarray(heights, np.int32))
        self.m.from_numpy(m.astype(dtype))
        self.Gh.from_numpy(Gh.astype(dtype))
        self.node.from_numpy(node)

    @ti.func
    def tau_at(self, s, k):
        """The shear stress at node k (the mean of the mid-node values on each side; 0 above the
        top node)."""
        lo = 0.0
        if k > 0:
            lo = self.tau[s, k - 1]
        hi = 0.0
        if k < self.nn[s] - 1:
            hi = self.tau[s, k]
        return 0.5 * (lo + hi)

    @ti.kernel
    def advance(self, ag: float, c: float, dt: float):
        """One step of both columns on its own (the section's step calls :meth:`advance_func`
        at the end of its second pass instead, with its own input and damping)."""
        self.advance_func(ag, c, dt)

    @ti.func
    def advance_func(self, ag, c, dt):
        """One step of both columns (symplectic Euler: v from tau, then tau from the new v)
        under the frame's acceleration ``ag`` [m/s2] with the mass-proportional damping ``c``
        [1/s]."""
        # a few dozen nodes: serial on the launching thread (waking the workers costs more)
        ti.loop_config(serialize=True)
        for s, k in ti.ndrange(2, self.nmax):
            if k < self.nn[s]:
                f = -self.m[s, k] * ag
                if k < self.nn[s] - 1:
                    f += self.tau[s, k]
                if k > 0:
                    f -= self.tau[s, k - 1]
                v = self.v[s, k] + dt * (f / self.m[s, k] - c * self.v[s, k])
                if k == 0:
                    if ti.static(self.compliant):
                        v = v / (1.0 + dt * self.Zb / self.m[s, 0])
                    else:
                        v = 0.0
                self.v[s, k] = v
        ti.loop_config(serialize=True)
        for s, k in ti.ndrange(2, self.nmax):
            if k < self.nn[s] - 1:
                self.tau[s, k] += dt * self.Gh[s, k] * (self.v[s, k + 1] - self.v[s, k]) / self.dp

    def surface_velocity(self) -> np.ndarray:
        """(left, right) top-node velocities."""
        v = self.v.to_numpy()
        nn = self.nn.to_numpy()
        return np.array([v[0, nn[0] - 1], v[1, nn[1] - 1]])


def side_columns(x: np.ndarray, dp: float):
    """The particle indices of the leftmost and rightmost lattice columns, bottom up, for
    :class:`FreeField`; each must be one unbroken column of at least 3 particles standing on
    the base row."""
    out = []
    e = 1e-6 * dp
    y0 = x[:, 1].min()
    for where, xs in (("left", x[:, 0].min()), ("right", x[:, 0].max())):
        idx = np.flatnonzero(np.abs(x[:, 0] - xs) < e)
        idx = idx[np.argsort(x[idx, 1])]
        y = x[idx, 1]
        if abs(y[0] - y0) > e or (len(y) > 1 and np.abs(np.diff(y) - dp).max() > e):
            raise ConfigError(f"free-field sides: the {where} side column (x = {xs:g} m) must "
                              f"stand on the base and be unbroken (rows dp apart from y = "
                              f"{y0:g} m up)")
        if len(idx) < 3:
            raise ConfigError(f"free-field sides: the {where} side column (x = {xs:g} m) has "
                              f"{len(idx)} particles at dp = {dp:g} m; it needs at least 3")
        out.append(idx)
    return out
