"""Rigid walls of fixed particles for a Lagrangian solid (the granular collapse's floor and
wall, a collapse model's ``[[wall]]`` regions): a part of :class:`~taichi_sph.solid2d.Solid2D`
(``Solid2D(walls=...)``) that owns the walls' normals and runs, every step between the stress
update and the momentum equation,

1. the walls' stress, assigned as the kernel-weighted mean of the stress of the moving
   particles within their support (Adami, Hu & Adams 2012's wall pressure, for a stress; zero
   where none is), so that the boundary carries the stress of the material on it, and
2. the contact of each moving particle: Monaghan's (1994) repulsion within ``r0`` and Coulomb
   friction with coefficient ``mu`` on the load the walls carry it with (:func:`_contact`).

Left to the solver, a fixed particle would integrate its own stress from the strain rate its
moving neighbours give it and, never moving, keep it: a floor under a surge would stay
compressed after the flow had thinned to a layer of stress-free particles, and its pressure
would hold that layer floating above the floor.
"""
import numpy as np
import taichi as ti

from .particles import FLAG_FIXED


@ti.kernel
def _mirror_boundary_stress(sigma: ti.template(), x: ti.template(), rho: ti.template(),
                            flags: ti.template(), count: ti.template(), nbr: ti.template(),
                            w: ti.template(), n: ti.i32, g: float):
    """sigma_w = sum_j W_wj (sigma_j - rho_j g (y_j - y_w) I) / sum_j W_wj over the moving
    neighbours j of each fixed particle w (Adami, Hu & Adams 2012's wall pressure, for a stress)."""
    for i in range(n):
        if flags[i] & FLAG_FIXED:
            acc = ti.Matrix.zero(float, 3, 3)
            ws = 0.0
            for k in range(count[i]):
                j = nbr[i, k]
                if (flags[j] & FLAG_FIXED) == 0:
                    hyd = rho[j] * g * (x[j][1] - x[i][1])
                    acc += w[i, k] * (sigma[j] - hyd * ti.Matrix.identity(float, 3))
                    ws += w[i, k]
            if ws > 0.0:
                sigma[i] = acc / ws
            else:
                sigma[i] = ti.Matrix.zero(float, 3, 3)


@ti.kernel
def _contact(x: ti.template(), v: ti.template(), rho: ti.template(), vol: ti.template(),
             flags: ti.template(), normal: ti.template(), sigma: ti.template(),
             L: ti.template(), count: ti.template(), nbr: ti.template(), dw: ti.template(),
             n: ti.i32, r0: float, D: float, mu: float, dt: float) -> ti.i32:
    """The floor and wall contact of each moving particle i, as a velocity kick before the
    momentum update (so it enters this step's velocity and position, not its strain):

    - repulsion (Monaghan 1994) from fixed particles closer than r0:
      a = D ((r0/r)^12 - (r0/r)^4) x_ij / r^2;
    - Coulomb friction with coefficient ``mu``. The normal load N_i is what the fixed
      neighbours j push i with along their outward normals n_j: the pair's share of the
      momentum equation, V_j (sigma_i L_i + sigma_j L_j) grad_i W_ij / rho_i, plus the
      repulsion. The boundary resists sliding (the velocity tangential to the load-weighted
      normal) with at most mu N_i in all: where the pair stress terms already resist with
      more (a stressed bottom layer, whose shear stress its own Mohr-Coulomb strength caps)
      nothing is added; a stress-free particle resting on the floor, which the pair terms
      carry on the floor's pressure but cannot hold by friction, gets mu N_i. The kick never
      reverses the tangential velocity.

    Returns how many particles felt the repulsion."""
    hits = 0
    for i in range(n):
        if (flags[i] & FLAG_FIXED) == 0:
            si = ti.Matrix([[sigma[i][0, 0], sigma[i][0, 1]], [sigma[i][1, 0], sigma[i][1, 1]]])
            Pi = si @ L[i]
            a_rep = ti.Vector.zero(float, 2)
            F = ti.Vector.zero(float, 2)
            wn = ti.Vector.zero(float, 2)
            N = 0.0
            touched = 0
            for k in range(count[i]):
                j = nbr[i, k]
                if flags[j] & FLAG_FIXED:
                    sj = ti.Matrix([[sigma[j][0, 0], sigma[j][0, 1]],
                                    [sigma[j][1, 0], sigma[j][1, 1]]])
                    f = vol[j] * ((Pi + sj @ L[j]) @ dw[i, k]) / rho[i]
                    xij = x[i] - x[j]
                    r = xij.norm()
                    if D > 0.0 and r < r0 and r > 1e-12 * r0:
                        q = r0 / r
                        q4 = q * q * q * q
                        ar = D * (q4 * q4 * q4 - q4) * xij / (r * r)
                        a_rep += ar
                        f += ar
                        touched = 1
                    fn = ti.max(f.dot(normal[j]), 0.0)
                    N += fn
                    wn += fn * normal[j]
                    F += f
            vi = v[i] + dt * a_rep
            if mu > 0.0 and N > 0.0:
                nb = wn.normalized()
                vt = vi - vi.dot(nb) * nb
                slip = vt.norm()
                if slip > 0.0:
                    t = vt / slip
                    resisting = ti.max(-F.dot(t), 0.0)
                    vi -= ti.min(ti.max(mu * N - resisting, 0.0) * dt, slip) * t
            v[i] = vi
            hits += touched
    return hits


class WallContact:
    """The walls' part of a solver: ``normal`` (N, 2) per particle (the direction each wall
    particle faces the material with; zero on moving particles), the repulsion's range ``r0``
    [m] and strength ``D`` [m^2/s^2] (0: off) and the friction coefficient ``mu`` (0: off).
    ``n_repulsion_steps`` counts the steps in which some particle felt the repulsion."""

    def __init__(self, solver, normal, r0: float, D: float, mu: float):
        ps = solver.ps
        self.solver, self.r0, self.D, self.mu = solver, float(r0), float(D), float(mu)
        self.normal = ti.Vector.field(2, float, shape=ps.n)
        self.normal.from_numpy(np.asarray(normal).astype(ps.x.to_numpy().dtype))
        self.n_repulsion_steps = 0

    def fields(self):
        """The per-particle fields a cell sort must permute with the particles."""
        return [self.normal]

    def mirror_stress(self):
        """Assign the walls' stress from the material on them."""
        s, g, ps = self.solver, self.solver.grid, self.solver.ps
        _mirror_boundary_stress(s.sigma, ps.x, ps.rho, ps.flags, g.count, g.nbr, g.w, ps.n,
                                s.gravity)

    def contact(self, dt: float) -> int:
        """The repulsion and friction (see :func:`_contact`); how many particles felt the
        repulsion."""
        s, g, ps = self.solver, self.solver.grid, self.solver.ps
        return int(_contact(ps.x, ps.v, ps.rho, ps.vol, ps.flags, self.normal, s.sigma, s.L,
                            g.count, g.nbr, g.dw, ps.n, self.r0, self.D, self.mu, dt))

    def apply(self, dt: float):
        """Every step between the stress update and the forces: the walls' stress mirrored
        from the updated material, then the contact kick (repulsion and friction), so that it
        enters the next velocity and position update but not this step's strain."""
        self.mirror_stress()
        self.n_repulsion_steps += self.contact(dt) > 0
