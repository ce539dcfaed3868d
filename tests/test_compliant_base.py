"""The 2D ground on a compliant base (Lysmer-Kuhlemeyer dashpots, outcrop input) and on a
layered profile: the pulse leaves through the base, the layered ground follows the exact 1D
column, the at-rest state holds, and bad profiles or combinations are refused."""
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests"))

from test_bad_input import failed_clearly, scene  # noqa: E402


def write(path, text):
    path.write_text(text)
    return str(path)


#: 10 m of two layers (Vs 200 / 300 m/s) on rock (Vs 760 m/s): dp = 0.5 m is a fortieth of the
#: upper layer's wavelength at 10 Hz (the acceptance asks for a twentieth or finer)
SMALL = """name = "small"
[[layers]]
thickness = 5.0
vs = 200.0
density = 1900.0
poisson = 0.35
[[layers]]
thickness = 5.0
vs = 300.0
density = 2000.0
poisson = 0.35
[base]
type = "%s"
"""
ROCK = 'vs = 760.0\ndensity = 2300.0\npoisson = 0.3\n'


@pytest.fixture(scope="module")
def cpu():
    from taichi_sph import backend
    backend.init("cpu", 2, "f64")


def test_given_a_matched_half_space_when_an_s_pulse_comes_down_then_it_leaves_through_the_base(cpu):
    """The scene's spacing (dp 0.5 m) and kh: the pulse's second arrival, after the base, is
    <= 2 % of the first (measured 1.2 %, 2026-12-21; a rigid base returns it whole, see
    benchmarks/compliant_base.py)."""
    from compliant_base import pulse_reflection
    r = pulse_reflection(0.5, 2.5, "cspm", width=3.0)
    assert r["R"] <= 0.02, r["R"]
    # the first arrival is the outcrop velocity (twice the incident wave), to 2 %
    assert abs(r["first"] / r["incident_x2"] - 1.0) < 0.02, (r["first"], r["incident_x2"])


@pytest.mark.parametrize("method", ["cspm", "sph"])
def test_given_the_symmetric_form_when_an_s_pulse_comes_down_then_it_leaves_through_the_base(
        cpu, method):
    """The slopes' (symmetric) form takes the dashpots on the interface its own stress sum
    defines, spread over the lowest rows (CompliantBase.setup_shares): the second arrival is
    <= 2 % of the first at dp 0.5 m, kh 2.5 (measured 0.41 % CSPM, 0.54 % SPH, 2026-12-21;
    8.7 % / 6.5 % at dp 1 / 0.5 m with CSPM when they acted on the base row alone)."""
    from compliant_base import pulse_reflection
    r = pulse_reflection(0.5, 2.5, method, width=3.0, momentum="symmetric")
    assert r["R"] <= 0.02, r["R"]
    assert abs(r["first"] / r["incident_x2"] - 1.0) < 0.05, (r["first"], r["incident_x2"])


def test_given_the_symmetric_form_then_each_base_column_carries_its_interface(cpu):
    """The shares of the interface under a uniform stress add up to dp per column (CSPM
    exactly; SPH to its kernel sum, 1.001), and every column of the base gets the profile."""
    from compliant_base import pulse_profile, ricker_motion
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g
    import tempfile
    for method, tol in (("cspm", 1e-9), ("sph", 2e-3)):
        with tempfile.TemporaryDirectory() as tmp:
            prof = pulse_profile(Path(tmp) / "p.toml")
            mo = ricker_motion(t_end=0.1)[0]
            cfg = Ground2DConfig(dp=1.0, method=method, material="elastic", damping=0.0,
                                 width=6.0, profile=str(prof), input="outcrop", t_end=0.1,
                                 frame_dt=0.1, momentum="symmetric")
            s = g.build(cfg, mo)["solver"]
        share = s.base.share_rows
        assert np.allclose(share.sum(axis=0), 1.0, atol=tol), share
        assert share[0, 0] > 0.5, share          # mostly on the base row
        col = s.base.dash_col.to_numpy()[:s.n_own]
        b = s.base.dash_b.to_numpy()[:s.n_own]
        n_base = int((col >= 0).sum())
        assert s.base.n_col[None] == 7 and n_base >= 7 * 2
        for c in range(7):
            assert np.allclose(b[col == c].sum(axis=0), share.sum(axis=0), rtol=1e-12)


