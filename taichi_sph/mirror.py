"""A part of :class:`~taichi_sph.solid2d.Solid2D` on fixed particles: mirror images across the
sides of a laterally repeating ground (:func:`~taichi_sph.solid2d.wall_ghosts` builds them).

The images are the last particles of the set, each the image of a real particle ``src``
across a wall; every step their velocity (and displacement, with the dispersion correction)
after the momentum update, and their stress, correction matrix (and the correction's
gradients) after the stress update, are copied from the source with the wall's parity, so a
real particle next to the wall sees a full neighbourhood."""
import numpy as np
import taichi as ti


@ti.data_oriented
class MirrorImages:
    """``ghosts``: dict(src, vsign, ssign, refl) of :func:`~taichi_sph.solid2d.wall_ghosts`
    (None: no images; the fields hold one unused slot)."""

    def __init__(self, solver, ghosts):
        self.s = solver
        self.n = 0 if ghosts is None else len(ghosts["src"])
        ng = max(1, self.n)
        self.src = ti.field(ti.i32, shape=ng)
        self.vsign = ti.Vector.field(2, float, shape=ng)
        self.ssign = ti.Matrix.field(3, 3, float, shape=ng)
        self.refl = ti.Vector.field(2, float, shape=ng)
        if not self.n:
            return
        if solver.lagrangian:
            from .errors import ConfigError
            raise ConfigError("ghost particles are for fixed-particle (Case 3) solids only")
        src = np.asarray(ghosts["src"], np.int32)
        if src.min() < 0 or src.max() >= solver.n - self.n:
            raise ValueError("ghost sources must be real particles (indices < n - n_ghost)")
        dt_ = solver.ps.rho.to_numpy().dtype
        self.src.from_numpy(src)
        self.vsign.from_numpy(np.asarray(ghosts["vsign"], float).astype(dt_))
        self.ssign.from_numpy(np.asarray(ghosts["ssign"], float).astype(dt_))
        self.refl.from_numpy(np.asarray(ghosts["refl"], float).astype(dt_))

    @ti.kernel
    def copy_velocity(self):
        for g in range(self.n):
            self.s.ps.v[self.s.n_own + g] = self.vsign[g] * self.s.ps.v[self.src[g]]
            if ti.static(self.s.disp_beta > 0.0):
                self.s.u[self.s.n_own + g] = self.vsign[g] * self.s.u[self.src[g]]

    @ti.kernel
    def copy_stress(self):
        """sigma_g = sigma0_g + S (sigma_s - sigma0_s) (S: the wall's parity of each
        component, sigma0: the geostatic start at each one's own depth), L_g = R L_s R, and P_g."""
        for g in range(self.n):
            i, s = self.s.n_own + g, self.src[g]
            self.s.sigma[i] = self.s.sigma0[i] + self.ssign[g] * (self.s.sigma[s] - self.s.sigma0[s])
            r = self.refl[g]
            self.s.L[i] = r.outer_product(r) * self.s.L[s]
            if ti.static(self.s.disp_beta > 0.0):
                self.s.disp.Gu[i] = self.vsign[g].outer_product(r) * self.s.disp.Gu[s]
            if ti.static(self.s.hyper_alpha > 0.0):
                self.s.disp.Gv[i] = self.vsign[g].outer_product(r) * self.s.disp.Gv[s]
            self.s.finish_stress(i)
