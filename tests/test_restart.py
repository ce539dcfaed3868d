"""Checkpoints, resume and stopping on a signal (slope scene and model files): a resumed run
ends bitwise equal to the uninterrupted one; a stopped run leaves a readable file with true
attributes and the probes so far."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_sph import runner
from taichi_sph.config import RunOptions, SlopeConfig
from taichi_sph.io import read_run

ROOT = Path(__file__).resolve().parents[1]

# dp 1 m, 0.2 s of settling, 1.5 s of shaking; k_y given (no limit-equilibrium search)
CFG = SlopeConfig(dp=1.0, t_settle=0.2, t_end=1.5, render=False, ky_g=0.5)


def _stop_after(monkeypatch, n_calls, signum=signal.SIGTERM):
    calls = {"n": 0}

    def fake():
        calls["n"] += 1
        return signum if calls["n"] > n_calls else None
    monkeypatch.setattr(runner, "stop_requested", fake)


def _same_run(a, b):
    assert a.n_frames == b.n_frames > 2
    assert np.array_equal(a.frames["t"], b.frames["t"])
    for f in a.frame_fields:
        assert np.array_equal(a.frames[f], b.frames[f]), f
    for p in a.probes:
        for k in ("t", "v", "a"):
            assert np.array_equal(a.probes[p][k], b.probes[p][k]), (p, k)


@pytest.mark.slow
@pytest.mark.parametrize("stop_at", [300, 1500])     # in the settling, in the shaking
def test_given_a_run_stopped_then_resumed_then_it_ends_bitwise_as_the_uninterrupted_one(
        tmp_path, monkeypatch, ti64, stop_at):
    from taichi_sph.scenes import slope_collapse as sc
    a = sc.run(CFG, RunOptions(out=str(tmp_path / "a"), progress=False))
    assert a["stopped"] is None
    _stop_after(monkeypatch, stop_at)
    b = sc.run(CFG, RunOptions(out=str(tmp_path / "b"), progress=False))
    assert b["stopped"]["signal"] == signal.SIGTERM and b["stopped"]["step"] == stop_at + 1
    h5 = tmp_path / "b" / "slope_collapse.h5"
    stopped = read_run(h5)                              # readable, with true attributes
    assert stopped.attrs["n_steps"] == stop_at + 1 and stopped.attrs["dt"] == a["dt"]
    assert stopped.attrs["stopped"].startswith("SIGTERM at t = ")
    assert stopped.n_frames >= (1 if stop_at > 400 else 0)
    if stopped.n_frames:
        assert np.array_equal(stopped.frames["x"][0], read_run(tmp_path / "a" / "slope_collapse.h5").frames["x"][0])
    monkeypatch.undo()
    c = sc.run(CFG, RunOptions(out=str(tmp_path / "b"), progress=False), resume=h5)
    assert c["stopped"] is None
    _same_run(read_run(tmp_path / "a" / "slope_collapse.h5"), read_run(h5))
    for k in ("x", "v", "stress", "plastic_strain", "displacement", "boundary"):
        assert np.array_equal(a["final"][k], c["final"][k]), k
    assert not (tmp_path / "b" / "slope_collapse.h5.interrupted").exists()
    assert read_run(h5).attrs["resumed_from"] == str(h5)


@pytest.mark.slow
def test_given_periodic_checkpoints_then_a_resume_from_the_last_one_ends_bitwise(tmp_path, ti64):
    """As after a SIGKILL: the run's file holds frames past its last periodic checkpoint;
    resumed from that checkpoint, the run recomputes them and ends bitwise the same."""
    import shutil
    from taichi_sph.io import checkpoint
    from taichi_sph.scenes import slope_collapse as sc
    a = sc.run(CFG, RunOptions(out=str(tmp_path / "a"), progress=False), checkpoint_every=0.5)
    h5 = tmp_path / "a" / "slope_collapse.h5"
    arrays, scalars, meta = checkpoint.read(h5)
    assert 0 < meta["loop"]["g"] <= a["n_steps"]
    assert "solver.sigma" in arrays and any(k.startswith("grid.") for k in arrays)
    assert scalars["solver.step_count"] >= 0
    shutil.copy(h5, tmp_path / "whole.h5")
    c = sc.run(CFG, RunOptions(out=str(tmp_path / "a"), progress=False), resume=h5)
    _same_run(read_run(tmp_path / "whole.h5"), read_run(h5))
    for k in ("x", "v", "stress", "plastic_strain", "displacement"):
        assert np.array_equal(a["final"][k], c["final"][k]), k


@pytest.mark.slow
def test_given_a_resume_file_without_a_checkpoint_then_the_error_says_so(tmp_path, ti64, capsys):
    from taichi_sph.scenes import slope_collapse as sc
    sc.run(CFG, RunOptions(out=str(tmp_path / "a"), progress=False))
    rc = sc.main(["--resume", str(tmp_path / "a" / "slope_collapse.h5"), "--out",
                  str(tmp_path / "c"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no checkpoint in this run file" in err[0], err


@pytest.mark.slow
@pytest.mark.parametrize("signum,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_given_a_signal_to_the_command_then_it_stops_cleanly_and_resumes_bitwise(
        tmp_path, signum, code):
    """The command line end to end: a run signalled mid-shaking exits 128 + signal with one
    line saying where and how to resume, the file reads with its frames and probes so far, and
    the resumed run's file equals the uninterrupted run's."""
    args = ["--dp", "1", "--t-settle", "0.2", "--t-end", "3", "--no-render", "--no-progress",
            "--precision", "f64", "--threads", "2", "--ky", "0.5"]
    cmd = [sys.executable, "-m", "taichi_sph.cli", "run", "slope_collapse"]
    subprocess.run(cmd + args + ["--out", str(tmp_path / "a")], check=True, cwd=ROOT,
                   capture_output=True, timeout=600)
    h5 = tmp_path / "b" / "slope_collapse.h5"
    p = subprocess.Popen(cmd + args + ["--out", str(tmp_path / "b")], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import h5py
    t0 = time.time()
    while time.time() - t0 < 300:                      # wait for the shaking's frames
        try:
            with h5py.File(h5, "r", locking=False) as f:   # read it while it is written
                if len(f["frames/t"]) >= 3:
                    break
        except (OSError, KeyError):
            pass
        time.sleep(0.2)
    assert p.poll() is None, "the run ended before it could be stopped"
    p.send_signal(signum)
    out, err = p.communicate(timeout=300)
    assert p.returncode == code, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("[Taichi]")]
    assert len(lines) == 1 and lines[0].startswith(f"stopped by {signal.Signals(signum).name}")
    assert "--resume" in lines[0]
    run = read_run(h5)
    assert run.attrs["n_steps"] > 0 and run.n_frames >= 3
    assert len(run.probes["crest"]["t"]) > 0
    r = subprocess.run(cmd + ["--resume", str(h5), "--out", str(tmp_path / "b"), "--no-progress",
                              "--threads", "2", "--precision", "f64"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    _same_run(read_run(tmp_path / "a" / "slope_collapse.h5"), read_run(h5))


@pytest.mark.slow
@pytest.mark.parametrize("site", ["rigid", "compliant+free-field"])
def test_given_a_model_run_stopped_then_resumed_then_it_ends_bitwise(tmp_path, monkeypatch, ti64,
                                                                     site):
    """Stopped in the shaking (step 900 at dp 1 m); with a compliant base and free-field
    sides their columns' state is in the checkpoint too."""
    import dataclasses
    from taichi_sph import model as mdl
    from taichi_sph.scenes import model_2d
    m = dataclasses.replace(mdl.load(ROOT / "models" / "cut_slope.toml"), dp=1.0)
    if site != "rigid":
        m = dataclasses.replace(m, base="compliant", base_vs=760.0, base_density=2300.0,
                                base_input="outcrop", sides="free-field")
    over = dict(t_settle=0.2, t_end=1.0, render=False)
    a = model_2d.run(m, RunOptions(out=str(tmp_path / "a"), progress=False), **over)
    _stop_after(monkeypatch, 900)
    b = model_2d.run(m, RunOptions(out=str(tmp_path / "b"), progress=False), **over)
    assert b["stopped"] is not None
    monkeypatch.undo()
    h5 = tmp_path / "b" / "cut_slope.h5"
    model_2d.run(m, RunOptions(out=str(tmp_path / "b"), progress=False), resume=h5, **over)
    _same_run(read_run(tmp_path / "a" / "cut_slope.h5"), read_run(h5))
    assert os.path.exists(tmp_path / "b" / "summary.json")