def layered_eta(tmp_path, base, t_end):
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.scenes import ground_2d as g
    prof = write(tmp_path / f"{base}.toml", SMALL % base + (ROCK if base == "elastic" else ""))
    cfg = Ground2DConfig(dp=0.5, material="elastic", damping=0.0, width=5.0, profile=prof,
                         input="outcrop" if base == "elastic" else "within", t_end=t_end,
                         frame_dt=t_end or 5.0)
    site = g.load_site(cfg)
    res = g.simulate(cfg, RunOptions(progress=False), site=site)
    ex = g.exact_reference(cfg, site, res["motion"], res["n_steps"] * res["dt"])
    return g.surface_eta(res, ex), ex


@pytest.mark.slow
def test_given_a_layered_ground_on_rock_then_point_b_follows_the_exact_1d_column(cpu, tmp_path):
    """Elastic, undamped, outcrop input through the dashpots, the first 4 s of the Kobe record:
    Point B's absolute acceleration against the exact frequency-domain column, eta <= 2e-2;
    and the compliant column is not the rigid one (the base matters)."""
    from taichi_sph.metrics import eta
    from taichi_sph.reference.column_freq import solve_column_freq
    e, ex = layered_eta(tmp_path, "elastic", 4.0)
    assert e <= 2e-2, e
    from taichi_sph.motion import default_motion
    mo = default_motion()
    rigid = solve_column_freq([5.0, 5.0], [200.0, 300.0], [1900.0, 2000.0], [0.0, 0.0], mo.t,
                              mo.acc, t_end=4.0)
    assert eta(ex["t"], ex["surface_a_abs"], rigid["t"], rigid["surface_a_abs"]) > 0.1


@pytest.mark.slow
def test_given_a_layered_ground_on_rock_then_it_follows_the_1d_column_over_the_whole_record(
        cpu, tmp_path):
    """The same over the whole record (41 s)."""
    e, _ = layered_eta(tmp_path, "elastic", None)
    assert e <= 2e-2, e


def test_given_a_compliant_base_at_rest_then_the_ground_stays_at_rest(cpu, tmp_path):
    """Gravity only (a zero record), geostatic start, no balancing forces, CSPM, one layer (CSPM
    is exact on its linear geostatic stress; at a layer interface the stress has a kink and the
    balance is 2e-3 g there, measured 2026-12-21): the dashpot row carries the overburden
    (sigma0) and nothing moves. Without sigma0 in the dashpot traction the ground would fall
    at g."""
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes import ground_2d as g
    one = SMALL.split("[[layers]]")
    prof = write(tmp_path / "p.toml", (one[0] + "[[layers]]" + one[1]).replace("5.0", "10.0", 1) +
                 '[base]\ntype = "elastic"\n' + ROCK)
    cfg = Ground2DConfig(dp=1.0, material="elastic", width=10.0, profile=prof, input="outcrop",
                         t_end=1.0, balance="off")
    m = g.build(cfg, GroundMotion(np.zeros(200), 0.01))
    s = m["solver"]
    for _ in range(m["n_steps"]):
        s.step(m["dt"])
    v = np.abs(s.ps.v.to_numpy()).max()
    assert v < 1e-9, v
    # the bottom row is the dashpot row, not fixed
    from taichi_sph.particles import FLAG_DASHPOT, FLAG_FIXED
    fl = s.ps.flags.to_numpy()[:m["n"]]
    bottom = m["x"][:, 1] < 1e-9
    assert (fl[bottom] & FLAG_DASHPOT).all() and not (fl[bottom] & FLAG_FIXED).any()


def test_given_a_layered_profile_then_the_rows_take_their_layer_and_the_overburden_adds_up(tmp_path):
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g
    prof = write(tmp_path / "p.toml", SMALL % "rigid")
    cfg = Ground2DConfig(dp=0.5, profile=prof)
    site = g.load_site(cfg)
    assert site.height == 10.0 and site.dashpot is None
    y = np.array([10.0, 7.5, 5.0, 2.5, 0.0])
    pp = g.properties(cfg, site, y)
    assert pp["G"][1] == pytest.approx(1900 * 200 ** 2) and pp["G"][3] == pytest.approx(2000 * 300 ** 2)
    # the interface row: harmonic mean of G, mean of rho
    assert pp["G"][2] == pytest.approx(2 / (1 / (1900 * 200 ** 2) + 1 / (2000 * 300 ** 2)))
    assert pp["rho"][2] == pytest.approx(1950.0)
    g0 = cfg.gravity
    assert pp["sv"][0] == 0.0
    assert pp["sv"][2] == pytest.approx(-1900 * g0 * 5.0)
    assert pp["sv"][4] == pytest.approx(-(1900 + 2000) * g0 * 5.0)
    el = write(tmp_path / "e.toml", SMALL % "elastic" + ROCK)
    site = g.load_site(Ground2DConfig(dp=0.5, profile=el, input="outcrop"))
    vp = 760.0 * np.sqrt(2 * 0.7 / 0.4)
    assert site.dashpot == pytest.approx((2300 * 760.0, 2300 * vp))


