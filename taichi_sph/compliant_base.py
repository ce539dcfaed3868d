"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the compliant (absorbing) base, the
Lysmer-Kuhlemeyer dashpots of an elastic half-space under the particles flagged FLAG_DASHPOT,
with the input entering as outcrop motion.

The particles flagged FLAG_DASHPOT form the bottom row, which lies on the interface with an
elastic half-space (rho_b, V_s,b, V_p,b; impedances Z_s = rho_b V_s,b, Z_p = rho_b V_p,b). The
solver's frame moves with the outcrop motion u_g(t) (the body force -a_g e_x, as for a rigid
base), so a particle's velocity v is relative to it. In the half-space the up-going wave is the
incident one, v_inc = v_g / 2 (a free outcrop doubles it), and whatever goes down leaves; for
vertically propagating waves the interface traction is then (the 1D argument of Lysmer &
Kuhlemeyer 1969 and Joyner & Chen 1975, per component, y up)

    sigma_xy = sigma0_xy + rho_b V_s,b (v_abs,x - 2 v_inc) = sigma0_xy + Z_s v_x,
    sigma_yy = sigma0_yy + Z_p v_y,

sigma0 the at-rest (geostatic) stress the half-space carries. In the outcrop's frame the
dashpots act on the particle's own velocity and the input enters as the body force alone.
sigma_xx and sigma_zz stay the material's (stresses along the interface). A rigid base is
FLAG_FIXED instead (v = 0: the motion is the base's own, "within").

That is the difference form (the paper's eq. 2.10 on sigma), where an assigned boundary stress
acts as a traction (:meth:`CompliantBase.assign`). The symmetric form conserves momentum pair
by pair, so no assigned stress can push on the body (its natural condition is traction-free,
and the dashpot stress would enter the particle's own acceleration with the wrong sign); there
the half-space acts as an external force on the interface the form's own stress sum defines:
each particle's share b_i of it (:meth:`CompliantBase.setup_shares`, over the lowest rows), the
traction t = -(Z_s v_s,x, Z_p v_s,y) on each column's interface velocity v_s = sum b_i v_i / dp,
integrated implicitly (:meth:`CompliantBase.traction`, stable at any impedance), each particle
moved by dt b_i t / m_i; with a linear velocity profile v_s is the velocity dp/2 under the
lowest row (CSPM), the bottom of the lowest cells. The at-rest part is the reaction the base row
needs (the solver's ``f_eq``, set by :meth:`CompliantBase.hold`, which
:meth:`CompliantBase.release` calls). The energy the traction brings in and radiates, in
absolute velocities: the solver's ``energy()`` (a solver built with ``energy=True``).
"""
import numpy as np
import taichi as ti

from .errors import ConfigError
from .particles import FLAG_DASHPOT, FLAG_FIXED


@ti.data_oriented
class CompliantBase:
    """``base_dashpot``: (Z_s, Z_p) [Pa s/m], or None (no compliant base: nothing compiled);
    ``momentum``: the solver's momentum form (the symmetric one needs the interface shares)."""

    def __init__(self, solver, base_dashpot, momentum: str):
        self.s = solver
        self.on = base_dashpot is not None
        self.Zs, self.Zp = (float(base_dashpot[0]), float(base_dashpot[1])) if self.on \
            else (0.0, 0.0)
        if self.on and not (self.Zs > 0.0 and self.Zp > 0.0):
            raise ConfigError(f"base_dashpot impedances must be > 0, got {base_dashpot!r}")
        self.difference = self.on and momentum == "difference"
        # the symmetric form's dashpots: each base-zone particle's share of the interface
        # (dash_b [m], per component), its base column (dash_col, -1 outside the zone) and the
        # columns' sums of one step
        self.share = self.on and momentum == "symmetric"
        self.share_rows = None          # the shares' profile, found when the base is released
        if self.share:
            n = solver.ps.n
            self.dash_b = ti.Vector.field(2, float, shape=n)
            self.dash_col = ti.field(ti.i32, shape=n)
            self.col_v = ti.Vector.field(2, float, shape=n)
            self.col_w = ti.Vector.field(2, float, shape=n)
            self.n_col = ti.field(ti.i32, shape=())
            self.dash_col.fill(-1)

    def fields(self) -> list:
        """The per-particle fields a sort permutes."""
        return [self.dash_b, self.dash_col] if self.share else []

    # ------------------------------------------------------------------ set-up
    def release(self):
        """Turn the fixed particles into the dashpot particles, their at-rest traction sigma0
        the stress they carry now: a structure settled on a rigid base keeps its equilibrium,
        and from here the base radiates and the input enters as outcrop motion."""
        if not self.on:
            raise ConfigError("release_base needs a solver built with base_dashpot=(Zs, Zp)")
        self._release()
        self.hold()

    @ti.kernel
    def _release(self):
        s = self.s
        for i in range(s.n_own):
            fl = s.ps.flags[i]
            if fl & FLAG_FIXED:
                s.ps.flags[i] = (fl & ~FLAG_FIXED) | FLAG_DASHPOT
                s.sigma0[i] = s.sigma[i]

    def hold(self):
        """With the symmetric form: the at-rest traction of each dashpot particle, the constant
        force that holds it at rest under the current stress and gravity (the reaction a rigid
        base gives it), and the interface shares. The difference form carries it in sigma0
        instead; nothing to do."""
        if self.share:
            self.s._static_pass()
            self._hold()
            self.setup_shares()

    @ti.kernel
    def _hold(self):
        s = self.s
        for i in range(s.n_own):
            if s.ps.flags[i] & FLAG_DASHPOT:
                s.f_eq[i] = -(s.stress_force(i) / s.rho_of(i) + ti.Vector([0.0, -s.gravity]))

    @ti.kernel
    def _forces_now(self, out: ti.types.ndarray()):
        s = self.s
        for i in range(s.n_own):
            f = s.stress_force(i)
            out[i, 0] = f[0]
            out[i, 1] = f[1]

    def setup_shares(self):
        """The symmetric form's discrete interface measure: the force its stress sum puts on
        each particle under a uniform unit stress (sigma_xy = 1 for x, sigma_yy = 1 for y) is
        that particle's share b_i [m] of the base's traction, by the energy-dual argument (the
        internal forces' work under a uniform stress is the boundary traction's). It is not
        the base row's alone: with CSPM at kh 2.5 a dp-wide column carries 1.413 / -0.329 /
        -0.080 / -0.004 dp on its lowest four rows, with SPH 0.917 / 0.084 dp on two (each
        column's shares add up to dp). The dashpots act on the interface velocity this measure
        defines, v_s = sum_col b_i v_i / dp, and their traction reaches each particle as b_i t.
        The shares are a property of the lattice and the operator at a straight base, taken
        from the base column furthest from the sides (a side's rollers change the
        uniform-stress forces near it; images carry the uniform stress) and given to every
        column."""
        s = self.s
        n, dp = s.n_own, s.dp
        sig_keep, sig0_keep = s.sigma.to_numpy(), s.sigma0.to_numpy()
        x = s.ps.x.to_numpy()[:n].astype(float)
        flags = s.ps.flags.to_numpy()[:n]
        vol = s.ps.vol.to_numpy()[:n].astype(float)
        base = (flags & FLAG_DASHPOT) != 0
        y0 = x[base, 1].min()
        x_base = np.sort(x[base, 0])
        x_mid = x_base[np.argmin(np.abs(x_base - 0.5 * (x_base[0] + x_base[-1])))]
        row = np.rint((x[:, 1] - y0) / dp).astype(int)
        col = np.rint((x[:, 0] - x_base[0]) / dp).astype(int)
        # (by lattice index: a Lagrangian body has moved a little while it settled)
        mid = col == int(np.rint((x_mid - x_base[0]) / dp))
        rows = int(np.ceil(s.grid.support / dp)) + 1
        f = np.zeros((n, 2))
        share = np.zeros((rows, 2))
        for c, (a, b) in enumerate(((0, 1), (1, 1))):
            unit = np.zeros_like(sig_keep)
            unit[:, a, b] = unit[:, b, a] = 1.0
            s.sigma.from_numpy(unit)
            s.sigma0.from_numpy(unit)      # mirror images then carry it too
            s._static_pass()
            self._forces_now(f)
            for r in range(rows):
                k = np.nonzero(mid & (row == r))[0]
                share[r, c] = f[k[0], c] * vol[k[0]] if len(k) else 0.0
        s.sigma.from_numpy(sig_keep)
        s.sigma0.from_numpy(sig0_keep)
        s._static_pass()
        total = share.sum(axis=0)
        if not np.allclose(total, dp, rtol=1e-2):
            raise ConfigError(f"the compliant base: the base column at x = {x_mid:g} m carries "
                              f"{total[0] / dp:.4f} / {total[1] / dp:.4f} of its interface "
                              f"(x / y, 1 expected): the body must be at least "
                              f"{2 * rows * dp:g} m deep and wide there")
        zone = (row >= 0) & (row < rows) & (col >= 0) & (col <= col[base].max()) & \
            np.any(np.abs(share[np.clip(row, 0, rows - 1)]) > 0.0, axis=1)
        bb = np.zeros((s.ps.n, 2))
        bb[:n][zone] = share[row[zone]]
        dcol = np.full(s.ps.n, -1, np.int32)
        dcol[:n][zone] = col[zone]
        self.dash_b.from_numpy(bb.astype(sig_keep.dtype))
        self.dash_col.from_numpy(dcol)
        self.n_col[None] = int(col[base].max()) + 1
        self.share_rows = share / dp

    # ------------------------------------------------------------------ in the step
    @ti.func
    def assign(self, i):
        """The difference form: the dashpot row's assigned half-space traction."""
        s = self.s
        if s.ps.flags[i] & FLAG_DASHPOT:
            sg = s.sigma[i]
            v = s.ps.v[i]
            sg[0, 1] = s.sigma0[i][0, 1] + self.Zs * v[0]
            sg[1, 0] = sg[0, 1]
            sg[1, 1] = s.sigma0[i][1, 1] + self.Zp * v[1]
            s.sigma[i] = sg

    @ti.func
    def clear_column(self, c):
        self.col_v[c] = ti.Vector.zero(float, 2)
        self.col_w[c] = ti.Vector.zero(float, 2)

    @ti.func
    def add_to_column(self, i, dt):
        """Particle i's share of its column's interface velocity before the dashpots."""
        c = self.dash_col[i]
        if c >= 0:
            b = self.dash_b[i]
            self.col_v[c] += b * (self.s.ps.v[i] + dt * self.s.acc[i])
            self.col_w[c] += b * b / self.s.mass_of(i)

    @ti.func
    def apply(self, i, v, dt):
        """Particle i's new velocity ``v`` with its share of the column's traction (and its
        acceleration made to match)."""
        out = v
        c = self.dash_col[i]
        if c >= 0:
            out += dt * self.dash_b[i] * self.traction(c, dt) / self.s.mass_of(i)
            self.s.acc[i] = (out - self.s.ps.v[i]) / dt
        return out

    @ti.func
    def velocity(self, c, dt):
        """Base column c's interface velocity at the end of the step (relative to the frame):
        v_s = col_v / dp from the column's velocities before the dashpots, each particle then
        moved by dt b_i t / m_i with t = -Z v_s(new), so v_s(new) = v_s / (1 + dt Z sum b_i^2 /
        (m_i dp))."""
        Z = ti.Vector([self.Zs, self.Zp])
        return self.col_v[c] / self.s.dp / (1.0 + dt * Z * self.col_w[c] / self.s.dp)

    @ti.func
    def traction(self, c, dt):
        """The symmetric form's dashpot traction on base column c (implicit): -Z v_s(new)."""
        return -ti.Vector([self.Zs, self.Zp]) * self.velocity(c, dt)
