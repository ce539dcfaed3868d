#!/usr/bin/env python
"""Factor of safety by strength reduction and the pseudo-static yield acceleration from the SPH
run, at several spacings, against the limit-equilibrium reference.

Cases: the main job's slope at peak strength (c = 60 kPa, phi = 20 deg) -- FoS and k_y --,
Griffiths & Lane (1999) example 1 (``benchmarks/configs/griffiths_lane_1999_ex1.toml``; published
FE 1.4, Bishop 1.38) -- FoS --, and the shipped model files ``models/embankment_two_layer.toml``
(``emb_fos``, ``emb_ky``) and ``models/cut_slope.toml`` (``cut_fos``, ``cut_ky``) against the
limit-equilibrium reference on their polygon sections. Each is
:func:`taichi_sph.stability.factor_of_safety` / :func:`~taichi_sph.stability.yield_acceleration`
(the same as ``taichi-sph fos`` / ``yield-acc``).

    python benchmarks/stability_checks.py [--dp 1.0,0.5] [--cases slope_fos,slope_ky,gl_fos,...]
        [--set capture_eps=100,dilation=0.0] [--bracket 0.45,0.65] [--trial 0.53]

``--set`` overrides configuration fields (TOML values) of every case, e.g. ``capture_eps=100``
(no boundary capture: every particle keeps its stress and CSPM's gradients) or
``capture_stress="zero"`` (the captured surface stress-free, the main job's default, where the
analyses keep its stress: ``taichi_sph.stability.CAPTURE_STRESS``) or ``kinematics="large"``
(the particles moving, where the analyses hold them: ``taichi_sph.stability.KINEMATICS``); the
rows carry it as
``variant``. ``--keep`` (with ``--trial``) keeps each trial's frames for a look at where it
moved. ``--sides free-field`` runs the k_y cases on free-field columns instead of rollers
(the variant ``free_field``). ``--trial V[,V...]``: one run at each k (``_ky`` cases) or F (``_fos``), the run one
bisection trial makes, printed (stands or fails, the motion ratio, the crest's and the body's
RMS |u| at the end) and nothing written.

Writes ``OUT/stability/<case>_dp<dp>/{fos,yield_acc}.json`` + plots and ``OUT/stability.csv``
(a row per case and spacing, appended as each ends).
"""
import argparse
import csv
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

GL = ROOT / "benchmarks" / "configs" / "griffiths_lane_1999_ex1.toml"
MODELS = {"emb": ROOT / "models" / "embankment_two_layer.toml", "cut": ROOT / "models" / "cut_slope.toml"}
# brackets (chosen around the limit-equilibrium answers, wide enough to hold the SPH ones)
BRACKETS = {"slope_fos": (1.5, 2.2), "gl_fos": (1.0, 1.8), "emb_fos": (0.8, 1.8),
            "cut_fos": (1.2, 2.6), "slope_ky": (0.3, 0.8), "emb_ky": (0.0, 0.4),
            "cut_ky": (0.2, 0.8)}
PUBLISHED = {"gl_fos": "FE 1.4, Bishop 1.38 (Griffiths & Lane 1999)"}


