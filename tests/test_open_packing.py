"""The open-grain state of a cohesionless material (``Solid2D(open_packing=True)``): a particle
the Mohr-Coulomb return maps to the stress-free apex while it expands past the elastic unloading
of its mean stress stays stress-free until compaction has taken that excess back.

Checked on a block under a prescribed uniform expansion and then the same compaction
(kinematic steps, no momentum equation): with psi = 0 every return off the apex is isochoric,
so the mean stress follows dp = K tr(D) dt wherever the particle is in contact, and the open
strain is exactly the total areal strain less the elastic unloading |p0| / K.
"""
import numpy as np
import pytest


def _block(open_packing, n_side=8, dp=0.1, p0=-10e3, G=1e6, lam=1e6, phi=30.0, cohesion=0.0):
    from taichi_sph.materials import MohrCoulomb
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.operators import Operators
    from taichi_sph.particles import ParticleState
    from taichi_sph.solid2d import Solid2D
    X, Y = np.meshgrid(np.arange(n_side) * dp, np.arange(n_side) * dp, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1) - 0.5 * (n_side - 1) * dp
    n = len(x)
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, mass=np.full(n, 19.0), rho=np.full(n, 1900.0))
    grid = NeighbourGrid(2, n, [-1.5, -1.5], [1.5, 1.5], 0.125, dp=dp)
    ops = Operators(ps, grid, "cspm")
    s = Solid2D(ps, grid, ops, MohrCoulomb(cohesion, phi, psi_deg=0.0,
                                           decomposition="plane_strain"),
                G=np.full(n, G), lam=np.full(n, lam), lagrangian=True, jaumann=True, dp=dp,
                open_packing=open_packing)
    s.set_stress(np.tile(p0 * np.eye(3), (n, 1, 1)))
    return s, ps, lam + 2.0 * G / 3.0


def _strain(s, ps, rate, t, steps=200):
    """Uniform in-plane velocity v = rate x for a time t (areal strain 2 rate t)."""
    dt = t / steps
    for _ in range(steps):
        ps.v.from_numpy(rate * ps.x.to_numpy())
        s.kinematic_step(dt)


def _mean_stress(s):
    sig = s.sigma.to_numpy()
    return np.trace(sig, axis1=1, axis2=2) / 3.0


@pytest.mark.slow
def test_given_an_expanded_cohesionless_block_then_it_stays_stress_free_until_compacted_back(ti64):
    s, ps, K = _block(True)
    p0 = -10e3
    _strain(s, ps, 1.0, 0.01)                         # areal strain +0.02 (log)
    e = s.grains.e_open.to_numpy()
    expected = 0.02 + p0 / K                          # 0.02 - 0.006
    print(f"open strain {e.min():.6f}..{e.max():.6f}, expected {expected:.6f}")
    assert np.abs(_mean_stress(s)).max() == 0.0
    assert np.allclose(e, expected, rtol=1e-9, atol=1e-12)
    # compact by less than the excess: still open, still no stress
    _strain(s, ps, -1.0, 0.5 * expected / 2.0)
    assert np.abs(s.sigma.to_numpy()).max() == 0.0
    assert np.allclose(s.grains.e_open.to_numpy(), 0.5 * expected, rtol=1e-9, atol=1e-12)
    # the rest of the way back: contact again, and the mean stress is K times the compaction
    # past the excess, i.e. exactly where it started
    _strain(s, ps, -1.0, 0.01 - 0.5 * expected / 2.0)
    p = _mean_stress(s)
    print(f"mean stress back at the start {p.min():.2f}..{p.max():.2f} Pa (p0 {p0:.0f})")
    assert (s.grains.e_open.to_numpy() == 0.0).all()
    assert np.allclose(p, p0, rtol=1e-6)


@pytest.mark.slow
def test_given_no_open_packing_then_the_expanded_block_takes_up_stress_at_once(ti64):
    """Without the state the same cycle leaves the block compressed by the whole compaction:
    K * 0.02 = 33 kPa instead of the 10 kPa it started with."""
    s, ps, K = _block(False)
    _strain(s, ps, 1.0, 0.01)
    assert np.abs(_mean_stress(s)).max() == 0.0         # at the apex, as with the state
    _strain(s, ps, -1.0, 0.01)
    p = _mean_stress(s)
    assert np.allclose(p, -K * 0.02, rtol=1e-6)


@pytest.mark.slow
def test_given_elastic_unloading_only_then_nothing_opens(ti64):
    """Expansion short of the elastic unloading (areal 0.004 < |p0| / K = 0.006) and back: the
    particles never reach the apex, the open strain stays 0 and the stress returns to p0."""
    s, ps, K = _block(True)
    _strain(s, ps, 1.0, 0.002)
    assert (s.grains.e_open.to_numpy() == 0.0).all()
    assert (_mean_stress(s) < 0.0).all()
    _strain(s, ps, -1.0, 0.002)
    assert np.allclose(_mean_stress(s), -10e3, rtol=1e-6)


def test_given_open_packing_with_cohesion_or_an_elastic_material_then_it_is_refused(ti64):
    from taichi_sph.config import GranularCollapseConfig
    from taichi_sph.errors import ConfigError
    with pytest.raises(ConfigError, match="cohesion"):
        _block(True, cohesion=1e3)
    with pytest.raises(ConfigError, match="open_packing is for a cohesionless material"):
        GranularCollapseConfig(cohesion=5.0, open_packing=True)
    cfg = GranularCollapseConfig(cohesion=5.0, open_packing=False)
    assert cfg.cohesion == 5.0
