"""f32 positions of a moving body: a slow particle's step increment dt v is below half a unit in
the last place of its coordinate at fine spacings; the solver keeps the increments until they
count (Solid2D.x_lo), so a body that creeps moves as far as it should."""
import dataclasses

import numpy as np
import pytest


@pytest.fixture(scope="module")
def ti32():
    from taichi_sph import backend
    return backend.init("cpu", threads=2, precision="f32", offline_cache=True)


def drift(dt, n_steps, v=(0.01, -0.01)):
    """The paper's slope at dp 1 m with no gravity, no stress, no constraint and no input,
    given a uniform velocity v [m/s]: a rigid translation (no strain, so no force)."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes import slope_collapse as sc
    cfg = SlopeConfig(dp=1.0, render=False, gravity=0.0)
    st = sc.slope_structure(cfg)
    st = dataclasses.replace(st, flags=np.zeros_like(st.flags), depth=0.0 * st.depth)
    quiet = GroundMotion(acc=np.zeros(8), dt=0.01, name="none")
    s = sc.build(cfg, quiet, structure=st)["solver"]
    s.begin_stage(0.0, 0.0, recording=False, origin=True)
    s.set_velocity(np.tile(v, (len(st.x), 1)))
    for _ in range(n_steps):
        s.step(dt)
    return s, s.snapshot()


def test_given_an_f32_body_creeping_at_1_cm_s_with_a_fine_time_step_when_stepped_then_it_moves_v_t(ti32):
    # dt 3.75e-5 s is the step at dp 0.25 m, cfl 0.125 (or dp 0.125 m, cfl 0.25): 3.75e-7 m a
    # step, under half a unit in the last place of x in 16-45 m (9.5e-7 and 1.9e-6 m), so a
    # plain f32 update x += dt v leaves those particles where they are
    dt, n = 3.75e-5, 4000
    s, snap = drift(dt, n)
    assert s.compensate_x
    expected = 0.01 * dt * n                          # 1.5 mm
    np.testing.assert_allclose(snap["v"], np.tile([0.01, -0.01], (len(snap["v"]), 1)), rtol=1e-6)
    d = snap["displacement"]
    assert np.abs(d[:, 0] - expected).max() < 1e-3 * expected
    assert np.abs(d[:, 1] + expected).max() < 1e-3 * expected
    # the positions the kernels read lag the true ones by less than the flush threshold
    from taichi_sph.solid2d import X_LO_FLUSH
    lag = np.abs(snap["x"] - s.particle_array(s.ps.x)[:s.n_own])
    assert lag.max() < X_LO_FLUSH * s.dp * 1.01


def test_given_the_plain_f32_update_when_a_body_creeps_then_the_loss_it_prevents_is_real(ti32):
    # the same increments added to f32 coordinates one step at a time (NumPy, the plain
    # update): the particles beyond x = 16 m do not move at all
    x = np.float32(31.0)
    inc = np.float32(0.01 * 3.75e-5)
    y = x
    for _ in range(1000):
        y = np.float32(y + inc)
    assert y == x


def test_given_pending_increments_when_the_particles_are_sorted_then_each_keeps_its_own(ti32):
    s, _ = drift(3.75e-5, 2)
    rng = np.random.default_rng(3)
    lo = rng.uniform(-1e-4, 1e-4, (s.n, 2)).astype(np.float32)
    s.x_lo.from_numpy(lo)
    before = s.snapshot()["x"]
    s.sort_by_cell()                      # the lattice order is not the cell order
    assert not np.array_equal(s.cells.pid.to_numpy(), np.arange(s.n))
    after = s.snapshot()["x"]             # x + x_lo, back in the original order
    np.testing.assert_array_equal(after, before)
