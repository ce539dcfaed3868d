"""Case 4 pieces: crack-boundary capture (eqs. 3.6-3.7), the slope scene end to end, the MP4."""
import subprocess
import sys

import h5py
import numpy as np
import pytest


def particle_set(x, dp=0.1, kh=2.5, method="cspm", flags=None, kernel_values=True):
    """(ParticleState, NeighbourGrid, Operators) of positions x: rho 1900 kg/m^3, a box 1 m
    beyond them, neighbours built and the operators baked."""
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.operators import Operators
    from taichi_sph.particles import ParticleState
    n = len(x)
    ps = ParticleState(2, n, with_stress=False)
    extra = {} if flags is None else dict(flags=flags)
    ps.from_numpy(x=x, mass=np.full(n, 1900 * dp * dp), rho=np.full(n, 1900.0), **extra)
    grid = NeighbourGrid(2, n, x.min(0) - 1, x.max(0) + 1, 0.5 * kh * dp,
                         kernel_values=kernel_values)
    grid.build(ps.x)
    ops = Operators(ps, grid, method)
    ops.bake()
    return ps, grid, ops


def block_solver(x, dp=0.1, kh=2.5, capture_eps=0.5):
    from taichi_sph.materials import LinearElastic
    from taichi_sph.solid2d import Solid2D
    n = len(x)
    ps, grid, ops = particle_set(x, dp, kh)
    s = Solid2D(ps, grid, ops, LinearElastic(), G=np.full(n, 1e6), lam=np.full(n, 1e6), capture=True,
                capture_eps=capture_eps, dp=dp)
    return s


def _falling_block(kernel_values, art_stress=0.0, serial_update=True, pair_lists=True,
                   uniform_constants=True, mass_scale=None):
    """A 12 x 8 Mohr-Coulomb block (dp 0.1 m) on two fixed rows, Lagrangian, under gravity and a
    side kick: 40 steps with the neighbours rebuilt every step."""
    from taichi_sph.materials import MohrCoulomb
    from taichi_sph.particles import FLAG_FIXED
    from taichi_sph.solid2d import Solid2D
    dp = 0.1
    x = lattice(12, 10, dp)
    n = len(x)
    flags = np.where(x[:, 1] < 1.5 * dp, FLAG_FIXED, 0).astype(np.int32)
    ps, grid, ops = particle_set(x, dp, flags=flags, kernel_values=kernel_values)
    if mass_scale is not None:                  # a non-uniform set: per-particle mass and volume
        ps.from_numpy(x=x, mass=1900 * dp * dp * mass_scale, rho=np.full(n, 1900.0), flags=flags)
    s = Solid2D(ps, grid, ops, MohrCoulomb(5e3, 30.0, decomposition="plane_strain"),
                G=np.full(n, 1e7), lam=np.full(n, 1e7), lagrangian=True, jaumann=True,
                av_alpha=0.1, art_stress=art_stress, capture=True, dp=dp, pair_lists=pair_lists,
                uniform_constants=uniform_constants)
    s.serial_update = serial_update
    v = np.zeros((n, 2))
    v[flags == 0, 0] = np.linspace(0, 2.0, int((flags == 0).sum()))
    s.set_velocity(v)
    for _ in range(40):
        s.step(1e-4)
    out = s.snapshot()
    out["uniform"] = s.uniform
    return out


@pytest.mark.slow
def test_given_a_grid_without_kernel_values_then_the_lagrangian_step_is_bitwise_the_same(ti64):
    """The slope scene's grid keeps only grad W (``kernel_values=False``, no W store per pair):
    positions, velocities, stresses and plastic strain after 40 rebuilt steps are identical."""
    _assert_same_moved_state(_falling_block(True), _falling_block(False))


def _assert_same_moved_state(a, b, rtol=0.0):
    for k in ("x", "v", "stress", "plastic_strain"):
        if rtol == 0.0:
            assert np.array_equal(a[k], b[k]), k
        else:
            assert np.abs(a[k] - b[k]).max() <= rtol * np.abs(a[k]).max(), k
    assert np.array_equal(a["boundary"], b["boundary"])
    assert np.abs(a["v"]).max() > 0.1        # it moved


