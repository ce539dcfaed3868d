"""A part of :class:`~taichi_sph.solid2d.Solid2D`: the energy account (compiled only with
``energy=True``: without it nothing here is compiled and a step is the same to the bit).

One more sweep between the passes (:meth:`EnergyAccount.pre`: the body's stored energies where
sigma, u and grad u belong to one time level, and what pass 2 will add to each velocity, split
by kind), one loop after pass 2 (:meth:`EnergyAccount.post`: the step's work of each kind on the
mean absolute velocity) and the plastic work in pass 1 (:meth:`EnergyAccount.plastic`). The
terms and the balance: :meth:`EnergyAccount.energy`.
"""
import taichi as ti

from .errors import ConfigError
from .particles import FLAG_DASHPOT

#: the energy accounting's terms [J per m out of plane] (:meth:`EnergyAccount.energy`): integrals
#: over the accounting (W_*: work, D_*: dissipated, E_rad: radiated) and the body's energy now
#: (E_*, KE*)
ENERGY_TERMS = ("W_in", "E_rad", "D_damp", "D_visc", "D_plastic", "W_int", "W_corr", "W_bc",
                "KE", "KE_end", "E_strain", "E_corr", "E_grav", "W_geo")
_E = {k: i for i, k in enumerate(ENERGY_TERMS)}


