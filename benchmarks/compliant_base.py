#!/usr/bin/env python
"""The 2D ground on a compliant base: the reflection of a vertically incident S pulse, the
layered ground against the exact 1D column, and long-run stability.

Parts (``--part``, comma-separated):

- ``reflection``: a uniform 30 m layer (Vs 100 m/s, rho 1900 kg/m3, nu 0.4) on a half-space of
  the same material (no impedance contrast), outcrop input a Ricker pulse in acceleration
  (5 Hz, 1 m/s2 peak; wavelength 20 m). The surface's absolute velocity shows the pulse once
  at t0 + H/Vs; what the base reflects comes back at t0 + 3 H/Vs. R = peak of the second
  arrival / peak of the first (a rigid base gives R = 1). CSPM at kh 2.0 / 2.5 / 2.9 and SPH at
  kh 2.5, dp 1 / 0.5 / 0.25 m.
- ``eta``: ``models/profiles/two_layers_on_rock.toml`` (the paper's two layers on rock, Vs 760
  m/s), elastic, undamped, the packaged Kobe record (outcrop input), 2D CSPM against the exact
  frequency-domain solution of the same column (taichi_sph.reference.column_freq): eta of Point
  B's absolute surface acceleration over the whole record, at dp 1 and 0.5 m; beside it the
  same layers on a rigid base (within input) against the rigid column, and against the
  compliant column (what the base changes).
- ``stability``: CSPM at kh 2.0 / 2.5 / 2.9, dp 1 m, compliant base, the whole record and 20 s
  after: the largest speed in the last 5 s against the largest of the run.
- ``level``: a 30 m x 10 m elastic level ground as a model file, rigid or compliant base,
  free-field or roller sides: eta of the surface velocity 2 m from each side against the
  middle's (the Kobe record's Arias window), and the run's wall time (the columns' cost).
- ``slope``: the main job's slope (``models/slope_collapse.toml``) on its rigid base and on
  rock (Vs 760 m/s, rho 2300 kg/m3, nu 0.3) as a compliant base with the record as outcrop
  motion, with rollers or free-field sides: the crest displacement, and the far field 2 m from
  the left side against the exact 1D column of that side, at dp 1 and 0.5 m.
- ``farfield``: the slope with elastic materials on rock, free-field sides or rollers, its
  foundation as shipped or 30 m longer on the left: eta of the surface velocity 2 m from each
  side against the exact 1D column of that side, at dp 1 and 0.5 m.
- ``energy``: the energy account of the compliant base (``Solid2D.energy``, absolute
  velocities): PROFILE, elastic, undamped, CSPM, the whole Kobe record and 20 s after as
  outcrop motion, a 4 m wide strip of the laterally uniform ground (mirror sides; every term
  per m2 of base, so any width gives the same): the input work W_in, the radiated energy
  E_rad, the dissipated D (the correction's grid-scale viscosity), the body's energy E and the
  residual W_in - dE - D - E_rad, against dp and kh (``--kh``, default 2.5,2.0,2.9).
  ``energy_one``: the same on one uniform 20 m layer (Vs 200 m/s) on the same rock (no
  interface). ``energy_force``: for both grounds, the net horizontal force of the stress and
  of the dispersion correction on the column against the base traction's resultant (the
  first 13 s, dp 1 and 0.5 m, the first kh), what the residual's two causes are measured by.
- ``cost``: the slope's step time at dp 0.5 m with free-field sides (rigid and compliant base)
  against rollers, A/B in one process (best of 5 x 400 steps each, alternating).

    python benchmarks/compliant_base.py [--part reflection,eta,stability] [--dp 1,0.5,0.25]
        [--threads 2]

Writes ``OUT/compliant_base/{reflection,eta,stability,...,energy}.csv`` and ``reflection.png``,
``eta.png``, ``energy.png`` (with ``energy_history.csv``, the finest run at the first kh).
"""
import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PROFILE = ROOT / "models" / "profiles" / "two_layers_on_rock.toml"

#: the pulse test's layer and half-space (no impedance contrast), pulse and times
PULSE = dict(H=30.0, vs=100.0, density=1900.0, nu=0.4, f0=5.0, t0=0.3, amp=1.0, width=10.0)


def pulse_profile(path: Path, base: str = "elastic") -> Path:
    P = PULSE
    text = (f'name = "uniform layer on a matched half-space"\n[[layers]]\nthickness = {P["H"]}\n'
            f'vs = {P["vs"]}\ndensity = {P["density"]}\npoisson = {P["nu"]}\n[base]\n'
            f'type = "{base}"\n')
    if base == "elastic":
        text += f'vs = {P["vs"]}\ndensity = {P["density"]}\npoisson = {P["nu"]}\n'
    path.write_text(text)
    return path