def parse_set(text):
    """``KEY=VALUE[,KEY=VALUE]`` (TOML values) -> {key: value}: the ``--set`` overrides."""
    return {k.strip(): tomllib.loads(f"v = {v}")["v"]
            for k, v in (kv.split("=", 1) for kv in text.split(",") if kv.strip())}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dp", default="1.0,0.5")
    p.add_argument("--cases", default="slope_fos,slope_ky,gl_fos")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--precision", default="f32")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    p.add_argument("--bracket", default=None, help="LO,HI: the bisection's bracket (default: "
                   "each case's own)")
    p.add_argument("--set", default="", help="KEY=VALUE[,KEY=VALUE]: config overrides (TOML values)")
    p.add_argument("--trial", default=None, help="V[,V...]: one run at each k or F, no bisection")
    p.add_argument("--keep", action="store_true", help="with --trial: keep each trial's "
                   "frames (t, settled positions x0, displacement u, plastic strain) in "
                   "OUT/trials/CASE_dpDP[_VARIANT]_V.npz")
    p.add_argument("--sides", default="roller", choices=("roller", "free-field"),
                   help="the sides of the k_y runs (taichi_sph.stability.run_pseudo_static)")
    a = p.parse_args(argv)
    import dataclasses
    over = parse_set(a.set)
    variant = ";".join(f"{k}={v}" for k, v in over.items())
    from taichi_sph import backend, stability
    from taichi_sph.config import RunOptions, SlopeConfig
    opts = RunOptions(precision=a.precision, progress=False)
    out = Path(a.out)
    table = out / "stability.csv"
    new = not table.exists()
    for dp in [float(d) for d in a.dp.split(",")]:
        for case in a.cases.split(","):
            # a fresh Taichi runtime per analysis: every trial allocates its solver's fields,
            # which Taichi frees only on a new init (a process running seven analyses one after
            # another crashed in the seventh)
            backend.init("cpu", a.threads, a.precision)
            tag = "_".join(x for x in (variant, "" if a.sides == "roller" or case.endswith(
                "fos") else "free_field") if x)
            where = out / "stability" / (f"{case}_dp{dp:g}" + (f"_{tag}" if tag else ""))
            print(f"== {case} dp {dp:g}", flush=True)
            model = None
            if case.startswith("gl"):
                cfg = SlopeConfig(**tomllib.loads(GL.read_text()), dp=dp, render=False)
            elif case.split("_")[0] in MODELS:
                from taichi_sph import model as mdl
                model = dataclasses.replace(mdl.load(MODELS[case.split("_")[0]]), dp=dp)
                cfg = model.slope_config(render=False)
            else:
                cfg = SlopeConfig(dp=dp, render=False)
            if over:
                cfg = dataclasses.replace(cfg, **over)
            # the analyses' surface and kinematics (stability.ANALYSIS) unless --set names them
            cfg = stability.with_analysis(cfg, **stability.analysis_settings(over))
            if a.trial is not None:
                import time
                from taichi_sph.scenes.model_2d import downslope
                down = -1 if model is None else downslope(model)
                for v in (float(x) for x in a.trial.split(",")):
                    t0 = time.perf_counter()
                    frames = []
                    keep = (lambda t, snap: frames.append(
                        (t, snap["x"] - snap["displacement"], snap["displacement"].copy(),
                         snap["plastic_strain"].copy()))) if a.keep else None
                    if case.endswith("fos"):
                        f, r, ue, _, d = stability.run_reduced(cfg, opts, v, 8.0, model, keep)
                    else:
                        f, r, ue, _, d = stability.run_pseudo_static(cfg, opts, v, 1.0, 6.0,
                                                                     model, down, a.sides, keep)
                    if a.keep:
                        import numpy as np
                        (out / "trials").mkdir(parents=True, exist_ok=True)
                        npz = out / "trials" / f"{where.name}_{v:g}.npz"
                        np.savez_compressed(npz, t=np.array([q[0] for q in frames]),
                                            x0=frames[0][1], u=np.array([q[2] for q in frames]),
                                            plastic_strain=np.array([q[3] for q in frames]),
                                            rms_u=d)
                        print(f"kept the frames in {npz}")
                    print(f"{case} dp {dp:g} {tag or 'default'} {a.precision} at {v:g}: "
                          f"{'fails' if f else 'stands'} (motion ratio {r:.3g}, crest |u| "
                          f"{ue:.4g} m, body RMS |u| {d[-1]:.4g} m, "
                          f"{time.perf_counter() - t0:.0f} s)", flush=True)
                continue
            lo, hi = BRACKETS[case] if a.bracket is None else map(float, a.bracket.split(","))
            if case.endswith("fos"):
                d = stability.factor_of_safety(cfg, opts, where, lo, hi, model=model,
                                               capture_stress=None, kinematics=None)
                row = dict(case=case, dp=dp, sph=d["fos"], lower=d["lower"], upper=d["upper"],
                           lem_bishop=d["lem_fos"], lem_spencer=d["lem_spencer_fos"])
            else:
                d = stability.yield_acceleration(cfg, opts, where, lower=lo, upper=hi, model=model,
                                                 sides=a.sides, capture_stress=None,
                                                 kinematics=None)
                row = dict(case=case, dp=dp, sph=d["ky_g"], lower=d["lower"], upper=d["upper"],
                           lem_bishop=d["lem_ky_g"], lem_spencer="")
            row["variant"] = tag
            row["rel_diff"] = f"{row['sph'] / row['lem_bishop'] - 1:+.4f}"
            row["published"] = PUBLISHED.get(case, "")
            row["wall_s"] = d["wall_s"]
            with open(table, "a", newline="") as fh:
                w = csv.DictWriter(fh, fieldnames=list(row))
                if new:
                    w.writeheader()
                    new = False
                w.writerow(row)
            print(f"{case} dp {dp:g}: SPH {row['sph']:.3f} [{row['lower']:.3f}, {row['upper']:.3f}], "
                  f"Bishop {row['lem_bishop']:.3f} ({row['rel_diff']}), {d['wall_s']:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