@pytest.mark.slow
def test_given_no_pair_lists_then_the_lagrangian_step_is_the_stored_one_to_round_off(ti64):
    """Without pair lists nothing is stored per pair: both sweeps evaluate grad W from the
    Verlet candidates (beyond 2h it is exactly 0). The same state after 40 rebuilt steps, up to
    the compiler's ordering of the same operations."""
    _assert_same_moved_state(_falling_block(False, pair_lists=True),
                             _falling_block(False, pair_lists=False), rtol=1e-12)


@pytest.mark.slow
def test_given_uniform_particles_then_their_constants_are_baked_and_the_step_unchanged(ti64):
    a = _falling_block(False, uniform_constants=False)
    b = _falling_block(False, uniform_constants=True)
    assert a["uniform"] is None
    assert b["uniform"] == pytest.approx((1900 * 0.1 * 0.1, 1900.0, 0.1 * 0.1))
    _assert_same_moved_state(a, b, rtol=1e-12)


@pytest.mark.slow
def test_given_non_uniform_masses_then_nothing_is_baked_and_the_masses_count(ti64):
    """A set whose masses differ keeps its per-particle loads (the check is exact), and the
    masses do enter the step: it differs from the uniform one."""
    scale = np.linspace(0.9, 1.1, 120)
    a = _falling_block(False, mass_scale=scale)
    b = _falling_block(False, mass_scale=scale, uniform_constants=False)
    assert a["uniform"] is None
    _assert_same_moved_state(a, b)
    c = _falling_block(False)
    assert np.abs(a["v"] - c["v"]).max() > 1e-3 * np.abs(c["v"]).max()