def ricker_motion(dt: float = 0.001, t_end: float = 1.6):
    """A Ricker pulse in acceleration [m/s2] as a GroundMotion, and its velocity (trapezoid)."""
    from taichi_sph.motion import GroundMotion
    P = PULSE
    t = np.arange(0.0, t_end, dt)
    u = np.pi * P["f0"] * (t - P["t0"])
    acc = P["amp"] * (1.0 - 2.0 * u * u) * np.exp(-u * u)
    vel = np.concatenate(([0.0], np.cumsum(0.5 * dt * (acc[1:] + acc[:-1]))))
    return GroundMotion(acc, dt, name="ricker"), t, vel


def pulse_reflection(dp: float, kh: float, method: str = "cspm", work: Path | None = None,
                     base: str = "elastic", momentum: str = "auto", width: float | None = None
                     ) -> dict:
    """One run of the pulse test (backend already initialised): R and the surface history.
    ``width`` [m] (default PULSE's): the ground is laterally uniform (mirror sides), so any
    width gives the same response."""
    import tempfile
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.scenes import ground_2d as g
    P = PULSE
    T = P["H"] / P["vs"]
    mo, tm, vm = ricker_motion(t_end=P["t0"] + 3 * T + 0.4)
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        prof = pulse_profile(Path(tmp) / "pulse.toml", base)
        cfg = Ground2DConfig(dp=dp, kh=kh, method=method, material="elastic", damping=0.0,
                             width=width or P["width"], profile=str(prof),
                             input="outcrop" if base == "elastic" else "within",
                             t_end=mo.duration, frame_dt=mo.duration, momentum=momentum)
        m = g.build(cfg, mo)
    s, dt = m["solver"], m["dt"]
    t1 = time.perf_counter()
    for _ in range(m["n_steps"]):
        s.step(dt)
    wall = time.perf_counter() - t1
    nrec = m["n_steps"] // m["rec_every"] + 1
    tp = np.arange(nrec) * dt * m["rec_every"]
    v_abs = s.probe_records(nrec)[0][:, 0, 0] + np.interp(tp, tm, vm)
    half = 0.25
    first = np.abs(tp - (P["t0"] + T)) < half
    echo = np.abs(tp - (P["t0"] + 3 * T)) < half
    a1, a2 = float(np.abs(v_abs[first]).max()), float(np.abs(v_abs[echo]).max())
    form = g.momentum_of(cfg)
    return dict(dp=dp, kh=kh, method=method, form=form, R=a2 / a1, first=a1, echo=a2,
                incident_x2=float(np.abs(vm).max()), n=m["n"], steps=m["n_steps"], wall_s=wall,
                t=tp, v_abs=v_abs)


def run_ground(profile: Path, dp: float, kh: float, inp: str, t_end=None, work=None,
               momentum: str = "auto") -> dict:
    from taichi_sph.config import Ground2DConfig, RunOptions
    from taichi_sph.scenes import ground_2d as g
    cfg = Ground2DConfig(dp=dp, kh=kh, material="elastic", damping=0.0, profile=str(profile),
                         input=inp, t_end=t_end, frame_dt=5.0, momentum=momentum)
    site = g.load_site(cfg)
    motion = g.load_motion(None, "auto", None, None, None)
    res = g.simulate(cfg, RunOptions(progress=False), motion=motion, site=site)
    return dict(cfg=cfg, site=site, motion=motion, res=res)


def rigid_twin(work: Path) -> Path:
    """The same layers as PROFILE on a rigid base."""
    import tomllib
    d = tomllib.loads(PROFILE.read_text())
    lines = [f'name = "{d["name"]}, rigid base"']
    for ly in d["layers"]:
        lines.append("[[layers]]")
        lines += [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in ly.items()]
    lines += ["[base]", 'type = "rigid"']
    path = work / "two_layers_rigid.toml"
    path.write_text("\n".join(lines).replace("'", '"') + "\n")
    return path


def write_csv(path: Path, rows: list, keys: list):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow([f"{r[k]:.6g}" if isinstance(r[k], float) else r[k] for k in keys])
    print(f"wrote {path}")


