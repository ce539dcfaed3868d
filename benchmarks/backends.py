#!/usr/bin/env python
"""Backend switch: the slope (and the 2D ground) stepped on every Taichi backend available.

For each (scene, backend, precision) a fresh subprocess (``ti.init`` cannot be changed reliably
inside one process, and a backend that crashes, as Taichi's OpenGL backend does on a headless
machine, takes only its own run down):

1. ``backend.init(arch, threads, precision)`` (CPU workers pinned one per CPU where there are no
   more of them than CPUs, ``pinned`` lists the CPUs; ``TAICHI_SPH_PIN=off`` leaves them free);
   a backend that is not there is *skipped* with a one-line reason (``BackendError`` from
   :func:`taichi_sph.backend.init`, Taichi's own warning appended, or the signal the subprocess died of and the stage it was in);
2. the scene is built as its script builds it (``slope_collapse.build`` / ``ground_2d.build``:
   particles, neighbour grid, CSPM matrices, geostatic stress; ``build_s`` includes compiling the
   set-up kernels);
3. the first step runs alone (``first_step_s``: compiling the step kernels + one step; the
   ``compile_s`` column is ``first_step_s`` less one steady step);
4. ``--warmup`` more steps, then ``--steps`` steps timed in ``--repeats`` chunks, each chunk with
   ``ti.sync()`` before and after; ``step_ms`` is the median chunk, ``step_ms_best`` the fastest,
   ``psteps_per_s`` = particles x steps / time of the median chunk;
5. memory: the subprocess's resident set after ``ti.init`` (``rss_init_mb``), at the end
   (``rss_end_mb``) and its peak (``peak_rss_mb``, VmHWM); ``field_mb`` is what the Taichi fields
   of the run hold (summed over every live field: shape x components x bytes); ``device_mem_mb``
   is the GPU memory ``nvidia-smi`` reports for the subprocess (CUDA only; Taichi's CUDA backend
   reserves a memory pool, so this is the pool, not the fields).

The speed-up is over one CPU thread of the same scene and precision. One step is the scene's
whole Lagrangian step (``Solid2D.step``, two kernel launches: for the slope, binning + neighbour
search + CSPM matrices + boundary capture + velocity gradient + stress update in the first, forces
+ artificial viscosity + velocity/position update in the second, every step; the ground's
particles are fixed, so no rebuild).

``--profile`` adds a second subprocess per successful run with Taichi's kernel profiler on
(``ti.init(kernel_profiler=True)``), which times every offloaded task of every kernel over
``--profile-steps`` steps: ``backends_kernels.csv`` (per task and per kernel, with its share of
the kernel time and the time per step outside any kernel, i.e. Python and launch overhead) and
``backends_profile.txt`` (Taichi's own table). The profiled runs are not used for the speed
columns.

Writes ``OUT/backends.csv``, ``OUT/backends.png`` (+ the profile files) and prints a table and
every skip reason.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]

BACKENDS = ("cpu", "cuda", "vulkan", "metal", "opengl")
SCENES = ("slope", "ground")
DEFAULT_DP = {"slope": 0.25, "ground": 0.125}   # about 9,800 and 13,000 particles
COLUMNS = ("scene", "backend", "arch", "threads", "pinned", "precision", "status", "reason", "device",
           "dp", "n_particles", "steps", "warmup", "repeats", "dt", "build_s", "first_step_s",
           "compile_s", "taichi_compile_s", "step_ms", "step_ms_best", "psteps_per_s",
           "psteps_per_s_best", "speedup_vs_cpu1", "rss_init_mb", "rss_end_mb", "peak_rss_mb",
           "field_mb", "device_mem_mb", "offline_cache", "wall_s")
KERNEL_COLUMNS = ("scene", "backend", "precision", "level", "kernel", "task", "calls", "total_ms",
                  "mean_ms", "min_ms", "max_ms", "ms_per_step", "share")
STAGE = "@@stage "
RESULT = "@@result "


# ====================================================================== inside the subprocess

def _proc_status_kb(key: str) -> float | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return float(line.split()[1])
    except OSError:
        pass
    return None


def rss_mb() -> float | None:
    """Current resident set of this process [MiB] (Linux /proc; None elsewhere)."""
    kb = _proc_status_kb("VmRSS")
    return None if kb is None else kb / 1024.0


def peak_rss_mb() -> float:
    """Peak resident set of this process [MiB] (VmHWM, else getrusage's ru_maxrss)."""
    kb = _proc_status_kb("VmHWM")
    if kb is not None:
        return kb / 1024.0
    import resource
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 ** 2 if sys.platform == "darwin" else r / 1024.0   # bytes on macOS, KiB on Linux


def field_bytes() -> int:
    """Bytes held by every live, placed Taichi field (shape x components x dtype size)."""
    import gc

    import numpy as np
    from taichi.lang.field import Field
    from taichi.lang.matrix import MatrixField
    from taichi.lang.util import to_numpy_type
    total = 0
    for o in gc.get_objects():
        if not isinstance(o, Field):
            continue
        try:
            shape = o.shape          # unplaced (e.g. gradient) fields have no SNode: skip them
        except Exception:
            continue
        comps = o.n * o.m if isinstance(o, MatrixField) else 1
        total += int(np.prod(shape, dtype=np.int64)) * comps * np.dtype(to_numpy_type(o.dtype)).itemsize
    return total


def cuda_device_mem_mb() -> float | None:
    """GPU memory nvidia-smi reports for this process [MiB], or None."""
    if shutil.which("nvidia-smi") is None:
        return None
    try:
        out = subprocess.run(["nvidia-smi", "--query-compute-apps=pid,used_memory",
                              "--format=csv,noheader,nounits"], capture_output=True, text=True,
                             timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    for line in out.splitlines():
        parts = [p.strip() for p in line.split(",")]
        if len(parts) == 2 and parts[0] == str(os.getpid()):
            try:
                return float(parts[1])
            except ValueError:
                return None
    return None


def init_backend(arch: str, threads, precision: str, kernel_profiler: bool = False,
                 offline_cache: bool = True):
    """``taichi_sph.backend.init`` (its default thread placement: the CPU workers are pinned one
    per CPU where there are no more of them than CPUs; ``TAICHI_SPH_PIN=off`` leaves them free)."""
    from taichi_sph import backend
    return backend.init(arch, threads, precision, kernel_profiler=kernel_profiler,
                        offline_cache=offline_cache)


def build_scene(scene: str, dp: float):
    """(solver, dt, n) of a scene built exactly as its script builds it."""
    from taichi_sph.config import Ground2DConfig, SlopeConfig
    from taichi_sph.scenes import ground_2d, slope_collapse
    from taichi_sph.scenes.common import load_motion
    if scene == "slope":
        cfg = SlopeConfig(dp=dp, render=False)
        m = slope_collapse.build(cfg, slope_collapse.shaking_motion(cfg))
    elif scene == "ground":
        cfg = Ground2DConfig(dp=dp)
        motion = load_motion(cfg.motion, cfg.motion_format, cfg.motion_units, cfg.motion_dt, cfg.pga)
        m = ground_2d.build(cfg, motion)
    else:
        raise ValueError(f"unknown scene {scene!r}; choose from {', '.join(SCENES)}")
    return m["solver"], float(m["dt"]), int(m["n"])


def _stage(name: str):
    print(STAGE + name, flush=True)


def kernel_breakdown(steps: int) -> dict:
    """Per-task records of Taichi's kernel profiler, plus its own printed table."""
    import taichi as ti
    kp = ti.profiler.kernel_profiler.get_default_kernel_profiler()
    total_s = ti.profiler.get_kernel_profiler_total_time()    # syncs, updates and counts records
    stats = getattr(kp, "_statistical_results", {}) or {}
    tasks = [dict(task=name, calls=r.counter, total_ms=r.total_time, min_ms=r.min_time,
                  max_ms=r.max_time) for name, r in stats.items()]
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        ti.profiler.print_kernel_profiler_info()
    return dict(tasks=tasks, total_ms=1e3 * total_s, steps=steps, table=text.getvalue())


def worker(spec: dict) -> dict:
    """One (scene, backend, precision) run; prints stage markers, returns the result dict."""
    from taichi_sph.errors import BackendError
    out = dict(status="ok", reason="")
    t_all = time.perf_counter()
    _stage("init")
    try:
        info = init_backend(spec["arch"], spec.get("threads"), spec["precision"],
                            kernel_profiler=spec.get("profile", False),
                            offline_cache=spec.get("offline_cache", True))
    except BackendError as e:
        return dict(status="skipped", reason=str(e))
    import numpy as np
    import taichi as ti
    out.update(arch=info.arch, threads=info.threads if spec["arch"] == "cpu" else "",
               pinned=" ".join(map(str, info.pinned)))   # the CPU of each worker ("" = free)
    out["rss_init_mb"] = rss_mb()
    _stage("build")
    t0 = time.perf_counter()
    solver, dt, n = build_scene(spec["scene"], spec["dp"])
    ti.sync()
    out.update(build_s=time.perf_counter() - t0, n_particles=n, dt=dt)
    _stage("first step (compile)")
    t0 = time.perf_counter()
    solver.step(dt)
    ti.sync()
    first = time.perf_counter() - t0
    _stage("warm-up")
    for _ in range(max(0, spec["warmup"] - 1)):
        solver.step(dt)
    ti.sync()
    steps, repeats = int(spec["steps"]), max(1, int(spec.get("repeats", 1)))
    if spec.get("profile"):
        _stage("profiled steps")
        ti.profiler.clear_kernel_profiler_info()
        t0 = time.perf_counter()
        for _ in range(steps):
            solver.step(dt)
        ti.sync()
        out["step_ms"] = 1e3 * (time.perf_counter() - t0) / steps
        out["profile"] = kernel_breakdown(steps)
    else:
        _stage("timed steps")
        chunk = [steps // repeats + (1 if k < steps % repeats else 0) for k in range(repeats)]
        per_step = []
        for k in chunk:
            if k == 0:
                continue
            ti.sync()
            t0 = time.perf_counter()
            for _ in range(k):
                solver.step(dt)
            ti.sync()
            per_step.append((time.perf_counter() - t0) / k)
        med, best = statistics.median(per_step), min(per_step)
        out.update(step_ms=1e3 * med, step_ms_best=1e3 * best, psteps_per_s=n / med,
                   psteps_per_s_best=n / best, first_step_s=first,
                   compile_s=max(first - med, 0.0))
    _stage("check")
    x = solver.ps.x.to_numpy()
    if not np.isfinite(x).all():
        bad = int(np.argmax(~np.isfinite(x).all(axis=1)))
        return dict(out, status="failed",
                    reason=f"non-finite position of particle {bad} after {steps + spec['warmup']} steps")
    try:
        out["taichi_compile_s"] = float(ti.lang.impl.get_runtime().prog.get_total_compilation_time())
    except Exception:
        pass
    out["field_mb"] = field_bytes() / 2 ** 20
    if info.arch == "cuda":
        out["device_mem_mb"] = cuda_device_mem_mb()
    out["rss_end_mb"] = rss_mb()
    out["peak_rss_mb"] = peak_rss_mb()
    out["wall_s"] = time.perf_counter() - t_all
    return out


def worker_main(spec_json: str) -> int:
    spec = json.loads(spec_json)
    try:
        res = worker(spec)
    except Exception as e:   # report, don't hide: the parent prints the reason in the CSV
        lines = [s.strip() for s in str(e).strip().splitlines() if s.strip()]
        msg = lines[-1] if lines else ""
        if len(lines) > 1:       # Taichi's compile errors: a location line, code, then the error
            msg += f" ({lines[0]})"
        res = dict(status="failed", reason=f"{type(e).__name__}: {msg}"[:400])
    print(RESULT + json.dumps(res, default=float), flush=True)
    return 0


# ====================================================================== in the parent

_TI_WARNING = re.compile(r"^\[[WE] [^\]]*\] \[[^\]]*\] (.*)$")


def _taichi_hint(stderr: str) -> str:
    """Taichi's first warning/error line (e.g. 'libcuda.so lib not found'), if any."""
    for line in stderr.splitlines():
        m = _TI_WARNING.match(line.strip())
        if m and "falling back" not in m.group(1):
            return m.group(1).strip()
    return ""


def run_subprocess(spec: dict, timeout: float) -> dict:
    """Run one spec in a fresh interpreter; always returns a result dict with status/reason."""
    cmd = [sys.executable, str(HERE), "--worker", json.dumps(spec)]
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=timeout, env=env)
        stdout, stderr, rc, timed_out = r.stdout, r.stderr, r.returncode, False
    except subprocess.TimeoutExpired as e:
        stdout = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        stderr = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
        rc, timed_out = None, True
    stages = [line[len(STAGE):] for line in stdout.splitlines() if line.startswith(STAGE)]
    stage = stages[-1] if stages else "start-up"
    res = None
    for line in stdout.splitlines():
        if line.startswith(RESULT):
            res = json.loads(line[len(RESULT):])
    if res is None:
        if timed_out:
            reason = f"timed out after {timeout:g} s during {stage}"
        elif rc is not None and rc < 0:
            try:
                sig = signal.Signals(-rc).name
            except ValueError:
                sig = f"signal {-rc}"
            reason = f"subprocess crashed ({sig}) during {stage}"
        else:
            tail = [s for s in stderr.strip().splitlines() if s.strip()]
            reason = f"subprocess exited with {rc} during {stage}" + (f": {tail[-1][:200]}" if tail else "")
        hint = _taichi_hint(stderr)
        if hint:
            reason += f"; Taichi: {hint}"
        res = dict(status="skipped" if stage == "init" else "failed", reason=reason)
    elif res["status"] == "skipped":
        hint = _taichi_hint(stderr)
        if hint and hint not in res["reason"]:
            res["reason"] += f"; Taichi: {hint}"
    res["reason"] = " ".join(str(res.get("reason", "")).split())   # one line
    res["stage"] = stage
    res.setdefault("wall_s", time.perf_counter() - t0)
    return res


def device_name(arch: str) -> str:
    """A short description of the device a backend runs on (best effort, never raises)."""
    def first_match(cmd, pattern):
        if shutil.which(cmd[0]) is None:
            return ""
        try:
            text = subprocess.run(cmd, capture_output=True, text=True, timeout=20).stdout
        except (OSError, subprocess.SubprocessError):
            return ""
        m = re.search(pattern, text, re.MULTILINE)
        return m.group(1).strip() if m else ""

    if arch == "cpu":
        name = ""
        try:
            with open("/proc/cpuinfo") as fh:
                m = re.search(r"^model name\s*:\s*(.*)$", fh.read(), re.MULTILINE)
                name = m.group(1).strip() if m else ""
        except OSError:
            import platform
            name = platform.processor()
        return f"{name} ({os.cpu_count()} logical CPUs)"
    if arch == "cuda":
        return first_match(["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"],
                           r"^(.+)$")
    if arch == "vulkan":
        name = first_match(["vulkaninfo", "--summary"], r"deviceName\s*=\s*(.*)$")
        kind = first_match(["vulkaninfo", "--summary"], r"deviceType\s*=\s*(.*)$")
        if "CPU" in kind:
            name += " [software Vulkan on the CPU]"
        return name
    if arch == "metal":
        import platform
        return platform.processor()
    return ""


def backend_label(arch: str, threads) -> str:
    return f"cpu-{threads}t" if arch == "cpu" else arch


def plan(args) -> list[dict]:
    specs = []
    for scene in args.scenes:
        for arch in args.archs:
            for threads in (args.cpu_threads if arch == "cpu" else [None]):
                for prec in args.precisions:
                    specs.append(dict(scene=scene, arch=arch, threads=threads, precision=prec,
                                      dp=args.dp[scene], steps=args.steps, warmup=args.warmup,
                                      repeats=args.repeats, offline_cache=not args.cold))
    return specs


def fmt(v, spec=".3g"):
    if v is None or v == "":
        return ""
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def run_all(args) -> tuple[list[dict], list[dict], list[str]]:
    rows, kernel_rows, tables = [], [], []
    init_failed = {}          # backend label -> reason: no need to start it again
    devices = {}
    for spec in plan(args):
        label = backend_label(spec["arch"], spec["threads"])
        if spec["arch"] not in devices:
            devices[spec["arch"]] = device_name(spec["arch"])
        row = dict(scene=spec["scene"], backend=label, arch="", threads=spec["threads"] or "",
                   precision=spec["precision"], dp=spec["dp"], steps=spec["steps"],
                   warmup=spec["warmup"], repeats=spec["repeats"],
                   offline_cache=int(spec["offline_cache"]))
        if label in init_failed:
            res = dict(status="skipped", reason=init_failed[label], stage="init")
        else:
            res = run_subprocess(spec, args.timeout)
            if res["status"] != "ok" and res.get("stage") == "init":
                init_failed[label] = res["reason"]
        row.update({k: v for k, v in res.items() if k in COLUMNS})
        row["device"] = devices[spec["arch"]] if res["status"] == "ok" else ""
        rows.append(row)
        if res["status"] == "ok":
            print(f"  {row['scene']:6s} {label:8s} {row['precision']}  n={row['n_particles']:>6}  "
                  f"build {row['build_s']:6.2f} s  first step {row['first_step_s']:6.2f} s  "
                  f"step {row['step_ms']:8.2f} ms  {row['psteps_per_s'] / 1e6:7.3f} M particle-steps/s  "
                  f"peak RSS {row['peak_rss_mb']:.0f} MiB", flush=True)
        else:
            print(f"  {row['scene']:6s} {label:8s} {row['precision']}  {res['status']}: {res['reason']}",
                  flush=True)
        if args.profile and res["status"] == "ok":
            pspec = dict(spec, profile=True, steps=args.profile_steps, repeats=1)
            pres = run_subprocess(pspec, args.timeout)
            if pres["status"] != "ok":
                print(f"    profile {pres['status']}: {pres['reason']}")
                continue
            kr, table = profile_rows(row, pres)
            kernel_rows += kr
            tables.append(table)
    add_speedups(rows)
    return rows, kernel_rows, tables


_TASK = re.compile(r"^(?P<kernel>.+?)_c\d+_\d+_kernel_\d+_(?P<kind>.+)$")


def profile_rows(row: dict, pres: dict):
    """Per-task and per-kernel rows from one profiled run, and a printable summary."""
    prof = pres["profile"]
    steps = prof["steps"]
    total = max(prof["total_ms"], 1e-12)
    base = dict(scene=row["scene"], backend=row["backend"], precision=row["precision"])
    out, per_kernel = [], {}
    for t in sorted(prof["tasks"], key=lambda t: -t["total_ms"]):
        m = _TASK.match(t["task"])
        kernel = m.group("kernel") if m else t["task"]
        out.append(dict(base, level="task", kernel=kernel, task=t["task"], calls=t["calls"],
                        total_ms=t["total_ms"], mean_ms=t["total_ms"] / max(t["calls"], 1),
                        min_ms=t["min_ms"], max_ms=t["max_ms"], ms_per_step=t["total_ms"] / steps,
                        share=t["total_ms"] / total))
        k = per_kernel.setdefault(kernel, dict(calls=0, total_ms=0.0, tasks=0))
        k["total_ms"] += t["total_ms"]
        k["tasks"] += 1
        k["calls"] = max(k["calls"], t["calls"])
    for kernel, k in sorted(per_kernel.items(), key=lambda kv: -kv[1]["total_ms"]):
        out.append(dict(base, level="kernel", kernel=kernel, task=f"{k['tasks']} tasks",
                        calls=k["calls"], total_ms=k["total_ms"],
                        mean_ms=k["total_ms"] / max(k["calls"], 1), min_ms="", max_ms="",
                        ms_per_step=k["total_ms"] / steps, share=k["total_ms"] / total))
    step_ms = pres["step_ms"]
    kernel_ms = prof["total_ms"] / steps
    out.append(dict(base, level="outside kernels", kernel="(python, launches, syncs)", task="",
                    calls=steps, total_ms=max(step_ms - kernel_ms, 0.0) * steps, mean_ms="",
                    min_ms="", max_ms="", ms_per_step=max(step_ms - kernel_ms, 0.0),
                    share=""))
    lines = [f"== {row['scene']} on {row['backend']} {row['precision']} (n = {row['n_particles']}, "
             f"{steps} profiled steps): {step_ms:.3f} ms per step, of which {kernel_ms:.3f} ms in "
             f"kernels ({100 * kernel_ms / max(step_ms, 1e-12):.0f} %)"]
    for kernel, k in sorted(per_kernel.items(), key=lambda kv: -kv[1]["total_ms"]):
        lines.append(f"   {kernel:40s} {k['total_ms'] / steps:9.3f} ms/step  "
                     f"{100 * k['total_ms'] / total:5.1f} %")
    summary = "\n".join(lines)
    print(summary)
    return out, summary + "\n\nTaichi's table:\n" + prof["table"]


def add_speedups(rows):
    base = {(r["scene"], r["precision"]): r["psteps_per_s"] for r in rows
            if r["status"] == "ok" and r["backend"] == "cpu-1t"}
    for r in rows:
        b = base.get((r["scene"], r["precision"]))
        r["speedup_vs_cpu1"] = r["psteps_per_s"] / b if (r["status"] == "ok" and b) else ""


def write_csv(path, rows, columns):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: ("" if r.get(c) is None else r.get(c, "")) for c in columns})