BAD_SITES = [
    (None, dict(input="outcrop"), ("outcrop", "profile")),
    (SMALL % "rigid", dict(input="outcrop"), ("outcrop", "elastic base")),
    (SMALL % "elastic" + 'vs = -5.0\ndensity = 2300.0\n', dict(input="outcrop"), ("base.vs",)),
    (SMALL % "elastic" + 'vs = 760.0\ndensity = 0.0\n', dict(input="outcrop"), ("base.density",)),
    (SMALL % "elastic" + 'vs = 760.0\ndensity = 2300.0\ndamping = 0.05\n', dict(input="outcrop"),
     ("base.damping",)),
    (SMALL.replace("poisson = 0.35\n[[", "poisson = 0.35\ndamping = 0.02\n[[", 1) % "rigid", {},
     ("layers[1].damping",)),
    (SMALL % "rigid", dict(dp=4.0), ("dp = 4", "depth H = 10")),
    (SMALL % "rigid", dict(input="upward"), ("input",)),
]
BAD_IDS = ["outcrop-without-profile", "outcrop-on-rigid", "base-vs", "base-density", "damped-base",
           "damped-layer", "dp-not-dividing", "unknown-input"]


@pytest.mark.parametrize("body,over,needles", BAD_SITES, ids=BAD_IDS)
def test_given_a_bad_site_then_the_error_names_it(tmp_path, body, over, needles):
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g
    kw = dict(t_end=0.1, **over)
    if body is not None:
        kw["profile"] = write(tmp_path / "p.toml", body)
    with pytest.raises(ConfigError) as e:
        g.load_site(Ground2DConfig(**kw))
    for n in needles:
        assert n in str(e.value), (n, str(e.value))


@pytest.mark.parametrize("k", [0, 1], ids=BAD_IDS[:2])
def test_given_a_bad_site_on_the_command_line_then_one_error_line_and_nothing_written(tmp_path, k):
    body, over, needles = BAD_SITES[k]
    extra = [] if body is None else ["--profile", write(tmp_path / "p.toml", body)]
    out = tmp_path / "out"
    r = scene("ground_2d", "--t-end", "0.1", *extra, "--input", over["input"], "--out", out)
    failed_clearly(r, *needles)
    assert not (out / "ground_2d.h5").exists()


@pytest.mark.slow
def test_given_free_field_sides_then_a_level_ground_moves_near_its_sides_as_in_the_middle(cpu,
                                                                                        tmp_path):
    """A 30 m x 10 m elastic level ground (model file, rigid base), 4 s of the Kobe record's
    Arias window: 2 m from each side the surface velocity equals the middle's to eta <= 1e-2
    with free-field sides (measured 2.6e-3 at dp 1 m, 2026-12-21); with rollers it does not."""
    from compliant_base import level_ground
    ff = level_ground(1.0, "rigid", "free-field", tmp_path, t_end=4.0)
    assert max(ff["eta_left"], ff["eta_right"]) <= 1e-2, ff
    rollers = level_ground(1.0, "rigid", "roller", tmp_path, t_end=4.0)
    assert min(rollers["eta_left"], rollers["eta_right"]) > 0.1, rollers


def test_given_free_field_sides_then_the_model_file_says_so_and_a_broken_side_is_refused(tmp_path):
    from taichi_sph import model as mdl
    from taichi_sph.free_field import side_columns
    import compliant_base
    p = tmp_path / "level.toml"
    p.write_text(compliant_base.LEVEL + '[sides]\ntype = "free-field"\n')
    assert mdl.load(p).sides == "free-field"
    x = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 3.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
    with pytest.raises(ConfigError, match="left side column .* unbroken"):
        side_columns(x, 1.0)