@pytest.mark.slow
def test_given_no_pair_lists_then_what_needs_them_refuses_or_searches_again(ti64):
    """The artificial stress reads W_ij from the lists and a step between rebuilds reads the
    lists: both refuse to run without them; capturing the boundary searches again first."""
    from taichi_sph.errors import ConfigError
    from taichi_sph.materials import LinearElastic
    from taichi_sph.particles import FLAG_BOUNDARY
    from taichi_sph.solid2d import Solid2D
    with pytest.raises(ConfigError, match="pair_lists=True"):
        _falling_block(True, art_stress=0.3, pair_lists=False)
    dp = 0.1
    x = lattice(20, 12, dp)
    n = len(x)
    flags = []
    for pair_lists in (True, False):
        ps, grid, ops = particle_set(x, dp)
        s = Solid2D(ps, grid, ops, LinearElastic(), G=np.full(n, 1e6), lam=np.full(n, 1e6),
                    lagrangian=True, capture=True, dp=dp, pair_lists=pair_lists, gravity=0.0)
        v = np.zeros((n, 2))
        v[x[:, 0] > 0.95, 0] = 40.0                 # the right half pulled away: a crack opens
        s.set_velocity(v)
        for _ in range(20):
            s.kinematic_step(1e-3)
        s.capture_boundary()
        flags.append((s.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0)
        if not pair_lists:
            s.rebuild_every = 2
            with pytest.raises(ConfigError, match="rebuild_every=2"):
                s.step(1e-5)
    assert np.array_equal(flags[0], flags[1])
    face = np.isclose(x[:, 0], 0.9) | np.isclose(x[:, 0], 1.0)
    assert flags[1][face].all()                     # both crack faces captured


@pytest.mark.slow
def test_given_pass_two_update_serial_or_parallel_then_the_lagrangian_step_is_bitwise_the_same(ti64):
    """Pass 2's velocity/position loop runs serially by default (a parallel loop's start costs
    more than its work on a VM); run as a parallel loop it must give the same state."""
    _assert_same_moved_state(_falling_block(False, serial_update=True),
                             _falling_block(False, serial_update=False))


def test_given_a_grid_without_kernel_values_then_what_needs_w_refuses_it(ti64):
    import taichi as ti

    from taichi_sph.errors import ConfigError
    x = lattice(6, 6, 0.1)
    _, _, ops = particle_set(x, kernel_values=False)
    f = ti.field(float, shape=len(x))
    with pytest.raises(ConfigError, match="kernel_values=True"):
        ops.interpolate(f, f)
    with pytest.raises(ConfigError, match="kernel_values=True"):
        _falling_block(False, art_stress=0.3)


def lattice(nx, ny, dp, x0=0.0):
    X, Y = np.meshgrid(x0 + np.arange(nx) * dp, np.arange(ny) * dp, indexing="ij")
    return np.stack([X.ravel(), Y.ravel()], 1)


@pytest.mark.slow
@pytest.mark.parametrize("kh", [2.0, 2.5, 2.9])
def test_given_rectangular_block_then_exactly_the_outer_ring_is_captured(ti64, kh):
    from taichi_sph.particles import FLAG_BOUNDARY
    x = lattice(20, 12, 0.1)
    s = block_solver(x, kh=kh)
    s.capture_boundary()
    flagged = (s.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0
    ring = (np.isclose(x[:, 0], 0) | np.isclose(x[:, 0], 1.9) | np.isclose(x[:, 1], 0) | np.isclose(x[:, 1], 1.1))
    assert np.array_equal(flagged, ring)


@pytest.mark.slow
@pytest.mark.parametrize("kh", [2.0, 2.5, 2.9])
def test_given_a_straight_lattice_edge_then_its_psi_is_the_kernels_edge_value(ti64, kh):
    """kernels.edge_psi_h is the half-lattice sum; the solver's psi on a block's edge (not its
    corners) is that value, and an interior particle's is zero."""
    from taichi_sph.kernels import edge_psi_h
    dp = 0.1
    x = lattice(20, 12, dp)
    s = block_solver(x, dp, kh)
    s.capture_boundary()
    psi_h = np.linalg.norm(s.psi.to_numpy(), axis=1) * 0.5 * kh * dp
    top_mid = np.isclose(x[:, 1], 1.1) & (x[:, 0] > 0.45) & (x[:, 0] < 1.45)
    assert np.allclose(psi_h[top_mid], edge_psi_h(kh), rtol=1e-9)
    inner = (x[:, 0] > 0.45) & (x[:, 0] < 1.45) & (x[:, 1] > 0.45) & (x[:, 1] < 0.65)
    assert np.abs(psi_h[inner]).max() < 1e-9


def _missing_edge_neighbour(x, dp):
    """Lattice particles with one of their four edge neighbours (+-x, +-y) absent."""
    key = {tuple(np.round(p / dp).astype(int)) for p in x}
    out = np.zeros(len(x), bool)
    for i, p in enumerate(np.round(x / dp).astype(int)):
        out[i] = any((p[0] + a, p[1] + b) not in key for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1)))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("kh", [2.0, 2.5, 2.9])
