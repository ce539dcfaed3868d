"""The one driver (taichi_sph.driver): every scene is a Scene it runs; what it writes for a run
that ends, for one a signal stopped, and what it refuses."""
import json

import numpy as np
import pytest

from taichi_sph.config import RunOptions
from taichi_sph.driver import Scene, drive
from taichi_sph.io import read_run


class Toy:
    """A scene without a solver: three frames of two particles moving at 1 m/s."""

    scene = name = "toy"
    dim = 2
    method, dp, kh = "cspm", 0.5, 2.5
    n_particles = 2
    frame_fields = {"displacement": ((2,), np.float64)}
    static = {"material": np.array([0, 1], np.int32)}

    def __init__(self, restart=True, stop=False):
        self.restart, self.stop, self.calls = restart, stop, []

    def record(self, opts):
        return {"scene": {"dp": self.dp}, "run": opts.to_dict()}

    def start_attrs(self):
        return {"known_before": 1.5}

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        self.calls.append("simulate")
        x0 = np.array([[0.0, 0.0], [0.5, 0.0]])
        v = np.tile([1.0, 0.0], (2, 1))
        ts = [0.0, 0.1] if self.stop else [0.0, 0.1, 0.2]
        for t in ts:
            writer.write_frame(t, x=x0 + v * t, v=v, displacement=v * t)
        t = np.array(ts)
        return dict(probes={"p": dict(t=t, v=np.stack([t, 0 * t], 1), x=[0.0, 0.0])},
                    n_steps=len(ts) - 1, dt=0.1, wall_s=0.01, compile_s=0.5, n_particles=2,
                    moved=np.float64(0.2),
                    stopped=dict(signal=15, step=1, t=0.1) if self.stop else None)

    def run_attrs(self, res):
        self.calls.append("run_attrs")
        return {"moved_m": float(res["moved"])}

    def finish(self, res, out):
        self.calls.append("finish")
        res["png"] = None

    def summary(self, res):
        self.calls.append("summary")
        return {"moved_m": res["moved"], "n_steps": np.int64(res["n_steps"])}


def test_given_every_scene_when_checked_then_each_is_a_scene_the_driver_runs():
    from taichi_sph.scenes import (granular_collapse, ground_2d, model_2d, slope_collapse,
                                   soil_column_1d, wave_bar_1d)
    for cls in (slope_collapse.SlopeRun, ground_2d.GroundRun, granular_collapse.CollapseRun,
                soil_column_1d.ColumnRun, wave_bar_1d.WaveBarRun,
                model_2d._ground_run_class(), model_2d._collapse_run_class()):
        for member in ("record", "start_attrs", "simulate", "run_attrs", "finish", "summary"):
            assert callable(getattr(cls, member)), (cls.__name__, member)
        for attr in ("dim", "restart"):
            assert hasattr(cls, attr), (cls.__name__, attr)
    assert isinstance(Toy(), Scene)


def test_given_a_run_that_ends_when_driven_then_file_probes_attrs_and_summary_are_written(ti64, tmp_path):
    toy = Toy()
    res = drive(toy, RunOptions(out=str(tmp_path), progress=False, precision="f64"))
    assert toy.calls == ["simulate", "run_attrs", "finish", "summary"]
    run = read_run(res["path"])
    assert run.n_frames == 3
    np.testing.assert_array_equal(run.frames["t"], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(run.frames["displacement"][-1][:, 0], [0.2, 0.2])
    a = run.attrs
    assert (a["scene"], a["n_steps"], a["dt"], a["compile_time_s"]) == ("toy", 2, 0.1, 0.5)
    assert a["known_before"] == 1.5 and a["moved_m"] == pytest.approx(0.2)
    assert a["stopped"] == "" and a["resumed_from"] == ""
    assert a["config"]["scene"] == {"dp": 0.5}
    np.testing.assert_array_equal(run.probes["p"]["t"], [0.0, 0.1, 0.2])
    sm = json.loads((tmp_path / "summary.json").read_text())
    assert sm == {"moved_m": 0.2, "n_steps": 2}          # NumPy scalars written as numbers
    assert res["summary_path"] == tmp_path / "summary.json" and res["total_s"] > 0


def test_given_a_run_a_signal_stopped_when_driven_then_it_says_where_and_writes_no_summary(ti64, tmp_path):
    toy = Toy(stop=True)
    res = drive(toy, RunOptions(out=str(tmp_path), progress=False, precision="f64"))
    assert "summary" not in toy.calls and res["summary"] is None and res["summary_path"] is None
    assert not (tmp_path / "summary.json").exists()
    run = read_run(res["path"])
    assert run.n_frames == 2
    assert run.attrs["stopped"] == "SIGTERM at t = 0.1 s"


def test_given_a_scene_without_restart_when_asked_to_resume_then_it_is_refused(ti64, tmp_path):
    toy = Toy(restart=False)
    with pytest.raises(ValueError, match="does not checkpoint"):
        drive(toy, RunOptions(out=str(tmp_path), progress=False), checkpoint_every=1.0)
    assert toy.calls == [] and not (tmp_path / "toy.h5").exists()


def test_given_a_scene_without_restart_when_driven_then_no_restart_attrs_are_written(ti64, tmp_path):
    toy = Toy(restart=False)
    res = drive(toy, RunOptions(out=str(tmp_path), progress=False, precision="f64"))
    a = read_run(res["path"]).attrs
    assert "stopped" not in a and "resumed_from" not in a and a["n_steps"] == 2
