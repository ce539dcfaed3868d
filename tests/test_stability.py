"""Strength reduction and yield acceleration (taichi_sph.stability): the failure criterion, the
bisection, the bracket errors, and the command line's bad input (one `error:` line, exit 2)."""
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "taichi_sph.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=timeout)


def one_error_line(r, *needles):
    assert r.returncode == 2, f"rc={r.returncode}\n{r.stdout}\n{r.stderr}"
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_given_a_motion_that_settles_then_the_slope_stands_and_sliding_fails():
    """(D(T) - D(T/2)) / D(T/4): near 0 when the body settles early and comes to rest (also as
    a slow creep), 2 for steady sliding at any rate, more when accelerating, near 1.3 for a slide
    that slows down; motion under the floor is none."""
    from taichi_sph.stability import fails, motion_ratio
    t = np.linspace(0.0, 8.0, 33)
    settling = 0.01 * (1.0 - np.exp(-t / 0.4))          # exponential approach to rest
    creep = 0.004 * (1.0 - np.exp(-t / 0.3)) + 2e-4 * np.log1p(t)
    sliding = 0.3 * t                                    # steady sliding
    accelerating = 0.1 * t ** 2
    slowing = 0.5 * (1.0 - np.exp(-t / 12.0))            # a slide decelerating over the window
    assert not fails(t, settling)[0] and motion_ratio(t, settling) < 1e-3
    assert not fails(t, creep)[0] and motion_ratio(t, creep) < 0.1
    assert motion_ratio(t, sliding) == pytest.approx(2.0) and fails(t, sliding)[0]
    assert motion_ratio(t, accelerating) == pytest.approx((64 - 16) / 4) and fails(t, accelerating)[0]
    assert fails(t, slowing)[0]
    assert motion_ratio(t, slowing) == pytest.approx((np.exp(-4 / 12) - np.exp(-8 / 12)) /
                                                     (1 - np.exp(-2 / 12)))
    noise = 1e-9 * np.sin(7 * t)                         # round-off, no motion
    assert motion_ratio(t, noise, floor=1e-7) == 0.0 and not fails(t, noise, 1e-7)[0]


def test_given_a_known_threshold_then_bisection_brackets_it_to_the_tolerance():
    from taichi_sph.stability import bisect
    crit = 1.8372

    def run(F):
        return F >= crit, 0.0, 0.0, None, None
    lo, hi, trials = bisect(run, 1.0, 3.0, 0.01, "F", log=lambda *_: None)
    assert lo < crit <= hi and hi - lo <= 0.02 + 1e-12
    assert [d["failed"] for d in trials[:2]] == [False, True]
    assert len(trials) == 2 + math.ceil(math.log2(2.0 / 0.02))


@pytest.mark.parametrize("lower,upper,needle", [(2.0, 3.0, "already fails at the lower end"),
                                                (1.0, 1.5, "still stands at the upper end")])
def test_given_a_bracket_that_does_not_bracket_then_it_is_refused(lower, upper, needle):
    from taichi_sph.stability import bisect
    with pytest.raises(ConfigError, match=needle):
        bisect(lambda F: (F >= 1.8, 0.0, 0.0, None, None), lower, upper, 0.01, "F",
               log=lambda *_: None)


def test_given_strength_reduction_then_c_and_tan_phi_are_divided_by_F_and_softening_is_off():
    from taichi_sph.config import SlopeConfig
    from taichi_sph.stability import reduced
    cfg = SlopeConfig()
    r = reduced(cfg, 1.6)
    assert r.cohesion == pytest.approx(cfg.cohesion / 1.6)
    assert math.tan(math.radians(r.phi)) == pytest.approx(math.tan(math.radians(cfg.phi)) / 1.6)
    assert r.softening == "none" and r.cohesion_residual == r.cohesion and r.phi_residual == r.phi
    assert r.dilation is None                      # associated stays associated
    # a given dilation angle is kept, and capped by the reduced friction angle
    assert reduced(dataclasses.replace(cfg, dilation=0.0), 1.6).dilation == 0.0
    r = reduced(dataclasses.replace(cfg, dilation=10.0, phi_residual=20.0), 3.0)
    assert r.dilation == pytest.approx(r.phi) and r.phi < 10.0


@pytest.mark.slow
def test_given_an_f_bracket_where_the_slope_already_fails_then_fos_exits_2_naming_it(tmp_path):
    """The paper's slope at peak strength (Bishop 1.93): at F = 3 it fails, so [3, 3.5]
    brackets nothing. dp 2 m keeps the one probe short."""
    r = cli("fos", "slope_collapse", "--dp", "2", "--lower", "3.0", "--upper", "3.5",
            "--window", "4", "--threads", "2", "--out", tmp_path / "fos")
    one_error_line(r, "does not bracket", "lower end F = 3")
    assert not (tmp_path / "fos" / "fos.json").exists()