def part_reflection(out: Path, dps):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    fig, ax = plt.subplots(figsize=(8, 4), dpi=110)
    for dp in dps:
        for method, kh, form in (("cspm", 2.0, "auto"), ("cspm", 2.5, "auto"),
                                 ("cspm", 2.9, "auto"), ("sph", 2.5, "auto"),
                                 ("cspm", 2.5, "symmetric"), ("sph", 2.5, "symmetric"),
                                 ("cspm", 2.0, "symmetric"), ("cspm", 2.9, "symmetric")):
            r = pulse_reflection(dp, kh, method, work=out, momentum=form)
            rows.append(r)
            print(f"reflection dp {dp:g} kh {kh:g} {method} {r['form']}: R = {r['R']:.4f} (first "
                  f"{r['first']:.4g} m/s, 2 v_inc {r['incident_x2']:.4g} m/s), {r['n']} "
                  f"particles, {r['wall_s']:.1f} s", flush=True)
            if method == "cspm" and kh == 2.5 and form == "auto":
                ax.plot(r["t"], r["v_abs"], lw=0.9, label=f"compliant, dp {dp:g} m (R {r['R']:.3f})")
    rig = pulse_reflection(dps[0], 2.5, "cspm", work=out, base="rigid")
    rig["form"] = "rigid base"
    rows.append(rig)
    print(f"reflection dp {dps[0]:g} kh 2.5 cspm, rigid base: R = {rig['R']:.4f}", flush=True)
    ax.plot(rig["t"], rig["v_abs"], lw=0.8, ls="--", color="0.5", label=f"rigid base, dp {dps[0]:g} m")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("surface v_x, absolute [m/s]")
    ax.set_title("S pulse through a 30 m layer on a matched half-space (CSPM, kh 2.5)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "reflection.png")
    plt.close(fig)
    write_csv(out / "reflection.csv", rows,
              ["dp", "kh", "method", "form", "R", "first", "echo", "incident_x2", "n", "steps", "wall_s"])


def part_eta(out: Path, dps):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from taichi_sph.scenes import ground_2d as g
    rows = []
    rigid = rigid_twin(out)
    fig, ax = plt.subplots(figsize=(9, 4), dpi=110)
    for dp in dps:
        for prof, inp in ((PROFILE, "outcrop"), (rigid, "within")):
            t1 = time.perf_counter()
            r = run_ground(prof, dp, 2.5, inp)
            wall = time.perf_counter() - t1
            res, T = r["res"], r["res"]["n_steps"] * r["res"]["dt"]
            ex = g.exact_reference(r["cfg"], r["site"], r["motion"], T)
            row = dict(dp=dp, base=g.base_of(r["site"]), input=inp, t_end=T,
                       eta=g.surface_eta(res, ex), n=res["n_particles"], wall_s=wall)
            if inp == "within":      # the rigid-base run against the compliant column
                rc = run_ground_exact_compliant(r, T)
                row["eta_vs_compliant_column"] = g.surface_eta(res, rc)
            else:
                row["eta_vs_compliant_column"] = row["eta"]
                if dp == dps[-1]:
                    p = res["probes"]["B"]
                    ax.plot(ex["t"], ex["surface_a_abs"], lw=1.2, color="k", label="exact 1D column")
                    ax.plot(p["t"], p["a"][:, 0], lw=0.7, label=f"2D CSPM dp {dp:g} m, compliant")
            rows.append(row)
            print(f"eta dp {dp:g} {row['base']} ({inp}): eta {row['eta']:.3g}, against the "
                  f"compliant column {row['eta_vs_compliant_column']:.3g}; {row['n']} particles, "
                  f"{wall:.0f} s", flush=True)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Point B a_x, absolute [m/s2]")
    ax.set_xlim(0, 20)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "eta.png")
    plt.close(fig)
    write_csv(out / "eta.csv", rows, ["dp", "base", "input", "t_end", "eta",
                                      "eta_vs_compliant_column", "n", "wall_s"])


def run_ground_exact_compliant(r, T):
    from taichi_sph.reference.column_freq import solve_column_freq
    from taichi_sph.soil_profile import load_profile
    pr = load_profile(PROFILE)
    lay, mo = pr.layers, r["motion"]
    return solve_column_freq([ly.thickness for ly in lay], [ly.vs for ly in lay],
                             [ly.density for ly in lay], [0.0] * len(lay), mo.t, mo.acc,
                             base="elastic", base_vs=pr.base.vs, base_density=pr.base.density,
                             input="outcrop", t_end=T)


def part_stability(out: Path, dp: float):
    rows = []
    from taichi_sph.motion import default_motion
    T = default_motion().duration + 20.0
    for kh, form in ((2.0, "auto"), (2.5, "auto"), (2.9, "auto"), (2.0, "symmetric"),
                     (2.5, "symmetric"), (2.9, "symmetric")):
        t1 = time.perf_counter()
        r = run_ground(PROFILE, dp, kh, "outcrop", t_end=T, momentum=form)
        res = r["res"]
        p = res["probes"]["B"]
        late = p["t"] > p["t"][-1] - 5.0
        vmax = float(np.abs(p["v"][:, 0]).max())
        vlate = float(np.abs(p["v"][late, 0]).max())
        finite = all(np.isfinite(fr[1]["v"]).all() for fr in res["frames"])
        rows.append(dict(dp=dp, kh=kh, form=form, t_end=T, v_max=vmax, v_last5s=vlate,
                         ratio=vlate / vmax, finite=finite, wall_s=time.perf_counter() - t1))
        print(f"stability dp {dp:g} kh {kh:g} {form}: |v_B| max {vmax:.3g} m/s, last 5 s "
              f"{vlate:.3g} m/s (ratio {vlate / vmax:.3g}), finite {finite}", flush=True)
    write_csv(out / "stability.csv", rows, ["dp", "kh", "form", "t_end", "v_max", "v_last5s",
                                            "ratio", "finite", "wall_s"])


