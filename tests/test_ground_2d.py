"""Case 3 (2D ground): geostatic rest, the scene end to end, stability of the 2D operator pair."""
import subprocess
import sys

import h5py
import numpy as np
import pytest

from taichi_sph.config import Ground2DConfig, RunOptions


@pytest.mark.slow
@pytest.mark.parametrize("method", ["sph", "cspm"])
def test_given_geostatic_start_without_input_then_ground_stays_at_rest_for_1s(ti64, method):
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes.ground_2d import simulate
    cfg = Ground2DConfig(method=method, dp=1.0, t_end=1.0, frame_dt=0.25)
    res = simulate(cfg, RunOptions(), motion=GroundMotion(acc=np.zeros(200), dt=0.01))
    vmax = max(np.abs(s["v"]).max() for _, s in res["frames"])
    assert vmax < 1e-4
    t, s = res["frames"][-1]
    assert t == pytest.approx(1.0)
    x = s["x"]
    sv = -1900 * 9.80665 * (10.0 - x[:, 1])
    away = (x[:, 0] > 2.0) & (x[:, 0] < 18.0)
    assert np.abs(s["stress"][away, 1, 1] - sv[away]).max() < 0.01 * 1900 * 9.80665 * 10.0


@pytest.mark.slow
@pytest.mark.parametrize("method", ["sph", "cspm"])
def test_given_the_geostatic_start_then_the_balancing_forces_are_reported_and_only_cspm_needs_none(
        ti64, method):
    """The forces that hold the geostatic stress exactly are reported; with CSPM they are
    round-off (measured 1.1e-15 g at dp 1 m), so the ground stays at rest without them too;
    with SPH they reach 0.5 g on the surface row (the truncated support) and without them the
    ground does not stay at rest: the at-rest check can fail."""
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes.ground_2d import simulate
    still = GroundMotion(acc=np.zeros(60), dt=0.01)
    vmax = {}
    for balance in ("on", "off"):
        cfg = Ground2DConfig(method=method, dp=1.0, t_end=0.3, frame_dt=0.1, balance=balance)
        res = simulate(cfg, RunOptions(), motion=still)
        vmax[balance] = max(np.abs(s["v"]).max() for _, s in res["frames"])
        if balance == "on":
            b = res["balance"]
            assert b["max_g"] >= max(b["surface_max_g"], b["interior_max_g"])
        else:
            assert res["balance"] is None
    if method == "cspm":
        assert b["max_g"] < 1e-12
        assert vmax["on"] < 1e-9 and vmax["off"] < 1e-9
    else:
        assert 0.4 < b["surface_max_g"] < 0.6 and b["interior_max_g"] > 1e-6     # not round-off
        assert vmax["on"] < 1e-9
        assert vmax["off"] > 1e-3          # without them SPH's ground moves


def test_given_a_bad_balance_then_it_is_refused():
    from taichi_sph.errors import ConfigError
    with pytest.raises(ConfigError, match="balance"):
        Ground2DConfig(balance="maybe")


@pytest.mark.slow
@pytest.mark.parametrize("momentum,grows", [("difference", True), ("symmetric", False)])
def test_given_2d_lattice_with_free_edges_then_only_the_symmetric_form_is_stable(ti64, momentum, grows):
    from taichi_sph.materials import LinearElastic, lame_from_vs
    from taichi_sph.neighbours import NeighbourGrid
    from taichi_sph.operators import Operators
    from taichi_sph.particles import ParticleState
    from taichi_sph.solid2d import Solid2D
    dp = 1.0
    X, Y = np.meshgrid(np.arange(21) * dp, np.arange(11) * dp, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)
    n = len(x)
    ps = ParticleState(2, n, with_stress=False)
    v0 = np.random.default_rng(0).normal(size=(n, 2)) * 1e-6
    ps.from_numpy(x=x, mass=np.full(n, 1900.0), rho=np.full(n, 1900.0), v=v0)
    grid = NeighbourGrid(2, n, [-3, -3], [23, 13], 1.25 * dp)
    grid.build(ps.x)
    ops = Operators(ps, grid, "cspm")
    ops.bake()
    el = lame_from_vs(100.0, 1900.0, 0.4)
    s = Solid2D(ps, grid, ops, LinearElastic(), G=np.full(n, el["G"]), lam=np.full(n, el["lam"]),
                gravity=0.0, dp=dp, momentum=momentum)
    dt = 0.2 * dp / el["vp"]
    for _ in range(int(0.3 / dt)):
        s.step(dt)
    vmax = np.abs(ps.v.to_numpy()).max()
    if grows:
        assert vmax > 1.0          # the paper's difference form: growing boundary modes
    else:
        assert vmax < 1e-5         # energy-consistent: bounded by the initial perturbation