def test_given_the_slopes_stair_stepped_face_then_the_relative_criterion_captures_its_surface(ti64, kh):
    """The main job's lattice (a 60 deg face, stair-stepped): with the threshold 0.7 x the
    straight-edge value, the captured particles are exactly those missing an edge neighbour
    (the outer layer of the face, plateau and foundation top, and the box's sides and base),
    at every kh; no inner-corner or second-row particle. The paper's absolute 0.5 misses some
    of the face's outer layer at kh 2.0 and 2.5 (|psi|h 0.43 and 0.48: 0.84-0.85 of the edge
    value). The default 0.9 captures the straight edges and corners at every kh, and no
    particle the 0.7 criterion leaves interior."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.kernels import capture_threshold
    from taichi_sph.particles import FLAG_BOUNDARY
    from taichi_sph.scenes.slope_collapse import particles
    cfg = SlopeConfig(dp=1.0, kh=kh)
    x, _ = particles(cfg)
    surface = _missing_edge_neighbour(x, cfg.dp)
    s = block_solver(x, cfg.dp, kh, capture_eps=capture_threshold(0.7, kh))
    s.capture_boundary()
    flagged = (s.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0
    assert np.array_equal(flagged, surface)
    face = surface & (x[:, 0] > cfg.toe_x + 0.5) & (x[:, 0] < cfg.crest_x - 0.5) & \
        (x[:, 1] > cfg.foundation_height + 0.5)
    assert face.sum() >= 8
    if kh in (2.0, 2.5):
        s2 = block_solver(x, cfg.dp, kh, capture_eps=0.5)
        s2.capture_boundary()
        old = (s2.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0
        assert not old[surface].all()
    s3 = block_solver(x, cfg.dp, kh, capture_eps=capture_threshold(SlopeConfig().capture_eps, kh))
    s3.capture_boundary()
    default = (s3.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0
    straight = surface & ((x[:, 1] < 0.5) | (x[:, 0] < 0.5) | (x[:, 0] > cfg.length - 0.5) |
                          np.isclose(x[:, 1], cfg.foundation_height + cfg.slope_height) |
                          (np.isclose(x[:, 1], cfg.foundation_height) & (x[:, 0] < cfg.toe_x)))
    assert default[straight].all() and not default[~surface].any()


def test_given_two_blocks_moved_2h_apart_then_the_new_crack_faces_are_captured(ti64):
    from taichi_sph.particles import FLAG_BOUNDARY
    dp, kh = 0.1, 2.5
    h = 0.5 * kh * dp
    left = lattice(10, 10, dp)
    right = lattice(10, 10, dp, x0=1.0 + 2 * h)      # a gap of 2h beyond one spacing
    x = np.vstack([left, right])
    s = block_solver(x, dp, kh)
    s.capture_boundary()
    flagged = (s.ps.flags.to_numpy() & FLAG_BOUNDARY) != 0
    face_l = np.isclose(x[:, 0], 0.9)
    face_r = np.isclose(x[:, 0], 1.0 + 2 * h)
    assert flagged[face_l].all() and flagged[face_r].all()
    inner = (x[:, 0] > 0.05) & (x[:, 0] < 0.85) & (x[:, 1] > 0.05) & (x[:, 1] < 0.85)
    assert not flagged[inner].any()


@pytest.mark.slow
def test_given_short_coarse_slope_run_then_contract_video_and_conservation_hold(tmp_path):
    out = tmp_path / "slope_collapse"
    r = subprocess.run([sys.executable, "scenes/slope_collapse.py", "--dp", "1.0", "--t-end", "0.6",
                        "--t-settle", "0.1", "--render-dt", "0.1", "--frame-dt", "0.2",
                        "--out", str(out), "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    with h5py.File(out / "slope_collapse.h5") as f:
        assert f["frames/x"].shape[1:] == (f.attrs["n_particles"], 2)
        k = f["frames/t"].shape[0]
        assert k == 4                                   # t = 0, 0.2, 0.4, 0.6
        for name in ("plastic_strain", "boundary", "displacement", "stress"):
            assert f[f"frames/{name}"].shape[0] == k
        assert np.isfinite(f["frames/x"][:]).all()
        assert np.all(f["frames/plastic_strain"][:] >= 0)
        assert f["particles/material"].shape == (f.attrs["n_particles"],)
        assert "input" in f["probes"] and "crest" in f["probes"]
    from taichi_sph.render.video import probe_mp4
    nf, size = probe_mp4(tmp_path / "slope_collapse.mp4")
    assert size == (1280, 720)
    assert nf == 7                                      # t = 0, 0.1, ..., 0.6
    assert (out / "slope_collapse.xdmf").exists()
    import json
    sm = json.loads((out / "summary.json").read_text())
    with h5py.File(out / "slope_collapse.h5") as f:
        u_end = np.linalg.norm(f["frames/displacement"][-1], axis=1)
        assert sm["n_particles"] == f.attrs["n_particles"] and sm["dp"] == 1.0
        assert f["frames/softening"].shape[0] == k      # the nonlocal law's variable is written
    assert sm["crest_displacement_m"] == pytest.approx(np.hypot(sm["crest_dx_m"], sm["crest_dy_m"]))
    assert sm["softening"] == "nonlocal" and sm["wall_time_s"] > 0
    assert 0 < sm["ky_g"] < 1 and sm["newmark_rigid_m"] >= 0 and "eq6" in sm["jibson_2007_m"]
    assert sm["magnitude"] == 6.9 and "bray_travasarou_2007_m" in sm
    assert sm["crest_displacement_m"] <= u_end.max() + 1e-6   # the crest is one of the particles


def test_given_unknown_scene_value_then_slope_exits_nonzero_with_message(tmp_path):
    r = subprocess.run([sys.executable, "scenes/slope_collapse.py", "--dp", "-1", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "dp" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("jaumann", [True, False])
def test_given_prestressed_block_in_rigid_rotation_then_jaumann_keeps_its_material_stress(ti64, jaumann):
    from taichi_sph.materials import LinearElastic
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.operators import Operators
    from taichi_sph.particles import ParticleState
    from taichi_sph.solid2d import Solid2D
    dp = 0.1
    x = lattice(8, 8, dp) - 0.35
    n = len(x)
    omega = 1.0
    ps = ParticleState(2, n, with_stress=False)
    ps.from_numpy(x=x, mass=np.full(n, 19.0), rho=np.full(n, 1900.0))
    grid = NeighbourGrid(2, n, [-1, -1], [1, 1], 0.125)
    ops = Operators(ps, grid, "cspm")
    s = Solid2D(ps, grid, ops, LinearElastic(), G=np.full(n, 1e6), lam=np.full(n, 1e6), lagrangian=True,
                jaumann=jaumann, dp=dp)
    s0 = np.zeros((n, 3, 3))
    s0[:, 0, 0], s0[:, 1, 1], s0[:, 0, 1], s0[:, 1, 0], s0[:, 2, 2] = -100e3, -30e3, 20e3, 20e3, -50e3
    s.set_stress(s0)
    steps = 6000
    dt = (np.pi / 2) / omega / steps
    for _ in range(steps):
        xc = ps.x.to_numpy()
        ps.v.from_numpy(omega * np.stack([-xc[:, 1], xc[:, 0]], 1))
        s.kinematic_step(dt)
    th = np.pi / 2
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    st = s.sigma.to_numpy()[:, :2, :2]
    back = np.einsum("ji,njk,kl->nil", R, st, R)        # R^T sigma R: stress in the body frame
    err = np.abs(back - s0[:, :2, :2]).max() / 100e3
    print(f"jaumann={jaumann}: body-frame stress error after a quarter turn {err:.2e}")
    if jaumann:
        assert err < 1e-3
        eig0 = np.linalg.eigvalsh(s0[0, :2, :2])
        assert np.abs(np.linalg.eigvalsh(st[0]) - eig0).max() < 1e-3 * np.abs(eig0).max()
    else:
        assert err > 0.5


def gravity_only(dp, t_end, **strength):
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes.slope_collapse import simulate
    cfg = SlopeConfig(dp=dp, t_settle=0.0, t_end=t_end, render=False, frame_dt=0.5, render_dt=0.5,
                      pga=None, **strength)
    res = simulate(cfg, RunOptions(), motion=GroundMotion(acc=np.zeros(int(t_end / 0.01) + 2), dt=0.01))
    return res, np.linalg.norm(res["hist"]["crest_disp"], axis=1)


@pytest.mark.slow
def test_given_gravity_only_and_peak_strength_then_slope_stands_within_5cm_over_3s(ti64):
    res, u = gravity_only(1.0, 3.0)                       # Bishop FoS about 1.94
    print(f"peak strength, gravity only: crest |u| = {u[-1]:.4f} m after 3 s")
    assert u.max() < 0.05
    assert np.isfinite(res["final"]["x"]).all()


@pytest.mark.slow
def test_given_gravity_only_and_weak_strength_then_slope_fails(ti64):
    res, u = gravity_only(1.0, 2.0, cohesion=20e3, phi=10.0, cohesion_residual=20e3, phi_residual=10.0)
    print(f"c=20 kPa, phi=10 deg (FoS about 0.72): crest |u| = {u[-1]:.3f} m after 2 s")
    assert u[-1] > 0.5                                     # well within the 10 s of the requirement
    mass = res["mass"]
    assert len(mass) == res["n_particles"] and np.isfinite(res["final"]["x"]).all()


@pytest.mark.slow
@pytest.mark.parametrize("opts", [dict(viscosity_alpha=0.0), dict(art_stress=0.3), dict(jaumann=False),
                                  dict(viscosity_alpha=0.1, art_stress=0.3)])
def test_given_each_stabiliser_switched_then_a_short_shaking_run_stays_finite(ti64, opts):
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.scenes.slope_collapse import simulate
    cfg = SlopeConfig(dp=1.0, t_settle=0.05, t_end=0.5, render=False, frame_dt=0.25, **opts)
    res = simulate(cfg, RunOptions())
    assert np.isfinite(res["final"]["x"]).all() and np.isfinite(res["final"]["stress"]).all()
    assert res["final"]["plastic_strain"].min() >= 0.0


@pytest.mark.slow
def test_given_cell_order_sorting_then_the_run_matches_the_unsorted_one(ti64):
    """sort_by_cell permutes the particles for memory locality; what comes out (snapshots in the
    original order, the probe) is the same run up to the order of the neighbour sums."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes import slope_collapse as sc
    out = []
    for sort_every in (0, 7):
        cfg = SlopeConfig(dp=2.0, render=False, sort_every=sort_every)
        m = sc.build(cfg, sc.shaking_motion(cfg))
        s, dt = m["solver"], m["dt"]
        s.t = 3.0                      # strong shaking
        for _ in range(60):
            s.step(dt)
        out.append((s.snapshot(), s.probes.rec_v.to_numpy().copy(), s.n_sorts))
        moved = (s.cells.pid.to_numpy() != np.arange(s.n)).mean()
    (a, va, na), (b, vb, nb) = out
    assert na == 0 and nb == 8
    assert moved > 0.5                 # the sort did permute the particles
    for k in ("x", "v", "stress", "plastic_strain", "boundary"):
        scale = np.abs(a[k]).max() + 1e-30
        assert np.abs(a[k] - b[k]).max() <= 1e-9 * scale, k
    assert np.abs(va - vb).max() <= 1e-9 * (np.abs(va).max() + 1e-30)


