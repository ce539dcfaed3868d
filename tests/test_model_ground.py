"""Fixed-particle model files (``[model] particles = "fixed"``): a level ground of horizontal
layers run on the 2D ground's solver. The paper's Case 3 and a layered ground on rock as model
files against the scene, the configuration they map to, and the files refused."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from taichi_sph import model as mdl
from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"

GROUND = """
[model]
name = "level"
dp = 1.0
particles = "fixed"

[[material]]
name = "soil"
density = 1900.0
vs = 150.0
nu = 0.35
cohesion = 40e3
phi = 30.0

[[region]]
name = "soil"
material = "soil"
polygon = [[2.0, 1.0], [14.0, 1.0], [14.0, 9.0], [2.0, 9.0]]

[motion]
pga = 0.3
t_end = 0.5

[output]
[[output.probe]]
name = "surface"
x = 8.0
y = 9.0
"""


def _write(tmp_path, text, name="g.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_given_case3_as_a_model_file_then_it_maps_to_the_scenes_default_configuration():
    from taichi_sph.config import Ground2DConfig
    gc = mdl.ground_config(mdl.load(MODELS / "ground_case3.toml"))
    assert gc["cfg"] == Ground2DConfig()
    assert gc["profile"] is None and gc["origin"] == (0.0, 0.0)
    assert gc["probes"] == {"B": (10.0, 10.0)}


def test_given_layers_on_rock_as_a_model_file_then_the_profile_is_the_shipped_one():
    from taichi_sph.soil_profile import load_profile
    gc = mdl.ground_config(mdl.load(MODELS / "ground_two_layers_on_rock.toml"))
    ref = load_profile(MODELS / "profiles" / "two_layers_on_rock.toml")
    pr = gc["profile"]
    assert [(ly.thickness, ly.vs, ly.density, ly.poisson) for ly in pr.layers] == \
        [(ly.thickness, ly.vs, ly.density, ly.poisson) for ly in ref.layers]
    assert (pr.base.type, pr.base.vs, pr.base.density, pr.base.poisson) == \
        (ref.base.type, ref.base.vs, ref.base.density, ref.base.poisson)
    c = gc["cfg"]
    assert (c.input, c.material, c.damping, c.boundary, c.height) == \
        ("outcrop", "elastic", 0.0, "mirror", 20.0)


def test_given_a_ground_off_the_origin_then_the_lattice_and_probes_are_shifted_back(tmp_path):
    gc = mdl.ground_config(mdl.load(_write(tmp_path, GROUND)))
    c = gc["cfg"]
    assert (c.width, c.height, c.vs, c.nu, c.cohesion, c.phi, c.pga, c.t_end) == \
        (12.0, 8.0, 150.0, 0.35, 40e3, 30.0, 0.3, 0.5)
    assert gc["origin"] == (2.0, 1.0) and gc["probes"] == {"surface": (6.0, 8.0)}
    assert (c.boundary, c.sides) == ("mirror", "roller")       # mirror by default


def test_given_fixed_particles_then_the_sides_map_to_the_grounds_boundaries(tmp_path):
    for side, want in (("roller", ("paper", "roller")), ("free-field", ("paper", "free-field"))):
        p = _write(tmp_path, GROUND.replace("[motion]", f'[sides]\ntype = "{side}"\n\n[motion]'))
        c = mdl.ground_config(mdl.load(p))["cfg"]
        assert (c.boundary, c.sides) == want


BAD = [
    ("not a layer", "[[2.0, 1.0], [14.0, 1.0], [14.0, 9.0], [2.0, 9.0]]",
     "[[2.0, 1.0], [14.0, 1.0], [14.0, 9.0], [2.0, 9.0]]\n\n[[region]]\nname = \"mound\"\n"
     "material = \"soil\"\npolygon = [[4.0, 9.0], [8.0, 9.0], [6.0, 11.0]]",
     r"needs the regions to fill a rectangle"),
    ("a layer not across", "[[2.0, 1.0], [14.0, 1.0], [14.0, 9.0], [2.0, 9.0]]",
     "[[2.0, 1.0], [8.0, 1.0], [8.0, 9.0], [2.0, 9.0]]\n\n[[region]]\nname = \"right\"\n"
     "material = \"soil\"\npolygon = [[8.0, 1.0], [14.0, 1.0], [14.0, 9.0], [8.0, 9.0]]",
     r"region 'soil': with particles = 'fixed' every region is a horizontal layer"),
    ("dp does not divide", "dp = 1.0", "dp = 0.7", r"\[model\]\.dp: .* must divide the ground's width"),
    ("settle", "[motion]", "[analysis]\nsettle = 1.0\n\n[motion]",
     r"\[analysis\]\.settle: not used with particles = 'fixed'"),
    ("softening", "phi = 30.0", "phi = 30.0\nsoftening = \"paper\"\ncohesion_residual = 10e3",
     r"material 'soil'\.softening: with particles = 'fixed'"),
    ("psi", "phi = 30.0", "phi = 30.0\npsi = 5.0", r"material 'soil'\.psi: .* associated"),
    ("slope numerics", "[motion]", "[numerics]\ncapture_eps = 0.5\n\n[motion]",
     r"\[numerics\]: unknown key 'capture_eps'"),
    ("ground numerics bad", "[motion]", "[numerics]\nmomentum = \"sideways\"\n\n[motion]",
     r"\[numerics\]/\[analysis\]: .*momentum"),
    ("unknown particles", 'particles = "fixed"', 'particles = "frozen"',
     r"\[model\]\.particles: must be one of 'lagrangian', 'fixed'"),
    ("mixed models", "[[region]]", "[[material]]\nname = \"rock\"\nmodel = \"elastic\"\n"
     "density = 2200.0\nvs = 500.0\n\n[[region]]\nname = \"rock\"\nmaterial = \"rock\"\n"
     "polygon = [[2.0, -1.0], [14.0, -1.0], [14.0, 1.0], [2.0, 1.0]]\n\n[[region]]",
     r"all elastic or all Mohr-Coulomb"),
]


@pytest.mark.parametrize("what,old,new,msg", BAD, ids=[b[0] for b in BAD])
def test_given_a_bad_fixed_particle_model_then_load_names_the_key_or_region(tmp_path, what, old,
                                                                          new, msg):
    assert old in GROUND
    with pytest.raises(ConfigError, match=msg):
        mdl.load(_write(tmp_path, GROUND.replace(old, new, 1)))


def test_given_mirror_sides_on_a_lagrangian_section_then_the_model_is_refused(tmp_path):
    p = _write(tmp_path, GROUND.replace('particles = "fixed"', "").replace(
        "[motion]", '[sides]\ntype = "mirror"\n\n[motion]'))
    with pytest.raises(ConfigError, match=r"\[sides\]\.type: 'mirror' .* needs particles = 'fixed'"):
        mdl.load(p)


@pytest.mark.parametrize("cmd", ["fos", "yield-acc"])
def test_given_a_fixed_particle_ground_then_fos_and_yield_acc_refuse_it_in_one_line(tmp_path, cmd,
                                                                                    capsys):
    from taichi_sph import cli
    out = tmp_path / "out"
    assert cli.main([cmd, str(_write(tmp_path, GROUND)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "particles = 'fixed'" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("name", ["ground_case3", "ground_two_layers_on_rock"])
def test_given_a_shipped_ground_then_check_draws_it(tmp_path, name, capsys):
    from taichi_sph import cli
    png = tmp_path / f"{name}.png"
    assert cli.main(["check", str(MODELS / f"{name}.toml"), "--dp", "1.0", "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "ok (" in capsys.readouterr().out


def _scene_and_model(model, scene_cfg, site=None):
    """Both runs' results: the scene's configuration, and the model file's on the same solver."""
    from taichi_sph.config import RunOptions
    from taichi_sph.scenes import ground_2d as g2
    from taichi_sph.scenes import model_2d
    opts = RunOptions(progress=False)
    a = g2.simulate(scene_cfg, opts, site=site)
    cfg, site_m, origin, probes = model_2d.ground_site(model)
    b = g2.simulate(cfg, opts, motion=model_2d.ground_motion(model, cfg), site=site_m,
                    probes=probes, origin=origin)
    return a, b


