#!/usr/bin/env python
"""The scenes as model files, whole runs: each scene's command and its model file's, run in
their own processes, and every dataset of the two run files compared bit for bit.

    python benchmarks/model_parity.py [--cases case3,layers,granular] [--dp D] [--t-end T]
                                      [--threads 1]

- ``case3``: ``scenes/ground_2d.py`` against ``models/ground_case3.toml`` (whole record);
- ``layers``: ``scenes/ground_2d.py --profile models/profiles/two_layers_on_rock.toml --input
  outcrop --material elastic --damping 0`` against ``models/ground_two_layers_on_rock.toml``;
- ``granular``: ``scenes/granular_collapse.py`` against ``models/granular_column.toml`` (f64).

``--dp`` runs both at another spacing (the model files take ``--dp``; the granular scene's
wall and floor are three particles thick at any dp, the model's polygons are in metres, so
there the particles are the same only at the file's 5 mm); ``--t-end`` shortens the run (a
copy of the model file with ``[motion] t_end`` or ``[analysis] t_end`` set). Prints and writes
``OUT/model_parity.csv``: per case the steps, the datasets compared, those that differ, and
both wall times.
"""
import argparse
import csv
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASES = {
    "case3": (["scenes/ground_2d.py"], "ground_case3", "ground_2d", "motion"),
    "layers": (["scenes/ground_2d.py", "--profile", "models/profiles/two_layers_on_rock.toml",
                "--input", "outcrop", "--material", "elastic", "--damping", "0"],
               "ground_two_layers_on_rock", "ground_2d", "motion"),
    "granular": (["scenes/granular_collapse.py"], "granular_column", "granular_collapse",
                 "analysis"),
}


def datasets(path):
    import h5py
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset)
                     and not n.startswith("checkpoint") else None)
        n_steps = int(f.attrs["n_steps"])
    return out, n_steps


def with_t_end(src: Path, table: str, t_end: float, dst: Path) -> Path:
    """A copy of the model file with ``t_end`` set in ``[table]``."""
    text = src.read_text()
    text = re.sub(r"(?m)^t_end\s*=.*$", "", text)
    text = re.sub(rf"(?m)^\[{table}\]\s*$", f"[{table}]\nt_end = {t_end!r}", text, count=1)
    dst.write_text(text)
    return dst


def run(cmd, log):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    log.write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        raise SystemExit(f"error: {' '.join(cmd)} failed ({r.returncode}); see {log}")
    return time.perf_counter() - t0


def main(argv=None):
    import numpy as np
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="case3,layers,granular")
    p.add_argument("--dp", type=float, default=None)
    p.add_argument("--t-end", type=float, default=None)
    p.add_argument("--threads", default="1")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out" / "model_parity"))
    a = p.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in a.cases.split(","):
        if case not in CASES:
            raise SystemExit(f"error: --cases: unknown case {case!r} (known: {', '.join(CASES)})")
        scene_args, model, scene, table = CASES[case]
        mfile = ROOT / "models" / f"{model}.toml"
        if a.t_end is not None:
            mfile = with_t_end(mfile, table, a.t_end, out / f"{model}.toml")
        common = ["--threads", a.threads, "--precision", "f64", "--no-progress"]
        extra = (["--dp", str(a.dp)] if a.dp is not None else []) + \
            (["--t-end", str(a.t_end)] if a.t_end is not None else [])
        ws = run([sys.executable, *scene_args, *common, *extra, "--out", str(out / f"{case}_scene")],
                 out / f"{case}_scene.log")
        wm = run([sys.executable, "-m", "taichi_sph.cli", "run", str(mfile), *common,
                  "--no-render", *(["--dp", str(a.dp)] if a.dp is not None else []),
                  "--out", str(out / f"{case}_model")], out / f"{case}_model.log")
        A, na = datasets(out / f"{case}_scene" / f"{scene}.h5")
        B, nb = datasets(out / f"{case}_model" / f"{model}.h5")
        differ = sorted(k for k in A if k not in B or not np.array_equal(A[k], B[k]))
        rows.append(dict(case=case, steps_scene=na, steps_model=nb, datasets=len(A),
                         differ=";".join(differ) or "none", scene_wall_s=round(ws, 1),
                         model_wall_s=round(wm, 1)))
        print(f"{case}: {na} / {nb} steps, {len(A)} datasets, differ: {rows[-1]['differ']} "
              f"(scene {ws:.1f} s, model {wm:.1f} s)", flush=True)
    with open(out / "model_parity.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return 0 if all(r["differ"] == "none" and r["steps_scene"] == r["steps_model"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
