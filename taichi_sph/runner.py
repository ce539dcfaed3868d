"""Pieces of the run loop shared by the scenes: backend start, the contract attributes,
compile-time measurement, progress and divergence checks."""
from __future__ import annotations

import argparse
import dataclasses
import difflib
import os
import sys
import time

import numpy as np

from . import __version__
from .errors import ConfigError, SimulationDiverged, TaichiSPHError


def add_backend_args(p: argparse.ArgumentParser, default_out: str, default_precision="f64"):
    g = p.add_argument_group("backend and output")
    g.add_argument("--arch", default="cpu", help="Taichi backend: cpu, cuda, vulkan, metal, opengl, gpu")
    g.add_argument("--threads", type=int, default=None, help="CPU worker threads (default: two per logical core, which measured fastest; "
                   "no more than the CPUs are each pinned to one, TAICHI_SPH_PIN=off leaves them free)")
    g.add_argument("--precision", default=default_precision, help="f32 or f64")
    g.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")


def contract_attrs(*, scene, method, dp, kh, dim, backend, n_particles, n_steps, dt,
                   wall_time_s, compile_time_s, config_json) -> dict:
    import taichi as ti
    return dict(scene=scene, method=method, dp=float(dp), kh=float(kh), h=0.5 * kh * dp,
                dim=int(dim), arch=backend.arch, precision=backend.precision,
                threads=backend.threads if backend.threads is not None else 0,
                n_particles=int(n_particles), n_steps=int(n_steps), dt=float(dt),
                wall_time_s=float(wall_time_s), compile_time_s=float(compile_time_s),
                taichi_version=".".join(map(str, ti.__version__)), package_version=__version__,
                config=config_json)


class Progress:
    """A tqdm bar over simulated time with particle-steps/s; silent when disabled."""

    def __init__(self, t_end: float, n_particles: int, enabled: bool = True, desc: str = ""):
        self.n_particles = n_particles
        self.bar = None
        self.t0 = time.perf_counter()
        self.steps = 0
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=float(t_end), unit="s(sim)", desc=desc, file=sys.stderr,
                            bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s sim "
                                       "[{elapsed}<{remaining}{postfix}]")

    def update(self, t: float, steps: int):
        self.steps = steps
        if self.bar is not None:
            el = max(time.perf_counter() - self.t0, 1e-9)
            self.bar.n = min(t, self.bar.total)
            self.bar.set_postfix_str(f"{self.n_particles * steps / el:.3g} particle-steps/s")
            self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------ stopping on a signal
_STOP = {"signum": None, "depth": 0}


def stop_requested():
    """The signal (SIGTERM or SIGINT) that asked the run in progress to stop, else None."""
    return _STOP["signum"]


class stop_on_signals:
    """Context manager: SIGTERM and SIGINT set :func:`stop_requested` instead of killing the
    process (a second one of them kills it as usual), so a scene's step loop can stop at the
    end of the step, write what it has and say where it stopped. Only the main thread can
    install handlers; elsewhere it does nothing."""

    def __enter__(self):
        import signal
        import threading
        self.saved = {}
        if threading.current_thread() is not threading.main_thread():
            return self
        _STOP["signum"] = None

        def handler(signum, frame):
            if _STOP["signum"] is not None:          # asked twice: stop now
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)
            _STOP["signum"] = signum
        for sig in (signal.SIGTERM, signal.SIGINT):
            self.saved[sig] = signal.signal(sig, handler)
        return self

    def __exit__(self, *exc):
        import signal
        for sig, h in self.saved.items():
            signal.signal(sig, h)
        _STOP["signum"] = None
        return False


def signal_name(signum) -> str:
    import signal
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


#: The bound a checked quantity (a velocity in m/s, a position in m) may not exceed when the
#: scene gives none of its own. No earth structure comes near it (particle speeds are metres
#: per second, domains tens of metres), while an explicit step past its stability limit grows
#: geometrically (by 1e100 and more within one frame interval on the 2D ground), so a run that
#: has diverged is stopped at the first frame it would write out of range, not only once NaN.
DIVERGED_ABOVE = 1e6


