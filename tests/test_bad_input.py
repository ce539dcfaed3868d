"""Bad input: each mistake gives one clear line naming what is wrong, a non-zero exit
and no traceback, and loses nothing already written. The scene scripts run as subprocesses,
as a user would run them."""
import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def scene(name, *args, timeout=180):
    r = subprocess.run([sys.executable, str(ROOT / "scenes" / f"{name}.py"), "--threads", "2",
                        "--no-progress", *map(str, args)],
                       capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    return r


def failed_clearly(r, *needles):
    """Exit 2 (the scenes' code for a project error), one 'error:' line naming the problem,
    no traceback."""
    err = r.stderr
    assert r.returncode == 2, f"rc={r.returncode}\n{r.stdout}\n{err}"
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"
    return lines[0]


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


GROUND = ("--dp", "2", "--t-end", "0.2", "--frame-dt", "0.1")


@pytest.fixture(scope="module")
def previous_run(tmp_path_factory):
    """A good, short ground_2d run in the folder the bad runs then write to."""
    out = tmp_path_factory.mktemp("runs")
    r = scene("ground_2d", *GROUND, "--out", out)
    assert r.returncode == 0, r.stderr
    h5 = out / "ground_2d.h5"
    return out, h5, sha(h5)


def kept(previous_run):
    from taichi_sph.io import read_run
    out, h5, digest = previous_run
    assert sha(h5) == digest, "a failed run touched the previous run's file"
    run = read_run(h5)
    assert run.n_frames == 3 and np.isfinite(np.asarray(run.frames["v"])).all()


def two_column(path, rows):
    path.write_text("# time [s]  acceleration [g]\n" + "".join(f"{t} {a}\n" for t, a in rows))
    return path


# ------------------------------------------------------------------------------ motion files
@pytest.mark.slow
def test_given_a_motion_file_with_nan_then_the_file_and_line_are_named(tmp_path, previous_run):
    f = two_column(tmp_path / "nan.txt", [(0.0, 0.0), (0.01, 0.1), (0.02, "nan"), (0.03, 0.0)])
    line = failed_clearly(scene("ground_2d", *GROUND, "--motion", f, "--motion-units", "g",
                                "--out", previous_run[0]), "nan.txt", ":4", "not finite")
    print(line)
    kept(previous_run)


def test_given_a_motion_file_with_text_then_the_file_and_line_are_named(tmp_path, previous_run):
    f = two_column(tmp_path / "text.txt", [(0.0, 0.0), (0.01, "0.1g"), (0.02, 0.0)])
    failed_clearly(scene("ground_2d", *GROUND, "--motion", f, "--motion-units", "g",
                         "--out", previous_run[0]), "text.txt", ":3", "not a number")
    kept(previous_run)


def test_given_a_motion_dt_contradicting_the_file_then_both_steps_are_named(tmp_path,
                                                                         previous_run):
    f = two_column(tmp_path / "dt.txt", [(0.0, 0.0), (0.01, 0.1), (0.02, 0.0), (0.03, 0.0)])
    failed_clearly(scene("ground_2d", *GROUND, "--motion", f, "--motion-units", "g",
                         "--motion-dt", "0.02", "--out", previous_run[0]), "dt.txt", "0.01", "0.02")
    kept(previous_run)


def test_given_a_motion_time_column_that_steps_back_then_the_line_is_named(tmp_path,
                                                                        previous_run):
    f = two_column(tmp_path / "back.txt", [(0.0, 0.0), (0.01, 0.1), (0.005, 0.0), (0.03, 0.0)])
    failed_clearly(scene("ground_2d", *GROUND, "--motion", f, "--motion-units", "g",
                         "--out", previous_run[0]), "back.txt", ":4", "does not increase")
    kept(previous_run)


def test_given_a_non_positive_motion_dt_then_it_is_refused(tmp_path, previous_run):
    f = tmp_path / "one.txt"
    f.write_text("0.0\n0.1\n0.0\n")
    failed_clearly(scene("ground_2d", *GROUND, "--motion", f, "--motion-format", "one-column",
                         "--motion-units", "g", "--motion-dt", "-0.01", "--out", previous_run[0]),
                   "dt")
    kept(previous_run)


# ------------------------------------------------------------------------------ profiles
LAYER = "[[layers]]\nthickness = {t}\nvs = 150.0\ndensity = 2000.0\n{extra}\n"


@pytest.mark.parametrize("layers,needles", [
    ([dict(t=10.0, extra=""), dict(t=10.0, extra="top = 8.0")], ("layers[2].top", "overlap")),
    ([dict(t=10.0, extra=""), dict(t=0.0, extra="")], ("layers[2].thickness", "> 0")),
], ids=["overlapping", "zero-thickness"])
def test_given_a_bad_profile_then_the_layer_is_named_and_nothing_is_written(tmp_path, layers,
                                                                         needles):
    f = tmp_path / "profile.toml"
    f.write_text('name = "bad"\n' + "".join(LAYER.format(**lay) for lay in layers))
    out = tmp_path / "out"
    failed_clearly(scene("soil_column_1d", "--profile", f, "--t-end", "0.5", "--out", out),
                   "profile.toml", *needles)
    assert not out.exists() or not any(out.iterdir())


# ------------------------------------------------------------------------------ particles
@pytest.mark.slow
def test_given_a_floor_too_short_for_the_runout_then_the_run_stops_naming_the_particle(
        tmp_path):
    """The granular column runs out beyond a 0.25 m floor (and the domain): the neighbour
    grid refuses the particle that left, naming it and the step; the frames written before
    stay in a readable file."""
    from taichi_sph.io import read_run
    out = tmp_path / "g"
    line = failed_clearly(scene("granular_collapse", "--dp", "0.01", "--floor-length", "0.25",
                                "--t-end", "1.0", "--frame-dt", "0.02", "--no-png", "--out", out),
                          "outside the neighbour-grid domain", "at step", "particle")
    print(line)
    run = read_run(out / "granular_collapse.h5")
    x = np.asarray(run.frames["x"])
    assert run.n_frames >= 2 and np.isfinite(x).all()
    assert x[-1][:, 0].max() > 0.25 - 0.01       # the last frame already reached the floor end


def test_given_particles_outside_the_domain_or_overlapping_materials_then_they_are_named():
    """Scene set-ups are checked before a field is made: a particle outside the grid box, or
    two regions claiming the same place (here a block of material 1 laid over material 0)."""
    from taichi_sph.scenes.common import check_particles
    dp = 0.1
    X, Y = np.meshgrid(np.arange(5) * dp, np.arange(5) * dp, indexing="ij")
    a = np.stack([X.ravel(), Y.ravel()], 1)
    check_particles(a, [-dp, -dp], [1.0, 1.0], dp)                 # a clean block passes
    with pytest.raises(ConfigError, match=r"block: particle 20 at \[0.4, 0.0\] lies outside"
                                          r".*\(5 particles outside\)"):
        check_particles(a, [-dp, -dp], [0.35, 1.0], dp, what="block")
    b = a + [0.2 + 0.01, 0.0]                                     # overlaps a's right half
    x = np.vstack([a, b])
    mat = np.r_[np.zeros(len(a), int), np.ones(len(b), int)]
    with pytest.raises(ConfigError, match=r"materials 0 and 1\) are closer than dp/2"):
        check_particles(x, [-dp, -dp], [1.0, 1.0], dp, material=mat)


@pytest.mark.parametrize("args,needles", [
    (("--viscosity", "0.1", "--viscosity-nu", "1e-3"), ("viscosity_nu", "viscosity_alpha", "not both")),
    (("--viscosity-nu", "0"), ("viscosity_nu",)),
    (("--cohesion", "5", "--open-packing"), ("open_packing", "cohesion=5.0")),
], ids=["both-viscosities", "zero-nu", "open-with-cohesion"])
def test_given_conflicting_granular_options_then_the_fields_are_named(tmp_path, args, needles):
    out = tmp_path / "g"
    failed_clearly(scene("granular_collapse", *args, "--out", out), *needles)
    assert not (out / "granular_collapse.h5").exists()


# ------------------------------------------------------------------------------ backend, output
@pytest.mark.parametrize("args,needles", [
    (("--arch", "tpu"), ("arch", "'tpu'", "cpu, cuda")),
    (("--precision", "f16"), ("precision", "'f16'")),
    (("--threads", "0"), ("threads",)),
], ids=["arch", "precision", "threads"])
def test_given_an_unknown_backend_then_it_is_refused(previous_run, args, needles):
    failed_clearly(scene("ground_2d", *GROUND, *args, "--out", previous_run[0]), *needles)
    kept(previous_run)


def test_given_an_output_folder_under_a_regular_file_then_the_path_is_named(tmp_path,
                                                                         previous_run):
    """(A path under a file, not a chmod-ed folder: the CI runs as root, which writes anyway.)"""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file\n")
    failed_clearly(scene("ground_2d", *GROUND, "--out", blocker / "sub"), "not_a_folder")
    assert blocker.read_text() == "a file\n"
    kept(previous_run)


def test_given_an_unknown_scene_via_the_console_script_then_it_exits_non_zero():
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", "no_such_scene"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert "error: unknown scene 'no_such_scene'; choose one of wave_bar_1d" in r.stderr
    assert "granular_collapse" in r.stderr and "Traceback" not in r.stderr


# ------------------------------------------------------------------ the slope's choices by name
@pytest.mark.parametrize("field,value", [("capture_stress", "none"), ("capture_stress", "traction"),
                                         ("capture_stress", 1), ("kinematics", "finite"),
                                         ("kinematics", "Small"), ("kinematics", 0)])
def test_given_an_unknown_capture_stress_or_kinematics_then_the_config_names_it(field, value):
    from taichi_sph.config import SlopeConfig
    with pytest.raises(ConfigError, match=field):
        SlopeConfig(**{field: value})


@pytest.mark.parametrize("flag,value,field", [("--capture-stress", "half", "capture_stress"),
                                              ("--kinematics", "tiny", "kinematics")])
def test_given_an_unknown_capture_stress_or_kinematics_then_the_slope_exits_2_naming_it(
        tmp_path, flag, value, field):
    failed_clearly(scene("slope_collapse", flag, value, "--out", tmp_path / "o"), field)
    assert not (tmp_path / "o").exists()
