"""NeighbourGrid: grid-hashed neighbour search by counting sort.

Cells are squares (cubes) of side ``cell_size`` >= the kernel support 2h covering the domain box
``[lo, hi]``. A rebuild:

1. ``cell id`` of every particle (a particle outside the box is an error, never clamped);
2. particles counted per cell, an exclusive prefix sum gives each cell's start;
3. a counting sort writes particle indices cell by cell (serial and in index order, so the
   neighbour lists, and hence every sum, are deterministic run to run);
4. every particle scans the 3^dim cells around its own (bounds-checked at every edge, cell 0
   included) and stores the neighbours within the support — itself included — with the kernel
   value W_ij and gradient grad_i W_ij cached per pair, so every physics pass of a step reuses them.

More than ``max_neighbours`` within the support raises :class:`NeighbourError` instead of
dropping any.
"""

import math

import numpy as np
import taichi as ti

from . import kernels
from .errors import ConfigError, NeighbourError

ERR_NONE, ERR_OUTSIDE, ERR_OVERFLOW, ERR_NAN, ERR_CANDIDATES = 0, 1, 2, 3, 4


def lattice_capacity(radius: float, dim: int, headroom: float = 2.0) -> int:
    """Slots for the neighbours within ``radius`` (in lattice spacings) of a particle of a full
    lattice, times ``headroom``, plus 8: how far a neighbourhood may be squeezed before a list
    of this size overflows."""
    vol = {1: 2 * radius, 2: math.pi * radius * radius, 3: 4.0 / 3.0 * math.pi * radius ** 3}[dim]
    return int(headroom * vol) + 8