def check_finite(name: str, arr: np.ndarray, step: int, t: float, limit: float | None = None,
                 hint: str | None = None):
    """Raise SimulationDiverged naming the step, time and first bad particle when ``arr``
    holds a non-finite value or one beyond ``limit`` (default :data:`DIVERGED_ABOVE`); ``hint``
    replaces the default advice (lower the time step)."""
    lim = DIVERGED_ABOVE if limit is None else float(limit)
    a = np.asarray(arr)
    flat = a.reshape(a.shape[0], -1)
    nonfinite = ~np.isfinite(flat).all(axis=1)
    bad = nonfinite | (np.abs(np.nan_to_num(flat, nan=np.inf)) > lim).any(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        why = "is not finite" if nonfinite[i] else f"exceeds the bound {lim:g}"
        raise SimulationDiverged(
            f"the run diverged: {name} of particle {i} {why} ({flat[i].tolist()}) at step "
            f"{step}, t = {t:.6g} s; "
            + (hint or "the time step is probably past its stability limit (lower --cfl)")
            + ". The run was stopped; frames written so far are kept")


def run_steps(n_steps: int, *, advance, t_start: float, start: int = 0, checkpoint=None,
              checkpoint_every: float | None = None, on_stop=None) -> dict:
    """The driver of every 2D run's steps: ``advance(g)`` does step g (1-based, counted over
    the whole run, its stages included) and whatever the scene does after it (frames,
    sampling, the start of a stage), returning ``(written, end)``: whether it wrote a frame,
    whether the run ends there. From step ``start`` (0, or the steps a resumed run had done)
    to ``n_steps``. The first step of the process is timed with what came before it since
    ``t_start`` (``compile_s``: it compiles the step's kernels). ``checkpoint(g, extra)``
    (the scene's: keep the full state) runs every ``checkpoint_every`` seconds of wall time
    and when SIGTERM/SIGINT (under :class:`stop_on_signals`) stop the run at the end of a
    step; then ``on_stop(g, written)`` first writes what the scene keeps of that moment and
    returns ``extra`` (a frame off the frame grid was written). Returns ``dict(n_steps,
    stopped, ended_early, compile_s, wall_s)`` (``n_steps``: the steps done in all;
    ``stopped``: the signal, or None)."""
    import taichi as ti
    g, stopped, end, written = int(start), None, False, True
    compile_s = 0.0
    if g < n_steps:                          # the first step of this process compiles
        g += 1
        written, end = advance(g)
        ti.sync()
        compile_s = time.perf_counter() - t_start
    t_run = last_ck = time.perf_counter()
    while g < n_steps and not end:
        sig = stop_requested()
        if sig is not None:                  # the state at the end of the last step
            stopped = sig
            extra = bool(on_stop(g, written)) if on_stop is not None else False
            if checkpoint is not None:
                checkpoint(g, extra)
            break
        g += 1
        written, end = advance(g)
        if checkpoint_every and checkpoint is not None and \
                time.perf_counter() - last_ck >= checkpoint_every:
            checkpoint(g, False)
            last_ck = time.perf_counter()
    ti.sync()
    return dict(n_steps=g, stopped=stopped, ended_early=end, compile_s=compile_s,
                wall_s=time.perf_counter() - t_run)


def step_loop(solver, dt: float, n_steps: int, *, frame, frame_every: int, t_start: float,
              after_step=None, progress: "Progress | None" = None, start: int = 0,
              checkpoint=None, checkpoint_every: float | None = None) -> dict:
    """:func:`run_steps` for a run in one stage (the 2D ground, a collapse): each step
    ``solver.step(dt)``, then (but after the run's very first step) ``after_step(k)`` (the
    scene's own sampling; a true return ends the run there, with the frame of that step) and
    ``frame(k)`` at every ``frame_every``-th step and the last; a run stopped by a signal
    writes the frame of the step it stopped at; a neighbour search that fails names the step
    and time."""
    from .errors import NeighbourError

    def advance(k):
        try:
            solver.step(dt)
        except NeighbourError as e:
            raise NeighbourError(f"at step {k}, t = {k * dt:.6g} s: {e}; the run was "
                                 f"stopped, frames written so far are kept") from None
        if k == 1:                           # the run's first step (it compiled)
            return False, False
        if after_step is not None and after_step(k):
            frame(k)
            return True, True
        if k % frame_every == 0 or k == n_steps:
            frame(k)
            if progress is not None:
                progress.update(k * dt, k)
            return True, False
        return False, False

    def on_stop(k, written):
        if not written:
            frame(k)
        return not written

    return run_steps(n_steps, advance=advance, t_start=t_start, start=start,
                     checkpoint=checkpoint, checkpoint_every=checkpoint_every, on_stop=on_stop)


def add_restart_args(p):
    """``--checkpoint-every SECONDS`` and ``--resume RUN.h5`` (see :func:`restart_options`)."""
    g = p.add_argument_group("restart")
    g.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                   help="keep the full state in the run's HDF5 every SECONDS of wall time (it is "
                        "always kept when SIGTERM or SIGINT stops a run)")
    g.add_argument("--resume", default=None, metavar="RUN.h5",
                   help="continue the run of RUN.h5 from its checkpoint (its configuration is "
                        "the file's; backend and output flags still apply)")


