"""The paper's Case 1: elastic wave in a 1D bar (section 3.1, Figures 3-5).

The bar x in [0, L] is clamped at x = 0 (v = 0) and loaded by sigma(t) at x = L (step, or a
ramp to sigma0 over ``ramp_time``). Particles are fixed in space (Eulerian), spaced dp, with a
particle centred on each end carrying the assigned boundary value.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from ..config import RunOptions, WaveBarConfig
from ..driver import SceneBase
from ..errors import ConfigError
from ..runner import Progress, add_backend_args, check_finite, cli_main

SCENE = "wave_bar_1d"


def load_history(t, cfg: WaveBarConfig):
    t = np.asarray(t, dtype=float)
    if cfg.load == "step":
        return np.where(t > 0, cfg.sigma0, 0.0) + 0.0 * t
    return cfg.sigma0 * np.clip(t / cfg.ramp_time, 0.0, 1.0)


def build(cfg: WaveBarConfig, x=None, lengths=None):
    """Particles, neighbour lists, operators and the solver (after backend.init).

    x, lengths: other particle positions (n = cfg.n_particles, ends at 0 and L) and the length
    each particle stands for (its mass is rho x length); default the regular lattice, dp each
    (the hard case of a jittered bar uses them)."""
    from ..neighbours import NeighbourGrid
    from ..operators import Operators
    from ..particles import FLAG_FIXED, FLAG_TRACTION, ParticleState
    from ..solid1d import Wave1D

    n = cfg.n_particles
    x = np.linspace(0.0, cfg.length, n) if x is None else np.asarray(x, float)
    lengths = np.full(n, cfg.dp) if lengths is None else np.asarray(lengths, float)
    ps = ParticleState(1, n, with_stress=True)
    flags = np.zeros(n, np.int32)
    flags[0] = FLAG_FIXED
    flags[-1] = FLAG_TRACTION
    ps.from_numpy(x=x[:, None], mass=cfg.density * lengths, rho=np.full(n, cfg.density),
                  flags=flags)
    h = 0.5 * cfg.kh * cfg.dp
    grid = NeighbourGrid(1, n, [-cfg.dp], [cfg.length + cfg.dp], h)
    grid.build(ps.x)
    ops = Operators(ps, grid, cfg.method)
    ops.bake()
    c = cfg.wave_speed
    dt_cfl = cfg.cfl * cfg.dp / c
    record_every = max(1, math.ceil(cfg.probe_dt / dt_cfl - 1e-9))
    dt = cfg.probe_dt / record_every
    n_steps = int(round(cfg.t_end / dt))
    probes = {"right_end": n - 1, "middle": (n - 1) // 2}
    solver = Wave1D(ps, ops, np.full(n, cfg.youngs_modulus), left="fixed",
                    viscosity_alpha=cfg.viscosity_alpha, probes=probes,
                    record_every=record_every, n_records=n_steps // record_every + 1)
    return dict(ps=ps, grid=grid, ops=ops, solver=solver, x=x, dt=dt, n_steps=n_steps,
                record_every=record_every, probes=probes)


def simulate(cfg: WaveBarConfig, opts: RunOptions, writer=None, progress: bool = False,
             checkpoint_every: float | None = None, resume=None) -> dict:
    """Run the bar; returns frames and probes as NumPy (and streams them to ``writer``).
    Between its launches (a fiftieth of the run each, and up to each frame) it keeps its full
    state every ``checkpoint_every`` seconds of wall time and stops on SIGTERM/SIGINT with a
    checkpoint; ``resume``: a checkpoint to continue from (as
    :func:`taichi_sph.scenes.soil_column_1d.simulate`; a resumed run's ``frames`` hold those
    from the checkpoint on)."""
    from ..io import checkpoint as _ckpt
    from ..runner import run_1d_launches
    t_build = time.perf_counter()
    m = build(cfg)
    ps, solver, dt, n_steps = m["ps"], m["solver"], m["dt"], m["n_steps"]
    objs = dict(ps=ps, grid=m["grid"], ops=m["ops"], solver=solver)
    tn = np.arange(n_steps + 2) * dt
    load = load_history(tn, cfg)
    zeros = np.zeros_like(load)
    # compile the stepping kernel with a zero-step launch, timed apart from the run
    t0 = time.perf_counter()
    solver.advance(0, 0, dt, load, zeros, zeros)
    compile_s = time.perf_counter() - t0 + (t0 - t_build)
    frame_steps = sorted({int(round(t / dt)) for t in cfg.frame_times})
    frames = {"t": [], "x": [], "v": [], "stress": []}
    done, written = 0, [0]
    if resume is not None:
        _, meta = _ckpt.restore(objs, resume, ps.n, dt)
        done, written[0] = int(meta["loop"]["step"]), int(meta["loop"]["n_frames"])
    start = done

    def save_checkpoint(step):
        if writer is not None:
            _ckpt.keep(writer, objs, ps.n, dt, dict(step=step, n_frames=written[0]))

    def grab(step):
        st = ps.to_numpy("x", "v", "stress")
        st["stress"] = st["stress"].reshape(ps.n, 1, 1)
        st["x"], st["v"] = st["x"].reshape(ps.n, 1), st["v"].reshape(ps.n, 1)
        check_finite("velocity", st["v"], step, step * dt)
        frames["t"].append(step * dt)
        for k in ("x", "v", "stress"):
            frames[k].append(st[k].astype(float))
        if writer is not None:
            writer.write_frame(step * dt, x=st["x"], v=st["v"], stress=st["stress"])
            written[0] += 1

    prog = Progress(cfg.t_end, ps.n, enabled=progress, desc=SCENE)
    done, stopped, wall = run_1d_launches(
        solver, ps, lambda n0, n: solver.advance(n0, n, dt, load, zeros, zeros),
        n_steps=n_steps, chunk=max(1, n_steps // 50), frame_steps=frame_steps, grab=grab,
        progress=prog, dt=dt, start=start, resume=resume, checkpoint=save_checkpoint,
        checkpoint_every=checkpoint_every)
    prog.close()
    nrec = done // m["record_every"] + 1             # the records of the steps done
    tp = np.arange(nrec) * dt * m["record_every"]
    rec_v, rec_a = solver.probe_records(nrec)
    probes = {}
    for p, (name, idx) in enumerate(m["probes"].items()):
        probes[name] = dict(t=tp, v=rec_v[:, p:p + 1].astype(float), a=rec_a[:, p:p + 1].astype(float),
                            x=[float(m["x"][idx])])
    out = {k: np.asarray(v) for k, v in frames.items()}
    return dict(frames=out, probes=probes, dt=dt, n_steps=done, steps_run=done - start,
                stopped=stopped, wall_s=wall, compile_s=compile_s, n_particles=ps.n,
                vmax=float(solver.vmax[None]), x=m["x"])


class WaveBarRun(SceneBase):
    """The wave bar's run as a :class:`taichi_sph.driver.Scene`: ``OUT/wave_bar_1d.h5`` and a
    PNG beside it."""

    scene = name = SCENE
    dim = 1
    restart = True
    frame_fields = {"stress": ((1, 1), np.float64)}

    def __init__(self, cfg: WaveBarConfig):
        self.cfg = cfg
        self.resumed = False
        self.method, self.dp, self.kh, self.n_particles = cfg.method, cfg.dp, cfg.kh, cfg.n_particles

    def record(self, opts):
        return {"scene": self.cfg.to_dict(), "run": opts.to_dict()}

    def simulate(self, writer, opts, checkpoint_every=None, resume=None):
        self.resumed = resume is not None
        return simulate(self.cfg, opts, writer=writer, progress=opts.progress,
                        checkpoint_every=checkpoint_every, resume=resume)

    def finish(self, res, out):
        if res["stopped"] is not None:
            res["png"] = None
            return
        if self.resumed:                            # the frames before the checkpoint too
            from ..io import read_run
            f = read_run(res["path"]).frames
            res["frames"] = {k: f[k] for k in ("t", "x", "v", "stress")}
        res["png"] = plot(res, self.cfg, out / f"{SCENE}.png")


def run(cfg: WaveBarConfig, opts: RunOptions, checkpoint_every=None, resume=None) -> dict:
    """Run :class:`WaveBarRun` through :func:`taichi_sph.driver.drive` (``checkpoint_every``,
    ``resume``: as :func:`taichi_sph.scenes.slope_collapse.run`)."""
    from ..driver import drive
    return drive(WaveBarRun(cfg), opts, checkpoint_every=checkpoint_every, resume=resume)


def plot(res, cfg: WaveBarConfig, png: Path) -> Path:
    """Velocity along the bar at the frame times against the analytic solution (Figure 3 style)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..reference import bar_analytic
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    xs = np.linspace(0, cfg.length, 801)
    for k, t in enumerate(res["frames"]["t"]):
        va = bar_analytic.velocity(xs, t, cfg.youngs_modulus, cfg.density, cfg.length, cfg.sigma0,
                                   cfg.load, cfg.ramp_time)
        line, = ax.plot(xs, va, "-", lw=1.0, label=f"analytic t={t:g} s")
        ax.plot(res["x"], res["frames"]["v"][k][:, 0], ".", ms=3, color=line.get_color(),
                label=f"{cfg.method.upper()} kh={cfg.kh:g} t={t:g} s")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("v [m/s]")
    ax.set_title(f"Case 1: 1D elastic bar, {cfg.load} load, dp={cfg.dp:g} m")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    return png