def _same(a, b):
    assert a["n_steps"] == b["n_steps"] > 0 and a["dt"] == b["dt"]
    for (ta, fa), (tb, fb) in zip(a["frames"], b["frames"]):
        assert ta == tb
        for k in fa:
            assert np.array_equal(fa[k], fb[k]), k
    for k in ("t", "v", "a"):
        assert np.array_equal(a["probes"]["B"][k], b["probes"]["B"][k]), k


def test_given_case3_as_a_model_file_then_a_short_run_is_the_scenes_bit_for_bit(ti64):
    """dp 1 m, 1.5 s of the record, f64: every frame and Point B's record equal."""
    from taichi_sph.config import Ground2DConfig
    m = dataclasses.replace(mdl.load(MODELS / "ground_case3.toml"), dp=1.0, t_end=1.5)
    a, b = _scene_and_model(m, Ground2DConfig(dp=1.0, t_end=1.5))
    _same(a, b)
    assert np.abs(a["probes"]["B"]["v"]).max() > 1e-4                 # it was shaken


def test_given_layers_on_rock_as_a_model_file_then_a_short_run_is_the_scenes_bit_for_bit(ti64):
    """The layered profile on its compliant base (outcrop input), dp 1 m, 1.5 s, f64."""
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g2
    prof = str(MODELS / "profiles" / "two_layers_on_rock.toml")
    cfg = Ground2DConfig(dp=1.0, t_end=1.5, profile=prof, input="outcrop", material="elastic",
                         damping=0.0)
    m = dataclasses.replace(mdl.load(MODELS / "ground_two_layers_on_rock.toml"), dp=1.0, t_end=1.5)
    a, b = _scene_and_model(m, cfg, site=g2.load_site(cfg))
    _same(a, b)
    assert np.abs(a["probes"]["B"]["v"]).max() > 1e-4


