"""Every scene accepts ``--config FILE.toml``: the file's fields reach the config, flags given
on the command line override it, bad files fail with one clear line. Nothing is simulated:
each scene's ``run`` is replaced by one that hands back the config it was given."""
import dataclasses
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from taichi_sph.config import RunOptions, SlopeConfig
from taichi_sph.errors import ConfigError
from taichi_sph.runner import given_dests

ROOT = Path(__file__).resolve().parents[1]

#: scene -> (config class path, a field without a flag of its name or with one, its value)
SCENES = {
    "wave_bar_1d": ("taichi_sph.config:WaveBarConfig", {"youngs_modulus": 200.0, "sigma0": 2.5}),
    "soil_column_1d": ("taichi_sph.config:SoilColumnConfig",
                       {"viscosity_alpha": 0.07, "cfl": 0.4}),
    "ground_2d": ("taichi_sph.config:Ground2DConfig", {"width": 30.0, "hyper_alpha": 0.01}),
    "slope_collapse": ("taichi_sph.config:SlopeConfig", {"toe_x": 12.0, "face_angle": 45.0}),
    "granular_collapse": ("taichi_sph.config:GranularCollapseConfig",
                          {"floor_rows": 4, "png": False}),
}


class _Ran(Exception):
    pass


def merged(monkeypatch, scene, *argv):
    """(cfg, opts) the scene's _main would run with."""
    mod = importlib.import_module(f"taichi_sph.scenes.{scene}")

    def fake_run(cfg, opts, *a, **k):
        raise _Ran(cfg, opts)

    monkeypatch.setattr(mod, "run", fake_run)
    with pytest.raises(_Ran) as e:
        mod._main([str(x) for x in argv])
    return e.value.args


def toml(path, text):
    path.write_text(text)
    return path


def slope(tmp_path, monkeypatch, text, *argv):
    return merged(monkeypatch, "slope_collapse", "--config", toml(tmp_path / "s.toml", text), *argv)


def test_file_values_reach_the_config(tmp_path, monkeypatch):
    cfg, opts = slope(tmp_path, monkeypatch,
                      'cohesion = 50000\nphi = 25.0\nfield = "velocity"\njaumann = false\n'
                      '[run]\nthreads = 3\nprogress = false\n')
    assert cfg.cohesion == 50000.0 and isinstance(cfg.cohesion, float)
    assert (cfg.phi, cfg.field, cfg.jaumann) == (25.0, "velocity", False)
    assert (opts.threads, opts.progress, opts.precision) == (3, False, "f32")
    assert cfg.dp == SlopeConfig().dp


def test_a_flag_overrides_the_file_and_the_rest_comes_from_it(tmp_path, monkeypatch):
    cfg, opts = slope(tmp_path, monkeypatch, "cohesion = 50000\nphi = 25\nviscosity_alpha = 0.3\n"
                      "render = true\n[run]\nthreads = 3\n",
                      "--phi", "30", "--viscosity", "0.2", "--no-render", "--threads", "1")
    assert (cfg.cohesion, cfg.phi, cfg.viscosity_alpha, cfg.render) == (50000.0, 30.0, 0.2, False)
    assert opts.threads == 1
    # a flag given with its default value still wins over the file
    cfg, _ = slope(tmp_path, monkeypatch, "phi = 25\n", "--phi", str(SlopeConfig().phi))
    assert cfg.phi == SlopeConfig().phi


def test_fields_without_a_flag_work(tmp_path, monkeypatch):
    cfg, _ = slope(tmp_path, monkeypatch, "toe_x = 12.0\nface_angle = 45\nlength = 50\n")
    assert (cfg.toe_x, cfg.face_angle, cfg.length) == (12.0, 45.0, 50.0)


def test_relative_motion_path_is_taken_from_the_file_folder(tmp_path, monkeypatch):
    sub = tmp_path / "cfgs"
    sub.mkdir()
    f = toml(sub / "s.toml", 'motion = "rec.AT2"\n[run]\nout = "runs/a"\n')
    cfg, opts = merged(monkeypatch, "slope_collapse", "--config", f)
    assert Path(cfg.motion) == sub / "rec.AT2" and Path(opts.out) == sub / "runs" / "a"
    absolute = tmp_path / "abs.AT2"
    cfg, _ = slope(tmp_path, monkeypatch, f'motion = "{absolute.as_posix()}"\n')
    assert Path(cfg.motion) == absolute
    cfg, _ = slope(tmp_path, monkeypatch, 'motion = "rec.AT2"\n', "--motion", "cli.AT2")
    assert cfg.motion == "cli.AT2"          # a flag's path stays relative to the working folder