@pytest.mark.parametrize("base", ["rigid", "rock"])
def test_given_a_free_field_column_alone_then_it_follows_the_exact_1d_column(cpu, base):
    """The columns' own discretisation: 10 m of soil (Vs 150 m/s) under the Kobe record's Arias
    window at 0.82 g, dp 1 m, surface velocity against the exact frequency-domain column
    (measured 5.6e-4 on rock, 1.9e-2 on a rigid base, where the undamped column rings at
    resonance, 2026-12-21)."""
    from taichi_sph.free_field import FreeField
    from taichi_sph.metrics import eta
    from taichi_sph.motion import default_motion
    from taichi_sph.reference.column_freq import solve_column_freq
    mo = default_motion().scaled_to_pga(0.82)
    mo = mo.window(*mo.significant_duration(0.05, 0.95))
    dp, H, vs, rho = 1.0, 10.0, 150.0, 1900.0
    n = int(H / dp) + 1
    rock = base == "rock"
    ff = FreeField([np.arange(n), np.arange(n)], np.full(n, rho * vs * vs), np.full(n, rho), dp,
                   n, base_zs=2300.0 * 760.0 if rock else None)
    dt = 0.2 * dp / vs
    steps = int(mo.duration / dt)
    tt = np.arange(steps + 1) * dt
    ag = np.interp(tt, mo.t, mo.acc)
    v = np.zeros(steps + 1)
    for k in range(steps):
        ff.advance(ag[k], 0.0, dt)
        v[k + 1] = ff.surface_velocity()[0]
    ex = solve_column_freq([H], [vs], [rho], [0.0], mo.t, mo.acc,
                           base="elastic" if rock else "rigid", base_vs=760.0 if rock else None,
                           base_density=2300.0 if rock else None,
                           input="outcrop" if rock else "within", t_end=mo.duration)
    e = eta(ex["t"], ex["surface_v_rel"], tt, v, t_end=tt[-1])
    assert e <= (1e-2 if rock else 3e-2), e         # the side and far-field tolerances


@pytest.mark.slow
def test_given_layers_with_their_own_strength_then_each_row_takes_its_layer_and_the_column_refuses(
        cpu, tmp_path):
    """A weak upper layer (c 20 kPa, phi 30 deg) over a strong one (c 500 kPa, phi 40 deg), 1 s of
    a 3 Hz, 0.4 g sine at the base: the upper layer yields, the lower stays elastic; the 1D soil
    column (linear) refuses a profile with strengths."""
    from taichi_sph.motion import GroundMotion
    from taichi_sph.config import Ground2DConfig, RunOptions, SoilColumnConfig
    from taichi_sph.materials.material_set import MaterialSet
    from taichi_sph.scenes import ground_2d as g
    from taichi_sph.scenes.soil_column_1d import load_inputs
    body = SMALL.replace("poisson = 0.35\n[[", "poisson = 0.35\ncohesion = 20e3\nphi = 30.0\n[[", 1)
    body = body.replace("poisson = 0.35\n[base]", "poisson = 0.35\ncohesion = 500e3\nphi = 40.0\n"
                        "[base]") % "rigid"
    prof = write(tmp_path / "p.toml", body)
    cfg = Ground2DConfig(dp=1.0, width=6.0, profile=prof, t_end=1.0, frame_dt=0.5)
    t = np.arange(0.0, 1.0, 0.005)
    sine = GroundMotion(0.4 * 9.80665 * np.sin(2 * np.pi * 3.0 * t), 0.005)
    site = g.load_site(cfg)
    assert g.layer_strengths(cfg, site) == [(20e3, 30.0), (500e3, 40.0)]
    m = g.build(cfg, sine, site)
    assert isinstance(m["solver"].mat, MaterialSet)
    ids = m["ps"].material.to_numpy()[:m["n"]]
    y = m["x"][:, 1]
    assert (ids[y > 5.5] == 0).all() and (ids[y < 4.5] == 1).all()
    res = g.simulate(cfg, RunOptions(progress=False), site=site, motion=sine)
    ep = res["frames"][-1][1]["plastic_strain"]
    x0 = res["x0"]
    assert ep[x0[:, 1] > 5.5].max() > 0.0 and ep[x0[:, 1] < 4.5].max() == 0.0
    with pytest.raises(ConfigError, match=r"layers\[1\] has a strength"):
        load_inputs(SoilColumnConfig(profile=prof, dp=1.0))
    one = body.replace("phi = 30.0\n", "", 1)
    with pytest.raises(ConfigError, match=r"layers\[1\]\.cohesion is given without phi"):
        g.load_site(Ground2DConfig(dp=1.0, profile=write(tmp_path / "q.toml", one)))