def test_given_a_fixed_particle_model_then_run_writes_hdf5_xdmf_plot_and_summary(tmp_path):
    """The command line end to end (a ground off the origin, 0.5 s): the frames and probes in
    the model's coordinates, summary.json with each probe's peaks."""
    import subprocess
    import sys
    from taichi_sph.io import read_run
    p = _write(tmp_path, GROUND)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", str(p), "--out", str(out),
                        "--threads", "2", "--no-progress"], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    for f in ("level.h5", "level.xdmf", "level.png", "summary.json"):
        assert (out / f).stat().st_size > 0, f
    assert (tmp_path / "level.mp4").stat().st_size > 10_000           # coloured by plastic strain
    run = read_run(out / "level.h5")
    assert run.attrs["precision"] == "f64" and run.attrs["n_steps"] > 0
    x = run.frames["x"][0]
    assert x[:, 0].min() == 2.0 and x[:, 0].max() == 14.0 and x[:, 1].min() == 1.0
    sm = json.loads((out / "summary.json").read_text())
    s = sm["probes"]["surface"]
    assert (s["x"], s["y"]) == (8.0, 9.0)
    assert sm["particles"] == "fixed" and sm["n_particles"] == 13 * 9
    assert 0.0 < s["peak_v_rel_m_s"] < 1.0 and s["peak_a_abs_m_s2"] > 0.1


def _stop_after(monkeypatch, n_calls, signum):
    from taichi_sph import runner
    calls = {"n": 0}

    def fake():
        calls["n"] += 1
        return signum if calls["n"] > n_calls else None
    monkeypatch.setattr(runner, "stop_requested", fake)