def fails(tmp_path, monkeypatch, text, *needles):
    with pytest.raises(ConfigError) as e:
        slope(tmp_path, monkeypatch, text)
    msg = str(e.value)
    for n in needles:
        assert n in msg, msg
    return msg


def test_unknown_key_suggests_the_closest(tmp_path, monkeypatch):
    fails(tmp_path, monkeypatch, "cohesoin = 1\n", "s.toml", "unknown key 'cohesoin'",
          "(did you mean 'cohesion'?)")
    fails(tmp_path, monkeypatch, "[run]\nthread = 2\n", "[run]", "did you mean 'threads'?")
    fails(tmp_path, monkeypatch, "threads = 2\n", "run option", "[run]")


def test_wrong_type_and_out_of_range_name_the_key_and_file(tmp_path, monkeypatch):
    fails(tmp_path, monkeypatch, 'dp = "fine"\n', "s.toml", "dp", "'fine'")
    fails(tmp_path, monkeypatch, "rebuild_every = 1.5\n", "rebuild_every")
    fails(tmp_path, monkeypatch, "jaumann = 1\n", "jaumann", "true or false")
    fails(tmp_path, monkeypatch, "nu = 0.7\n", "s.toml: nu must be in")
    fails(tmp_path, monkeypatch, "toe_x = 44\n", "s.toml: the crest")
    fails(tmp_path, monkeypatch, '[run]\narch = "tpu"\n', "s.toml: arch")
    fails(tmp_path, monkeypatch, "run = 3\n", "run must be a table")


def test_an_error_from_the_flags_does_not_blame_the_file(tmp_path, monkeypatch):
    with pytest.raises(ConfigError) as e:
        slope(tmp_path, monkeypatch, "phi = 25\n", "--cfl", "2")
    assert "s.toml" not in str(e.value) and "cfl" in str(e.value)


def test_bad_toml_names_the_line_and_missing_file(tmp_path, monkeypatch):
    fails(tmp_path, monkeypatch, "phi = 20\ncohesion 5\n", "s.toml", "not valid TOML", "line 2")
    with pytest.raises(ConfigError, match="cannot read the config file"):
        merged(monkeypatch, "slope_collapse", "--config", tmp_path / "nope.toml")


def test_given_dests_sees_only_explicit_flags():
    mod = importlib.import_module("taichi_sph.scenes.slope_collapse")
    p = mod.parser()
    assert given_dests(p, ["--phi", "20", "--no-render", "--threads", "2"]) == \
        {"phi", "render", "threads"}
    assert p.parse_args([]).phi == SlopeConfig().phi          # the defaults are put back


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_every_scene_accepts_config(scene, tmp_path, monkeypatch, capsys):
    clspath, values = SCENES[scene]
    modname, clsname = clspath.split(":")
    cls = getattr(importlib.import_module(modname), clsname)
    lines = [f"{k} = " + (str(v).lower() if isinstance(v, bool) else repr(v)) for k, v in values.items()]
    f = toml(tmp_path / "c.toml", "\n".join(lines) + '\n[run]\nprecision = "f32"\n')
    cfg, opts = merged(monkeypatch, scene, "--config", f)
    assert isinstance(cfg, cls) and isinstance(opts, RunOptions)
    for k, v in values.items():
        assert getattr(cfg, k) == v, k
    assert opts.precision == "f32"
    # without a file nothing changes: the config is the one the flags alone give
    cfg0, _ = merged(monkeypatch, scene)
    names = {fl.name for fl in dataclasses.fields(cls)}
    assert {k for k in names if getattr(cfg0, k) != getattr(cfg, k)} <= set(values)
    mod = importlib.import_module(f"taichi_sph.scenes.{scene}")
    assert "--config" in mod.parser().format_help()


def test_the_cli_fails_on_a_bad_file_in_one_line(tmp_path):
    bad = toml(tmp_path / "bad.toml", "cohesoin = 5\n")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(ROOT / "scenes" / "slope_collapse.py"),
                        "--config", str(bad), "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "bad.toml" in lines[0] and "did you mean 'cohesion'?" in lines[0]
    assert not out.exists()


def test_the_cli_names_the_toml_line(tmp_path):
    bad = toml(tmp_path / "bad.toml", "dp = 0.2\n\nphi = = 3\n")
    r = subprocess.run([sys.executable, str(ROOT / "scenes" / "granular_collapse.py"),
                        "--config", str(bad)], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "line 3" in lines[0], r.stderr
