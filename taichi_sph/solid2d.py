"""2D plane-strain solid mechanics for soils: the paper's Case 3 (fixed particles) and Case 4
(Lagrangian, Jaumann rate, softening, crack-boundary capture).

Per step (symplectic Euler, the paper's explicit scheme), in the frame moving with the base,
in two passes over the neighbour pairs:

pass 1, per particle i (one sweep of its neighbours):
  0. [lagrangian, when needed] the grid is binned and each particle's Verlet candidates within
     2h + skin listed: at the first step and whenever a particle has moved skin/2 since the last
     binning (skin = 0: every step), so no neighbour within 2h is ever missed;
  1. [lagrangian] the neighbour search itself, over the candidates: W_ij and
     grad_i W_ij cached (``pair_lists``; without them nothing is stored per pair and pass 2
     evaluates grad W again from the candidates, which is cheaper here than the store and
     its reload: the slope's pass 1 0.83 -> 0.60 ms, pass 2 0.44 -> 0.49 ms at their
     fastest, 2 threads), and in the same sweep the CSPM matrix A_i (eq. 2.9, so L_i = A_i^-1),
     the boundary vector psi_i = -sum_j V_j grad W_ij (eq. 3.7) and the velocity-gradient sum
     sum_j V_j (v_j - v_i) (x) grad W_ij (the paper's Case 4: kernels and CSPM matrices
     recomputed every step);
  2. [capture] a particle with |psi_i| h >= eps is a boundary particle (eq. 3.6, psi made
     dimensionless by h: a straight edge of a square lattice gives |psi| h = 0.507 / 0.573 /
     0.611 at kh 2.0 / 2.5 / 2.9, ``kernels.edge_psi_h``; the continuum half-plane 0.68; an
     interior particle 0; scenes give eps relative to the edge value,
     ``kernels.capture_threshold``);
  3. grad v = (that sum) L_i^T, D = sym, W = skew; sigma += dt (W sigma - sigma W) [Jaumann],
     then the material update (elastic or Mohr-Coulomb return; [softening] the strength from
     the over-nonlocal plastic strain, ``materials.softening``; [open_packing] cohesionless
     grains spread apart at the apex stay stress-free until compacted back) with deps = D dt;
     plane strain: eps_zz = 0, sigma_zz carried; boundary and free-surface particles
     stress-free, assigned explicitly; P_i = V_i sigma_i L_i kept for pass 2;
pass 2:
  4. a_i = (div sigma)_i / rho_i + g - a_g(t) e_x - c v_i  [+ artificial viscosity]
     [+ artificial stress] [+ the compact-stencil dispersion correction and its grid-scale
     viscosity, fixed particles only: see :meth:`Solid2D._setup_dispersion`], in one sweep;
     then v += dt a with the constraints (fixed: v = 0, moving with the base; rollers;
     [compliant base] the half-space's dashpots, see :mod:`taichi_sph.compliant_base`;
     [free-field sides] the side columns' traction and dashpots, ``taichi_sph.free_field``),
     [fixed particles] u += dt v (their displacement), and [lagrangian] x += dt v; [softening]
     each particle's plastic strain spread to the nonlocal grid at its new position (serial).

So a step is kick-drift with the stress updated from the new velocities on the configuration
they act in; no gradient weights are stored (grad W and the per-particle L_i, psi_i suffice).
A snapshot taken between steps therefore holds the new x and v and the stress before the
increment those velocities will give it (one stress increment, dt times the rate, behind).
``walls`` (:mod:`taichi_sph.walls`: rigid walls' stress and contact) run between the passes;
``sort_every`` permutes the particles into cell order (everything handed out stays in the
original order). ``ghosts`` (fixed particles only, see :func:`wall_ghosts` and
:mod:`taichi_sph.mirror`): the last particles of the set are images of real ones across a
wall; between the passes their stress, correction matrix and P are set from their source,
after pass 2 their velocity, and no step updates them otherwise.

Parts: what a step may include lives in parts that own their fields and ``ti.func`` s, each
compiled into the same two sweeps only where it is on (``ti.static``): the excitation and the
probes (:mod:`taichi_sph.probes`), the pair viscosities (:mod:`taichi_sph.viscosity`), the
artificial stress (:mod:`taichi_sph.art_stress`), the crack capture (:mod:`taichi_sph.capture`),
the mirror images (:mod:`taichi_sph.mirror`), rigid walls (:mod:`taichi_sph.walls`), free-field
sides (:mod:`taichi_sph.free_field`), the dispersion correction (:mod:`taichi_sph.dispersion`),
the nonlocal softening (:mod:`taichi_sph.materials.softening`) and, in the neighbour module, the
Verlet candidates (:class:`taichi_sph.neighbours.VerletLists`); A_i and psi_i are summed
through :meth:`taichi_sph.operators.Operators.geometry_pair`; open grains, with their
cohesionless material, in :mod:`taichi_sph.materials.open_grains`; the momentum equation's
stress term, difference or symmetric form, in :mod:`taichi_sph.momentum`. The compliant base's
dashpots in :mod:`taichi_sph.compliant_base`; the energy account in
:mod:`taichi_sph.energy_account`; the cell-order permutation in the neighbour module
(:class:`taichi_sph.neighbours.CellOrder`).

Particle mass, density and volume are read when the solver is built (as G, lambda and c_p are);
where each is the same for every particle it is a compile-time constant of the sweeps
(``uniform_constants``: the same numbers, three loads per pair saved).

Every option is a compile-time constant (``ti.static``): a fixed elastic scene compiles no
neighbour rebuild, no plasticity, no capture. ``energy=True`` adds the energy account
(:meth:`Solid2D.energy`, the part :mod:`taichi_sph.energy_account`: the compliant base's input
work and radiated energy, the dissipated energy and the body's, in absolute velocities): one
more sweep between the passes, one loop after pass 2 and the plastic work in pass 1; without it
none of that is compiled and a run is the same to the bit.

Stress is the full 3x3 (plane strain: xx, yy, xy and zz) in ``self.sigma``; ``ps.stress`` is not
used here.
"""
import math

import numpy as np
import taichi as ti

from . import kernels
from .dispersion import DispersionCorrection
from .energy_account import EnergyAccount
from .momentum import MomentumForm
from .neighbours import VerletLists
from .particles import (FLAG_BOUNDARY, FLAG_DASHPOT, FLAG_FIXED, FLAG_FREEFIELD, FLAG_ROLLER_X,
                        FLAG_ROLLER_Y, FLAG_STRESS_FREE)