@ti.data_oriented
class EnergyAccount:
    def __init__(self, solver, on: bool):
        self.s = solver
        self.on = bool(on)
        self.e_start = None             # the account's starting values (reset)
        if self.on:
            why = ("free-field sides (their work is not accounted)" if solver.has_ff else
                   "artificial stress" if solver.art_stress > 0.0 else
                   "pair_lists=False" if not solver.pair_lists else None)
            if why:
                raise ConfigError(f"the energy accounting does not cover {why}")

    def allocate(self, n: int):
        """The per-particle fields (one slot when off)."""
        ne = n if self.on else 1
        self.e_vprev = ti.Vector.field(2, float, shape=ne)   # v at the start of the step
        self.e_aint = ti.Vector.field(2, float, shape=ne)    # stress + constant forces / m
        self.e_acorr = ti.Vector.field(2, float, shape=ne)   # dispersion stiffness / m
        self.e_avisc = ti.Vector.field(2, float, shape=ne)   # numerical viscosities / m
        self.e_sum = ti.field(float, shape=len(ENERGY_TERMS))
        self.e_vg = ti.field(float, shape=())                # the frame's velocity v_g

    @ti.func
    def plastic(self, i, s, s_new, deps_p):
        """Pass 1: particle i's plastic work this step (stress s -> s_new, plastic strain
        increment deps_p)."""
        if self.counted(i):
            # sigma_mid : deps_p, so that sigma_mid : D dt = dW_e + this exactly;
            # and the geostatic stress's share sigma0 : deps_p (see energy)
            self.e_sum[_E["D_plastic"]] += self.s.vol_of(i) * \
                (0.5 * (s + s_new) * deps_p).sum()
            self.e_sum[_E["W_geo"]] += self.s.vol_of(i) * \
                (self.s.sigma0[i] * deps_p).sum()

    @ti.func
    def counted(self, i):
        """Whether particle i's stress is a strain of the body (not the dashpot row's assigned
        half-space traction, not a free surface's assigned zero)."""
        return (self.s.ps.flags[i] & FLAG_DASHPOT) == 0 and not self.s.stress_zeroed(i)

    @ti.func
    def split(self, i):
        """Pass 2's acceleration of particle i, split (the same sums, see :meth:`Solid2D._pass2`):
        the stress and constant forces (div sigma / rho + g + f_eq), the dispersion
        correction's stiffness, and the numerical viscosities (Laplacian, Monaghan, the
        correction's grid-scale twin). The damping -c v and the frame's -a_g are left out."""
        f = self.s.mom.own(i)
        visc = ti.Vector.zero(float, 2)
        xi, vi, cpi, rhoi = self.s.ps.x[i], self.s.ps.v[i], self.s.cp[i], self.s.rho_of(i)
        corr_u = ti.Vector.zero(float, 2)
        corr_v = ti.Vector.zero(float, 2)
        ui, gui, gvi = self.s.disp.own(i)
        for k in range(self.s.grid.count[i]):
            j = self.s.grid.nbr[i, k]
            dwk = self.s.grid.dw[i, k]
            f += self.s.mom.pair(i, j, dwk)
            if ti.static(self.s.lap_alpha > 0.0):
                visc += self.s.visc.laplacian_pair(xi, vi, cpi, j, dwk)
            if ti.static(self.s.av_alpha > 0.0):
                visc -= self.s.visc.monaghan_pair(xi, vi, cpi, rhoi, j, dwk)
            if ti.static(self.s.disp_beta > 0.0):
                corr_u, corr_v = self.s.disp.pair(i, k, j, dwk, ui, gui, vi, gvi, corr_u, corr_v)
        corr, hvisc = self.s.disp.terms(i, corr_u, corr_v, gui, gvi, rhoi, cpi)
        if ti.static(self.s.hyper_alpha > 0.0):
            visc += hvisc
        a_int = f / self.s.rho_of(i) + ti.Vector([0.0, -self.s.gravity]) + self.s.f_eq[i]
        return a_int, corr, visc

    @ti.kernel
    def pre(self):
        """Between the passes, where sigma, u and grad u belong to one time level: the body's
        stored energies there, and what pass 2 will add to each velocity, split by kind."""
        self.e_sum[_E["E_strain"]] = 0.0
        self.e_sum[_E["E_corr"]] = 0.0
        self.e_sum[_E["E_grav"]] = 0.0
        for i in range(self.s.n_own):
            a_int, corr, visc = self.split(i)
            self.e_vprev[i] = self.s.ps.v[i]
            self.e_aint[i] = a_int
            self.e_acorr[i] = corr
            self.e_avisc[i] = visc
            m = self.s.mass_of(i)
            if self.counted(i):
                ds = self.s.sigma[i] - self.s.sigma0[i]
                G, lam = self.s.G[i], self.s.lam[i]
                tr = ds.trace()
                self.e_sum[_E["E_strain"]] += self.s.vol_of(i) * (
                    (ds * ds).sum() / (4.0 * G) - lam * tr * tr / (4.0 * G * (3.0 * lam + 2.0 * G)))
            uy = 0.0
            if ti.static(self.s.lagrangian):
                uy = self.s.ps.x[i][1] - self.s.x0[i][1]
            else:
                uy = self.s.u[i][1]
                if ti.static(self.s.disp_beta > 0.0):
                    self.e_sum[_E["E_corr"]] -= 0.5 * m * corr.dot(self.s.u[i])
            self.e_sum[_E["E_grav"]] += m * self.s.gravity * uy

    @ti.kernel
    def post(self, t: float, dt: float):
        """After pass 2: the step's work of each kind on the mean absolute velocity
        (v_old + v_new) / 2 + v_g,mid e_x, the base's input and radiated energy, and the
        kinetic energy (see :meth:`energy`)."""
        vg0 = self.e_vg[None]
        vg1 = vg0 + dt * self.s.ground_acc(t)      # the frame's velocity, as pass 2 moved it
        self.e_vg[None] = vg1
        c = self.s.damping_f[None]
        self.e_sum[_E["KE"]] = 0.0
        self.e_sum[_E["KE_end"]] = 0.0
        for i in range(self.s.n_own):
            m = self.s.mass_of(i)
            vr0 = self.e_vprev[i]
            v0 = vr0 + ti.Vector([vg0, 0.0])
            v1 = self.s.ps.v[i] + ti.Vector([vg1, 0.0])
            vb = 0.5 * (v0 + v1)
            self.e_sum[_E["KE"]] += 0.5 * m * v0.dot(v1)
            self.e_sum[_E["KE_end"]] += 0.5 * m * v1.dot(v1)
            ai, ac, av = self.e_aint[i], self.e_acorr[i], self.e_avisc[i]
            self.e_sum[_E["W_int"]] += dt * m * ai.dot(vb)
            self.e_sum[_E["W_corr"]] += dt * m * ac.dot(vb)
            self.e_sum[_E["D_visc"]] -= dt * m * av.dot(vb)
            self.e_sum[_E["D_damp"]] += dt * m * c * vr0.dot(vb)
            # the rest of the velocity change: constraints (a rigid base's input) and the
            # symmetric form's implicit dashpots
            abc = (v1 - v0) / dt - (ai + ac + av - c * vr0)
            self.e_sum[_E["W_bc"]] += dt * m * abc.dot(vb)
            if ti.static(self.s.base.difference):
                if self.s.ps.flags[i] & FLAG_DASHPOT:
                    # the traction at the time level the solver applies it, the step's start
                    # (the assigned stress, from v_old), on the mean velocity
                    self.e_sum[_E["W_in"]] += dt * self.s.dp * self.s.base.Zs * vg0 * vb[0]
                    self.e_sum[_E["E_rad"]] += dt * self.s.dp * (self.s.base.Zs * v0[0] * vb[0] +
                                                               self.s.base.Zp * v0[1] * vb[1])
            if ti.static(self.s.base.share):
                col = self.s.base.dash_col[i]
                if col >= 0:
                    # the symmetric form's: the column's interface velocity at the step's end
                    # (implicit), in absolute terms, on this particle's share and mean velocity
                    vs = self.s.base.velocity(col, dt) + ti.Vector([vg1, 0.0])
                    b = self.s.base.dash_b[i]
                    self.e_sum[_E["W_in"]] += dt * self.s.base.Zs * vg1 * b[0] * vb[0]
                    self.e_sum[_E["E_rad"]] += dt * (self.s.base.Zs * vs[0] * b[0] * vb[0] +
                                                     self.s.base.Zp * vs[1] * b[1] * vb[1])

    @ti.kernel
    def ke(self, vg: float):
        self.e_vg[None] = vg
        self.e_sum[_E["KE"]] = 0.0
        self.e_sum[_E["KE_end"]] = 0.0
        for i in range(self.s.n_own):
            va = self.s.ps.v[i] + ti.Vector([vg, 0.0])
            self.e_sum[_E["KE"]] += 0.5 * self.s.mass_of(i) * va.dot(va)
            self.e_sum[_E["KE_end"]] += 0.5 * self.s.mass_of(i) * va.dot(va)

    def reset(self, v_frame: float = 0.0):
        """Start the energy accounting here (a solver built with ``energy=True``): the
        integrals to zero, the frame's velocity ``v_frame`` [m/s] (the outcrop or base velocity
        now; 0 at the start of the record), and the body's energy now as the reference (taken
        at rest or between steps of a quiet state: between steps u is one step ahead of
        sigma)."""
        if not self.on:
            raise ConfigError("energy_reset needs a solver built with energy=True")
        self.e_sum.fill(0.0)
        self.pre()
        self.ke(float(v_frame))
        self.e_start = self.energy()

    def energy(self) -> dict:
        """The energy account since :meth:`energy_reset` [J per m out of plane], absolute
        velocities (v_abs = v + v_g e_x, v the solver's velocity relative to its frame, which
        moves with the outcrop or base motion: v_g = sum of dt a_g(t) over the steps, exactly
        as the steps move the frame).

        The compliant base (y up, the dashpot row on the interface): the half-space below
        carries the up-going (incident) wave v_in(t) = v_g(t) / 2 (the outcrop motion doubles
        it) and whatever goes down; its traction on the body is (the 1D interface condition
        per component, the at-rest part t0 = -sigma0 . n apart)

            tau_x = Z_s (2 v_in - v_b,x) = Z_s (v_g - v_b,x) = -Z_s v_x  (v_x: relative),
            tau_y = -Z_p v_b,y,

        so the power per unit length of base the half-space delivers into the body is
        tau . v_b = Z_s v_g v_b,x - (Z_s v_b,x^2 + Z_p v_b,y^2): the input work and the
        radiated power. Summed over the dashpot particles (tributary length dp each, as each
        carries the mass rho dp^2 of a dp-wide column), each step with the step's mean
        absolute velocity v_b = (v_old + v_new) / 2 + v_g,mid e_x:

            W_in  = sum_steps dt sum_base dp Z_s v_g,mid v_b,x,
            E_rad = sum_steps dt sum_base dp (Z_s v_b,x^2 + Z_p v_b,y^2)

        (the difference form; the symmetric form's: over the base zone, each particle's share
        b_i in place of dp and its column's interface velocity at the step's end in place of
        its own where the traction reads it, v_b staying the particle's mean velocity).

        The body's energy, counted from the geostatic state:

            E = KE + E_strain + E_corr,
            KE = sum_i m_i / 2 v_abs,i^old . v_abs,i^new (the last step's; the leapfrog's
                 conserved kinetic energy at the stress's time level; ``KE_end``: 1/2 m v^2
                 at the step's end),
            E_strain = sum_i V_i (1/2) ds : C^-1 : ds, ds = sigma_i - sigma0_i (3D isotropic
                 compliance, sigma_zz carried), over the particles whose stress is a strain of
                 the body (not the dashpot row, whose stress is the assigned traction, nor the
                 stress-free surface),
            E_corr = -sum_i m_i / 2 a_corr,i . u_i (the dispersion correction's stiffness
                 a_corr = -K u / m, as a quadratic form; 0 without it).

        The constant forces (gravity, the divergence of sigma0, the base's at-rest traction
        and the balancing forces f_eq) cancel on every particle at a balanced geostatic start,
        so they do no net work: the gravity potential ``E_grav`` = sum m g u_y (reported) is
        given back by the at-rest forces and is not part of E, while the body deforms
        elastically. Plastic flow releases some of it: the geostatic stress's plastic work

            W_geo = sum_steps sum_i V_i sigma0_i : deps_p

        (the at-rest loads' work sum sigma0 : eps over the plastic part of the strain; 0 for an
        elastic body) enters the balance as an input. Dissipated:

            D_damp = sum_steps dt sum_i m_i c v_i^old . v_abs,mid (the mass-proportional
                 damping acts on the velocity relative to the frame),
            D_visc = -sum_steps dt sum_i m_i a_visc,i . v_abs,mid (Laplacian and Monaghan
                 viscosity, the correction's grid-scale viscosity),
            D_plastic = sum_steps sum_i V_i sigma_mid : deps_p (Mohr-Coulomb materials).

        The balance, ``residual`` = W_in + W_geo - (E - E_start) - D - E_rad, with D = D_damp +
        D_visc + D_plastic, is the discretisation's for a compliant base (a rigid base's input
        enters the body through the fixed row's own stress in its neighbours' sums, which this
        account does not take apart: W_bc is only the work that moves the fixed particles, and
        the balance does not close there): the difference form is not energy-dual
        to the strain rate at the base row and surface, the traction enters it through the
        row's assigned stress rather than as tau dp, and the leapfrog's energy is exact only
        for a symmetric stiffness. Its parts (``residual_*``, adding up to it): the stress
        and base part W_in + W_geo - E_rad - (W_int + W_bc) - dE_strain - D_plastic (W_int: the
        stress and constant forces' work, W_bc: the constraints' and the symmetric form's
        dashpots'), the correction's -W_corr - dE_corr, and the kinetic energy's time level
        dKE_end - dKE (the work terms are exact for 1/2 m v^2 at the step ends)."""
        a = self.e_sum.to_numpy()
        d = {k: float(a[i]) for i, k in enumerate(ENERGY_TERMS)}
        d["v_frame"] = float(self.e_vg[None])
        d["E"] = d["KE"] + d["E_strain"] + d["E_corr"]
        d["D"] = d["D_damp"] + d["D_visc"] + d["D_plastic"]
        e0 = self.e_start
        if e0 is not None:
            dE = d["E"] - e0["E"]
            d["dE"] = dE
            d["residual"] = d["W_in"] + d["W_geo"] - dE - d["D"] - d["E_rad"]
            d["residual_stress"] = d["W_in"] + d["W_geo"] - d["E_rad"] - d["W_int"] - \
                d["W_bc"] - (d["E_strain"] - e0["E_strain"]) - d["D_plastic"]
            d["residual_corr"] = -d["W_corr"] - (d["E_corr"] - e0["E_corr"])
            d["residual_time"] = (d["KE_end"] - e0["KE_end"]) - (d["KE"] - e0["KE"])
        return d