def restart_options(a):
    """(checkpoint_every, resume path, the resumed run's stored attributes or None)."""
    import math
    every = a.checkpoint_every
    if every is not None and not (every > 0 and math.isfinite(every)):
        raise ConfigError(f"--checkpoint-every must be a positive number of seconds, got {every}")
    if a.resume is None:
        return every, None, None
    from .io import read_run
    attrs = read_run(a.resume, fields=[], frames=slice(0, 0)).attrs
    if not isinstance(attrs.get("config"), dict) or "scene" not in attrs["config"]:
        raise ConfigError(f"{a.resume}: the run file has no configuration to resume from")
    return every, a.resume, attrs


def resumed_config(attrs: dict, resume, scene: str, cls):
    """The configuration ``cls`` a scene's run file (``attrs``, from :func:`restart_options`)
    was started with; a run of another scene, or of a model file, is refused in one line."""
    conf = attrs["config"]
    stored = conf.get("scene")
    if attrs.get("scene") != scene or "model" in conf or \
            (isinstance(stored, dict) and "model" in stored):
        raise ConfigError(f"{resume}: not a run of {scene} (a run of {attrs.get('scene')!r}; "
                          f"resume a model file's run with taichi-sph run MODEL.toml --resume)")
    return cls.from_dict(stored, source=f"{resume} (config)")


def stopped_line(res, command: str) -> tuple[str, int]:
    """The line that says where a stopped run stopped, what it kept and how to resume it
    (``command``: the run's command line without --resume); its exit code 128 + signal."""
    st = res["stopped"]
    sig = signal_name(st["signal"])
    line = (f"stopped by {sig} at t = {st['t']:.4g} s (step {st['step']}); the frames and probes "
            f"so far and a checkpoint are in {res['path']}; resume with: {command} --resume "
            f"{res['path']}")
    return line, 128 + int(st["signal"])


def scene_command(p, argv, cls, scene: str, run, flags: dict | None = None):
    """The command line of a scene that restarts: ``p`` (the scene's parser; the restart flags
    are added here) parses ``argv`` into ``cls`` (``flags`` as :func:`config_from_args`), a
    resumed run takes its configuration from its file, ``run(cfg, opts, checkpoint_every=,
    resume=)`` runs it, and a stopped run prints where it stopped and how to resume it.
    Returns (res, cfg, opts, resume, code): ``code`` is a stopped run's exit code, else None."""
    add_restart_args(p)
    cfg, opts, a = config_from_args(p, argv, cls, flags, ignore=("checkpoint_every", "resume"))
    every, resume, attrs = restart_options(a)
    if attrs is not None:
        cfg = resumed_config(attrs, resume, scene, cls)
    res = run(cfg, opts, checkpoint_every=every, resume=resume)
    code = None
    if res["stopped"] is not None:
        line, code = stopped_line(res, f"taichi-sph run {scene} --out {opts.out}")
        print(line, file=sys.stderr)
    return res, cfg, opts, resume, code


