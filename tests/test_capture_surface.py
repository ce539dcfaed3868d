"""What a captured boundary particle's stress is (``capture_stress``, taichi_sph/capture.py): the
paper's stress-free surface against one that keeps its stress, on a stair-stepped 45 deg face
under gravity at full strength."""
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# an 8 m, 45 deg face of residual soil (models/cut_slope.toml's) on a rigid base, dp 1 m: the
# face's particles all stand on lattice corners and are captured. At 1 m depth the infinite
# slope's factor of safety is c / (gamma z sin b cos b) + tan phi / tan b = 2.7, and the whole
# face's larger: nothing here should slide.
FACE = """
[model]
name = "face45"
dp = 1.0
kh = 2.5
method = "cspm"
[[material]]
name = "soil"
model = "mohr-coulomb"
density = 1850.0
vs = 220.0
nu = 0.3
cohesion = 20e3
phi = 28.0
[[region]]
name = "soil"
material = "soil"
polygon = [[0.0, 0.0], [20.0, 0.0], [20.0, 8.0], [8.0, 8.0]]
[output]
[[output.probe]]
name = "crest"
x = 8.0
y = 8.0
"""


def gravity_run(tmp_path, mode, t_end=2.0):
    """(motion ratio, the largest |u| at each frame) of 2 s of gravity at full strength."""
    from taichi_sph import model as mdl, stability
    from taichi_sph.config import RunOptions
    f = tmp_path / "face.toml"
    f.write_text(FACE)
    m = mdl.load(f)
    cfg = dataclasses.replace(m.slope_config(render=False), capture_stress=mode)
    frames = []
    _, ratio, _, _, _ = stability.run_reduced(
        cfg, RunOptions(precision="f64", progress=False), 1.0, t_end, m,
        lambda t, snap: frames.append(np.linalg.norm(snap["displacement"], axis=1).max()))
    return ratio, np.array(frames)


def test_given_a_45_degree_face_when_captured_particles_keep_their_stress_then_it_stands(
        ti64, tmp_path):
    ratio, umax = gravity_run(tmp_path, "kept")
    assert ratio < 1.0, ratio
    # the elastic settlement only (gamma H^2 / 2M is 2.5 mm here), and no growth after 1 s
    assert umax[-1] < 5e-3, umax
    assert umax[-1] - umax[len(umax) // 2] < 1e-3, umax


def test_given_a_45_degree_face_when_captured_particles_are_stress_free_then_the_skin_slides(
        ti64, tmp_path):
    """The paper's treatment: the stress-free skin of the face slides on (the limitation the
    ``kept`` form removes; benchmarks/capture_skin.py measures it on the shipped cut)."""
    ratio, umax = gravity_run(tmp_path, "zero")
    assert ratio >= 1.0, ratio
    half = len(umax) // 2
    assert umax[-1] > 1.5 * umax[half] > 0.01, umax


def test_given_a_face_down_to_the_sections_corner_then_its_surface_starts_there(tmp_path):
    from taichi_sph import model as mdl
    from taichi_sph.scenes import model_2d
    f = tmp_path / "face.toml"
    f.write_text(FACE)
    s = model_2d.surface(mdl.load(f))
    assert np.allclose(s, [[0.0, 0.0], [8.0, 8.0], [20.0, 8.0]]), s


def fos_cli(tmp_path, text):
    f = tmp_path / "face.toml"
    f.write_text(text)
    return subprocess.run([sys.executable, "-m", "taichi_sph.cli", "fos", str(f), "--lower", "1",
                           "--upper", "8", "--tol", "2", "--window", "0.5", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


def test_given_fos_on_a_model_then_the_surface_keeps_its_stress(tmp_path):
    import json
    r = fos_cli(tmp_path, FACE)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "fos.json").read_text())
    assert doc["capture_stress"] == "kept"
    assert doc["trials"][0]["value"] == 1.0 and not doc["trials"][0]["failed"]


def test_given_fos_on_a_model_naming_the_stress_free_surface_then_its_skin_fails_at_f_1(
        tmp_path):
    """The file's [numerics] capture_stress is used as named: with the paper's stress-free
    surface the skin already fails at F = 1, and the bracket is refused (one error line)."""
    r = fos_cli(tmp_path, FACE + '[numerics]\ncapture_stress = "zero"\n')
    assert r.returncode == 2, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1 and "F = 1" in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("flags,expected", [((), "kept"), (("--capture-stress", "zero"), "zero")])
def test_given_fos_on_the_slope_scene_then_a_named_capture_stress_is_kept_as_named(
        tmp_path, flags, expected):
    import json
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "fos", "slope_collapse", "--dp",
                        "1", *flags, "--lower", "1", "--upper", "8", "--tol", "2", "--window",
                        "0.3", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "fos.json").read_text())
    assert doc["capture_stress"] == expected
    assert doc["config"]["capture_stress"] == expected