def plot(rows, png, title_extra=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    precs = list(dict.fromkeys(r["precision"] for r in rows))
    fig, axes = plt.subplots(2, len(scenes), figsize=(6.5 * len(scenes), 7.5), dpi=110, squeeze=False)
    width = 0.8 / max(len(precs), 1)
    skipped = {}
    for c, scene in enumerate(scenes):
        sub = [r for r in rows if r["scene"] == scene]
        labels = list(dict.fromkeys(r["backend"] for r in sub))
        xs = np.arange(len(labels))
        n = next((r["n_particles"] for r in sub if r["status"] == "ok"), None)
        for p, prec in enumerate(precs):
            rate, comp = [], []
            for lab in labels:
                r = next((r for r in sub if r["backend"] == lab and r["precision"] == prec), None)
                ok = r is not None and r["status"] == "ok"
                rate.append(r["psteps_per_s"] / 1e6 if ok else 0.0)
                comp.append(r["first_step_s"] if ok else 0.0)
                if r is not None and not ok:
                    skipped.setdefault(f"{lab} {prec}", r["reason"])
            off = (p - (len(precs) - 1) / 2) * width
            ax = axes[0, c]
            bars = ax.bar(xs + off, rate, width, label=prec)
            for lab, b, v in zip(labels, bars, rate):
                r = next((r for r in sub if r["backend"] == lab and r["precision"] == prec), None)
                if r is None:
                    continue
                if r["status"] == "ok":
                    s = r.get("speedup_vs_cpu1")
                    txt = f"{v:.2f}" + (f"\n{s:.2f}x" if isinstance(s, float) else "")
                else:
                    txt = "n/a"
                ax.annotate(txt, (b.get_x() + b.get_width() / 2, b.get_height()), ha="center",
                            va="bottom", fontsize=7)
            axes[1, c].bar(xs + off, comp, width, label=prec)
        for row_ax, ylabel in ((axes[0, c], "M particle-steps/s (steady)"),
                               (axes[1, c], "first step [s] (compile + 1 step)")):
            row_ax.set_xticks(xs, labels)
            row_ax.set_ylabel(ylabel)
            row_ax.grid(axis="y", alpha=0.3)
            row_ax.legend(fontsize=8)
        axes[0, c].set_title(f"{scene} (n = {n}){title_extra}\nlabel: M p-steps/s and speed-up over cpu-1t")
        axes[0, c].margins(y=0.2)
    if skipped:
        import textwrap
        note = "\n".join(textwrap.shorten(f"{k}: {v}", 150) for k, v in skipped.items())
        fig.text(0.01, 0.005, "not run: " + note.replace("\n", "\n         "), fontsize=7, va="bottom",
                 family="monospace")
        fig.tight_layout(rect=(0, 0.02 + 0.018 * len(skipped), 1, 1))
    else:
        fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="backends", description=__doc__.splitlines()[0])
    p.add_argument("--scenes", default="slope,ground", help="comma-separated: slope, ground")
    p.add_argument("--archs", default=None,
                   help=f"comma-separated backends (default: {','.join(BACKENDS)}; --quick: cpu)")
    p.add_argument("--cpu-threads", default="1,2", help="CPU thread counts to run (default 1,2)")
    p.add_argument("--precisions", default=None, help="comma-separated: f32, f64 (default both; --quick f32)")
    p.add_argument("--dp", type=float, default=None,
                   help="particle spacing [m] of every scene (default: slope 0.25, ground 0.125)")
    p.add_argument("--steps", type=int, default=None, help="timed steps (default 200; --quick 6)")
    p.add_argument("--warmup", type=int, default=None,
                   help="steps before timing, the compiling first one included (default 10; --quick 2)")
    p.add_argument("--repeats", type=int, default=None,
                   help="timed chunks; the median chunk is reported (default 3; --quick 2)")
    p.add_argument("--profile", action="store_true", help="add Taichi's kernel-profiler breakdown")
    p.add_argument("--profile-steps", type=int, default=None, help="profiled steps (default 50; --quick 3)")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per subprocess")
    p.add_argument("--cold", action="store_true",
                   help="disable Taichi's offline kernel cache (compile times from cold)")
    p.add_argument("--quick", action="store_true",
                   help="tiny CI run: dp = 1.0, 6 steps, CPU only, f32 (explicit flags win)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--no-progress", action="store_true", help="accepted for uniformity; no bar here")
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    return p