def test_given_a_checkpoint_entry_the_solver_lacks_then_restoring_it_is_refused_naming_it():
    """A checkpoint's state goes back only into state the objects have: an entry they lack
    (written by code whose parts kept it elsewhere) is an error naming it, not an attribute set
    beside the real one; an attribute that exists but is None (the particle order before any
    sort) is restored."""
    import types

    from taichi_sph.errors import TaichiSPHError
    from taichi_sph.io.checkpoint import scatter
    objs = {"solver": types.SimpleNamespace(t=0.0), "cells": types.SimpleNamespace(order=None)}
    scatter(objs, {"cells.order": np.arange(3)}, {"solver.t": 1.5})
    assert list(objs["cells"].order) == [0, 1, 2] and objs["solver"].t == 1.5
    with pytest.raises(TaichiSPHError, match="'solver.P' is no part of this solver's state"):
        scatter(objs, {"solver.P": np.zeros((3, 2, 2))}, {})
    with pytest.raises(TaichiSPHError, match="'solver._need_bin' is no part"):
        scatter(objs, {}, {"solver._need_bin": True})


def test_given_a_soil_column_stopped_then_resumed_then_it_ends_bitwise(tmp_path, monkeypatch,
                                                                       ti64):
    """The 1D column checks for a signal between its launches (a tenth of the run each):
    stopped after three, it keeps a checkpoint and a readable file; resumed, its frames and
    probes equal the uninterrupted run's to the bit, the FEM's eta with them."""
    from taichi_sph.config import SoilColumnConfig
    from taichi_sph.io.checkpoint import read as read_checkpoint
    from taichi_sph.scenes import soil_column_1d as col
    cfg = SoilColumnConfig(dp=0.5, t_end=12.0)
    a = col.run(cfg, RunOptions(out=str(tmp_path / "a"), progress=False))
    assert a["stopped"] is None
    _stop_after(monkeypatch, 3)
    b = col.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False))
    monkeypatch.undo()
    h5 = tmp_path / "b" / "soil_column_1d.h5"
    assert b["stopped"]["signal"] == signal.SIGTERM and 0 < b["stopped"]["step"] < a["n_steps"]
    stopped = read_run(h5)
    assert stopped.attrs["n_steps"] == b["stopped"]["step"]
    assert stopped.attrs["stopped"].startswith("SIGTERM at t = ")
    assert read_checkpoint(h5)[2]["loop"]["step"] == b["stopped"]["step"]
    assert not (tmp_path / "b" / "summary.json").exists() and b["png"] is None
    c = col.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False), resume=h5)
    assert c["stopped"] is None and c["n_steps"] == a["n_steps"]
    _same_run(read_run(tmp_path / "a" / "soil_column_1d.h5"), read_run(h5))
    assert c["eta"] == a["eta"]