#: the energy account's terms in the table, J per m2 of base
ENERGY_KEYS = ("W_in", "E_rad", "net_in", "D", "E_max", "dE", "residual", "rel_W_in", "rel_net",
               "rel_E_max", "res_max", "rel_res_max", "residual_stress", "residual_corr",
               "residual_time", "W_bc")


def energy_run(dp: float, kh: float, t_end: float | None = None, width: float = 4.0,
               sample: float = 0.05, profile: Path = PROFILE, motion=None) -> dict:
    """One run of the energy account (backend already initialised): PROFILE's elastic,
    undamped layers on their compliant base, the Kobe record (or ``motion``) as outcrop motion,
    CSPM at ``kh``. Every term per m2 of base (divided by the base's tributary length, its
    nx particles times dp). Returns the final account, its history every ``sample`` s, the
    largest body energy E_max, and the residual relative to W_in, to the net input W_in - E_rad
    and to E_max."""
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.motion import default_motion
    from taichi_sph.scenes import ground_2d as g
    mo = motion or default_motion()
    T = mo.duration + 20.0 if t_end is None else t_end
    cfg = Ground2DConfig(dp=dp, kh=kh, material="elastic", damping=0.0, width=width,
                         profile=str(profile), input="outcrop", t_end=T, frame_dt=T)
    m = g.build(cfg, mo, energy=True)
    s, dt = m["solver"], m["dt"]
    base = float((m["x"][:, 1] < 1e-9).sum()) * dp
    s.energy_reset()
    every = max(1, int(round(sample / dt)))
    hist = {k: [] for k in ("t", "W_in", "E_rad", "D", "E", "KE", "E_strain", "E_corr",
                            "residual")}

    def keep(e, t):
        hist["t"].append(t)
        for k in list(hist)[1:]:
            hist[k].append((e[k] if k != "E" else e["E"] - s.account.e_start["E"]) / base)
    keep(s.energy(), 0.0)
    t1 = time.perf_counter()
    for k in range(1, m["n_steps"] + 1):
        s.step(dt)
        if k % every == 0 or k == m["n_steps"]:
            keep(s.energy(), k * dt)
    wall = time.perf_counter() - t1
    e = s.energy()
    row = dict(dp=dp, kh=kh, t_end=m["n_steps"] * dt, n=m["n"], steps=m["n_steps"], wall_s=wall)
    for k in ("W_in", "E_rad", "D", "dE", "residual", "residual_stress", "residual_corr",
              "residual_time", "W_bc"):
        row[k] = e[k] / base
    row["net_in"] = row["W_in"] - row["E_rad"]
    row["E_max"] = float(np.max(hist["E"]))
    row["rel_W_in"] = row["residual"] / row["W_in"]
    row["rel_net"] = row["residual"] / row["net_in"]
    row["rel_E_max"] = row["residual"] / row["E_max"]
    row["res_max"] = float(np.max(np.abs(hist["residual"])))   # the largest over the samples
    row["rel_res_max"] = row["res_max"] / row["E_max"]
    return dict(row=row, hist={k: np.asarray(v) for k, v in hist.items()})


