"""A part of :class:`~taichi_sph.solid2d.Solid2D`, with its cohesionless material: open grains.

A particle the Mohr-Coulomb return maps to the stress-free apex while it expands by more than
the elastic unloading of the mean stress it had opens by that excess volumetric strain; an open
particle stays stress-free, whatever its strain rate, until compaction (the trace of its
velocity gradient) has taken the excess back. Without it a cohesionless particle that has
spread apart at zero stress takes up a compressive stress at its first compaction, so a
loosened layer carries load, and keeps its volume, at any spacing.

The part owns the open strain ``e_open`` (0: in contact) and wraps the material's stress
update (:meth:`update`); a solver without it compiles none of this."""
import taichi as ti

from ..errors import ConfigError


@ti.data_oriented
class OpenGrains:
    def __init__(self, solver, material):
        if not getattr(material, "has_plasticity", False) or \
                float(getattr(material, "c", 1.0)) != 0.0 or \
                float(getattr(material, "c_residual", 0.0) or 0.0) != 0.0:
            raise ConfigError("open_packing needs a cohesionless plastic material (c = 0): "
                              f"got {material!r}")
        if hasattr(material, "update_m"):
            raise ConfigError("open_packing needs one cohesionless material, not a material set")
        self.s = solver
        self.mat = material
        # the volumetric strain by which a particle is open (0: in contact)
        self.e_open = ti.field(float, shape=solver.n)

    @ti.func
    def update(self, i, s, D, L2, dt):
        """Particle i's stress update over dt from stress ``s``, strain rate ``D`` and velocity
        gradient ``L2``: (new stress, plastic strain increment, yield flag)."""
        sv = self.s
        s_new, deps_p, y_new = s, D * dt, sv.yielded[i]
        trd = (L2[0, 0] + L2[1, 1]) * dt
        e = self.e_open[i]
        if e > 0.0:
            e2 = e + trd
            self.e_open[i] = ti.max(e2, 0.0)
            s_new = ti.Matrix.zero(float, 3, 3)
            if e2 < 0.0:
                # back in contact within the step: the compaction past it loads the
                # stress-free grains (that fraction of the step's strain increment)
                s_new, deps_p, y_new = self.mat.update(s_new, D * (dt * e2 / trd), sv.G[i],
                                                       sv.lam[i], sv.yielded[i])
                deps_p += D * (dt * (1.0 - e2 / trd))
        else:
            s_new, deps_p, y_new = self.mat.update(s, D * dt, sv.G[i], sv.lam[i], sv.yielded[i])
            if s_new[0, 0] + s_new[1, 1] + s_new[2, 2] >= 0.0:
                # c = 0: the apex is the only admissible stress with p >= 0
                K = sv.lam[i] + 2.0 / 3.0 * sv.G[i]
                p_old = (s[0, 0] + s[1, 1] + s[2, 2]) / 3.0
                self.e_open[i] = ti.max(trd + p_old / K, 0.0)
        return s_new, deps_p, y_new