def _csv_list(s: str, allowed=None, name="") -> list[str]:
    from taichi_sph.errors import ConfigError
    items = [x.strip() for x in s.split(",") if x.strip()]
    if not items:
        raise ConfigError(f"--{name} is empty")
    if allowed is not None:
        bad = [x for x in items if x not in allowed]
        if bad:
            raise ConfigError(f"--{name}: unknown {', '.join(bad)}; choose from {', '.join(allowed)}")
    return items


def resolve(a):
    """Fill the defaults (which depend on --quick) and check every flag."""
    from taichi_sph.errors import ConfigError
    q = a.quick
    a.scenes = _csv_list(a.scenes, SCENES, "scenes")
    a.archs = _csv_list(a.archs or ("cpu" if q else ",".join(BACKENDS)), BACKENDS, "archs")
    a.precisions = _csv_list(a.precisions or ("f32" if q else "f32,f64"), ("f32", "f64"), "precisions")
    try:
        a.cpu_threads = [int(t) for t in _csv_list(a.cpu_threads, None, "cpu-threads")]
    except ValueError:
        raise ConfigError(f"--cpu-threads must be integers, got {a.cpu_threads!r}") from None
    if any(t < 1 for t in a.cpu_threads):
        raise ConfigError("--cpu-threads must be positive")
    dp = a.dp if a.dp is not None else (1.0 if q else None)
    a.dp = {s: dp if dp is not None else DEFAULT_DP[s] for s in SCENES}
    a.steps = a.steps if a.steps is not None else (6 if q else 200)
    a.warmup = a.warmup if a.warmup is not None else (2 if q else 10)
    a.repeats = a.repeats if a.repeats is not None else (2 if q else 3)
    a.profile_steps = a.profile_steps if a.profile_steps is not None else (3 if q else 50)
    for name in ("steps", "warmup", "repeats", "profile_steps"):
        if getattr(a, name) < 1:
            raise ConfigError(f"--{name.replace('_', '-')} must be at least 1")
    if a.repeats > a.steps:
        a.repeats = a.steps
    if any(v <= 0 or not math.isfinite(v) for v in a.dp.values()):
        raise ConfigError("--dp must be positive")
    return a