@pytest.mark.parametrize("args,needles", [
    (("--softening-length", "-1"), ("softening_length", "positive")),
    (("--softening", "exponential"), ("softening", "nonlocal, paper, none")),
    (("--dilation", "25"), ("dilation=25.0", "friction angle (20.0 deg)")),
    (("--dilation", "15", "--softening", "paper"), ("dilation=15.0", "phi_residual (10.0 deg)")),
    (("--dilation-residual", "12"), ("dilation_residual=12.0", "phi_residual (10.0 deg)")),
    (("--dilation", "-1"), ("dilation",)),
])
def test_given_a_bad_softening_option_then_the_slope_exits_2_naming_it(tmp_path, args, needles):
    r = subprocess.run([sys.executable, "scenes/slope_collapse.py", "--no-progress",
                        "--out", str(tmp_path / "o"), *args], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    one_error_line(r, *needles)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text,needles", [
    ("softening_length = \"long\"\n", ("softening_length",)),
    ("softning = \"paper\"\n", ("unknown key 'softning'", "did you mean 'softening'")),
])
def test_given_a_bad_config_file_then_fos_and_the_scene_exit_2_naming_the_key(tmp_path, text,
                                                                              needles):
    f = tmp_path / "slope.toml"
    f.write_text(text)
    for r in (cli("fos", "slope_collapse", "--config", f, "--out", tmp_path / "fos"),
              subprocess.run([sys.executable, "scenes/slope_collapse.py", "--config", str(f),
                              "--no-progress", "--out", str(tmp_path / "o")],
                             capture_output=True, text=True, cwd=ROOT, timeout=120)):
        one_error_line(r, *needles)
    assert not (tmp_path / "fos").exists() and not (tmp_path / "o").exists()


def test_given_a_slope_config_file_then_its_geometry_reaches_the_fos_reference(tmp_path):
    """The Griffiths & Lane (1999) example 1 file: the limit-equilibrium section built from it
    gives the published Bishop value (1.38, charts) to 2 %."""
    import tomllib
    from taichi_sph.config import SlopeConfig
    from taichi_sph.reference import limit_equilibrium as lem
    from taichi_sph.stability import lem_section
    cfg = SlopeConfig(**tomllib.loads((ROOT / "benchmarks/configs/griffiths_lane_1999_ex1.toml")
                                      .read_text()), dp=1.0)
    fos = lem.critical_circle(lem_section(cfg), method="bishop")["fos"]
    assert fos == pytest.approx(1.38, rel=0.02)



@pytest.mark.parametrize("sides", ["free-field", "roller"])
def test_given_a_horizontal_body_force_then_free_field_sides_shear_with_the_far_field(
        ti64, sides):
    """Under k g toward -x the level ground behind the crest is in simple shear: at height y it
    moves by -k rho g * integral_0^y (H - s) / G(s) ds (elastic; foundation and slope layers),
    which the free-field columns let the right-hand side do and rollers (held at the base's
    displacement) do not. The paper's slope at dp 1 m, k = 0.1 g (far inside its k_y), the side
    column from the base to two rows under the top (the stress-free surface rows lag: the top
    particle moves 1.23 times the column's), compared as the least-squares scale of the
    analytic profile onto it (row by row the particles scatter about it by up to a third of
    their small displacements near the base)."""
    from taichi_sph import stability
    from taichi_sph.config import RunOptions, SlopeConfig
    last = {}

    def keep(t, snap):
        last["x"], last["u"] = snap["x"].copy(), snap["displacement"].copy()
    cfg = SlopeConfig(dp=1.0, render=False)
    k = 0.1
    f, r, _, _, _ = stability.run_pseudo_static(cfg, RunOptions(progress=False), k, 1.0, 2.0,
                                                sides=sides, on_frame=keep)
    assert not f
    H, hf = cfg.foundation_height + cfg.slope_height, cfg.foundation_height
    Gf, Gs = cfg.density * cfg.vs_foundation ** 2, cfg.density * cfg.vs_slope ** 2
    x0 = last["x"] - last["u"]
    col = np.flatnonzero(x0[:, 0] > x0[:, 0].max() - 1e-3)
    col = col[np.argsort(x0[col, 1])]
    y = x0[col, 1]
    keep = (y > 0.5 * cfg.dp) & (y < H - 1.5 * cfg.dp)
    lo = np.minimum(y, hf)
    shear = (H * lo - 0.5 * lo ** 2) / Gf + np.where(
        y > hf, (H * (y - hf) - 0.5 * (y ** 2 - hf ** 2)) / Gs, 0.0)   # integral (H - s) / G
    expected = -k * cfg.density * cfg.gravity * shear[keep]
    ux = last["u"][col[keep], 0]
    scale = float(ux @ expected / (expected @ expected))    # least-squares fit of the profile
    if sides == "free-field":
        assert abs(scale - 1.0) < 0.1, (scale, ux, expected)
    else:
        assert abs(scale) < 0.01, (scale, ux, expected)


def test_given_a_trial_that_throws_a_particle_out_then_it_counts_as_failing(tmp_path):
    """A slide that throws a particle out of the grid's box has failed: the bisection goes on
    and records it; a diverged run still stops it."""
    from taichi_sph.errors import NeighbourError, SimulationDiverged
    from taichi_sph.stability import _plot, bisect

    def run(k):
        if k >= 0.6:
            raise NeighbourError("particle 51 at [-3.3, 5.0] is outside the neighbour-grid domain")
        return k >= 0.45, (2.0 if k >= 0.45 else 0.1), 0.01 + k, None, None
    lo, hi, trials = bisect(run, 0.3, 0.8, 0.01, "k", log=lambda *_: None)
    assert lo < 0.45 <= hi and hi - lo <= 0.02 + 1e-12
    out = [d for d in trials if "left_domain" in d]
    assert len(out) == 1 and out[0]["value"] == 0.8 and out[0]["failed"]
    assert out[0]["crest_u_m"] is None and out[0]["motion_ratio"] == math.inf
    _plot(trials, "k", 0.5, "ref", tmp_path / "p.png", "t")       # draws the others
    assert (tmp_path / "p.png").exists()

    def diverging(k):
        raise SimulationDiverged("the run diverged")
    with pytest.raises(SimulationDiverged):
        bisect(diverging, 0.3, 0.8, 0.01, "k", log=lambda *_: None)