#: the flags' help (everything else about a flag comes from its WaveBarConfig field)
HELP = {"method": "sph or cspm", "kh": "support radius / dp (h = kh dp / 2)",
        "dp": "particle spacing [m]", "length": "bar length [m]",
        "youngs_modulus": "Young's modulus [Pa]", "density": "density [kg/m^3]",
        "load": "step or ramp", "sigma0": "load amplitude [Pa]", "ramp_time": "ramp duration [s]",
        "t_end": "end time [s]", "frame_times": "comma-separated frame times [s]",
        "cfl": "time step over dp / c", "probe_dt": "probe sampling interval [s]",
        "viscosity_alpha": "artificial viscosity alpha (nu = alpha c h; 0 = off)"}


def parser() -> argparse.ArgumentParser:
    from ..runner import add_config_arg, add_field_flags
    p = argparse.ArgumentParser(prog="wave_bar_1d", description=__doc__.splitlines()[0])
    add_field_flags(p, WaveBarConfig, help=HELP, names={"viscosity_alpha": "--viscosity"})
    add_config_arg(p)
    add_backend_args(p, "renders/wave_bar_1d")
    return p


def parse_times(text: str, name: str) -> tuple:
    try:
        return tuple(float(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated numbers, got {text!r}") from None


def _main(argv=None):
    from ..runner import scene_command
    # flags whose dest is not their field's name; every other dest is a field name
    flags = {"frame_times": ("frame_times", lambda v: parse_times(v, "--frame-times"))}
    res, cfg, opts, resume, code = scene_command(parser(), argv, WaveBarConfig, SCENE, run, flags)
    if code is not None:
        return code
    print(f"{SCENE}: {res['n_particles']} particles, {res['n_steps']} steps of dt={res['dt']:.4g} s; "
          f"compile {res['compile_s']:.2f} s, run {res['wall_s']:.2f} s "
          f"({res['n_particles'] * res['steps_run'] / max(res['wall_s'], 1e-9):.3g} particle-steps/s"
          + (f", resumed at step {res['n_steps'] - res['steps_run']})" if resume else ")"))
    print(f"wrote {res['path']} and {res['png']}")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