def _main(argv=None) -> int:
    a = parser().parse_args(argv)
    if a.worker is not None:
        return worker_main(a.worker)
    a = resolve(a)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(f"backends: scenes {','.join(a.scenes)}; backends {','.join(a.archs)} "
          f"(CPU threads {','.join(map(str, a.cpu_threads))}); {','.join(a.precisions)}; "
          f"{a.steps} timed steps after {a.warmup}; one subprocess each", flush=True)
    rows, kernel_rows, tables = run_all(a)
    write_csv(out / "backends.csv", rows, COLUMNS)
    plot(rows, out / "backends.png")
    written = [out / "backends.csv", out / "backends.png"]
    if a.profile:
        write_csv(out / "backends_kernels.csv", kernel_rows, KERNEL_COLUMNS)
        (out / "backends_profile.txt").write_text("\n\n".join(tables))
        written += [out / "backends_kernels.csv", out / "backends_profile.txt"]
    skipped = {(r["backend"], r["precision"]): r["reason"] for r in rows if r["status"] != "ok"}
    if skipped:
        print("not run:")
        for (lab, prec), why in skipped.items():
            print(f"  {lab} {prec}: {why}")
    for r in rows:
        if r["status"] == "ok" and isinstance(r.get("speedup_vs_cpu1"), float) and r["backend"] != "cpu-1t":
            print(f"  speed-up {r['scene']} {r['backend']} {r['precision']} over cpu-1t: "
                  f"{r['speedup_vs_cpu1']:.2f}x")
    print(f"done in {time.perf_counter() - t0:.0f} s; wrote " + ", ".join(str(p) for p in written))
    return 0 if any(r["status"] == "ok" for r in rows) else 1


def main(argv=None) -> int:
    from taichi_sph.runner import cli_main
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
