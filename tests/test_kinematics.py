"""Small-deformation kinematics (``kinematics = "small"``): the particles stay where the run
starts and integrate their displacements, the setting of the stability analyses
(taichi_sph/stability.py)."""
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_capture_surface import FACE  # noqa: E402


def face_run(tmp_path, kinematics, t_end=2.0):
    """The frames (x, displacement) of t_end s of gravity on the 45 deg face at full strength,
    its surface keeping its stress."""
    from taichi_sph import model as mdl, stability
    from taichi_sph.config import RunOptions
    f = tmp_path / "face.toml"
    f.write_text(FACE)
    m = mdl.load(f)
    cfg = dataclasses.replace(m.slope_config(render=False), capture_stress="kept",
                              kinematics=kinematics)
    frames = []
    failed, _, _, _, _ = stability.run_reduced(
        cfg, RunOptions(precision="f64", progress=False), 1.0, t_end, m,
        lambda t, snap: frames.append((snap["x"].copy(), snap["displacement"].copy())))
    return failed, frames


def test_given_small_kinematics_then_the_particles_stay_and_the_displacement_is_the_large_ones(
        ti64, tmp_path):
    """Under gravity the face settles elastically by under a millimetre (strains ~1e-4), where
    the two kinematics differ only by terms of the order of the strain: the largest |u|
    agrees to 1 % (measured 0.3 %), while with small kinematics no particle moves at all."""
    f_small, small = face_run(tmp_path, "small")
    f_large, large = face_run(tmp_path, "large")
    assert not f_small and not f_large
    x0 = small[0][0]
    assert all(np.array_equal(x, x0) for x, _ in small)
    assert not np.array_equal(large[-1][0], large[0][0])
    us, ul = small[-1][1], large[-1][1]
    top = np.linalg.norm(ul, axis=1).max()
    assert 1e-4 < top < 5e-3, top
    assert np.linalg.norm(us - ul, axis=1).max() < 0.01 * top


def test_given_the_analyses_then_a_named_field_keeps_the_configurations_value():
    from taichi_sph import stability
    assert stability.analysis_settings(set()) == {"capture_stress": "kept", "kinematics": "small"}
    assert stability.analysis_settings({"kinematics", "dp"}) == {"capture_stress": "kept",
                                                                  "kinematics": None}
    from taichi_sph.config import SlopeConfig
    c = stability.with_analysis(SlopeConfig(), **stability.analysis_settings({"capture_stress"}))
    assert (c.capture_stress, c.kinematics) == ("zero", "small")


@pytest.mark.slow
def test_given_the_shipped_cut_far_above_its_fos_then_only_small_kinematics_reads_failure():
    """models/cut_slope.toml at dp 1 m, F = 2.6 (Bishop 1.79): the slide forms in both, but with
    the particles moving it slows within the 8 s window as the section it changes flattens
    (motion ratio < 1, "stands"); with them held it goes on (ratio >= 1)."""
    from taichi_sph import backend, model as mdl, stability
    from taichi_sph.config import RunOptions
    backend.init("cpu", 2, "f32")
    m = dataclasses.replace(mdl.load(ROOT / "models" / "cut_slope.toml"), dp=1.0)
    cfg = dataclasses.replace(m.slope_config(render=False), capture_stress="kept")
    opts = RunOptions(precision="f32", progress=False)
    out = {}
    for kin in ("large", "small"):
        c = dataclasses.replace(cfg, kinematics=kin)
        out[kin] = stability.run_reduced(c, opts, 2.6, 8.0, m)
    (f_large, r_large, u_large, _, _), (f_small, r_small, u_small, _, _) = out["large"], out["small"]
    assert u_large > 0.3 and u_small > 0.3, (u_large, u_small)      # a slide in both
    assert not f_large and r_large < 1.0, r_large
    assert f_small and r_small >= 1.0, r_small


@pytest.mark.slow
@pytest.mark.parametrize("flags,expected", [((), "small"), (("--kinematics", "large"), "large")])
def test_given_fos_on_the_slope_scene_then_the_kinematics_is_small_unless_named(
        tmp_path, flags, expected):
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "fos", "slope_collapse", "--dp",
                        "1", *flags, "--lower", "1", "--upper", "8", "--tol", "2", "--window",
                        "0.3", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "fos.json").read_text())
    assert doc["kinematics"] == expected and doc["config"]["kinematics"] == expected
    assert doc["capture_stress"] == "kept"


@pytest.mark.slow
def test_given_fos_on_the_shipped_embankment_then_the_bisection_brackets_it_above_bishops(
        tmp_path):
    """`taichi-sph fos models/embankment_two_layer.toml --dp 1`: with the particles moving this
    section had no answer (its spreading slows as it flattens); held, the trials stand below and
    fail above a bracket 0.02 wide, above Bishop's 1.30 as at every spacing measured (+7.5 / +5.1
    % at dp 1 / 0.5 m, benchmarks/README.md "Small-deformation analyses"); the 10 % bound is that
    regression figure with its margin, not a tolerance on the method."""
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "fos",
                        str(ROOT / "models" / "embankment_two_layer.toml"), "--dp", "1",
                        "--threads", "2", "--lower", "0.8", "--upper", "1.8", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "fos.json").read_text())
    assert doc["kinematics"] == "small" and doc["capture_stress"] == "kept"
    assert doc["upper"] - doc["lower"] <= 0.02 + 1e-9
    stands = [t["value"] for t in doc["trials"] if not t["failed"]]
    fails = [t["value"] for t in doc["trials"] if t["failed"]]
    assert max(stands) == doc["lower"] and min(fails) == doc["upper"]
    assert 1.0 < doc["fos"] / doc["lem_fos"] < 1.10, (doc["fos"], doc["lem_fos"])