@pytest.mark.slow
def test_given_scene_cli_short_run_then_contract_and_plastic_strain_written(tmp_path):
    out = tmp_path / "g"
    r = subprocess.run([sys.executable, "scenes/ground_2d.py", "--dp", "1.0", "--t-end", "1.0",
                        "--pga", "0.8", "--frame-dt", "0.5", "--out", str(out), "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    with h5py.File(out / "ground_2d.h5") as f:
        assert f.attrs["dim"] == 2 and f.attrs["n_particles"] == 21 * 11
        assert f["frames/stress"].shape == (3, 231, 2, 2)
        assert f["frames/plastic_strain"].shape == (3, 231)
        assert f["probes/B/v"].shape[1] == 2
    assert (out / "ground_2d.png").exists()


@pytest.mark.parametrize("args,word", [(["--material", "clay"], "material"), (["--nu", "0.5"], "nu"),
                                       (["--motion", "/nonexistent.at2"], "nonexistent")])
def test_given_bad_values_then_ground_scene_exits_nonzero_naming_them(tmp_path, args, word):
    r = subprocess.run([sys.executable, "scenes/ground_2d.py", *args, "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and word in r.stderr and "Traceback" not in r.stderr


def test_given_roller_walls_then_images_mirror_positions_with_antisymmetric_parities():
    from taichi_sph.solid2d import wall_ghosts
    X, Y = np.meshgrid(np.arange(6) * 1.0, np.arange(5) * 1.0, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], 1)          # 0..5 x 0..4
    xg, g = wall_ghosts(x, [(0, 0.0), (0, 5.0)], support=2.5)   # images 1 and 2 beyond
    key = {tuple(p): k for k, p in enumerate(np.round(xg, 9))}
    assert len(key) == len(xg) == 4 * 5
    assert sorted(set(xg[:, 0])) == [-2.0, -1.0, 6.0, 7.0]
    for (px, py), sx in (((-2.0, 3.0), 2.0), ((-1.0, 0.0), 1.0), ((7.0, 4.0), 3.0)):
        k = key[(px, py)]
        assert tuple(x[g["src"][k]]) == (sx, py)
        assert tuple(g["vsign"][k]) == (1, -1) and tuple(g["refl"][k]) == (-1, 1)
        ss = g["ssign"][k]
        assert (ss[0, 0], ss[1, 1], ss[2, 2], ss[0, 1], ss[1, 0]) == (-1, -1, -1, 1, 1)
    assert wall_ghosts(x, [(0, 0.0)], support=1.0)[1] is None   # nothing within the support


def _uniform_shear_run(boundary, kh, t, gravity=0.0, laplacian=None, dispersion="none"):
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes.ground_2d import build
    cfg = Ground2DConfig(dp=1.0, kh=kh, material="elastic", damping=0.0, gravity=gravity,
                         geostatic=gravity > 0, boundary=boundary, laplacian_alpha=laplacian,
                         dispersion=dispersion)
    m = build(cfg, GroundMotion(acc=np.zeros(10), dt=0.01))
    s, ps = m["solver"], m["ps"]
    x = m["x"]
    v = np.zeros_like(x)
    v[:, 0] = np.sin(np.pi * x[:, 1] / 20.0)          # the first shear mode's shape
    v[x[:, 1] < 1e-9] = 0.0
    s.set_velocity(v)
    amp = []
    for _ in range(int(round(t / m["dt"]))):
        s.step(m["dt"])
        amp.append(abs(ps.v[m["probe_b"]][0]))
    return x, s.snapshot()["v"], np.array(amp), m["dt"]


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["mirror", "paper"])
def test_given_laterally_uniform_shear_then_only_mirror_walls_keep_it_uniform(ti64, boundary):
    x, v, _, _ = _uniform_shear_run(boundary, 2.5, 0.5)
    spread = max(np.ptp(v[np.abs(x[:, 1] - y) < 1e-9, 0]) for y in np.unique(x[:, 1]))
    if boundary == "mirror":
        assert spread < 1e-12 and np.abs(v[:, 1]).max() < 1e-12
    else:
        assert spread > 1e-3        # the half-kernel side columns ring apart from the rest


@pytest.mark.slow
@pytest.mark.parametrize("kh,alpha,dispersion", [(2.0, 0.0, "none"), (2.5, 0.0, "none"),
                                                  (2.5, None, "none"), (2.9, None, "auto")])
def test_given_mirror_walls_then_free_vibration_stays_bounded_for_50_periods(ti64, kh, alpha,
                                                                             dispersion):
    """The plain difference form (no correction) without and with its Laplacian viscosity, and
    the default (the compact correction with its grid-scale viscosity) at kh 2.9, where the
    plain form diverges."""
    _, _, amp, dt = _uniform_shear_run("mirror", kh, 20.0, laplacian=alpha, dispersion=dispersion)
    ratio = amp[-int(1.0 / dt):].max() / amp[:int(1.0 / dt)].max()
    if dispersion == "auto":
        assert 0.95 < ratio < 1.0               # the grid-scale viscosity costs the mode little
    elif alpha == 0.0:
        assert abs(ratio - 1.0) < 5e-3          # no viscosity: the amplitude is kept
    else:
        assert 0.3 < ratio < 1.0                # the Laplacian viscosity only damps


@pytest.mark.slow
def test_given_kh_29_with_the_plain_difference_form_then_the_run_stops_with_what_to_use(tmp_path):
    r = subprocess.run([sys.executable, "scenes/ground_2d.py", "--kh", "2.9", "--dp", "1",
                        "--material", "elastic", "--damping", "0", "--t-end", "12",
                        "--dispersion", "none",
                        "--no-progress", "--threads", "1", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "diverged" in r.stderr and "--dispersion auto" in r.stderr
    assert "Traceback" not in r.stderr
    with h5py.File(tmp_path / "ground_2d.h5") as f:       # the frames before it stay readable
        assert f["frames/x"].shape[0] >= 1 and f["frames/x"].shape[1:] == (231, 2)


@pytest.mark.slow
def test_given_kh_29_mohr_coulomb_then_only_the_correction_kept_on_yielded_particles_holds(tmp_path):
    """With the dispersion correction's stiffness off where the soil has yielded the plain
    difference form runs there: at kh 2.9 it grows (measured: dp 1 m diverges at 11.5 s) and the
    run stops naming --dispersion-plastic on; the default at kh 2.9 keeps it on, and holds."""
    base = [sys.executable, "scenes/ground_2d.py", "--kh", "2.9", "--dp", "1", "--t-end", "14",
            "--frame-dt", "2", "--no-progress", "--threads", "1"]
    r = subprocess.run(base + ["--dispersion-plastic", "off", "--out", str(tmp_path / "a")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "diverged" in r.stderr and "--dispersion-plastic on" in r.stderr
    r = subprocess.run(base + ["--out", str(tmp_path / "b")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    with h5py.File(tmp_path / "b" / "ground_2d.h5") as f:
        v = f["frames/v"][-1]
        assert f["frames/t"][-1] == pytest.approx(14.0) and np.abs(v).max() < 5.0


@pytest.fixture(scope="module")
def fem_10s():
    from taichi_sph.reference.ground_fem2d import solve_ground_fem2d
    from taichi_sph.scenes.common import load_motion
    mo = load_motion(None)
    d = Ground2DConfig()
    fem = solve_ground_fem2d(elem_size=0.5, width=d.width, height=d.height, vs=d.vs,
                             density=d.density, nu=d.nu, material=d.material, cohesion=d.cohesion,
                             phi_deg=d.phi, damping=d.damping, gravity=d.gravity, t=mo.t,
                             acc=mo.acc, t_end=10.0, output_dt=mo.dt)
    return mo, fem


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["mirror", "paper"])
def test_given_the_paper_case_3_at_dp_1m_then_side_images_bring_point_b_onto_the_fem(
        ti64, fem_10s, boundary):
    """Mohr-Coulomb, c = 0.2 1/s, the first 10 s of the Kobe record, CSPM kh = 2.5, against the
    independent 2D FEM (0.5 m elements). Measured: eta 0.041 with the side images, 0.41 with
    the truncated side supports (benchmarks/README.md, Case 3, has the converged sweep)."""
    from taichi_sph.metrics import eta
    from taichi_sph.scenes.ground_2d import simulate
    mo, fem = fem_10s
    res = simulate(Ground2DConfig(dp=1.0, kh=2.5, t_end=10.0, frame_dt=10.0, boundary=boundary),
                   RunOptions(), motion=mo)
    p = res["probes"]["B"]
    e = eta(fem["t"], fem["probe_v"][:, 0], p["t"], p["v"][:, 0], t_end=10.0)
    if boundary == "mirror":
        assert e < 0.06
    else:
        assert e > 0.3           # the half-kernel side columns: an order of magnitude worse


@pytest.mark.slow
def test_given_fixed_particles_then_the_displacement_written_is_the_integrated_velocity(ti64):
    """The ground's particles stay on their lattice (small strain), so its displacement is the
    integral of the velocity, not x - x0 (which is zero there)."""
    from taichi_sph.scenes.ground_2d import simulate
    res = simulate(Ground2DConfig(dp=2.0, material="elastic", t_end=8.0, frame_dt=8.0),
                   RunOptions())
    p = res["probes"]["B"]
    t_last, last = res["frames"][-1]
    b = int(np.argmin(np.linalg.norm(last["x"] - np.asarray(p["x"]), axis=1)))
    ux = np.trapezoid(p["v"][:, 0], p["t"])    # the probe's v, sampled every 0.01 s
    assert abs(last["displacement"][b, 0]) > 1e-3
    assert last["displacement"][b, 0] == pytest.approx(ux, rel=2e-2, abs=1e-5)
    assert np.abs(last["x"] - res["x0"]).max() == 0.0