def run_launches(stops, *, start: int, dt: float, launch, checkpoint,
                 checkpoint_every: float | None = None):
    """The driver of the 1D runs, which step in launches of many steps: for each of ``stops``
    past ``start``, ``launch(done, stop)`` runs steps ``done`` .. ``stop`` - 1 and whatever the
    scene does after them (checks, frames, progress). Between launches SIGTERM/SIGINT (under
    :class:`stop_on_signals`) stop the run with ``checkpoint(done)``, which also runs every
    ``checkpoint_every`` seconds of wall time. Returns (the steps done, None or dict(signal,
    step, t) of the stop)."""
    done, last_ck = int(start), time.perf_counter()
    for stop in stops:
        if stop <= done:
            continue
        sig = stop_requested()
        if sig is not None:                         # the state at the end of the last launch
            checkpoint(done)
            return done, dict(signal=sig, step=done, t=done * dt)
        launch(done, stop)
        done = stop
        if checkpoint_every and time.perf_counter() - last_ck >= checkpoint_every:
            checkpoint(done)
            last_ck = time.perf_counter()
    return done, None


def run_1d_launches(solver, ps, advance, *, n_steps: int, chunk: int, frame_steps, grab,
                    progress, dt: float, start: int, resume, checkpoint,
                    checkpoint_every: float | None = None):
    """A 1D run's stepping: launches of ``advance(first_step, n)`` ending at every frame step
    and every ``chunk`` steps, each followed by a finiteness check of the solver's ``vmax``,
    the frame (``grab(step)``) where one is due and ``progress``; frame 0 first unless
    ``resume``d. Signals and checkpoints as :func:`run_launches`. Returns (the steps done, the
    stop or None, the wall time of the stepping [s])."""
    import math
    import taichi as ti
    stops = sorted(set(frame_steps) | set(range(0, n_steps, chunk)) | {n_steps})
    t_run = time.perf_counter()
    if 0 in frame_steps and resume is None:
        grab(0)

    def launch(n0, stop):
        advance(n0, stop - n0)
        if not math.isfinite(float(solver.vmax[None])):
            check_finite("velocity", ps.v.to_numpy(), stop, stop * dt)
        if stop in frame_steps:
            grab(stop)
        progress.update(stop * dt, stop)
    done, stopped = run_launches(stops, start=start, dt=dt, launch=launch, checkpoint=checkpoint,
                                 checkpoint_every=checkpoint_every)
    ti.sync()
    return done, stopped, time.perf_counter() - t_run


def cli_main(fn, argv=None) -> int:
    """Run fn(argv) turning project errors into one clear line and exit code 2."""
    try:
        return int(fn(argv) or 0)
    except TaichiSPHError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


# ------------------------------------------------------------------------ --config FILE.toml
#: The backend flags of :func:`add_backend_args` and the RunOptions field each one sets
#: (a name alone: the same value; a pair: the field and a function of the flag's value).
RUN_FLAGS = {"arch": "arch", "threads": "threads", "precision": "precision", "out": "out",
             "no_progress": ("progress", lambda v: not v)}

#: Fields holding a file or folder path: a relative one in a config file is taken relative
#: to that file's folder (``out`` is the [run] table's output folder).
PATH_FIELDS = ("motion", "profile", "out")


#: annotation (as the config module writes it) -> argparse type of its flag
_FLAG_TYPES = {"float": float, "float | None": float, "int": int, "int | None": int,
               "str": str, "str | None": str, "tuple": str, "tuple | None": str}


def add_field_flags(p: argparse.ArgumentParser, cls, *, help: dict | None = None,
                    names: dict | None = None, skip=(), group: str | None = None):
    """One flag per field of the configuration dataclass ``cls`` (its type, default and name
    from the field; nothing restated by hand): ``--field-name`` (``names`` renames one, e.g.
    ``{"viscosity_alpha": "--viscosity"}``; the dest stays the field's), a bool field as
    ``--name`` / ``--no-name``, a tuple one as comma-separated text (the scene's converter
    reads it). ``help``: {field: text}, else the field's name in ``cls``'s docstring;
    ``skip``: the fields a scene gives a flag of its own (a converter, a legacy spelling)."""
    help, names = help or {}, names or {}
    g = p.add_argument_group(group) if group else p
    d = cls()
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        flag = names.get(f.name, "--" + f.name.replace("_", "-"))
        default = getattr(d, f.name)
        text = help.get(f.name, f"{cls.__name__}.{f.name} (see its docstring)").replace("%", "%%")
        kind = str(f.type)
        if kind == "bool":
            g.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction,
                           default=default, help=text)
            continue
        if kind not in _FLAG_TYPES:
            raise TypeError(f"{cls.__name__}.{f.name}: no flag for a field of type {kind}")
        if kind.startswith("tuple") and default is not None:
            default = ",".join(f"{v:g}" for v in default)
        g.add_argument(flag, dest=f.name, type=_FLAG_TYPES[kind], default=default,
                       help=f"{text} (default: %(default)s)")