@ti.data_oriented
class NeighbourGrid:
    def __init__(self, dim: int, n: int, lo, hi, h: float, max_neighbours: int | None = None,
                 cell_size: float | None = None, kernel_values: bool = True,
                 dp: float | None = None):
        """``kernel_values=False``: the search stores only the neighbours and grad W, not W
        itself (``w`` is then not kept; what reads it - interpolation, Shepard sums, the
        artificial stress - refuses such a grid). A Lagrangian solid that needs only
        gradients saves a store per pair and step (pass 1 of the slope step 13 % faster at
        its fastest).

        ``max_neighbours``: the per-particle capacity (more within 2h raises
        :class:`NeighbourError`). Default: with the lattice spacing ``dp`` given, twice the
        count of a full lattice within the support plus 8 (a neighbourhood would have to be
        squeezed to half its area to overflow); without it, the count at kh = 4 with 50 %
        headroom. A tight capacity keeps each particle's row of neighbours short, which the
        sweeps read faster (slope step: pass 1 about 6 % and pass 2 about 8 % faster at their
        fastest with 48 slots instead of 84)."""
        self.dim, self.n, self.h = dim, int(n), float(h)
        self.kernel_values = bool(kernel_values)
        self.support = 2.0 * self.h
        self.cell_size = float(cell_size) if cell_size else self.support
        if self.cell_size < self.support:
            raise NeighbourError(f"cell size {self.cell_size} is smaller than the support 2h={self.support}")
        self.lo = np.asarray(lo, dtype=float).reshape(dim)
        self.hi = np.asarray(hi, dtype=float).reshape(dim)
        if np.any(self.hi <= self.lo):
            raise NeighbourError(f"domain box is empty: lo={self.lo}, hi={self.hi}")
        ncell = np.maximum(1, np.ceil((self.hi - self.lo) / self.cell_size).astype(int))
        self.ncell = tuple(int(c) for c in ncell)
        self.n_cells = int(np.prod(ncell))
        if max_neighbours is None:
            if dp is not None:
                if not dp > 0:
                    raise NeighbourError(f"lattice spacing dp={dp} must be positive")
                # twice a full lattice of spacing dp within the support
                max_neighbours = lattice_capacity(self.support / float(dp), dim, 2.0)
            else:
                # a full lattice at dp = support / kh, kh <= 4, with 50 % headroom
                max_neighbours = lattice_capacity(4.0, dim, 1.5)
        self.max_neighbours = int(max_neighbours)
        self._lo = ti.Vector(self.lo.tolist())
        self._ncell = ti.Vector(list(self.ncell), dt=ti.i32)
        self.cell_of = ti.field(ti.i32, shape=n)
        self.cell_count = ti.field(ti.i32, shape=self.n_cells)
        self.cell_start = ti.field(ti.i32, shape=self.n_cells + 1)
        self.sorted_idx = ti.field(ti.i32, shape=n)
        self.count = ti.field(ti.i32, shape=n)
        # one scratch slot past max_neighbours, where an overflowing search writes
        slots = self.max_neighbours + 1
        self.nbr = ti.field(ti.i32, shape=(n, slots))
        self.w = ti.field(float, shape=(n, slots))
        self.dw = ti.Vector.field(dim, float, shape=(n, slots))
        self.err = ti.field(ti.i32, shape=3)   # code, particle, count
        self.builds = 0

    # ------------------------------------------------------------------ kernels
    @ti.func
    def cell_coord(self, p):
        return ti.floor((p - self._lo) / self.cell_size, ti.i32)

    @ti.func
    def flat(self, c):
        idx = c[0]
        if ti.static(self.dim >= 2):
            idx = idx * self._ncell[1] + c[1]
        if ti.static(self.dim == 3):
            idx = idx * self._ncell[2] + c[2]
        return idx

    @ti.kernel
    def _bin(self, x: ti.template(), n: ti.i32):
        self.bin_func(x, n)

    @ti.func
    def bin_func(self, x: ti.template(), n: ti.i32):
        """Steps 1-3, as top-level loops of the calling kernel (call it at kernel scope).
        Every loop is serial: each is a few operations per particle or cell, and a parallel
        loop's start (waking the worker threads) costs more than that on a virtual machine
        (~0.1 ms each, measured); serial also keeps the counting sort deterministic."""
        ti.loop_config(serialize=True)
        for e in range(3):
            self.err[e] = 0
        ti.loop_config(serialize=True)
        for c in range(self.n_cells):
            self.cell_count[c] = 0
        ti.loop_config(serialize=True)
        for i in range(n):
            p = x[i]
            c = self.cell_coord(p)
            inside = True
            for d in ti.static(range(self.dim)):
                if c[d] < 0 or c[d] >= self._ncell[d]:
                    inside = False
                if p[d] != p[d]:
                    inside = False
            if inside:
                f = self.flat(c)
                self.cell_of[i] = f
                self.cell_count[f] += 1
            else:
                self.cell_of[i] = -1
                if ti.atomic_max(self.err[0], ERR_OUTSIDE) < ERR_OUTSIDE:
                    self.err[1] = i
        # exclusive prefix sum and counting sort
        ti.loop_config(serialize=True)
        for c in range(self.n_cells + 1):
            if c == 0:
                self.cell_start[0] = 0
            else:
                self.cell_start[c] = self.cell_start[c - 1] + self.cell_count[c - 1]
        ti.loop_config(serialize=True)
        for c in range(self.n_cells):
            self.cell_count[c] = 0
        ti.loop_config(serialize=True)
        for i in range(n):
            f = self.cell_of[i]
            if f >= 0:
                self.sorted_idx[self.cell_start[f] + self.cell_count[f]] = i
                self.cell_count[f] += 1

    @ti.func
    def cell_span(self, c):
        """(start, end) into ``sorted_idx`` of cell ``c``; empty outside the grid."""
        s0, s1 = 0, 0
        ok = True
        for d in ti.static(range(self.dim)):
            if c[d] < 0 or c[d] >= self._ncell[d]:
                ok = False
        if ok:
            f = self.flat(c)
            s0, s1 = self.cell_start[f], self.cell_start[f + 1]
        return s0, s1

    @ti.func
    def store(self, i, k, j, rij, r):
        """Record j as neighbour k of i (r = |rij| < 2h) with W_ij and grad_i W_ij cached;
        returns grad_i W_ij. Past ``max_neighbours`` the scratch slot is overwritten and
        :meth:`finish` flags the overflow."""
        wv, g = kernels.w_dw(rij, r, self.h, self.dim)
        kk = ti.min(k, self.max_neighbours)
        self.nbr[i, kk] = j
        if ti.static(self.kernel_values):
            self.w[i, kk] = wv
        self.dw[i, kk] = g
        return g

    @ti.func
    def finish(self, i, k):
        self.count[i] = ti.min(k, self.max_neighbours)
        if k > self.max_neighbours:
            ti.atomic_max(self.err[2], k)
            if ti.atomic_max(self.err[0], ERR_OVERFLOW) < ERR_OVERFLOW:
                self.err[1] = i

    @ti.kernel
    def _search(self, x: ti.template(), n: ti.i32):
        s2 = self.support * self.support
        for i in range(n):
            k = 0
            if self.cell_of[i] >= 0:
                base = self.cell_coord(x[i])
                for off in ti.grouped(ti.ndrange(*([(-1, 2)] * self.dim))):
                    s0, s1 = self.cell_span(base + off)
                    for s in range(s0, s1):
                        j = self.sorted_idx[s]
                        rij = x[i] - x[j]
                        r2 = rij.norm_sqr()
                        if r2 < s2:
                            self.store(i, k, j, rij, ti.sqrt(r2))
                            k += 1
            self.finish(i, k)

    # ------------------------------------------------------------------ Python API
    def build(self, x, n: int | None = None) -> None:
        """Rebuild from the position field ``x`` (first ``n`` particles); raises on error.
        (Solid2D fuses steps 1-4 into its own pass: :meth:`bin_func`, :meth:`cell_span`,
        :meth:`store`, :meth:`finish`, then :meth:`check`.)"""
        n = self.n if n is None else int(n)
        self._bin(x, n)
        self._search(x, n)
        self.builds += 1
        self.check(x)

    def check(self, x) -> None:
        """Raise :class:`NeighbourError` for what the last build flagged (outside, overflow)."""
        code = int(self.err[0])
        if code:
            self._raise(code, int(self.err[1]), int(self.err[2]), x)

    def _raise(self, code, i, kmax, x):
        p = x[i]
        pos = [float(p[d]) for d in range(self.dim)]
        if code == ERR_CANDIDATES:
            raise NeighbourError(
                f"particle {i} at {pos} has {kmax} candidate neighbours within the support plus "
                f"the Verlet skin, more than the solver's candidate list holds; particles are "
                f"clumped, or lower the skin")
        if code == ERR_OUTSIDE:
            raise NeighbourError(
                f"particle {i} at {pos} is outside the neighbour-grid domain "
                f"[{self.lo.tolist()}, {self.hi.tolist()}] (or its position is NaN)")
        raise NeighbourError(
            f"particle {i} at {pos} has {kmax} neighbours within the support 2h={self.support:g}, "
            f"more than max_neighbours={self.max_neighbours}; particles are clumped, or raise "
            f"max_neighbours")

    def lists(self) -> list[np.ndarray]:
        """Neighbour index lists (sorted) as NumPy, for tests and debugging."""
        cnt = self.count.to_numpy()
        nb = self.nbr.to_numpy()
        return [np.sort(nb[i, :cnt[i]]) for i in range(self.n)]


