"""The one driver of every run: a scene is a declaration (:class:`Scene`) and :func:`drive`
owns its life around the steps.

What the driver does, in order: start the backend (``opts.arch``, ``threads``, ``precision``),
open ``OUT/NAME.h5`` with the contract attributes and the scene's record of its configuration
(``config_json``), carry a resumed run's frames into it, catch SIGTERM/SIGINT for scenes that
stop cleanly, call the scene's :meth:`Scene.simulate` (its stages, frames and checkpoints run
through :func:`taichi_sph.runner.run_steps`, which times the compiling first step apart and
polls the signals; :class:`~taichi_sph.runner.Progress` and
:func:`~taichi_sph.runner.check_finite` are the progress bar and the divergence checks), write
the probes and the run's attributes (steps, dt, wall and compile time, where a signal stopped
it, the file it resumed), close the file, then let the scene draw its plots and video
(:meth:`Scene.finish`) and write ``OUT/summary.json`` from :meth:`Scene.summary` -- only for a
run that reached its end: a stopped run keeps its frames, probes and checkpoint, no summary of
half a run.

A scene's command line is generated from its configuration dataclass
(:func:`taichi_sph.runner.add_field_flags`, :func:`~taichi_sph.runner.config_from_args`), so no
field is restated by hand; its ``_main`` turns the driver's result into lines of text.
"""
from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Scene(Protocol):
    """What a run hands the driver. Attributes:

    ``scene``: the run file's ``scene`` attribute (what ``--resume`` checks); ``name``: the
    output names (``OUT/NAME.h5``); ``dim``, ``method``, ``dp``, ``kh``, ``n_particles``: the
    contract attributes; ``frame_fields``: name -> (shape, dtype) of each frame's fields beside
    ``x`` and ``v``; ``static``: per-particle arrays written once (or None); ``restart``: the
    scene checkpoints, resumes and stops at the end of a step on SIGTERM/SIGINT (else a signal
    interrupts it as Python does, and the file written so far stays readable)."""

    scene: str
    name: str
    dim: int
    method: str
    dp: float
    kh: float
    n_particles: int
    frame_fields: dict
    static: dict | None
    restart: bool

    def record(self, opts) -> dict:
        """The run's configuration as the HDF5's ``config_json`` keeps it."""

    def start_attrs(self) -> dict:
        """Attributes known before the run (beside the contract's)."""

    def simulate(self, writer, opts, checkpoint_every=None, resume=None) -> dict:
        """Build the solver and run its stages, frames streamed to ``writer``. Returns at least
        ``probes`` (name -> dict(t, v[, a, x])), ``n_steps``, ``dt``, ``wall_s``, ``compile_s``,
        ``n_particles`` and ``stopped`` (None, or dict(signal, step, t))."""

    def run_attrs(self, res: dict) -> dict:
        """The scene's own attributes of the ended (or stopped) run, written into the file
        (references compared there go into ``res`` too)."""

    def finish(self, res: dict, out: Path) -> None:
        """Plots and video after the file is closed (``res["stopped"]`` says whether the run
        ended; a scene draws what it can of a stopped run)."""

    def summary(self, res: dict) -> dict | None:
        """The headline numbers of an ended run (``OUT/summary.json``), or None for none."""


class SceneBase:
    """The members a scene may leave out: no attributes beside the contract's before or after
    the run, no plots, no summary.json; a scene class derives from it and writes the rest."""

    static = None

    def start_attrs(self) -> dict:
        return {}

    def run_attrs(self, res: dict) -> dict:
        return {}

    def finish(self, res: dict, out: Path) -> None:
        pass

    def summary(self, res: dict) -> dict | None:
        return None


def stopped_attr(stopped) -> str:
    from .runner import signal_name
    return "" if stopped is None else \
        f"{signal_name(stopped['signal'])} at t = {stopped['t']:.4g} s"


def drive(scene: Scene, opts, *, checkpoint_every: float | None = None, resume=None) -> dict:
    """Run ``scene`` under ``opts`` (:class:`~taichi_sph.config.RunOptions`); ``checkpoint_every``
    [s of wall time] and ``resume`` (a run file with a checkpoint) for scenes with ``restart``.
    Returns the scene's result with ``path`` (the HDF5), ``total_s``, ``summary`` and
    ``summary_path`` (None where no summary was written) added."""
    from . import backend
    from .io import RunWriter
    from .io.checkpoint import Resumed
    from .runner import contract_attrs, stop_on_signals
    if not scene.restart and (checkpoint_every is not None or resume is not None):
        raise ValueError(f"{scene.scene} does not checkpoint or resume")
    t_wall0 = time.perf_counter()
    info = backend.init(opts.arch, opts.threads, opts.precision)
    out = Path(opts.out)
    h5 = out / f"{scene.name}.h5"
    attrs = contract_attrs(scene=scene.scene, method=scene.method, dp=scene.dp, kh=scene.kh,
                           dim=scene.dim, backend=info, n_particles=scene.n_particles,
                           n_steps=0, dt=0.0, wall_time_s=0.0, compile_time_s=0.0,
                           config_json=json.dumps(scene.record(opts), default=str))
    attrs.update(scene.start_attrs())
    resumed = Resumed(resume, h5) if resume is not None else None
    signals = stop_on_signals() if scene.restart else contextlib.nullcontext()
    with signals, RunWriter(h5, scene.scene, attrs, scene.n_particles, scene.dim,
                            frame_fields=scene.frame_fields, static=scene.static) as w:
        if resumed is not None:              # the frames before the checkpoint
            resumed.carry(w, scene.frame_fields)
        kw = dict(checkpoint_every=checkpoint_every,
                  resume=None if resumed is None else resumed.state) if scene.restart else {}
        res = scene.simulate(w, opts, **kw)
        res.setdefault("stopped", None)
        for pname, p in res["probes"].items():
            w.write_probe(pname, p["t"], p["v"], a=p.get("a"), x=p.get("x"))
        run = dict(n_steps=res["n_steps"], dt=res["dt"], wall_time_s=res["wall_s"],
                   compile_time_s=res["compile_s"])
        if scene.restart:
            run.update(stopped=stopped_attr(res["stopped"]),
                       resumed_from="" if resume is None else str(resume))
        w.set_attrs(**run, **scene.run_attrs(res))
    if resumed is not None:
        resumed.done(res["stopped"])
    res["path"] = h5
    scene.finish(res, out)
    res["total_s"] = time.perf_counter() - t_wall0
    res["summary"] = None if res["stopped"] is not None else scene.summary(res)
    res["summary_path"] = None
    if res["summary"] is not None:
        res["summary_path"] = out / "summary.json"
        res["summary_path"].write_text(json.dumps(res["summary"], indent=1, default=_plain))
    return res


def _plain(v: Any):
    """NumPy scalars and arrays in a summary, as JSON numbers and lists."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"summary value of type {type(v).__name__} is not JSON")