def energy_pulse(dp, momentum="auto", energy=True, t_end=1.2, kh=2.5):
    """SMALL's two layers on rock, elastic, undamped, a 5 Hz Ricker pulse (1 m/s2) as outcrop
    motion, a 2 m strip (mirror sides): the solver after t_end, and its energy account per m2
    of base."""
    from compliant_base import ricker_motion
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g
    import tempfile
    mo = ricker_motion(t_end=t_end)[0]
    with tempfile.TemporaryDirectory() as tmp:
        prof = write(Path(tmp) / "p.toml", SMALL % "elastic" + ROCK)
        cfg = Ground2DConfig(dp=dp, kh=kh, material="elastic", damping=0.0, width=2.0,
                             profile=prof, input="outcrop", t_end=t_end, frame_dt=t_end,
                             momentum=momentum)
        m = g.build(cfg, mo, energy=energy)
    s = m["solver"]
    if energy:
        s.energy_reset()
    for _ in range(m["n_steps"]):
        s.step(m["dt"])
    if not energy:
        return s, None
    base = float((m["x"][:, 1] < 1e-9).sum()) * dp
    return s, {k: v / base for k, v in s.energy().items()}


@pytest.mark.slow
def test_given_a_compliant_base_then_the_energy_account_closes_to_the_discretisation(cpu):
    """Elastic, undamped, a Ricker pulse as outcrop motion (``energy_pulse``), CSPM with the
    difference form, dp 1 m: the account's split of each step's acceleration is pass 2's own
    (the remainder W_bc is round-off: the base row has no constraint in x, and its corners'
    rollers do no work), and input work - energy change - dissipated - radiated (Solid2D.energy,
    absolute velocities) is <= 1e-4 W_in: measured 6.6e-5 at dp 1 m, 5.4e-6 / 4.5e-6 at dp 0.5 /
    0.25 m (2026-12-21); taking the traction at the mean velocity instead of the one the
    difference form assigns it from moves it by O(Z_s dt) (3e-4 W_in on the Kobe record at dp
    1 m, benchmarks/README.md)."""
    s, e = energy_pulse(1.0)
    assert abs(e["W_bc"]) <= 1e-9 * e["W_in"], e
    # (D is not asserted >= 0: the grid-scale viscosity is not sign-definite at the truncated
    # rows, -3e-5 J/m2 here)
    assert e["W_in"] > 0.0 and e["E_rad"] > 0.0, e
    assert abs(e["residual"]) <= 1e-4 * e["W_in"], e


@pytest.mark.slow
def test_given_the_symmetric_form_then_the_energy_account_closes_to_round_off(cpu):
    """The symmetric form is energy-dual to the strain rate and applies the half-space's
    traction as an implicit external force (the step's end velocity): its work on the body,
    which the account finds as the remainder W_bc of each step's velocity change, is W_in -
    E_rad to round-off, and the whole balance closes to the leapfrog's time-level term:
    measured 2.3e-8 W_in at dp 1 m, 4.6e-8 at dp 0.5 m (2026-12-21, the dashpots on the
    interface of CompliantBase.setup_shares; 5e-9 / 6e-11 on the base row alone), asserted <= 1e-7."""
    s, e = energy_pulse(1.0, momentum="symmetric")
    assert abs(e["W_bc"] - (e["W_in"] - e["E_rad"])) <= 1e-9 * e["W_in"], e
    assert abs(e["residual"]) <= 1e-7 * e["W_in"], e
    assert e["D"] > 0.0, e            # the Laplacian viscosity of this form dissipates


@pytest.mark.slow
def test_given_a_compliant_base_then_the_energy_residual_shrinks_with_dp_and_the_run_is_unchanged(
        cpu):
    """The difference form's residual at least halves from dp 1 to 0.5 m (measured 12x), and
    the accounting leaves the run as it is, to the bit."""
    runs = {dp: energy_pulse(dp) for dp in (1.0, 0.5)}
    r1, r05 = (abs(runs[dp][1]["residual"]) for dp in (1.0, 0.5))
    assert r05 <= 0.5 * r1, (r1, r05)
    plain, _ = energy_pulse(1.0, energy=False)
    assert np.array_equal(plain.ps.v.to_numpy(), runs[1.0][0].ps.v.to_numpy())
    assert np.array_equal(plain.sigma.to_numpy(), runs[1.0][0].sigma.to_numpy())