@ti.data_oriented
class VerletLists:
    """Verlet candidates of a moving (Lagrangian) body over a :class:`NeighbourGrid`: at a
    binning of the grid every particle lists the particles within 2h + skin (:meth:`list_func`,
    called inside the caller's own sweep). While no particle has moved skin/2 since that binning
    a pair within 2h now was within 2h + skin then, so the neighbours within 2h are found
    exactly from the candidates at every step, and the grid is binned again only when
    :meth:`rebin` says so (skin = 0: at every step). ``skin`` is a fraction of the support 2h;
    ``active=False`` (a body that does not move) keeps one-slot lists and never bins.

    The largest squared displacement since the binning is gathered by :meth:`moved` in the
    caller's position update and handed to :meth:`after_step`."""

    def __init__(self, grid: NeighbourGrid, n: int, dp: float, skin: float = 0.0,
                 active: bool = True):
        self.grid = grid
        self.skin = float(skin) * grid.support if active else 0.0
        if self.skin < 0.0:
            raise ConfigError(f"skin must be >= 0 (a fraction of the support 2h), got {skin!r}")
        rc = grid.support + self.skin
        self.rc2 = rc * rc
        self.rings = max(1, int(math.ceil(rc / grid.cell_size - 1e-9)))
        # the same headroom as the lattice-sized neighbour lists, over the larger radius
        self.max_cand = max(grid.max_neighbours, lattice_capacity(rc / dp, grid.dim, 2.0)) \
            if active else 1
        self.cand = ti.field(ti.i32, shape=(n if active else 1, self.max_cand))
        self.ncand = ti.field(ti.i32, shape=n)
        self.x_bin = ti.Vector.field(grid.dim, float, shape=n)
        self.disp2 = ti.field(float, shape=())
        self.need_bin = True
        self.n_bins = 0

    @ti.func
    def list_func(self, x: ti.template(), i):
        """List the particles within 2h + skin of i from the grid's binning (its candidates);
        more than ``max_cand`` flags ERR_CANDIDATES in the grid's error record."""
        R = ti.static(self.rings)
        xi = x[i]
        self.x_bin[i] = xi
        c = 0
        if self.grid.cell_of[i] >= 0:
            base = self.grid.cell_coord(xi)
            for off in ti.grouped(ti.ndrange(*([(-R, R + 1)] * self.grid.dim))):
                s0, s1 = self.grid.cell_span(base + off)
                for q in range(s0, s1):
                    j = self.grid.sorted_idx[q]
                    if (xi - x[j]).norm_sqr() < self.rc2:
                        self.cand[i, ti.min(c, self.max_cand - 1)] = j
                        c += 1
        self.ncand[i] = ti.min(c, self.max_cand)
        if c > self.max_cand:
            ti.atomic_max(self.grid.err[2], c)
            if ti.atomic_max(self.grid.err[0], ERR_CANDIDATES) < ERR_CANDIDATES:
                self.grid.err[1] = i

    @ti.func
    def moved(self, i, xn):
        """Particle i is now at ``xn``: keep the largest squared move since the binning."""
        ti.atomic_max(self.disp2[None], (xn - self.x_bin[i]).norm_sqr())

    def rebin(self) -> bool:
        """Whether the coming rebuild must bin the grid and list the candidates again."""
        return self.need_bin or self.skin == 0.0

    def binned(self):
        self.n_bins += 1

    def after_step(self, d2: float):
        """``d2``: the largest squared move since the binning (from :meth:`moved`)."""
        # a pair within 2h now was within 2h + skin at the binning if nobody moved skin/2
        self.need_bin = d2 >= (0.45 * self.skin) ** 2