def add_config_arg(p: argparse.ArgumentParser):
    """Add ``--config FILE.toml`` (see :func:`config_from_args`)."""
    p.add_argument("--config", metavar="FILE.toml", default=None,
                   help="TOML file of configuration fields (the scene's dataclass field names as "
                        "top-level keys, backend options in a [run] table: arch, threads, "
                        "precision, out, progress); flags given here override it, relative paths "
                        "in it are relative to its folder")


def given_dests(p: argparse.ArgumentParser, argv=None) -> set:
    """The dests of the options given explicitly in ``argv`` (parsed with every default
    suppressed, then the defaults put back)."""
    saved = [(act, act.default) for act in p._actions]
    saved_defaults = dict(p._defaults)
    try:
        for act, _ in saved:
            act.default = argparse.SUPPRESS
        p._defaults.clear()
        ns, _ = p.parse_known_args(argv)
    finally:
        for act, d in saved:
            act.default = d
        p._defaults.update(saved_defaults)
    return set(vars(ns))


def _map_args(values: dict, cls, flags: dict, run_cls, ignore) -> tuple[dict, dict]:
    """Argparse dests -> (scene kwargs, run kwargs). A dest is mapped by ``flags`` (scene) or
    RUN_FLAGS (backend), else to the scene field of the same name; any other dest is a
    programming error (a flag that would be silently dropped)."""
    names = {f.name for f in dataclasses.fields(cls)}
    scene, run = {}, {}
    for dest, v in values.items():
        if dest == "config" or dest in ignore:
            continue
        if dest in flags:
            target, spec = scene, flags[dest]
        elif dest in RUN_FLAGS:
            target, spec = run, RUN_FLAGS[dest]
        elif dest in names:
            target, spec = scene, dest
        else:
            raise TypeError(f"flag dest {dest!r} maps to no field of {cls.__name__}: add it to "
                            f"the scene's flag mapping (or to ignore)")
        field, conv = (spec, None) if isinstance(spec, str) else spec
        target[field] = conv(v) if conv is not None else v
    return scene, run


_TYPE_CHECKS = {
    "float": ("a number", lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)),
    "int": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "bool": ("true or false", lambda v: isinstance(v, bool)),
    "str": ("text", lambda v: isinstance(v, str)),
    "tuple": ("a list", lambda v: isinstance(v, (list, tuple))),
    "list": ("a list", lambda v: isinstance(v, (list, tuple))),
}


def _check_types(d: dict, cls, source: str) -> dict:
    """The TOML values ``d`` checked against the field annotations of ``cls`` (a plain
    ``float``, ``int``, ``bool``, ``str``, ``tuple`` or ``list``, optionally ``| None``; other
    annotations are left to the dataclass's own validation); integers given for float fields
    become floats, lists for tuple fields tuples."""
    types = {f.name: (f.type if isinstance(f.type, str) else getattr(f.type, "__name__", ""))
             for f in dataclasses.fields(cls)}
    out = {}
    for k, v in d.items():
        parts = [s.strip() for s in str(types[k]).split("|")]
        parts = [s for s in parts if s not in ("None", "NoneType")]
        if parts and all(s in _TYPE_CHECKS for s in parts):
            if not any(_TYPE_CHECKS[s][1](v) for s in parts):
                what = " or ".join(dict.fromkeys(_TYPE_CHECKS[s][0] for s in parts))
                shown = "a table" if isinstance(v, dict) else repr(v)
                raise ConfigError(f"{source}: {k} must be {what}, got {shown}")
            if parts == ["float"] and isinstance(v, int):
                v = float(v)
            elif isinstance(v, list) and "tuple" in parts:
                v = tuple(v)
        out[k] = v
    return out


def _unknown_key(k, names, source, other=()):
    close = difflib.get_close_matches(k, sorted(names), n=1)
    if k in other:
        hint = f" ({k!r} is a run option: put it in the [run] table)"
    else:
        hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ConfigError(f"{source}: unknown key {k!r}{hint}")


