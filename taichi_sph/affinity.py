"""CPU placement of Taichi's worker threads (see :func:`pin_workers`).

Kept apart from :mod:`taichi_sph.backend` because it defines a Taichi kernel (that module's
postponed annotations would hide the kernel's argument types from Taichi).
"""
import os
import threading

import taichi as ti


def can_pin() -> bool:
    """Linux with per-thread affinity and /proc: what :func:`pin_workers` needs."""
    return hasattr(os, "sched_setaffinity") and os.path.isdir("/proc/self/task")


def _run_ns(tid: int) -> int:
    """CPU time a thread of this process has run, in ns (0 if it is gone)."""
    try:
        with open(f"/proc/self/task/{tid}/schedstat") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0


@ti.kernel
def _spin(m: ti.i32) -> ti.f32:
    """A parallel loop long enough for every worker to take part (its sum is unused)."""
    acc = 0.0
    ti.loop_config(block_dim=16)
    for i in range(m):
        x = ti.cast(i, ti.f32) * 1e-6
        for _ in range(400):
            x = x * 0.999 + 1e-3
        acc += x
    return acc


def pin_workers(n: int) -> tuple:
    """Bind Taichi's CPU worker threads, one per CPU round robin, and return the CPUs.

    On the project's 2-vCPU virtual machine the scheduler now and then places both workers of
    a parallel loop on one vCPU for a while (their wake-ups are short and it keeps a wakee near
    its waker), and the slope's steps then take up to twice as long; bound to a CPU each they do
    not: 600-step windows of the slope on 2 threads ran at 5.0-5.55e6 particle-steps/s bound
    against 3.95-5.3e6 unbound, alternating in one hour (benchmarks/README.md, "Speed").

    The workers are found by running :func:`_spin` (again, up to eight times, until ``n``
    threads have each taken a fair share of it) and taking the ``n`` threads that ran most
    (Taichi names no thread); the launching thread stays free. Results do not depend on it
    (nothing but the placement changes). Returns ``()`` where nothing could be found or bound.
    """
    main = threading.get_native_id()
    try:
        _spin(256)                                # compile, and start the pool
        tids = [int(t) for t in os.listdir("/proc/self/task") if int(t) != main]
        before = {t: _run_ns(t) for t in tids}
        for _ in range(8):                        # a busy machine may starve a worker a while
            _spin(1 << 15)
            ran = {t: _run_ns(t) - before[t] for t in tids}
            top = sorted(ran.values(), reverse=True)[:n]
            if len(top) == n and top[-1] >= 0.2 * top[0] > 0:
                break
        busy = [t for t in sorted(tids, key=lambda t: -ran[t]) if ran[t] > 0][:n]
        cpus = sorted(os.sched_getaffinity(0))
        pinned = []
        for k, t in enumerate(sorted(busy)):
            c = cpus[k % len(cpus)]
            os.sched_setaffinity(t, {c})
            pinned.append(c)
        return tuple(pinned)
    except OSError:
        return ()