@pytest.mark.slow
def test_given_a_verlet_skin_then_the_run_matches_binning_every_step(ti64):
    """With a skin the grid is binned only when a particle has moved skin/2; the neighbours
    within 2h are still recomputed every step, so the run is the one binned every step (up to
    the order of the neighbour sums)."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes import slope_collapse as sc
    out = []
    for skin in (0.0, 0.2):
        cfg = SlopeConfig(dp=2.0, render=False, sort_every=0, skin=skin, pair_lists=True)
        m = sc.build(cfg, sc.shaking_motion(cfg))
        s, dt = m["solver"], m["dt"]
        s.t = 3.0
        lists = []
        for k in range(80):
            s.step(dt)
            if k % 20 == 19:
                lists.append(s.grid.lists())
        out.append((s.snapshot(), lists, s.n_bins))
    (a, la, na), (b, lb, nb) = out
    assert na == 80 and 1 <= nb < 40
    for x, y in zip(la, lb):                       # the same neighbour sets, step by step
        assert all(np.array_equal(p, q) for p, q in zip(x, y))
    for k in ("x", "v", "stress", "plastic_strain"):
        assert np.abs(a[k] - b[k]).max() <= 1e-9 * (np.abs(a[k]).max() + 1e-30), k


@pytest.mark.slow
def test_given_a_particle_thrown_out_of_the_domain_then_the_run_stops_naming_it_and_keeps_frames(
        tmp_path):
    """An absurd input (1000 g) throws particles out of the grid's box: the run stops with the
    step, time and particle named, exits 2, and the frames written before stay readable."""
    from taichi_sph.io import read_run
    out = tmp_path / "bad"
    r = subprocess.run([sys.executable, "scenes/slope_collapse.py", "--dp", "2.0", "--pga", "1000",
                        "--t-end", "2.0", "--t-settle", "0.05", "--frame-dt", "0.05",
                        "--no-render", "--no-progress", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    err = r.stderr.strip().splitlines()[-1]
    assert err.startswith("error:") and "Traceback" not in r.stderr
    assert "at step" in err and "t = " in err and "particle" in err and "outside" in err
    run = read_run(out / "slope_collapse.h5")
    assert run.n_frames >= 2 and np.isfinite(run.frames["x"]).all()


@pytest.mark.slow
def test_given_shaking_then_a_band_of_plastic_strain_forms_and_the_slope_slips(ti64):
    """The paper's law: under the scaled Kobe input the slope slips (crest > 0.5 m) on localised plastic
    strain (the peak far above the typical particle's, most particles well below it); mass is
    conserved exactly and nothing is lost (dp = 1 m, the first 4 s of the shaking window)."""
    from taichi_sph.config import RunOptions, SlopeConfig
    from taichi_sph.scenes.slope_collapse import simulate
    cfg = SlopeConfig(dp=1.0, t_settle=0.5, t_end=4.0, render=False, frame_dt=0.5, render_dt=0.5,
                      softening="paper")
    res = simulate(cfg, RunOptions())
    u = np.linalg.norm(res["hist"]["crest_disp"], axis=1)
    ep = res["final"]["plastic_strain"]
    print(f"crest |u| {u[-1]:.3f} m; plastic strain max {ep.max():.3f}, median {np.median(ep):.4f}, "
          f"share above 0.05: {(ep > 0.05).mean():.2f}")
    assert u[-1] > 0.5
    assert ep.max() > 20 * np.median(ep) and (ep > 0.05).mean() < 1 / 3
    assert res["mass"].sum() == cfg.density * cfg.dp ** 2 * res["n_particles"]
    assert len(res["final"]["x"]) == res["n_particles"] and np.isfinite(res["final"]["x"]).all()


@pytest.mark.slow
def test_given_one_or_four_worker_threads_then_the_slope_run_is_bitwise_the_same(tmp_path):
    """Neighbour lists come from a serial counting sort and every per-particle sum runs in list
    order, so the thread count (the default oversubscribes two per core) changes nothing."""
    frames = []
    for threads in (1, 4):
        out = tmp_path / f"t{threads}"
        r = subprocess.run([sys.executable, "scenes/slope_collapse.py", "--dp", "2.0", "--t-end", "0.6",
                            "--t-settle", "0.1", "--frame-dt", "0.2", "--no-render", "--no-progress",
                            "--threads", str(threads), "--out", str(out)],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        with h5py.File(out / "slope_collapse.h5") as f:
            assert f.attrs["threads"] == threads
            frames.append({k: f[f"frames/{k}"][:] for k in ("x", "v", "stress", "plastic_strain")})
    for k in frames[0]:
        assert np.array_equal(frames[0][k], frames[1][k]), k


@pytest.mark.slow
@pytest.mark.parametrize("receding,beta", [(False, 0.0), (True, 0.0), (True, 1.0)])
def test_given_two_particles_separating_then_only_the_receding_viscosity_slows_them(ti64, receding,
                                                                                    beta):
    """Monaghan's viscosity has a switch: it acts on approaching pairs only. With
    ``av_receding`` it acts on separating pairs too (the granular scene's
    ``--viscosity-receding``), its quadratic beta term braking them as well."""
    from taichi_sph.materials import LinearElastic
    from taichi_sph.solid2d import Solid2D
    dp = 0.1
    x = np.array([[0.0, 0.0], [dp, 0.0]])
    ps, grid, ops = particle_set(x, dp, method="sph")
    s = Solid2D(ps, grid, ops, LinearElastic(), G=np.full(2, 1e-6), lam=np.full(2, 1e-6),
                lagrangian=True, gravity=0.0, av_alpha=1.0, av_beta=beta, av_receding=receding,
                dp=dp)
    s.cp.from_numpy(np.full(2, 100.0))       # the viscosity's sound speed
    s.set_velocity(np.array([[-0.1, 0.0], [0.1, 0.0]]))
    for _ in range(20):
        s.step(1e-4)
    v = s.snapshot()["v"]
    rel = v[1, 0] - v[0, 0]
    print(f"receding={receding} beta={beta}: relative velocity 0.2 -> {rel:.4f} m/s")
    if receding:
        assert rel < 0.19
    else:
        assert abs(rel - 0.2) < 1e-6