def read_config_file(path, cls, run_cls=None, path_fields=PATH_FIELDS) -> tuple[dict, dict]:
    """Read a scene's TOML config file: (scene field values, [run] table values).

    Keys are ``cls``'s field names (``[run]``: ``run_cls``'s, default RunOptions); unknown
    keys and values of the wrong type raise ConfigError naming the file and the key (with the
    closest valid name); relative paths in ``path_fields`` are resolved against the file's
    folder. Ranges are the dataclass's business (see :func:`config_from_args`)."""
    import tomllib
    from pathlib import Path
    if run_cls is None:
        from .config import RunOptions as run_cls
    src = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise ConfigError(f"{src}: cannot read the config file: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw.count(b"\n", 0, e.start) + 1
        raise ConfigError(f"{src}:{line}: not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{src}: not valid TOML: {e}") from None
    names = {f.name for f in dataclasses.fields(cls)}
    run_names = {f.name for f in dataclasses.fields(run_cls)}
    run = {}
    if "run" in data and "run" not in names:
        run = data.pop("run")
        if not isinstance(run, dict):
            raise ConfigError(f"{src}: run must be a table ([run]) of backend options, "
                              f"got {run!r}")
    for k in data:
        if k not in names:
            raise _unknown_key(k, names | {"run"}, src, other=run_names)
    for k in run:
        if k not in run_names:
            raise _unknown_key(k, run_names, f"{src}: [run]")
    data = _check_types(data, cls, src)
    run = _check_types(run, run_cls, f"{src}: [run]")
    base = Path(path).parent
    for d in (data, run):
        for k in path_fields:
            if isinstance(d.get(k), str) and d[k]:
                p = Path(d[k]).expanduser()
                d[k] = str(p if p.is_absolute() else base / p)
    return data, run


def _construct(cls, merged: dict, from_file: dict, defaults: dict, src):
    """cls(**merged); on a ConfigError the message names the file where the file's values
    alone (on the command line's defaults) give an error too."""
    try:
        return cls(**merged)
    except ConfigError as e:
        if not from_file:
            raise
        try:
            cls(**{**defaults, **from_file})
        except ConfigError as fe:
            if str(fe) == str(e):
                raise ConfigError(f"{src}: {e}") from None
            raise ConfigError(f"{src} with the command-line flags: {e}") from None
        raise


def config_from_args(p: argparse.ArgumentParser, argv, cls, flags: dict | None = None, *,
                     run_cls=None, ignore=(), path_fields=PATH_FIELDS):
    """Parse ``argv`` with the scene parser ``p`` and build (cfg, opts, args) without running.

    Precedence: the dataclass (and parser) defaults < the ``--config`` file < the flags given
    on the command line. ``flags`` maps the argparse dests whose name is not the field's:
    ``{"viscosity": "viscosity_alpha", "no_render": ("render", lambda v: not v)}``; every
    other dest must be a field name (or a backend flag, or listed in ``ignore``), so a field
    added to the dataclass works in the file at once, and from a flag of its own name."""
    if run_cls is None:
        from .config import RunOptions as run_cls
    flags = flags or {}
    a = p.parse_args(argv)
    values = vars(a)
    scene, run = _map_args(values, cls, flags, run_cls, ignore)
    src = getattr(a, "config", None)
    if src is None:
        return cls(**scene), run_cls(**run), a
    f_scene, f_run = read_config_file(src, cls, run_cls, path_fields)
    given = given_dests(p, argv)
    g_scene, g_run = _map_args({k: values[k] for k in given if k in values}, cls, flags,
                               run_cls, ignore)
    try:                               # the command line's defaults, to blame the file or not
        d_scene, d_run = _map_args(vars(p.parse_args([])), cls, flags, run_cls, ignore)
    except SystemExit:                 # a parser with required arguments
        d_scene, d_run = scene, run
    cfg = _construct(cls, {**scene, **{k: v for k, v in f_scene.items() if k not in g_scene}},
                     f_scene, d_scene, src)
    opts = _construct(run_cls, {**run, **{k: v for k, v in f_run.items() if k not in g_run}},
                      f_run, d_run, src)
    return cfg, opts, a
