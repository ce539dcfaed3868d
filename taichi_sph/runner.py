"""Pieces of the run loop shared by the scenes: backend start, the contract attributes,
compile-time measurement, progress and divergence checks."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from . import __version__
from .errors import SimulationDiverged, TaichiSPHError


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


def cli_main(fn, argv=None) -> int:
    """Run fn(argv) turning project errors into one clear line and exit code 2."""
    try:
        return int(fn(argv) or 0)
    except TaichiSPHError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