class CellOrder:
    """Memory locality of a moving body over a :class:`NeighbourGrid`: every ``every`` steps
    (0: never) the particles are permuted into the grid's cell order, so that a particle's
    neighbours sit near it in memory (they drift apart as a body deforms). ``pid[slot]`` is the
    particle in a slot (permuted with the other fields), ``order`` = argsort(pid) maps the slots
    back (None while unsorted), so everything handed out can stay in the original order."""

    def __init__(self, grid: NeighbourGrid, n: int, every: int = 0):
        self.grid = grid
        self.every = int(every)
        self.pid = ti.field(ti.i32, shape=n)
        self.pid.from_numpy(np.arange(n, dtype=np.int32))
        self.order = None
        self.n_sorts = 0

    def due(self, step_count: int) -> bool:
        """Whether the step after ``step_count`` steps starts with a sort."""
        return bool(self.every and step_count and step_count % self.every == 0)

    def permute(self, x, fields) -> np.ndarray:
        """Bin the grid at ``x`` and permute every field of ``fields`` (``pid`` among them) into
        its cell order; returns the new ``order``."""
        self.grid.build(x)
        perm = self.grid.sorted_idx.to_numpy()
        for f in fields:
            f.from_numpy(f.to_numpy()[perm])
        self.order = np.argsort(self.pid.to_numpy())
        self.n_sorts += 1
        return self.order

    def original(self, a: np.ndarray) -> np.ndarray:
        """A per-slot array in the original particle order."""
        return a if self.order is None else a[self.order]
