"""Collapse model files (``[analysis] type = "collapse"``, ``[[wall]]``): a section released
under gravity in a container, run on the granular collapse's solver. The granular column as a
model file against the scene, and the files refused."""
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph import model as mdl
from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
COLUMN = ROOT / "models" / "granular_column.toml"
TEXT = COLUMN.read_text()


def _write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_given_the_granular_column_as_a_model_file_then_config_and_particles_are_the_scenes():
    from taichi_sph.config import GranularCollapseConfig
    from taichi_sph.scenes import granular_collapse as gc
    geo = mdl.collapse_config(mdl.load(COLUMN))
    ref = GranularCollapseConfig()
    assert geo["cfg"] == ref
    x, fixed, n_col = gc.particles(ref)
    assert np.array_equal(geo["x"], x) and np.array_equal(geo["fixed"], fixed)
    assert geo["n_col"] == n_col == 800
    assert (geo["lo"], geo["hi"]) == gc.domain(ref)
    floor = fixed & (x[:, 1] < 0)
    wall = fixed & (x[:, 1] >= 0)
    assert (geo["normal"][floor] == [0.0, 1.0]).all() and (geo["normal"][wall] == [1.0, 0.0]).all()
    assert (geo["normal"][~fixed] == 0.0).all()
    assert np.array_equal(geo["depth"][:n_col], ref.height - x[:n_col, 1])


def test_given_the_granular_column_as_a_model_file_then_a_short_run_is_the_scenes_bit_for_bit(ti64):
    """dp 5 mm, 0.03 s of the collapse, f64: the final state equal in every field."""
    from taichi_sph.scenes import granular_collapse as gc
    geo = mdl.collapse_config(mdl.load(COLUMN))
    cfg = dataclasses.replace(geo["cfg"], t_end=0.03)
    a = gc.simulate(cfg)
    b = gc.simulate(cfg, geometry=geo)
    for k in a["final"]:
        assert np.array_equal(a["final"][k], b["final"][k]), k
    assert np.abs(a["final"]["displacement"]).max() > 1e-3            # it moved


BAD = [
    ("misspelt wall", "[[wall]]\nname = \"floor\"", "[[wal]]\nname = \"floor\"",
     r"unknown table \[wal\] \(did you mean 'wall'\?\)"),
    ("zero normal", "normal = [0.0, 1.0]", "normal = [0.0, 0.0]", r"wall 'floor'\.normal: must be \[nx, ny\]"),
    ("a base", "[analysis]", "[base]\ntype = \"rigid\"\n\n[analysis]",
     r"\[base\]: not used with \[analysis\] type = 'collapse'"),
    ("a motion", "[analysis]", "[motion]\npga = 0.3\n\n[analysis]",
     r"\[motion\]: not used with \[analysis\] type = 'collapse'"),
    ("settle", "t_end = 1.0 ", "settle = 1.0\nt_end = 1.0 ", r"\[analysis\]\.settle: not used with type = 'collapse'"),
    ("a probe", "frame_dt = 0.05", "frame_dt = 0.05\n[[output.probe]]\nname = \"top\"\nx = 0.1\ny = 0.1",
     r"\[\[output\.probe\]\]: not used with \[analysis\] type = 'collapse'"),
    ("off the origin", "[[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]]",
     "[[0.05, 0.0], [0.2, 0.0], [0.2, 0.1], [0.05, 0.1]]", r"material starts at x = 0, y = 0"),
    ("wall overlaps", "[[-0.015, 0.0], [0.0, 0.0], [0.0, 0.15], [-0.015, 0.15]]",
     "[[-0.015, 0.0], [0.02, 0.0], [0.02, 0.15], [-0.015, 0.15]]",
     r"region and wall 'column' and 'wall' overlap"),
    ("unknown analysis", 'type = "collapse"', 'type = "colapse"',
     r"\[analysis\]\.type: must be one of 'shaking', 'collapse'.*did you mean 'collapse'"),
    ("softening", "psi = 0.0", "psi = 0.0\nsoftening = \"paper\"\ncohesion_residual = 0.0\nphi_residual = 10.0",
     r"a collapse takes a Mohr-Coulomb material without softening"),
    ("bad numerics", "[output]", "[numerics]\nviscosity_nu = -1.0\n\n[output]", r"viscosity_nu"),
    ("slope numerics", "[output]", "[numerics]\nsettle_damping = 1.0\n\n[output]",
     r"\[numerics\]: unknown key 'settle_damping'"),
    ("wall too thin", "[analysis]", "[[wall]]\nname = \"sliver\"\nnormal = [1.0, 0.0]\n"
     "polygon = [[0.3, 0.001], [0.302, 0.001], [0.302, 0.002]]\n\n[analysis]",
     r"wall 'sliver' holds no particle"),
]


@pytest.mark.parametrize("what,old,new,msg", BAD, ids=[b[0] for b in BAD])
def test_given_a_bad_collapse_model_then_load_names_the_key_or_region(tmp_path, what, old, new, msg):
    assert old in TEXT
    with pytest.raises(ConfigError, match=msg):
        mdl.load(_write(tmp_path, TEXT.replace(old, new, 1)))


