#!/usr/bin/env python
"""A/B of the step time of two source trees (e.g. before and after a refactor), interleaved.

    python benchmarks/step_ab.py --trees OLD_DIR,NEW_DIR [--scenes slope,ground,granular]
                                 [--rounds 3] [--steps 300] [--threads 1]

Each tree is a checkout of the project (``git worktree add /tmp/old COMMIT`` makes one). For
every round, scene and tree in turn, a fresh subprocess with the tree first on ``PYTHONPATH``
builds the scene as its script does (the slope at dp 0.5 m in f32, the ground at dp 0.5 m and
the granular column at dp 5 mm in f64), steps 100 times to warm up, then times 5 chunks of
``--steps`` steps (``ti.sync()`` around each): ``best_ms`` and ``median_ms`` per step. The
trees alternate within each round, so a machine that speeds up or slows down during the run
affects both alike. Writes ``OUT/step_ab.csv`` and prints each run and, per scene and tree,
the best over the rounds.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r'''
import json, sys, time
scene, steps = sys.argv[1], int(sys.argv[2])
threads = int(sys.argv[3])
from taichi_sph import backend
import taichi as ti
if scene == "slope":
    backend.init("cpu", threads=threads, precision="f32")
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes import slope_collapse as sc
    cfg = SlopeConfig(dp=0.5, render=False)
    m = sc.build(cfg, sc.shaking_motion(cfg))
elif scene == "ground":
    backend.init("cpu", threads=threads, precision="f64")
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g2
    from taichi_sph.scenes.common import load_motion
    m = g2.build(Ground2DConfig(dp=0.5), load_motion(None))
else:
    backend.init("cpu", threads=threads, precision="f64")
    from taichi_sph.config import GranularCollapseConfig
    from taichi_sph.scenes import granular_collapse as gc
    m = gc.build(GranularCollapseConfig())
s, dt = m["solver"], m["dt"]
for _ in range(100):
    s.step(dt)
ti.sync()
ts = []
for r in range(5):
    t0 = time.perf_counter()
    for _ in range(steps):
        s.step(dt)
    ti.sync()
    ts.append((time.perf_counter() - t0) / steps * 1e3)
print("RESULT " + json.dumps(dict(best_ms=min(ts), median_ms=sorted(ts)[2], n=int(m["n"]))))
'''


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trees", required=True, help="two source trees, comma-separated (A,B)")
    p.add_argument("--scenes", default="slope,ground,granular")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    a = p.parse_args(argv)
    trees = [Path(t).resolve() for t in a.trees.split(",")]
    if len(trees) != 2 or not all((t / "taichi_sph").is_dir() for t in trees):
        raise SystemExit("error: --trees: give two checkouts of the project (each with taichi_sph/)")
    scenes = a.scenes.split(",")
    for sc in scenes:
        if sc not in ("slope", "ground", "granular"):
            raise SystemExit(f"error: --scenes: unknown scene {sc!r} (slope, ground, granular)")
    rows = []
    for rnd in range(a.rounds):
        for sc in scenes:
            for tree in (trees if rnd % 2 == 0 else trees[::-1]):
                env = dict(os.environ, PYTHONPATH=str(tree))
                r = subprocess.run([sys.executable, "-c", WORKER, sc, str(a.steps), str(a.threads)],
                                   cwd=tree, env=env, capture_output=True, text=True)
                line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
                if r.returncode != 0 or not line:
                    raise SystemExit(f"error: {sc} on {tree} failed:\n{r.stderr[-2000:]}")
                res = json.loads(line[0][7:])
                rows.append(dict(round=rnd, scene=sc, tree=str(tree), particles=res["n"],
                                 best_ms=round(res["best_ms"], 4),
                                 median_ms=round(res["median_ms"], 4)))
                print(f"round {rnd} {sc:8s} {tree}: best {res['best_ms']:.3f} ms, "
                      f"median {res['median_ms']:.3f} ms", flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "step_ab.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for sc in scenes:
        best = {t: min(r["best_ms"] for r in rows if r["scene"] == sc and r["tree"] == str(t))
                for t in trees}
        print(f"{sc}: best over {a.rounds} rounds " +
              ", ".join(f"{t.name} {v:.3f} ms" for t, v in best.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
