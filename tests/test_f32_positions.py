"""f32 positions of a moving body: a slow particle's step increment dt v is below half a unit in
the last place of its coordinate at fine spacings; the solver keeps each position as x_ref + du
(Solid2D.du, small and so finely resolved), so a body that creeps moves as far as it should."""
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
    # a rebase every step is the plain update: the particles beyond x = 16 m stay put
    from taichi_sph import solid2d
    keep = solid2d.X_REBASE
    try:
        solid2d.X_REBASE = 0.0
        _, plain = drift(dt, n)
    finally:
        solid2d.X_REBASE = keep
    assert plain["displacement"][:, 0].mean() < 0.5 * expected


def test_given_the_plain_f32_update_when_a_body_creeps_then_the_loss_it_prevents_is_real(ti32):
    # the same increments added to f32 coordinates one step at a time (NumPy, the plain
    # update): the particles beyond x = 16 m do not move at all
    x = np.float32(31.0)
    inc = np.float32(0.01 * 3.75e-5)
    y = x
    for _ in range(1000):
        y = np.float32(y + inc)
    assert y == x


def test_given_positions_written_from_outside_when_stepped_then_the_body_goes_on_from_there(ti32):
    dt, n = 3.75e-5, 400
    s, first = drift(dt, n)
    x = s.ps.x.to_numpy()
    x[:s.n_own, 0] += 1.0                 # as a wall or a scene would move them
    s.ps.x.from_numpy(x)
    for _ in range(n):
        s.step(dt)
    d = s.snapshot()["x"] - first["x"]
    np.testing.assert_allclose(d[:, 0], 1.0 + 0.01 * dt * n, rtol=0, atol=1e-5)
    np.testing.assert_allclose(d[:, 1], -0.01 * dt * n, rtol=0, atol=1e-6)


def test_given_the_cell_sort_when_a_creeping_body_is_sorted_mid_run_then_it_moves_as_unsorted(ti32):
    dt, n = 3.75e-5, 1000
    a, ra = drift(dt, 2 * n)
    b, _ = drift(dt, n)
    b.sort_by_cell()                      # the lattice order is not the cell order
    assert not np.array_equal(b.cells.pid.to_numpy(), np.arange(b.n))
    for _ in range(n):
        b.step(dt)
    np.testing.assert_allclose(b.snapshot()["x"], ra["x"], rtol=0, atol=2e-6)


@pytest.mark.slow
def test_given_an_f32_slope_stopped_then_resumed_then_it_ends_bitwise_with_its_x_ref_and_du(tmp_path, monkeypatch, ti32):
    import signal
    from taichi_sph import runner
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.scenes import slope_collapse as sc
    cfg = SlopeConfig(dp=1.0, t_settle=0.2, t_end=1.5, render=False, ky_g=0.5)

    def opts(d):
        return RunOptions(out=str(tmp_path / d), progress=False, precision="f32")
    a = sc.run(cfg, opts("a"))
    calls = {"n": 0}

    def stop():
        calls["n"] += 1
        return signal.SIGTERM if calls["n"] > 1500 else None
    monkeypatch.setattr(runner, "stop_requested", stop)
    b = sc.run(cfg, opts("b"))
    assert b["stopped"] is not None
    monkeypatch.undo()
    c = sc.run(cfg, opts("b"), resume=tmp_path / "b" / "slope_collapse.h5")
    assert c["stopped"] is None
    for k in ("x", "v", "stress", "displacement"):
        assert np.array_equal(a["final"][k], c["final"][k]), k
