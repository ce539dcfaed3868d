#!/usr/bin/env python
"""Ensembles on Dask: the 10-record fragility sweep, and the throughput on 1 and 2 workers.

    python benchmarks/sweep_suite.py --part suite      # benchmarks/configs/sweep_suite.toml
    python benchmarks/sweep_suite.py --part scaling    # 4 records x 2 PGAs, dp 2 m, on 1 then 2 workers

``suite`` runs the sweep file (the main job's slope at dp 2 m, the Kobe record and the nine
suite records at five PGAs) into renders/sweep_suite/ (results.parquet, fragility.json,
report.png/html) and prints the fragility fits. ``scaling`` runs the same small sweep twice
into fresh folders, on a local cluster of one worker and of two (one Taichi thread each), and
prints the wall time and the throughput ratio; every run's result must be identical in both.
"""
import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
SUITE_FILE = ROOT / "benchmarks" / "configs" / "sweep_suite.toml"


def suite(args):
    from taichi_sph import sweep
    sw = sweep.load(SUITE_FILE)
    r = sweep.run_sweep(sw, progress=True)
    df = r["table"]
    print(f"{r['n_runs']} runs ({r['ran']} run now in {r['wall_s']:.0f} s), {r['failed']} failed")
    frag = json.loads((Path(sw.out) / "fragility.json").read_text())
    print("| threshold [m] | IM | runs exceeding | median | beta |")
    print("|---|---|---|---|---|")
    for c in frag["curves"]:
        fit = (f"{c['theta']:.3g} (se ln {c['se_ln_theta']:.2f})", f"{c['beta']:.2f} "
               f"(se {c['se_beta']:.2f})") if c["status"] == "ok" else (c["status"], "")
        print(f"| {c['threshold_m']:g} | {c['im']} | {c['n_exceeded']} / {c['n']} | "
              f"{fit[0]} | {fit[1]} |")
    ok = df[df["status"] == "ok"]
    slid = ok[ok["newmark_rigid_m"] > 0.05]
    if len(slid):
        ratio = slid["displacement_m"] / slid["newmark_rigid_m"]
        print(f"SPH / rigid-block Newmark where the block moves > 5 cm: {len(slid)} runs, "
              f"median {ratio.median():.2f}, range {ratio.min():.2f}-{ratio.max():.2f}")
    print(f"wall per run: median {ok['wall_s'].median():.1f} s, compile median "
          f"{ok['compile_s'].median():.1f} s")


def scaling(args):
    import tomllib
    from taichi_sph import sweep
    text = SUITE_FILE.read_text()
    base = tomllib.loads(text)
    out = {}
    for workers in (1, 2):
        d = ROOT / "renders" / f"sweep_scaling_{workers}w"
        shutil.rmtree(d, ignore_errors=True)
        data = dict(base)
        data["records"] = [str((SUITE_FILE.parent / base["records"][0]).resolve())] + \
            [str(p) for p in sorted((ROOT.parent / "shared" / "motions" / "suite")
                                    .glob("*.csv"))[:args.records - 1]]
        data["pga"] = [0.4, 0.8]
        data["overrides"] = dict(base.get("overrides", {}), dp=args.dp)
        data["cluster"] = dict(workers=workers, threads_per_worker=1)
        data["output"] = dict(dir=str(d), threshold_m=[0.05])
        sw = sweep.from_dict(data, str(SUITE_FILE), SUITE_FILE.parent)
        t0 = time.perf_counter()
        r = sweep.run_sweep(sw, progress=False)
        out[workers] = (time.perf_counter() - t0, r)
        print(f"{workers} worker(s): {r['ran']} runs in {out[workers][0]:.1f} s "
              f"({r['ran'] / out[workers][0] * 3600:.0f} runs/hour)")
    cols = ["key", "status", "displacement_m", "ky_g", "newmark_rigid_m"]
    same = out[1][1]["table"][cols].equals(out[2][1]["table"][cols])
    print(f"throughput 2 workers / 1 worker: {out[1][0] / out[2][0]:.2f}; results identical: "
          f"{same}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", default="suite,scaling")
    p.add_argument("--records", type=int, default=4, help="records in the scaling sweep")
    p.add_argument("--dp", type=float, default=2.0, help="spacing of the scaling sweep [m]")
    a = p.parse_args()
    for part in a.part.split(","):
        {"suite": suite, "scaling": scaling}[part](a)


if __name__ == "__main__":
    main()