def test_given_a_collapse_without_walls_then_it_is_refused(tmp_path):
    head, tail = TEXT.split("[[wall]]", 1)
    p = _write(tmp_path, head + "[analysis]" + tail.split("[analysis]", 1)[1])
    with pytest.raises(ConfigError, match=r"type = 'collapse' needs at least one \[\[wall\]\]"):
        mdl.load(p)


def test_given_a_wall_in_a_shaking_model_then_it_is_refused(tmp_path):
    p = _write(tmp_path, TEXT.replace('type = "collapse"\n', "").replace("t_end = 1.0 ", "after = 1.0 "))
    with pytest.raises(ConfigError, match=r"\[\[wall\]\]: only with \[analysis\] type = 'collapse'"):
        mdl.load(p)


@pytest.mark.parametrize("cmd", ["fos", "yield-acc"])
def test_given_a_collapse_model_then_fos_and_yield_acc_refuse_it_in_one_line(tmp_path, cmd, capsys):
    from taichi_sph import cli
    out = tmp_path / "out"
    assert cli.main([cmd, str(COLUMN), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "collapse" in err[0], err
    assert not out.exists()


def test_given_the_granular_column_then_check_draws_the_walls(tmp_path, capsys):
    from taichi_sph import cli
    png = tmp_path / "g.png"
    assert cli.main(["check", str(COLUMN), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "1259 particles" in capsys.readouterr().out


def test_given_a_collapse_model_then_run_writes_hdf5_xdmf_plot_and_summary(tmp_path):
    """The command line end to end at dp 1 cm for 0.05 s."""
    from taichi_sph.io import read_run
    p = _write(tmp_path, TEXT.replace("t_end = 1.0 ", "t_end = 0.05 "))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", str(p), "--dp", "0.01",
                        "--out", str(out), "--threads", "2", "--no-progress"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    for f in ("granular_column.h5", "granular_column.xdmf", "granular_column.png", "summary.json"):
        assert (out / f).stat().st_size > 0, f
    run = read_run(out / "granular_column.h5")
    from taichi_sph.render.video import probe_mp4
    n, size = probe_mp4(tmp_path / "granular_column.mp4")
    assert n == run.n_frames
    assert run.attrs["n_steps"] > 0 and run.attrs["dp"] == 0.01
    sm = json.loads((out / "summary.json").read_text())
    assert sm["analysis"] == "collapse" and sm["n_material"] == 20 * 10
    assert 0.2 <= sm["runout_m"] < 0.6 and 0.0 < sm["final_height_m"] <= 0.1 + 0.005
    assert sm["pe_drop_j_m"] > 0


@pytest.mark.slow
def test_given_a_signal_mid_collapse_then_it_stops_cleanly_and_resumes_bitwise(
        tmp_path, monkeypatch, ti64):
    """The collapse asked to stop at step 300 (dp 1 cm, 0.1 s): the file reads with n_steps,
    the stopped attribute and the frame where it stopped, no summary of half a run; resumed
    from its checkpoint it ends bitwise as the uninterrupted run."""
    import signal
    from taichi_sph import runner
    from taichi_sph.config import RunOptions
    from taichi_sph.io import read_run
    from taichi_sph.scenes import model_2d
    calls = {"n": 0}

    def fake():
        calls["n"] += 1
        return signal.SIGINT if calls["n"] > 299 else None
    monkeypatch.setattr(runner, "stop_requested", fake)
    m = dataclasses.replace(mdl.load(COLUMN), dp=0.01, t_end=0.1)
    out = tmp_path / "out"
    res = model_2d.run(m, RunOptions(out=str(out), progress=False))
    assert res["stopped"] == dict(signal=signal.SIGINT, step=300, t=300 * res["dt"])
    run = read_run(out / "granular_column.h5")
    assert run.attrs["n_steps"] == 300 and run.attrs["stopped"].startswith("SIGINT at t = ")
    assert run.frames["t"][-1] == pytest.approx(300 * res["dt"])
    assert not (out / "summary.json").exists() and not (out / "granular_column.png").exists()
    monkeypatch.undo()
    full = model_2d.run(m, RunOptions(out=str(tmp_path / "full"), progress=False), render=False)
    r = model_2d.run(m, RunOptions(out=str(out), progress=False), render=False,
                     resume=out / "granular_column.h5")        # resumed: the whole run's
    assert r["stopped"] is None
    a, c = read_run(tmp_path / "full" / "granular_column.h5"), read_run(out / "granular_column.h5")
    assert c.attrs["n_steps"] == a.attrs["n_steps"] and c.n_frames == a.n_frames
    for f in a.frame_fields:
        assert np.array_equal(a.frames[f], c.frames[f]), f
    assert np.array_equal(a.probes["front"]["v"], c.probes["front"]["v"])
    assert r["summary"]["runout_m"] == full["summary"]["runout_m"]