def plot_energy(path: Path, h: dict, dp: float, kh: float):
    """The energy terms over time (``h``: an ``energy_run`` history, or energy_history.csv
    read back as columns)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(3, 1, figsize=(9, 9), dpi=110, sharex=True)
    axs[0].plot(h["t"], h["W_in"], lw=1.0, label="W_in (input work)")
    axs[0].plot(h["t"], h["E_rad"], lw=1.0, ls="--", label="E_rad (radiated)")
    axs[0].set_title(f"energy account, compliant base (CSPM kh {kh:g}, dp {dp:g} m)")
    axs[1].plot(h["t"], h["W_in"] - h["E_rad"], lw=1.0, label="W_in - E_rad (net input)")
    axs[1].plot(h["t"], h["E"], lw=0.8, ls="--", label="E - E0 (body)")
    axs[1].plot(h["t"], h["KE"], lw=0.6, label="KE (absolute)")
    axs[1].plot(h["t"], h["E_strain"], lw=0.6, label="E_strain")
    axs[2].plot(h["t"], h["D"], lw=1.0, label="D (dissipated)")
    axs[2].plot(h["t"], h["E_corr"], lw=0.6, label="E_corr (dispersion correction)")
    axs[2].plot(h["t"], h["residual"], lw=1.0, color="k", label="residual W_in - dE - D - E_rad")
    axs[2].set_xlabel("t [s]")
    for ax in axs:
        ax.set_ylabel("J per m2 of base")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


#: one uniform layer on the same rock as PROFILE (no interface), for the energy account
ONE_LAYER = """name = "one layer on rock"
[[layers]]
thickness = 20.0
vs = 200.0
density = 2000.0
poisson = 0.40
[base]
type = "elastic"
vs = 760.0
density = 2300.0
poisson = 0.30
"""


def net_force_ratio(dp: float, kh: float, t_end: float = 13.0, profile: Path = PROFILE) -> dict:
    """The net horizontal force of the stress (and of the dispersion correction) on the whole
    column against the resultant of the base traction, -sum_base Z_s dp v_x (least squares
    over every step to t_end), and the lattice column's mass against the continuum's."""
    from taichi_sph.config import Ground2DConfig
    from taichi_sph.motion import default_motion
    from taichi_sph.scenes import ground_2d as g
    from taichi_sph.soil_profile import load_profile
    cfg = Ground2DConfig(dp=dp, kh=kh, material="elastic", damping=0.0, width=4.0,
                         profile=str(profile), input="outcrop", t_end=t_end)
    m = g.build(cfg, default_motion(), energy=True)
    s, dt, n = m["solver"], m["dt"], m["n"]
    bot = m["x"][:, 1] < 1e-9
    mass = s.ps.mass.to_numpy()[:n]
    s.energy_reset()
    F, Fc, T = [], [], []
    for _ in range(m["n_steps"]):
        s.step(dt)
        F.append((mass * s.account.e_aint.to_numpy()[:n, 0]).sum())
        Fc.append((mass * s.account.e_acorr.to_numpy()[:n, 0]).sum())
        T.append(-(s.base.Zs * dp * s.account.e_vprev.to_numpy()[:n][bot, 0]).sum())
    F, Fc, T = np.array(F), np.array(Fc), np.array(T)
    pr = load_profile(profile)
    M = sum(ly.density * ly.thickness for ly in pr.layers) * bot.sum() * dp
    return dict(dp=dp, kh=kh, stress=float(F @ T / (T @ T)),
                with_correction=float((F + Fc) @ T / (T @ T)), mass_ratio=float(mass.sum() / M))


def part_energy_force(out: Path, dps, kh: float = 2.5):
    one = out / "one_layer.toml"
    one.write_text(ONE_LAYER)
    rows = []
    for name, prof in (("two layers", PROFILE), ("one layer", one)):
        for dp in dps:
            r = dict(ground=name, **net_force_ratio(dp, kh, profile=prof))
            rows.append(r)
            print(f"net force dp {dp:g} kh {kh:g}, {name}: stress / traction {r['stress']:.5f}, "
                  f"with the correction {r['with_correction']:.5f}; column mass / continuum's "
                  f"{r['mass_ratio']:.5f}", flush=True)
    write_csv(out / "energy_force.csv", rows, ["ground", "dp", "kh", "stress", "with_correction",
                                               "mass_ratio"])


def part_energy(out: Path, dps, khs=(2.5, 2.0, 2.9), profile: Path = PROFILE,
                name: str = "energy"):
    rows, shown = [], None
    for kh in khs:
        for dp in dps:
            r = energy_run(dp, kh, profile=profile)
            w = r["row"]
            rows.append(w)
            if kh == khs[0] and dp == dps[-1]:
                shown = r
            print(f"energy dp {dp:g} kh {kh:g}: W_in {w['W_in']:.6g}, E_rad {w['E_rad']:.6g}, "
                  f"net {w['net_in']:.4g}, D {w['D']:.4g}, E_max {w['E_max']:.4g}, dE "
                  f"{w['dE']:.3g} J/m2; residual {w['residual']:.3g} J/m2 = {w['rel_W_in']:.2e} "
                  f"W_in = {w['rel_net']:.3g} net = {w['rel_E_max']:.3g} E_max (stress/base "
                  f"{w['residual_stress']:.3g}, correction {w['residual_corr']:.3g}, time level "
                  f"{w['residual_time']:.2g}), largest over the run {w['res_max']:.3g} = "
                  f"{w['rel_res_max']:.3g} E_max; W_bc {w['W_bc']:.2g}; {w['n']} particles, "
                  f"{w['steps']} steps, {w['wall_s']:.0f} s", flush=True)
    write_csv(out / f"{name}.csv", rows, ["dp", "kh", "t_end", *ENERGY_KEYS, "n", "steps",
                                          "wall_s"])
    h, w = shown["hist"], shown["row"]
    with open(out / f"{name}_history.csv", "w", newline="") as f:
        cw = csv.writer(f)
        cw.writerow(list(h))
        for vals in zip(*h.values()):
            cw.writerow([f"{v:.9g}" for v in vals])
    print(f"wrote {out / f'{name}_history.csv'}")
    plot_energy(out / f"{name}.png", h, w["dp"], w["kh"])
    print(f"wrote {out / f'{name}.png'}")


#: the slope's variants: (base, sides)
SLOPE_CASES = (("rigid", "roller"), ("compliant", "roller"), ("compliant", "free-field"),
               ("rigid", "free-field"))
ROCK = dict(base_vs=760.0, base_density=2300.0, base_poisson=0.3)


def part_slope(out: Path, dps):
    """The main job's slope as a model file (``models/slope_collapse.toml``) on its rigid base
    and on rock (a compliant base, the record as outcrop motion), with rollers or free-field
    sides: the crest displacement, and the far field (a probe 2 m from the left side, on the
    foundation's surface) against the exact 1D column of the left side (6 m of foundation on
    the same base, elastic: taichi_sph.reference.column_freq)."""
    import dataclasses
    import json
    import h5py
    from taichi_sph import model as mdl
    from taichi_sph.config import RunOptions
    from taichi_sph.metrics import eta
    from taichi_sph.reference.column_freq import solve_column_freq
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    base = mdl.load(ROOT / "models" / "slope_collapse.toml")
    found = base.material("foundation")
    rows = []
    for dp in dps:
        for kind, sides in SLOPE_CASES:
            over = dict(dp=dp, name=f"slope_{kind}_{sides}_dp{dp:g}", sides=sides,
                        probes=base.probes + (mdl.Probe("far_left", 2.0, 6.0),))
            if kind == "compliant":
                over.update(base="compliant", base_input="outcrop", **ROCK)
            m = dataclasses.replace(base, **over)
            where = out / "slope" / m.name
            t1 = time.perf_counter()
            model_2d.run(m, RunOptions(out=str(where), progress=False), render=False)
            wall = time.perf_counter() - t1
            summ = json.loads((where / "summary.json").read_text())
            c = summ["probes"]["crest"]
            with h5py.File(where / f"{m.name}.h5", "r") as f:
                tp, vp = f["probes/far_left/t"][()], f["probes/far_left/v"][()][:, 0]
            mo = sc.shaking_motion(m.slope_config(dp=dp))
            comp = kind == "compliant"
            ex = solve_column_freq([6.0], [found.vs], [found.density], [0.0], mo.t, mo.acc,
                                   base="elastic" if comp else "rigid",
                                   base_vs=ROCK["base_vs"] if comp else None,
                                   base_density=ROCK["base_density"] if comp else None,
                                   input="outcrop" if comp else "within", t_end=mo.duration)
            e_far = eta(ex["t"], ex["surface_v_rel"], tp, vp, t_end=min(mo.duration, tp[-1]))
            rows.append(dict(dp=dp, base=kind, sides=sides, crest_m=c["displacement_m"],
                             crest_dx_m=c["dx_m"], max_m=summ["max_displacement_m"],
                             far_eta=e_far, n=summ["n_particles"],
                             simulation_s=summ["simulation_s"], wall_s=wall))
            print(f"slope dp {dp:g} {kind} base, {sides} sides: crest |u| "
                  f"{c['displacement_m']:.3f} m, largest {summ['max_displacement_m']:.3f} m, far "
                  f"field eta {e_far:.3g} against the 1D column; simulation "
                  f"{summ['simulation_s']:.0f} s", flush=True)
    write_csv(out / "slope.csv", rows, ["dp", "base", "sides", "crest_m", "crest_dx_m", "max_m",
                                        "far_eta", "n", "simulation_s", "wall_s"])


LEVEL = """[model]
name = "level"
dp = 1.0
[[material]]
name = "soil"
model = "elastic"
density = 1900.0
vs = 150.0
nu = 0.3
[[region]]
name = "ground"
material = "soil"
polygon = [[0.0, 0.0], [30.0, 0.0], [30.0, 10.0], [0.0, 10.0]]
[motion]
window = "arias"
[analysis]
settle = 0.5
after = 0.0
[output]
render = false
frame_dt = 1.0
[[output.probe]]
name = "mid"
x = 15.0
y = 10.0
[[output.probe]]
name = "left2"
x = 2.0
y = 10.0
[[output.probe]]
name = "right2"
x = 28.0
y = 10.0
"""


def level_ground(dp: float, base: str, sides: str, work: Path, t_end: float | None = None):
    """A 30 m x 10 m elastic level ground (Vs 150 m/s) as a model file, the Kobe record's Arias
    window: eta of the surface velocity 2 m from each side against the middle's, and the run's
    simulation wall time."""
    import dataclasses
    from taichi_sph import model as mdl
    from taichi_sph.config import RunOptions
    from taichi_sph.metrics import eta
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    path = work / "level.toml"
    path.write_text(LEVEL)
    over = dict(dp=dp, sides=sides, t_end=t_end)
    if base == "compliant":
        over.update(base="compliant", base_input="outcrop", **ROCK)
    m = dataclasses.replace(mdl.load(path), **over)
    cfg = m.slope_config(render=False)
    res = sc.simulate(cfg, RunOptions(progress=False), structure=model_2d.structure(m, cfg),
                      motion=sc.shaking_motion(cfg))
    p = res["probes"]
    mid = p["mid"]
    e = [eta(mid["t"], mid["v"][:, 0], p[k]["t"], p[k]["v"][:, 0]) for k in ("left2", "right2")]
    return dict(dp=dp, base=base, sides=sides, eta_left=e[0], eta_right=e[1],
                mid_peak=float(np.abs(mid["v"][:, 0]).max()), n=res["n_particles"],
                steps=res["n_steps"], run_s=res["wall_s"])


def part_level(out: Path, dps):
    rows = []
    for dp in dps:
        for base in ("rigid", "compliant"):
            for sides in ("free-field", "roller"):
                r = level_ground(dp, base, sides, out)
                rows.append(r)
                print(f"level dp {dp:g} {base} base, {sides} sides: eta 2 m from the sides "
                      f"against the middle {r['eta_left']:.3g} / {r['eta_right']:.3g}; middle "
                      f"peak {r['mid_peak']:.3g} m/s; run {r['run_s']:.1f} s "
                      f"({r['steps']} steps, {r['n']} particles)", flush=True)
    write_csv(out / "level.csv", rows, ["dp", "base", "sides", "eta_left", "eta_right",
                                        "mid_peak", "n", "steps", "run_s"])


def part_farfield(out: Path, dps, extra=(0.0, 30.0)):
    """The main job's slope with elastic materials on rock (outcrop input), free-field sides or
    rollers, the foundation as it is or ``extra`` m longer on the left: eta of the surface
    velocity (relative to the outcrop) and of the absolute acceleration 2 m from each side (the
    toe side on the 6 m foundation, the crest side on the 18 m column) against the exact 1D
    column of that side."""
    import dataclasses
    from taichi_sph import model as mdl
    from taichi_sph.config import RunOptions
    from taichi_sph.metrics import eta
    from taichi_sph.reference.column_freq import solve_column_freq
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    base = mdl.load(ROOT / "models" / "slope_collapse.toml")
    mats = tuple(dataclasses.replace(mt, model="elastic", softening="none", cohesion=0.0,
                                     phi=0.0, cohesion_residual=None, phi_residual=None)
                 for mt in base.materials)
    f, sl = base.material("foundation"), base.material("slope")
    columns = {"toe side": ([6.0], [f.vs], [f.density]),
               "crest side": ([12.0, 6.0], [sl.vs, f.vs], [sl.density, f.density])}
    rows = []
    for dp in dps:
        for L in extra:
            regs = tuple(dataclasses.replace(r, polygon=tuple(
                (x + L if x > 0.0 else x, y) for x, y in r.polygon)) for r in base.regions)
            x_right = max(x for r in regs for x, _ in r.polygon)
            for sides in ("free-field", "roller"):
                m = dataclasses.replace(
                    base, dp=dp, sides=sides, base="compliant", base_input="outcrop",
                    materials=mats, regions=regs, **ROCK,
                    probes=(mdl.Probe("toe side", 2.0, 6.0),
                            mdl.Probe("crest side", x_right - 2.0, 18.0)))
                cfg = m.slope_config(render=False)
                mo = sc.shaking_motion(cfg)
                res = sc.simulate(cfg, RunOptions(progress=False),
                                  structure=model_2d.structure(m, cfg), motion=mo)
                row = dict(dp=dp, extra_m=L, sides=sides)
                for name, (H, vs, rho) in columns.items():
                    ex = solve_column_freq(H, vs, rho, [0.0] * len(H), mo.t, mo.acc,
                                           base="elastic", base_vs=ROCK["base_vs"],
                                           base_density=ROCK["base_density"], input="outcrop",
                                           t_end=mo.duration)
                    p = res["probes"][name]
                    key = name.replace(" ", "_")
                    row[key] = eta(ex["t"], ex["surface_v_rel"], p["t"], p["v"][:, 0],
                                   t_end=mo.duration)
                    # the absolute acceleration, the measure of the level ground's checks
                    row[key + "_a"] = eta(ex["t"], ex["surface_a_abs"], p["t"], p["a"][:, 0],
                                          t_end=mo.duration)
                rows.append(row)
                print(f"far field dp {dp:g}, foundation +{L:g} m, {sides} sides: eta toe side "
                      f"{row['toe_side']:.3g} (v relative) / {row['toe_side_a']:.3g} (a "
                      f"absolute), crest side {row['crest_side']:.3g} / {row['crest_side_a']:.3g}",
                      flush=True)
    write_csv(out / "farfield.csv", rows, ["dp", "extra_m", "sides", "toe_side", "crest_side",
                                           "toe_side_a", "crest_side_a"])


def part_cost(out: Path, dp: float, steps: int = 400, repeats: int = 5):
    """Step time of the main job's slope (model file, dp) with free-field sides against rollers
    (and with a compliant base), in one process, alternating: the time of ``steps`` shaking
    steps after the switch, best of ``repeats`` per variant (compile time apart)."""
    import dataclasses
    import taichi as ti
    from taichi_sph import model as mdl
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    base = dataclasses.replace(mdl.load(ROOT / "models" / "slope_collapse.toml"), dp=dp)
    variants = {"rigid, rollers": base,
                "rigid, free-field": dataclasses.replace(base, sides="free-field"),
                "compliant, free-field": dataclasses.replace(
                    base, sides="free-field", base="compliant", base_input="outcrop", **ROCK)}
    solvers = {}
    for name, m in variants.items():
        cfg = m.slope_config(render=False)
        b = sc.build(cfg, sc.shaking_motion(cfg), structure=model_2d.structure(m, cfg))
        s, dt = b["solver"], b["dt"]
        t0 = time.perf_counter()
        s.step(dt)
        ti.sync()
        compile_s = time.perf_counter() - t0
        s.begin_stage(0.0, cfg.damping, recording=True, origin=True)
        if b["dashpot"] is not None:
            s.release_base()
        if s.has_ff:
            s.release_sides()
        solvers[name] = (s, dt, compile_s, b["n"])
    best = {k: float("inf") for k in solvers}
    for _ in range(repeats):
        for name, (s, dt, _, _) in solvers.items():
            ti.sync()
            t0 = time.perf_counter()
            for _ in range(steps):
                s.step(dt)
            ti.sync()
            best[name] = min(best[name], (time.perf_counter() - t0) / steps)
    rows = []
    ref = best["rigid, rollers"]
    for name, (s, dt, compile_s, n) in solvers.items():
        rows.append(dict(dp=dp, variant=name, n=n, step_ms=1e3 * best[name],
                         ratio=best[name] / ref, compile_s=compile_s))
        print(f"cost dp {dp:g} {name}: {1e3 * best[name]:.3f} ms per step "
              f"({best[name] / ref:.3f} x rollers), compile {compile_s:.1f} s", flush=True)
    write_csv(out / "cost.csv", rows, ["dp", "variant", "n", "step_ms", "ratio", "compile_s"])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", default="reflection,eta,stability,level,slope,farfield,energy,cost")
    p.add_argument("--dp", default=None, help="spacings (default: 1,0.5,0.25 for reflection, "
                                              "1,0.5 for eta)")
    p.add_argument("--kh", default="2.5,2.0,2.9", help="kh of the energy part")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "out"))
    a = p.parse_args(argv)
    from taichi_sph import backend
    backend.init("cpu", a.threads, "f64")
    out = Path(a.out) / "compliant_base"
    out.mkdir(parents=True, exist_ok=True)
    parts = a.part.split(",")
    given = [float(d) for d in a.dp.split(",")] if a.dp else None
    if "reflection" in parts:
        part_reflection(out, given or [1.0, 0.5, 0.25])
    if "eta" in parts:
        part_eta(out, given or [1.0, 0.5])
    if "stability" in parts:
        part_stability(out, (given or [1.0])[0])
    if "level" in parts:
        part_level(out, given or [1.0, 0.5])
    if "slope" in parts:
        part_slope(out, given or [1.0, 0.5])
    if "farfield" in parts:
        part_farfield(out, given or [1.0, 0.5])
    khs = [float(k) for k in a.kh.split(",")]
    if "energy" in parts:
        part_energy(out, given or [1.0, 0.5, 0.25], khs)
    if "energy_one" in parts:
        one = out / "one_layer.toml"
        one.write_text(ONE_LAYER)
        part_energy(out, given or [1.0, 0.5, 0.25], khs, profile=one, name="energy_one")
    if "energy_force" in parts:
        part_energy_force(out, given or [1.0, 0.5], khs[0])
    if "cost" in parts:
        part_cost(out, (given or [0.5])[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