@pytest.mark.slow
def test_given_a_signal_mid_run_then_the_ground_stops_cleanly_and_resumes_bitwise(
        tmp_path, monkeypatch, ti64):
    """The 2D ground (a fixed-particle model's solver) asked to stop at step 500: the file
    reads, its n_steps and stopped attributes are true, the probes end where it stopped, what
    it wrote equals the uninterrupted run's first steps, and resumed from its checkpoint it
    ends bitwise as the uninterrupted run."""
    import signal
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.io import read_run
    from taichi_sph.scenes import ground_2d as g2
    cfg = Ground2DConfig(dp=1.0, t_end=1.5, frame_dt=0.1)
    full = g2.run(cfg, RunOptions(out=str(tmp_path / "a"), progress=False))
    _stop_after(monkeypatch, 500 - 1, signal.SIGTERM)
    res = g2.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False))
    assert res["stopped"]["signal"] == signal.SIGTERM and res["stopped"]["step"] == 500
    from taichi_sph.runner import stopped_line
    assert res["png"] is None and stopped_line(res, "taichi-sph run ground_2d")[1] == 143
    a, b = read_run(tmp_path / "a" / "ground_2d.h5"), read_run(tmp_path / "b" / "ground_2d.h5")
    assert b.attrs["n_steps"] == 500 and b.attrs["stopped"].startswith("SIGTERM at t = ")
    assert b.attrs["dt"] == a.attrs["dt"]
    assert b.frames["t"][-1] == pytest.approx(500 * b.attrs["dt"])       # the state where it stopped
    k = b.n_frames - 1                                  # the frames before it: the full run's
    assert k >= 2 and np.array_equal(a.frames["t"][:k], b.frames["t"][:k])
    assert np.array_equal(a.frames["v"][:k], b.frames["v"][:k])
    n = len(b.probes["B"]["t"])
    assert b.probes["B"]["t"][-1] <= 500 * b.attrs["dt"] + 1e-12
    assert np.array_equal(a.probes["B"]["v"][:n], b.probes["B"]["v"])
    monkeypatch.undo()
    r = g2.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False),
               resume=tmp_path / "b" / "ground_2d.h5")           # resumed: the whole run's
    assert r["stopped"] is None and not (tmp_path / "b" / "ground_2d.h5.interrupted").exists()
    c = read_run(tmp_path / "b" / "ground_2d.h5")
    assert c.attrs["n_steps"] == a.attrs["n_steps"] and c.attrs["resumed_from"]
    assert c.n_frames == a.n_frames and np.array_equal(a.frames["t"], c.frames["t"])
    for f in a.frame_fields:
        assert np.array_equal(a.frames[f], c.frames[f]), f
    for k in ("t", "v", "a"):
        assert np.array_equal(a.probes["B"][k], c.probes["B"][k]), k


@pytest.mark.slow
def test_given_a_signal_to_a_fixed_ground_run_then_it_exits_130_with_one_line_and_resumes(
        tmp_path):
    import signal
    import subprocess
    import sys
    import time
    import h5py
    from taichi_sph.io import read_run
    p = _write(tmp_path, GROUND.replace("t_end = 0.5", "t_end = 20.0"))
    out = tmp_path / "out"
    h5 = out / "level.h5"
    proc = subprocess.Popen([sys.executable, "-m", "taichi_sph.cli", "run", str(p), "--out",
                             str(out), "--threads", "2", "--no-progress"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while time.time() - t0 < 120:                       # wait for a few frames
        try:
            with h5py.File(h5, "r", locking=False) as f:
                if len(f["frames/t"]) >= 3:
                    break
        except (OSError, KeyError):
            pass
        time.sleep(0.2)
    assert proc.poll() is None, "the run ended before it could be stopped"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("[Taichi]")]
    assert len(lines) == 1 and lines[0].startswith("stopped by SIGINT at t = "), err
    run = read_run(h5)
    assert 0 < run.attrs["n_steps"] and run.attrs["stopped"].startswith("SIGINT")
    assert run.frames["t"][-1] == pytest.approx(run.attrs["n_steps"] * run.attrs["dt"])
    assert len(run.probes["surface"]["t"]) > 0 and not (out / "summary.json").exists()
    assert "--resume" in lines[0]
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", str(p), "--out", str(out),
                        "--threads", "2", "--no-progress", "--resume", str(h5)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    done = read_run(h5)
    assert done.attrs["n_steps"] > run.attrs["n_steps"] and done.attrs["stopped"] == ""
    assert (out / "summary.json").exists() and not (out / "level.h5.interrupted").exists()
