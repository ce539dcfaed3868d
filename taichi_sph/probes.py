"""Two small parts of :class:`~taichi_sph.solid2d.Solid2D`: the excitation (the input record
as a body force of the solver's frame) and the probes (named particles whose velocity and
absolute acceleration are recorded while the run goes). Each owns its fields; the solver
reaches them through the ``ti.func`` s below, inside its second sweep."""
import numpy as np
import taichi as ti


@ti.data_oriented
class Excitation:
    """The input acceleration a_g(t) [m/s^2]: the record ``acc`` sampled every ``dt`` [s],
    interpolated linearly, zero before t = 0 and after its end, times ``scale`` (1 unless a
    scene changes it)."""

    def __init__(self, acc, dt: float, dtype):
        acc = np.zeros(2) if acc is None else np.asarray(acc, float)
        self.motion = ti.field(float, shape=max(2, len(acc)))
        self.motion.from_numpy(np.pad(acc, (0, max(0, 2 - len(acc)))).astype(dtype))
        self.n = len(acc)
        self.dt = float(dt)
        self.scale = ti.field(float, shape=())
        self.scale[None] = 1.0

    @ti.func
    def acc(self, t):
        s = t / self.dt
        k = int(ti.floor(s))
        a = 0.0
        if k >= 0 and k < self.n - 1:
            f = s - k
            a = (1.0 - f) * self.motion[k] + f * self.motion[k + 1]
        return a * self.scale[None]


@ti.data_oriented
class Probes:
    """Named particles (``probes``: {name: particle index}; none: one placeholder) recorded
    every ``record_every`` steps into ``n_records`` slots: the velocity in the solver's frame
    and the absolute acceleration."""

    def __init__(self, probes: dict | None, record_every: int, n_records: int):
        self.names = list((probes or {}).keys())
        idx = list((probes or {}).values()) or [0]
        self.n = len(idx)
        self.idx = ti.field(ti.i32, shape=self.n)
        self.idx.from_numpy(np.asarray(idx, np.int32))
        self.pid = np.asarray(idx, np.int32)          # the probes' particles, original order
        self.record_every = int(record_every)
        self.n_records = int(n_records)
        self.rec_v = ti.Vector.field(2, float, shape=(self.n_records, self.n))
        self.rec_a = ti.Vector.field(2, float, shape=(self.n_records, self.n))

    @ti.func
    def record(self, r, v: ti.template(), acc: ti.template(), ag):
        """Slot ``r``: each probe's velocity ``v`` and acceleration ``acc`` + a_g e_x."""
        for p in range(self.n):
            q = self.idx[p]
            self.rec_v[r, p] = v[q]
            self.rec_a[r, p] = acc[q] + ti.Vector([ag, 0.0])

    def follow(self, order):
        """After a cell sort (``order[original index]`` = slot): where the probes are now."""
        self.idx.from_numpy(np.asarray(order)[self.pid].astype(np.int32))

    def records(self, n: int | None = None) -> tuple:
        """(v, a) float arrays (n, n_probes, 2), the first ``n`` records (None: all kept)."""
        n = self.n_records if n is None else min(int(n), self.n_records)
        return (self.rec_v.to_numpy()[:n].astype(float), self.rec_a.to_numpy()[:n].astype(float))