#: an f32 moving body's position is x_ref + du (Solid2D.du): du, the displacement since x_ref,
#: is moved into x_ref once a component reaches X_REBASE [m] (chosen, not derived: it balances
#: the rounding of du's increments, which grows with it, against that of a rebase, half a unit
#: in the last place of x once per X_REBASE of travel; benchmarks/f32_positions.py measures
#: both and the main job's sensitivity to it)
X_REBASE = 2.0 ** -6


@ti.data_oriented
class Solid2D:
    def __init__(self, ps, grid, ops, material, *, G, lam, lagrangian=False, jaumann=False,
                 damping=0.0, gravity=9.80665, av_alpha=0.0, av_beta=0.0, av_receding=False,
                 art_stress=0.0,
                 lap_alpha=0.0, momentum="symmetric",
                 capture=False, capture_eps=0.5, capture_stress="zero", motion_acc=None,
                 motion_dt=0.01, dp=1.0,
                 probes=None, record_every=1, n_records=1, sort_every=0, skin=0.0,
                 ghosts=None, dispersion_beta=0.0, hyper_alpha=0.0, dispersion_gate=True,
                 pair_lists=True, uniform_constants=True, open_packing=False, softening=None,
                 base_dashpot=None, free_field=None, energy=False, walls=None):
        assert ps.dim == 2
        self.ps, self.grid, self.ops, self.mat = ps, grid, ops, material
        self.n = ps.n
        self.h = grid.h
        self.dp = float(dp)
        self.lagrangian, self.jaumann = bool(lagrangian), bool(jaumann)
        self.gravity = float(gravity)
        self.damping_f = ti.field(float, shape=())
        self.damping_f[None] = float(damping)
        self.rebuild_every = 1
        # pass 2's per-particle update loop runs serially (compile-time; see _pass2)
        self.serial_update = True
        self.av_alpha, self.av_beta = float(av_alpha), float(av_beta)
        # Monaghan's viscosity acts on approaching pairs only (its shock-capturing switch);
        # av_receding: on separating pairs as well (a linear pair viscosity, compile-time)
        self.av_receding = bool(av_receding)
        self.lap_alpha = float(lap_alpha)
        from .viscosity import PairViscosity          # the part that computes them
        self.visc = PairViscosity(self, self.av_alpha, self.av_beta, self.av_receding,
                                  self.lap_alpha)
        self.momentum = momentum                      # checked by its part (MomentumForm)
        self.f_eq = ti.Vector.field(2, float, shape=ps.n)   # constant at-rest boundary tractions / m
        self.sigma0 = ti.Matrix.field(3, 3, float, shape=ps.n)  # initial stress (held components)
        # compliant base (a part, compile-time): the half-space's dashpots under the particles
        # flagged FLAG_DASHPOT, (Z_s, Z_p) = rho_b (V_s,b, V_p,b) [Pa s/m]
        from .compliant_base import CompliantBase
        self.base = CompliantBase(self, base_dashpot, momentum)
        # free-field sides (compile-time): a taichi_sph.free_field.FreeField, coupled to the
        # particles flagged FLAG_FREEFIELD (see release_sides)
        self.ff = free_field
        self.has_ff = free_field is not None
        if self.has_ff and momentum != "symmetric":
            from .errors import ConfigError
            raise ConfigError("free-field sides act as external forces: they need "
                              "momentum='symmetric'")
        self.art_stress = float(art_stress)
        if self.art_stress > 0.0 and not grid.kernel_values:
            from .errors import ConfigError
            raise ConfigError("art_stress > 0 needs the kernel values W_ij: build the "
                              "NeighbourGrid with kernel_values=True")
        self.capture, self.capture_eps = bool(capture), float(capture_eps)
        from .capture import CrackCapture               # the part (compiled with capture only)
        self.crack = CrackCapture(self, self.capture_eps, capture_stress)
        # pair_lists=False (Lagrangian, rebuilt every step): the step keeps no per-pair lists;
        # both sweeps evaluate grad W_ij again from the Verlet candidates (compile-time)
        self.pair_lists = bool(pair_lists) or not self.lagrangian
        if not self.pair_lists and self.art_stress > 0.0:
            from .errors import ConfigError
            raise ConfigError("art_stress > 0 reads W_ij from the neighbour lists: it needs "
                              "pair_lists=True")
        # particle mass, density and volume are read here, once (as G, lam, c_p are); uniform
        # ones become compile-time constants of the sweeps (the same values, loads saved)
        self.uniform = None
        if uniform_constants:
            mm, rr, vv = ps.mass.to_numpy(), ps.rho.to_numpy(), ps.vol.to_numpy()
            if (mm == mm[0]).all() and (rr == rr[0]).all() and (vv == vv[0]).all():
                self.uniform = (float(mm[0]), float(rr[0]), float(vv[0]))
        self.has_uniform = self.uniform is not None
        self.u_mass, self.u_rho, self.u_vol = self.uniform or (0.0, 0.0, 0.0)
        self.plastic = bool(getattr(material, "has_plasticity", False))
        # open_packing (cohesionless plastic materials, compile-time): the open-grain part
        # (taichi_sph.materials.open_grains), built with the fields below
        self.open_packing = bool(open_packing)
        # softening (a NonlocalSoftening, compile-time): the strength from the over-nonlocal
        # equivalent plastic strain instead of the material's own law (see materials/softening)
        self.soft = softening
        self.has_soft = softening is not None
        # a MaterialSet (compile-time): the strength looked up by each particle's material id
        self.multi = hasattr(material, "update_m")
        if self.soft is not None:
            from .errors import ConfigError
            if not self.plastic or not (hasattr(material, "update_soft") or self.multi):
                raise ConfigError(f"a regularised softening law needs a Mohr-Coulomb material, "
                                  f"got {material!r}")
            if self.open_packing:
                raise ConfigError("open_packing and the nonlocal softening law cannot be combined")
        # energy accounting (a part, compile-time, off unless asked for): see energy()
        self.account = EnergyAccount(self, energy)
        n = self.n
        self.sigma = ti.Matrix.field(3, 3, float, shape=n)
        self.G = ti.field(float, shape=n)
        self.lam = ti.field(float, shape=n)
        self.cp = ti.field(float, shape=n)             # P-wave speed, for the viscosity
        self.acc = ti.Vector.field(2, float, shape=n)
        self.x0 = ti.Vector.field(2, float, shape=n)
        # f32 positions of a moving body: a step's increment dt v falls below half a unit in
        # the last place of the coordinate at fine spacings and slow motion (dp 0.25 m, cfl
        # 0.25, 1 cm/s: 7.5e-7 m against 9.5e-7 m for x in 16-32 m) and is lost, so a slope
        # creeping near its limit stops moving. Such a solver keeps each position as x_ref +
        # du, du summing the increments (small, so finely resolved) and moved into x_ref once
        # it reaches X_REBASE; x = x_ref + du, rounded once, is what every kernel reads. A
        # position written by anything else (x != x_ref + du) starts x_ref there. Off in f64
        # (nothing compiled; its unit in the last place at 64 m is 7e-15 m).
        self.compensate_x = self.lagrangian and ps.x.dtype == ti.f32
        self.x_ref = ti.Vector.field(2, float, shape=n if self.compensate_x else 1)
        self.du = ti.Vector.field(2, float, shape=n if self.compensate_x else 1)
        self.eps_p = ti.field(float, shape=n)          # accumulated plastic strain (equivalent)
        self.grains = None
        if self.open_packing:
            from .materials.open_grains import OpenGrains
            self.grains = OpenGrains(self, material)
        self.yielded = ti.field(ti.i32, shape=n)
        # the nonlocal softening variable eps_hat (its last value, for output)
        self.eps_hat = ti.field(float, shape=n if softening is not None else 1)
        from .art_stress import ArtificialStress       # the part (its R_i field)
        self.astress = ArtificialStress(self, self.art_stress)
        self.L = ti.Matrix.field(2, 2, float, shape=n)       # CSPM correction A_i^-1 (I for SPH)
        self.psi = ti.Vector.field(2, float, shape=n)        # eq. 3.7
        self.mom = MomentumForm(self, momentum)              # its P_i = V_i sigma_i L_i
        self.G.from_numpy(np.asarray(G, float).astype(ps.rho.to_numpy().dtype))
        self.lam.from_numpy(np.asarray(lam, float).astype(ps.rho.to_numpy().dtype))
        rho = ps.rho.to_numpy().astype(float)
        self.cp.from_numpy(np.sqrt((np.asarray(lam) + 2 * np.asarray(G)) / rho).astype(rho.dtype))
        # parts (taichi_sph.probes): the input record and the probes
        from .probes import Excitation, Probes
        self.excitation = Excitation(motion_acc, motion_dt, rho.dtype)
        self.probes = Probes(probes, record_every, n_records)
        self.step_count = 0
        self.t = 0.0
        self.recording = True
        # memory locality: every sort_every steps (0 = never, lagrangian only) the particles are
        # permuted into the grid's cell order (the neighbour module's part); everything handed
        # out (snapshot, particle_array, probes) is in the original order
        from .neighbours import CellOrder
        self.cells = CellOrder(self.grid, n, int(sort_every) if lagrangian else 0)
        # rigid walls of fixed particles (a part, see taichi_sph.walls): their stress mirrored
        # from the material and the contact, each step between the stress update and the
        # momentum equation, so the forces see them
        self.walls = None
        if walls is not None:
            from .walls import WallContact
            self.walls = WallContact(self, **walls)
        # Verlet candidates (lagrangian): the grid is binned and every particle's candidates
        # within 2h + skin listed only when some particle has moved skin/2 since the last
        # binning; every step the neighbours within 2h, their kernels and the CSPM matrices are
        # recomputed exactly from the candidates (the same lists a search of the grid would give)
        self.verlet = VerletLists(grid, n, self.dp, skin, active=lagrangian)
        self.account.allocate(n)
        self._setup_ghosts(ghosts)
        if grid.builds == 0:
            grid.build(ps.x)
        self._setup_dispersion(dispersion_beta, hyper_alpha, dispersion_gate)
        self._geometry()

    # ------------------------------------------------------------------ set-up
    def _setup_ghosts(self, ghosts):
        """Image (ghost) particles: the mirror-images part (:mod:`taichi_sph.mirror`). Fixed
        particles only."""
        from .mirror import MirrorImages
        self.mirror = MirrorImages(self, ghosts)
        self.n_ghost = self.mirror.n
        self.n_own = self.n - self.n_ghost

    def _setup_dispersion(self, beta, hyper, gate=True):
        """The compact-stencil dispersion correction and its grid-scale viscosity (fixed
        particles only; 0 = off, nothing compiled): the part
        :class:`~taichi_sph.dispersion.DispersionCorrection` (the law and its checks there)."""
        self.disp_beta = float(beta)
        self.hyper_alpha = float(hyper)
        on = self.disp_beta > 0.0
        # displacement: fixed-particle solids integrate it (their x stays put); a Lagrangian
        # one reads it as x - x0
        self.u = ti.Vector.field(2, float, shape=self.n if (on or not self.lagrangian) else 1)
        self.disp = DispersionCorrection(self, beta, hyper, gate)

    def set_velocity(self, v: np.ndarray):
        """Velocities of the real particles (N_real, 2); the images follow."""
        full = self.ps.v.to_numpy()
        full[:self.n_own] = np.asarray(v)
        self.ps.v.from_numpy(full)
        if self.n_ghost:
            self.mirror.copy_velocity()

    def set_stress(self, s3: np.ndarray):
        a = np.asarray(s3).astype(self.ps.rho.to_numpy().dtype)
        self.sigma.from_numpy(a)
        self.sigma0.from_numpy(a)

    def release_base(self):
        """Turn the fixed particles into the compliant base's dashpot particles (a solver built
        with ``base_dashpot``; see :meth:`taichi_sph.compliant_base.CompliantBase.release`)."""
        self.base.release()

    def hold_base(self):
        """The symmetric form's at-rest base traction and interface shares (see
        :meth:`taichi_sph.compliant_base.CompliantBase.hold`)."""
        self.base.hold()

    @ti.kernel
    def remember_x0(self):
        for i in range(self.n):
            self.x0[i] = self.ps.x[i]
            if ti.static(not self.lagrangian):     # fixed particles: their integrated u
                self.u[i] = ti.Vector.zero(float, 2)

    def begin_stage(self, t: float, damping: float, recording: bool, *, origin: bool = False):
        """Start a stage of a run (settling, shaking): the clock at ``t`` [s] (the input motion
        starts at t = 0), the mass-proportional ``damping`` [1/s], probe ``recording`` on or off;
        ``origin``: displacements and probe records count from here (x0 = x, step 0)."""
        self.t = float(t)
        self.damping_f[None] = float(damping)
        self.recording = bool(recording)
        if origin:
            self.remember_x0()
            self.step_count = 0

    def neighbours(self):
        """Rebuild the neighbour lists at the current positions (and L, psi, the capture)."""
        self.grid.build(self.ps.x)
        self._geometry()
        self.verlet.need_bin = True

    # ------------------------------------------------------------------ physics
    @ti.func
    def ground_acc(self, t):
        return self.excitation.acc(t)

    @ti.func
    def is_free(self, i):
        # a scene's free surface (corners on a roller side included: its at-rest pressure is 0
        # at the surface); a captured boundary particle only where nothing is prescribed
        fl = self.ps.flags[i]
        held = FLAG_FIXED | FLAG_ROLLER_X | FLAG_ROLLER_Y | FLAG_DASHPOT | FLAG_FREEFIELD
        return (fl & FLAG_STRESS_FREE) != 0 or ((fl & FLAG_BOUNDARY) != 0 and (fl & held) == 0)

    @ti.func
    def stress_zeroed(self, i):
        """Particle i's stress is assigned zero: a free particle, where a captured one keeps its
        stress (``capture_stress = "kept"``) only the scene's stress-free surface."""
        out = False
        if ti.static(self.capture and self.crack.kept):
            out = (self.ps.flags[i] & FLAG_STRESS_FREE) != 0
        else:
            out = self.is_free(i)
        return out

    @ti.func
    def assign_boundary_stress(self, i):
        """Stress-free boundary values assigned explicitly (the paper's treatment); on a
        compliant base with the difference form, the half-space's traction (the part
        :mod:`taichi_sph.compliant_base`)."""
        if ti.static(self.base.difference):
            self.base.assign(i)
        if self.stress_zeroed(i):
            self.sigma[i] = ti.Matrix.zero(float, 3, 3)

    @ti.func
    def set_geometry(self, i, A, psi):
        self.L[i] = self.ops.invert(A)   # A^-1 (eq. 2.9; I for SPH or a near-singular A)
        self.psi[i] = psi
        if ti.static(self.capture):
            self.crack.classify(i, psi)
            if ti.static(self.crack.kept):
                if self.is_free(i):          # a captured particle: plain SPH's gradients
                    self.L[i] = ti.Matrix.identity(float, 2)

    @ti.kernel
    def _geometry_kernel(self):
        self.ops.n_fallback[None] = 0
        for i in range(self.n):
            A = ti.Matrix.zero(float, 2, 2)
            p = ti.Vector.zero(float, 2)
            for k in range(self.grid.count[i]):
                j = self.grid.nbr[i, k]
                A, p = self.ops.geometry_pair(A, p, self.vol_of(j) * self.grid.dw[i, k],
                                              self.ps.x[i] - self.ps.x[j])
            self.set_geometry(i, A, p)

    def _geometry(self):
        """L_i, psi_i (and the capture flags) from the current neighbour lists."""
        self._geometry_kernel()

    def capture_boundary(self):
        """eqs. 3.6-3.7 on the current neighbour lists; a captured particle keeps its flag
        while |psi| h >= eps (done inside every step when ``capture``)."""
        if not self.capture:
            from .errors import ConfigError
            raise ConfigError("capture_boundary() needs a solver built with capture=True")
        self._current_lists()
        self._geometry()

    def _current_lists(self):
        """Without pair lists the grid's lists are those of the last binning: search again at
        the current positions before anything reads them."""
        if not self.pair_lists:
            self.grid.build(self.ps.x)

    @ti.func
    def mass_of(self, j):
        if ti.static(self.has_uniform):
            return self.u_mass
        else:
            return self.ps.mass[j]

    @ti.func
    def rho_of(self, j):
        if ti.static(self.has_uniform):
            return self.u_rho
        else:
            return self.ps.rho[j]

    @ti.func
    def vol_of(self, j):
        if ti.static(self.has_uniform):
            return self.u_vol
        else:
            return self.ps.vol[j]

    @ti.func
    def s2(self, i):
        return ti.Matrix([[self.sigma[i][0, 0], self.sigma[i][0, 1]],
                          [self.sigma[i][1, 0], self.sigma[i][1, 1]]])

    @ti.func
    def stress_force(self, i):
        f = self.mom.own(i)
        for k in range(self.grid.count[i]):
            f += self.mom.pair(i, self.grid.nbr[i, k], self.grid.dw[i, k])
        return f

    @ti.func
    def finish_stress(self, i):
        """Stress-free boundary values, then what pass 2 reads of particle i: P_i and the
        artificial-stress tensor."""
        self.assign_boundary_stress(i)
        s2 = self.s2(i)
        self.mom.finish(i, s2)
        if ti.static(self.art_stress > 0.0):
            self.astress.update(i, s2)

    def equilibrate(self, threshold: float) -> int:
        """Constant forces that make the current stress an exact discrete equilibrium with
        gravity (no input) on particles with |psi| h > threshold (see :meth:`_equilibrate`).
        Returns how many particles got one."""
        self._static_pass()
        return int(self._equilibrate(threshold))

    def _static_pass(self):
        """P and the boundary values of the current stress (pass 1 without a stress increment),
        for what reads the stress forces outside a step."""
        self._current_lists()
        self._pass1(0.0, False, False, False)
        if self.n_ghost:
            self.mirror.copy_stress()

    @ti.kernel
    def _equilibrate(self, threshold: float) -> ti.i32:
        """Constant forces that make the current stress an exact discrete equilibrium with
        gravity (no input) on particles with |psi| h > threshold (threshold < 0: all particles;
        an interior particle near a boundary needs one too, as its neighbours L_j differ):
        the at-rest tractions of the ground beyond the cut (sides) and the operator's boundary
        error (surface). Returns how many particles got one."""
        cnt = 0
        for i in range(self.n_own):
            self.f_eq[i] = ti.Vector.zero(float, 2)
            if self.psi[i].norm() * self.h > threshold:
                a = self.stress_force(i) / self.rho_of(i) + ti.Vector([0.0, -self.gravity])
                self.f_eq[i] = -a
                cnt += 1
        return cnt

    @ti.kernel
    def _pass1(self, dt: float, rebuild: ti.template(), advance: ti.template(),
               rebin: ti.template()) -> ti.i32:
        """Steps 1-3 (see the module docstring), one launch; the flags are compile-time.
        rebuild: recompute the neighbours within 2h from the candidates (lagrangian only);
        rebin: first bin the grid and list the candidates within 2h + skin; advance: update the
        stress with dt (False: only refresh P and the boundary values). Returns the grid's error
        code (0 = none). With rebin, the candidates of particle i are listed in the same
        parallel loop as its sweep (they depend only on the binning), so a step costs one
        parallel loop start here either way."""
        if ti.static(rebuild):
            self.ops.n_fallback[None] = 0
        if ti.static(rebin):
            self.grid.bin_func(self.ps.x, self.n)
            for i in range(self.n):
                self.verlet.list_func(self.ps.x, i)
                if i < self.n_own:
                    self._sweep(i, dt, rebuild, advance)
        else:
            for i in range(self.n_own):
                self._sweep(i, dt, rebuild, advance)
        return self.grid.err[0]

    @ti.func
    def _sweep(self, i, dt, rebuild: ti.template(), advance: ti.template()):
        """Particle i's sweep of its neighbours (steps 1-3)."""
        s2max = self.grid.support * self.grid.support
        xi, vi = self.ps.x[i], self.ps.v[i]
        Gv = ti.Matrix.zero(float, 2, 2)        # sum_j V_j (v_j - v_i) (x) grad_i W_ij
        if ti.static(self.lagrangian and rebuild):
            A = ti.Matrix.zero(float, 2, 2)
            p = ti.Vector.zero(float, 2)
            k = 0
            if ti.static(self.pair_lists):
                for q in range(self.verlet.ncand[i]):
                    j = self.verlet.cand[i, q]
                    rij = xi - self.ps.x[j]
                    r2 = rij.norm_sqr()
                    if r2 < s2max:
                        g = self.vol_of(j) * self.grid.store(i, k, j, rij, ti.sqrt(r2))
                        k += 1
                        A, p = self.ops.geometry_pair(A, p, g, rij)
                        Gv += (self.ps.v[j] - vi).outer_product(g)
                self.grid.finish(i, k)
            else:
                # every candidate, without a branch: grad W is exactly 0 beyond 2h (and at j = i)
                for q in range(self.verlet.ncand[i]):
                    j = self.verlet.cand[i, q]
                    rij = xi - self.ps.x[j]
                    g = self.vol_of(j) * kernels.dw(rij, ti.sqrt(rij.norm_sqr()), self.h, 2)
                    A, p = self.ops.geometry_pair(A, p, g, rij)
                    Gv += (self.ps.v[j] - vi).outer_product(g)
            self.set_geometry(i, A, p)
        if ti.static(advance and not (self.lagrangian and rebuild)):
            for k in range(self.grid.count[i]):
                j = self.grid.nbr[i, k]
                Gv += (self.ps.v[j] - vi).outer_product(self.vol_of(j) * self.grid.dw[i, k])
        if ti.static(advance):
            L2 = Gv @ self.L[i].transpose()     # (grad v)_ab = d v_a / d x_b
            self.disp.record(i, dt, L2)
            D = ti.Matrix([[L2[0, 0], 0.5 * (L2[0, 1] + L2[1, 0]), 0.0],
                           [0.5 * (L2[0, 1] + L2[1, 0]), L2[1, 1], 0.0],
                           [0.0, 0.0, 0.0]])
            s = self.sigma[i]
            if ti.static(self.jaumann):
                w = 0.5 * (L2[0, 1] - L2[1, 0])
                Wm = ti.Matrix([[0.0, w, 0.0], [-w, 0.0, 0.0], [0.0, 0.0, 0.0]])
                s = s + dt * (Wm @ s - s @ Wm)
            s_new, deps_p, y_new = self._material_update(i, s, D, L2, dt)
            if ti.static(self.plastic):
                self.eps_p[i] += ti.sqrt(2.0 / 3.0 * (deps_p * deps_p).sum())
                self.yielded[i] = y_new
                if ti.static(self.account.on):
                    self.account.plastic(i, s, s_new, deps_p)
            self.sigma[i] = s_new
        self.finish_stress(i)

    @ti.func
    def _material_update(self, i, s, D, L2, dt):
        """The material's stress update: [open_packing] through the open-grain part, [softening]
        with the nonlocal degree of softening, [material set] by the particle's material."""
        s_new, deps_p, y_new = s, D * dt, self.yielded[i]
        if ti.static(self.open_packing):
            s_new, deps_p, y_new = self.grains.update(i, s, D, L2, dt)
        elif ti.static(self.has_soft):
            deg, e_hat = self.soft.degree(self.ps.x[i], self.eps_p[i])
            self.eps_hat[i] = e_hat
            if ti.static(self.multi):
                s_new, deps_p, y_new = self.mat.update_m(self.ps.material[i], s, D * dt,
                                                         self.G[i], self.lam[i],
                                                         self.yielded[i], deg)
            else:
                s_new, deps_p, y_new = self.mat.update_soft(s, D * dt, self.G[i], self.lam[i],
                                                            self.yielded[i], deg)
        elif ti.static(self.multi):
            s_new, deps_p, y_new = self.mat.update_m(self.ps.material[i], s, D * dt, self.G[i],
                                                     self.lam[i], self.yielded[i], 0.0)
        else:
            s_new, deps_p, y_new = self.mat.update(s, D * dt, self.G[i], self.lam[i],
                                                   self.yielded[i])
        return s_new, deps_p, y_new

    @ti.kernel
    def _pass2(self, t: float, dt: float, record: ti.i32, rec_index: ti.i32) -> float:
        """Step 4: accelerations in one sweep of the neighbours, then velocities, constraints
        and positions (a second loop: the sweep reads the old v_j and x_j). Returns the largest
        squared displacement since the last binning (lagrangian; 0 otherwise)."""
        ag = self.ground_acc(t)
        self.verlet.disp2[None] = 0.0
        for i in range(self.n_own):
            f = self.mom.own(i)
            extra = ti.Vector.zero(float, 2)
            xi, vi, cpi, rhoi = self.ps.x[i], self.ps.v[i], self.cp[i], self.rho_of(i)
            # dispersion correction: C(u) - div grad u, and its velocity twin
            corr_u = ti.Vector.zero(float, 2)
            corr_v = ti.Vector.zero(float, 2)
            ui, gui, gvi = self.disp.own(i)
            nk = self.grid.count[i]
            if ti.static(not self.pair_lists):
                nk = self.verlet.ncand[i]
            for k in range(nk):
                j = 0
                dwk = ti.Vector.zero(float, 2)
                if ti.static(self.pair_lists):
                    j = self.grid.nbr[i, k]
                    dwk = self.grid.dw[i, k]
                else:
                    # the candidates again, grad W evaluated again (0 beyond 2h)
                    j = self.verlet.cand[i, k]
                    rk = xi - self.ps.x[j]
                    dwk = kernels.dw(rk, ti.sqrt(rk.norm_sqr()), self.h, 2)
                f += self.mom.pair(i, j, dwk)
                # j = i adds nothing below (x_ii = 0, grad W_ii = 0); no branches in the sweep
                if ti.static(self.lap_alpha > 0.0):
                    extra += self.visc.laplacian_pair(xi, vi, cpi, j, dwk)
                if ti.static(self.av_alpha > 0.0):
                    extra -= self.visc.monaghan_pair(xi, vi, cpi, rhoi, j, dwk)
                if ti.static(self.art_stress > 0.0):
                    extra += self.astress.pair(i, j, k, dwk)
                if ti.static(self.disp_beta > 0.0):
                    corr_u, corr_v = self.disp.pair(i, k, j, dwk, ui, gui, vi, gvi,
                                                    corr_u, corr_v)
            corr, hvisc = self.disp.terms(i, corr_u, corr_v, gui, gvi, rhoi, cpi)
            if ti.static(self.disp_beta > 0.0):
                extra += corr
            if ti.static(self.hyper_alpha > 0.0):
                extra += hvisc
            self.acc[i] = f / self.rho_of(i) + ti.Vector([-ag, -self.gravity]) \
                - self.damping_f[None] * self.ps.v[i] + self.f_eq[i] + extra
        if ti.static(self.has_soft):
            self.soft.clear()
        # a few flops per particle: serial on the launching thread, which is cheaper than
        # waking the worker threads (~0.1 ms per parallel loop on a virtual machine); serial
        # always where it spreads the plastic strain to the nonlocal grid (summation order)
        if ti.static(self.base.share):
            # each base column's interface velocity before the dashpots, serially (the
            # summation order fixed, so the results are the same on any thread count)
            ti.loop_config(serialize=True)
            for c in range(self.base.n_col[None]):
                self.base.clear_column(c)
            ti.loop_config(serialize=True)
            for i in range(self.n_own):
                self.base.add_to_column(i, dt)
        ti.loop_config(serialize=ti.static(self.serial_update or self.has_soft))
        for i in range(self.n_own):
            fl = self.ps.flags[i]
            v = self.ps.v[i] + dt * self.acc[i]
            if ti.static(self.base.share):
                v = self.base.apply(i, v, dt)
            if ti.static(self.has_ff):
                if fl & FLAG_FREEFIELD:
                    v = self._free_field_velocity(i, v, dt)
            if fl & FLAG_FIXED:
                v = ti.Vector.zero(float, 2)
            if fl & FLAG_ROLLER_X:
                v[0] = 0.0
            if fl & FLAG_ROLLER_Y:
                v[1] = 0.0
            self.ps.v[i] = v
            if ti.static(not self.lagrangian):
                self.u[i] += dt * v
            if ti.static(self.lagrangian and not self.compensate_x):
                xn = self.ps.x[i] + dt * v
                self.ps.x[i] = xn
                self.verlet.moved(i, xn)
            if ti.static(self.compensate_x):
                d = self.du[i]
                if any(self.ps.x[i] != self.x_ref[i] + d):     # moved by something else
                    self.x_ref[i] = self.ps.x[i]
                    d = ti.Vector.zero(float, 2)
                d = d + dt * v
                xn = self.x_ref[i] + d
                if ti.abs(d).max() >= X_REBASE:
                    self.x_ref[i] = xn
                    d = ti.Vector.zero(float, 2)
                self.du[i] = d
                self.ps.x[i] = xn
                self.verlet.moved(i, xn)
            if ti.static(self.has_soft):
                self.soft.spread(self.ps.x[i], self.vol_of(i), self.eps_p[i])
        if ti.static(self.has_ff):
            # after the sides have read the columns at t
            self.ff.advance_func(ag, self.damping_f[None], dt)
        if record:
            self.probes.record(rec_index, self.ps.v, self.acc, ag)
        return self.verlet.disp2[None]

    @ti.func
    def _free_field_velocity(self, i, v, dt):
        """The side particle's new velocity with its free-field traction and dashpots (see
        taichi_sph.free_field), semi-implicit in the dashpots; ``v``: without them."""
        q = self.ff.node[i]
        sd = q // self.ff.nmax
        k = q - sd * self.ff.nmax
        rho = self.rho_of(i)
        kk = dt / (rho * self.dp)
        zp = rho * self.cp[i]
        zs = ti.sqrt(rho * self.G[i])
        nx = 2.0 * sd - 1.0                       # outward normal: -1 left, +1 right
        vn = ti.Vector([(v[0] + kk * zp * self.ff.v[sd, k]) / (1.0 + kk * zp),
                        (v[1] + kk * nx * self.ff.tau_at(sd, k)) / (1.0 + kk * zs)])
        self.acc[i] += (vn - v) / dt
        return vn

    # ------------------------------------------------------------------ energy accounting
    def energy_reset(self, v_frame: float = 0.0):
        """Start the energy accounting here (a solver built with ``energy=True``; see
        :meth:`taichi_sph.energy_account.EnergyAccount.reset`)."""
        self.account.reset(v_frame)

    def energy(self) -> dict:
        """The energy account since :meth:`energy_reset` [J per m out of plane] (its terms and
        balance: :meth:`taichi_sph.energy_account.EnergyAccount.energy`)."""
        return self.account.energy()

    def release_sides(self):
        """Turn the side columns' rollers into the free-field coupling (a solver built with
        ``free_field``): the horizontal reaction that held each side particle as a roller is
        kept as its at-rest force (``f_eq``, x component), and from here the free-field columns
        carry the far field."""
        if not self.has_ff:
            from .errors import ConfigError
            raise ConfigError("release_sides needs a solver built with free_field=FreeField")
        self._static_pass()
        self._release_sides()

    @ti.kernel
    def _release_sides(self):
        for i in range(self.n_own):
            fl = self.ps.flags[i]
            if self.ff.node[i] >= 0 and (fl & (FLAG_FIXED | FLAG_DASHPOT)) == 0:
                self.ps.flags[i] = (fl & ~FLAG_ROLLER_X) | FLAG_FREEFIELD
                self.f_eq[i][0] = -self.stress_force(i)[0] / self.rho_of(i)

    @ti.kernel
    def _refresh(self):
        """P and the boundary values again, after the walls changed sigma."""
        for i in range(self.n):
            self.finish_stress(i)

    @ti.kernel
    def _drift(self, dt: float):
        for i in range(self.n):
            self.ps.x[i] += dt * self.ps.v[i]

    def step(self, dt: float):
        if self.cells.due(self.step_count):
            self.sort_by_cell()
        if not self.pair_lists and self.rebuild_every != 1:
            from .errors import ConfigError
            raise ConfigError(f"rebuild_every={self.rebuild_every}: a step between rebuilds reads "
                              f"the neighbour lists, so it needs pair_lists=True")
        rebuild = self.lagrangian and self.step_count % self.rebuild_every == 0
        rebin = rebuild and self.verlet.rebin()
        self.grid.builds += int(rebin)
        if rebin:
            self.verlet.binned()
        if self._pass1(dt, rebuild, True, rebin):
            self.grid.check(self.ps.x)
        if self.walls is not None:
            self.walls.apply(dt)
            self._refresh()
        if self.n_ghost:
            self.mirror.copy_stress()
        self.step_count += 1
        every = self.probes.record_every
        rec = self.recording and self.step_count % every == 0 and \
            self.step_count // every < self.probes.n_records
        if self.account.on:
            self.account.pre()
        d2 = self._pass2(self.t, dt, int(rec), self.step_count // every if rec else 0)
        if self.n_ghost:
            self.mirror.copy_velocity()
        if self.account.on:
            self.account.post(self.t, dt)
        if self.lagrangian:
            self.verlet.after_step(d2)
        self.t += dt

    def _particle_fields(self):
        ps = self.ps
        fs = [ps.x, ps.v, ps.mass, ps.rho, ps.vol, ps.flags, ps.material, self.sigma,
              self.sigma0, self.G, self.lam, self.cp, self.acc, self.x0, self.eps_p, self.yielded,
              self.astress.r, self.L, self.psi, self.mom.P, self.f_eq, self.cells.pid]
        if self.compensate_x:
            fs += [self.x_ref, self.du]
        if self.soft is not None:
            fs.append(self.eps_hat)
        if self.walls is not None:
            fs += self.walls.fields()
        if self.open_packing:
            fs.append(self.grains.e_open)
        if self.has_ff:
            fs.append(self.ff.node)
        fs += self.base.fields()
        fs += [f for f in (ps.stress, ps.stress_zz) if f is not None] + list(ps.extra.values())
        return fs

    def sort_by_cell(self):
        """Permute every per-particle field into the neighbour grid's cell order, so that a
        particle's neighbours sit near it in memory (they drift apart as a slope deforms), and
        rebuild the neighbour lists. Output stays in the original particle order."""
        self.probes.follow(self.cells.permute(self.ps.x, self._particle_fields()))
        self.neighbours()

    @property
    def n_sorts(self) -> int:
        """How often the particles were permuted into cell order."""
        return self.cells.n_sorts

    @property
    def n_bins(self) -> int:
        """How often the grid was binned for the Verlet candidates."""
        return self.verlet.n_bins

    def state_objects(self) -> dict:
        """The solver and the parts whose state a checkpoint keeps (see
        :mod:`taichi_sph.io.checkpoint`), by name; absent parts are None."""
        return dict(solver=self, grid=self.grid, ops=self.ops, ps=self.ps, verlet=self.verlet,
                    cells=self.cells, base=self.base, account=self.account, excitation=self.excitation, probes=self.probes, mirror=self.mirror,
                    astress=self.astress, mom=self.mom, disp=self.disp, grains=self.grains, soft=self.soft, ff=self.ff,
                    walls=self.walls)

    def particle_array(self, field) -> np.ndarray:
        """A per-particle field as NumPy in the original particle order."""
        return self.cells.original(field.to_numpy())

    def kinematic_step(self, dt: float):
        """Stress update and motion with the velocities as they are (prescribed motion, e.g. a
        rigid rotation in the objectivity test): no momentum equation."""
        if self.has_soft:
            from .errors import ConfigError
            raise ConfigError("kinematic_step does not update the nonlocal softening grid (pass "
                              "2 spreads it): use step() with a softening law")
        self.grid.builds += int(self.lagrangian)
        if self._pass1(dt, self.lagrangian, True, self.lagrangian):
            self.grid.check(self.ps.x)
        if self.lagrangian:
            self._drift(dt)
        self.t += dt

    # ------------------------------------------------------------------ state out
    def probe_records(self, n: int | None = None) -> tuple:
        """The probes' records so far: (v, a) float arrays (n, n_probes, 2) of each probe's
        velocity (in the solver's frame) and absolute acceleration every ``record_every``
        steps from the start of the recording, the first ``n`` records (None: all kept)."""
        return self.probes.records(n)

    def balancing_forces(self) -> np.ndarray:
        """The constant forces per unit mass [m/s^2] (N, 2) that :meth:`equilibrate` added."""
        return self.f_eq.to_numpy()

    def snapshot(self) -> dict:
        """The state in the original particle order (whatever :meth:`sort_by_cell` did)."""
        m = self.n_own

        def pa(f):
            return self.particle_array(f)[:m]
        x = pa(self.ps.x)
        s = pa(self.sigma)
        disp = x - pa(self.x0) if self.lagrangian else pa(self.u)
        out = dict(x=x, v=pa(self.ps.v), stress=s[:, :2, :2], stress_zz=s[:, 2, 2],
                   displacement=disp,
                   boundary=((pa(self.ps.flags) & (FLAG_BOUNDARY | FLAG_STRESS_FREE)) != 0).astype(np.int8))
        if self.plastic:
            out["plastic_strain"] = pa(self.eps_p)
            out["yielded"] = pa(self.yielded).astype(np.int8)
        if self.soft is not None:
            out["softening"] = pa(self.eps_hat)
        return out


def dispersion_beta(kh: float) -> float:
    """The weight of the compact-stencil correction that cancels the (k dp)^2 dispersion of
    CSPM's first derivative applied twice, along a lattice axis, with the cubic spline at
    support kh dp. On a square lattice the CSPM derivative along y of a field varying in y
    only is sum_b c_b b (u_{+b} - u_{-b}) / (2 sum_b c_b b^2) / dp (rows b = 1, 2, ... away;
    c_b the row's kernel-gradient weights), whose square has the symbol
    -k^2 (1 - a_w (k dp)^2 + ...) with a_w = sum c_b b^4 / (3 sum c_b b^2); the 3-point
    Laplacian's is -k^2 (1 - (k dp)^2 / 12 + ...). (1 - beta) wide + beta compact is then
    fourth order for beta = a_w / (a_w - 1/12): 4/3 at kh 2.0 (a_w = 1/3, the central difference
    over 2 dp), 1.20 at kh 2.5."""
    from .kernels import dw_np
    h = 0.5 * float(kh)
    reach = int(math.ceil(float(kh)))
    num = den = 0.0
    for b in range(1, reach + 1):
        for a in range(-reach, reach + 1):
            g = dw_np(np.array([float(a), float(b)]), h)[1]    # d W / d y at offset (a, b)
            c = -g / b
            num += c * b ** 4
            den += c * b ** 2
    if den <= 0.0:
        from .errors import ConfigError
        raise ConfigError(f"kh={kh!r}: the support reaches no neighbouring row")
    aw = num / (3.0 * den)
    return aw / (aw - 1.0 / 12.0)


def compact_weights(x: np.ndarray, nbr: np.ndarray, count: np.ndarray, dp: float,
                    n_own: int) -> np.ndarray:
    """Per neighbour slot, the weight of the compact Laplacian sum_k w_ik (u_j - u_i): 1/dp^2
    for each nearest neighbour (distance < 1.2 dp), 2/dp^2 where the nearest neighbour
    opposite it is missing (a free surface: zero normal derivative), 0 otherwise; rows of
    images (>= n_own) are zero."""
    w = np.zeros(nbr.shape, float)
    for i in range(n_own):
        js = nbr[i, :count[i]]
        d = x[js] - x[i]
        r2 = (d * d).sum(axis=1)
        near = (r2 > 1e-12 * dp * dp) & (r2 < (1.2 * dp) ** 2)
        dirs = d[near]
        for k in np.flatnonzero(near):
            opposite = (dirs @ d[k]) < -0.8 * r2[k]
            w[i, k] = (1.0 if opposite.any() else 2.0) / (dp * dp)
    return w


def stable_dt(dp: float, cp_max: float, cfl: float) -> float:
    return cfl * dp / cp_max


def geostatic_stress(depth: np.ndarray, rho: np.ndarray, nu: np.ndarray, g: float = 9.80665):
    """sigma_v = -rho g depth, sigma_h = sigma_zz = K0 sigma_v, K0 = nu / (1 - nu), as (N,3,3)."""
    return k0_stress(-np.asarray(rho) * g * np.maximum(np.asarray(depth), 0.0), nu)


def k0_stress(sv: np.ndarray, nu: np.ndarray):
    """The at-rest stress of a vertical stress ``sv`` [Pa, compression negative]: sigma_h =
    sigma_zz = K0 sigma_v, K0 = nu / (1 - nu), as (N,3,3)."""
    sv = np.asarray(sv)
    k0 = np.asarray(nu) / (1.0 - np.asarray(nu))
    s = np.zeros((len(sv), 3, 3))
    s[:, 1, 1] = sv
    s[:, 0, 0] = k0 * sv
    s[:, 2, 2] = k0 * sv
    return s


def wall_ghosts(x: np.ndarray, walls, support: float):
    """Image particles beyond the roller sides of a particle lattice (the paper's side boundary:
    vertical velocity fixed, horizontal free).

    ``x`` (N, 2): the real particles, some of them on the walls; ``walls``: a list of
    ``(axis, position)``, axis 0 for a vertical wall x = position (1 for a horizontal one). The
    real particle at distance d inside a wall gets an image at d outside it, for 0 < d < support:
    the antisymmetric image, i.e. the side of a laterally repeating ground under horizontal
    shaking: the normal velocity and the shear stress even, the tangential velocity and the
    normal stresses odd about the at-rest state (``sigma_g = sigma0_g + S (sigma_s - sigma0_s)``
    with sigma0 at each one's own depth; the correction matrix reflected). This is an exact
    symmetry of the linear equations, so the real particles move as the repeated ground would.
    (Images below a fixed base and above a free surface were tried, see benchmarks/README.md,
    Case 3: with the exact symmetries there the elastic ground is stable at any kh, but the
    Mohr-Coulomb one diverges, so the Case 3 scene images its sides only.) Returns
    ``(x_ghost, dict(src=, vsign=, ssign=, refl=))`` for :class:`Solid2D`'s ``ghosts``, or
    ``(empty, None)``.
    """
    x = np.asarray(x, float)
    tol = 1e-9 * max(1.0, np.abs(x).max())
    pos_g, src, vs, ss, rf = [], [], [], [], []
    for axis, pos in walls:
        if axis not in (0, 1):
            raise ValueError(f"wall axis must be 0 or 1, got {axis!r}")
        inside = np.sign(np.median(x[:, axis]) - pos)
        d = (x[:, axis] - pos) * inside
        for i in np.flatnonzero((d > tol) & (d < support - tol)):
            xg = x[i].copy()
            xg[axis] = 2.0 * pos - x[i, axis]
            v = np.ones(2)
            v[1 - axis] = -1.0                     # tangential velocity odd
            sign = -np.eye(3) + (1.0 - np.eye(3))  # normal stresses odd, shear even
            r = np.ones(2)
            r[axis] = -1.0
            pos_g.append(xg), src.append(i), vs.append(v), ss.append(sign), rf.append(r)
    if not pos_g:
        return np.zeros((0, 2)), None
    return np.array(pos_g), dict(src=np.array(src, np.int32), vsign=np.array(vs),
                                 ssign=np.array(ss), refl=np.array(rf))
