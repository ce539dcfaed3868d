#!/usr/bin/env python
"""Experiment: a higher-order interior gradient for the Case 3 elastic check.

The undamped whole-record elastic check misses the required figures by the interior dispersion
of the collocated CSPM gradient pair (benchmarks/README.md, "Case 3 elastic check"). This script
asks how much a gradient exact for cubics would give back, without changing the package: it
builds the ground scene as usual, then replaces, for the interior particles only (at least 2h
from the base and from the surface; ``--all-rows`` takes every particle), the CSPM gradient
weights V_j L_i grad W_ij by generalised-MLS weights g_ij exact for the 9 monomials of degree
1-3 over the same support (the moment matrix of the kernel-weighted monomials inverted per
particle), so that both the strain rate sum_j (v_j - v_i) (x) g_ij and the difference-form
divergence sum_j (sigma_j - sigma_i) g_ij use them; the at-rest balance is then recomputed.
Point-B velocity against the undamped 1D FEM, eta over the first quarter, half and the whole
window. kh >= 2.5 (at kh 2 the lattice support holds only 8 neighbours for 9 monomials).

Not a method of the package: the artificial and Laplacian viscosities read the same stored
gradient, so they too see the new weights here.

Run: ``python benchmarks/ground_gradient_experiment.py [--dp 0.5] [--kh 2.5] [--t-end 40.95]
[--gradient cubic|cspm] [--all-rows] [--laplacian 0.01] [--threads 2]``.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from taichi_sph.errors import ConfigError  # noqa: E402
from taichi_sph.runner import add_backend_args, cli_main  # noqa: E402


def cubic_weights(x, vol, nbr, cnt, h, rows, w_of_r):
    """GMLS gradient weights (k, 2) for each particle i in ``rows``: sum_k g_ik p(x_jk - x_i)
    = grad p(0) for p in {x, y, x^2, xy, y^2, x^3, x^2 y, x y^2, y^3} (lengths scaled by h)."""
    out = {}
    D = np.zeros((2, 9))
    D[0, 0] = D[1, 1] = 1.0 / h
    for i in rows:
        js = nbr[i, :cnt[i]]
        d = (x[js] - x[i]) / h
        w = vol[js] * w_of_r(np.linalg.norm(d, axis=1) * h)
        dx, dy = d[:, 0], d[:, 1]
        P = np.stack([dx, dy, dx * dx, dx * dy, dy * dy, dx ** 3, dx * dx * dy, dx * dy * dy,
                      dy ** 3], 1)
        M = (P * w[:, None]).T @ P
        A = np.linalg.solve(M, D.T).T            # M is symmetric
        out[i] = w[:, None] * (P @ A.T)
    return out


def _main(argv=None):
    p = argparse.ArgumentParser(prog="ground_gradient_experiment", description=__doc__.splitlines()[0])
    p.add_argument("--dp", type=float, default=0.5)
    p.add_argument("--kh", type=float, default=2.5)
    p.add_argument("--t-end", type=float, default=None, help="default: the whole record")
    p.add_argument("--gradient", choices=("cubic", "cspm"), default="cubic")
    p.add_argument("--all-rows", action="store_true", help="the cubic weights on every particle")
    p.add_argument("--laplacian", type=float, default=None, help="Laplacian viscosity alpha "
                   "(default: the scene's, 0.01)")
    add_backend_args(p, "benchmarks/out")
    a = p.parse_args(argv)
    if a.gradient == "cubic" and a.kh < 2.5:
        raise ConfigError(f"--kh {a.kh:g}: the cubic fit needs kh >= 2.5 (9 monomials)")
    from taichi_sph import backend
    backend.init(a.arch, a.threads, a.precision)
    import taichi_sph.scenes.ground_2d as g2
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.kernels import w_np
    from taichi_sph.metrics import eta
    from taichi_sph.reference.column_fem import solve_column_fem
    from taichi_sph.scenes.common import load_motion

    plain_build = g2.build

    def build(cfg, motion, site=None, **kw):
        m = plain_build(cfg, motion, site, **kw)
        if a.gradient == "cubic":
            s, grid, ps = m["solver"], m["grid"], m["ps"]
            x = ps.x.to_numpy().astype(float)
            vol = ps.vol.to_numpy().astype(float)
            cnt, nbr = grid.count.to_numpy(), grid.nbr.to_numpy()
            dw, L = grid.dw.to_numpy(), s.L.to_numpy()
            h, H = grid.h, cfg.height
            rows = [i for i in range(s.n_own)
                    if a.all_rows or 2 * h - 1e-9 <= x[i, 1] <= H - 2 * h + 1e-9]
            for i, g in cubic_weights(x, vol, nbr, cnt, h, rows,
                                      lambda r: w_np(r, h, 2)).items():
                dw[i, :cnt[i]] = g / vol[nbr[i, :cnt[i]]][:, None]
                L[i] = np.eye(2)
            grid.dw.from_numpy(dw.astype(grid.dw.to_numpy().dtype))
            s.L.from_numpy(L.astype(s.L.to_numpy().dtype))
            s.equilibrate(-1.0)
            print(f"cubic gradient weights on {len(rows)} of {s.n_own} particles", flush=True)
        return m

    g2.build = build
    mo = load_motion(None)
    t_end = a.t_end or mo.duration
    d = Ground2DConfig()
    fem = solve_column_fem([d.height], [d.vs], [d.density], [0.0], mo.t, mo.acc,
                           elem_size=0.05, t_end=t_end)
    kw = {} if a.laplacian is None else dict(laplacian_alpha=a.laplacian)
    cfg = Ground2DConfig(dp=a.dp, kh=a.kh, material="elastic", damping=0.0, t_end=t_end,
                         frame_dt=t_end, **kw)
    r = g2.simulate(cfg, RunOptions(), motion=mo)
    pb = r["probes"]["B"]
    v = pb["v"][:, 0]
    e = [eta(fem["t"], fem["surface_v_rel"], pb["t"], v, t_end=t_end * f) for f in (0.25, 0.5, 1.0)]
    print(f"{a.gradient}{' all rows' if a.all_rows else ''} dp={a.dp:g} kh={a.kh:g}: eta "
          f"{e[0]:.3e} [0,{t_end / 4:g}] {e[1]:.3e} [0,{t_end / 2:g}] {e[2]:.3e} [0,{t_end:g}]  "
          f"peak |v_B| {np.abs(v).max():.3f}  ({r['wall_s']:.0f} s)")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