def test_given_a_wave_bar_stopped_then_resumed_then_it_ends_bitwise(tmp_path, monkeypatch, ti64):
    """The bar checks for a signal between its launches (a fiftieth of the run each, and up to
    each frame): stopped, it keeps a checkpoint; resumed, frames and probes equal the
    uninterrupted run's to the bit, and the plot has every frame."""
    from taichi_sph.config import WaveBarConfig
    from taichi_sph.scenes import wave_bar_1d as bar
    t_end = WaveBarConfig().t_end
    cfg = WaveBarConfig(frame_times=tuple(float(t) for t in np.linspace(0.0, t_end, 5)))
    a = bar.run(cfg, RunOptions(out=str(tmp_path / "a"), progress=False))
    _stop_after(monkeypatch, 20)
    b = bar.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False))
    monkeypatch.undo()
    h5 = tmp_path / "b" / "wave_bar_1d.h5"
    assert b["stopped"]["signal"] == signal.SIGTERM and 0 < b["stopped"]["step"] < a["n_steps"]
    assert read_run(h5).attrs["n_steps"] == b["stopped"]["step"] and b["png"] is None
    c = bar.run(cfg, RunOptions(out=str(tmp_path / "b"), progress=False), resume=h5)
    assert c["stopped"] is None and c["n_steps"] == a["n_steps"]
    _same_run(read_run(tmp_path / "a" / "wave_bar_1d.h5"), read_run(h5))
    assert len(c["frames"]["t"]) == len(a["frames"]["t"]) and c["png"].exists()
