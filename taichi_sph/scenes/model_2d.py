"""A 2D earth structure from a model file (:mod:`taichi_sph.model`), shaken like the paper's
slope: geostatic start under each column's overburden, ``settle`` s of gravity with strong
damping, the record over its Arias window (or whole), ``after`` s more; the lowest row is the
base (rigid, or a compliant base's dashpot row from the start of the shaking), the box's side
columns are rollers (or coupled to free-field columns from the start of the shaking), every
other boundary particle is found by the crack capture and is stress-free. The solver and the output are the slope scene's
(:mod:`taichi_sph.scenes.slope_collapse`): OUT/NAME.h5 (+ XDMF), NAME.mp4, NAME_t4s/t8s.png,
NAME_PROBE.png for the first probe, summary.json.

    taichi-sph run MODEL.toml [--out DIR] [--dp DP] [--no-render] [backend flags]
    taichi-sph check MODEL.toml [--out PNG]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from .. import model as mdl
from ..config import RunOptions
from ..errors import ConfigError
from ..runner import add_backend_args, cli_main

#: the cohesion [Pa] a limit-equilibrium section gives an elastic region (it does not yield)
ELASTIC_LEM_COHESION = 1e12


def structure(model: mdl.Model, cfg):
    """The :class:`~.slope_collapse.Structure` of a model (particles on the dp lattice)."""
    from ..particles import FLAG_FIXED, FLAG_ROLLER_X
    from .slope_collapse import Structure
    polys = mdl._polygons(model)
    pts = mdl.lattice(model)
    owner = mdl._owners(model, pts, polys)
    keep = owner >= 0
    x, region = pts[keep], owner[keep].astype(np.int32)
    names = [m.name for m in model.materials]
    reg_mat = np.array([names.index(r.material) for r in model.regions], np.int32)
    mat = reg_mat[region]
    mats = model.materials
    n = len(x)
    e = 1e-9
    x0, x1, y0 = x[:, 0].min(), x[:, 0].max(), x[:, 1].min()
    flags = np.zeros(n, np.int32)
    flags[(x[:, 0] < x0 + e) | (x[:, 0] > x1 - e)] |= FLAG_ROLLER_X
    flags[x[:, 1] < y0 + e] = FLAG_FIXED
    rho_m = np.array([m.density for m in mats])
    el = [m.lame() for m in mats]
    rho = rho_m[mat]
    h = 0.5 * cfg.kh * cfg.dp
    pad = 4 * cfg.dp + 2 * h
    y1 = x[:, 1].max()
    probes = {}
    for p in model.probes:
        probes[p.name] = int(np.argmin(np.hypot(x[:, 0] - p.x, x[:, 1] - p.y)))
    sides = None
    if model.sides == "free-field":                # each side one unbroken column (checked now,
        from ..free_field import side_columns      # before anything is written)
        try:
            sides = side_columns(x, cfg.dp)
        except ConfigError as e:
            raise ConfigError(f"{model.source}: {e}") from None
    if not probes:                                 # the top of the structure
        top = np.flatnonzero(x[:, 1] == y1)
        probes["top"] = int(top[np.argmin(np.abs(x[top, 0] - 0.5 * (x0 + x1)))])
    return Structure(x=x, mat=mat, flags=flags, mass=rho * cfg.dp ** 2, rho=rho,
                     G=np.array([m["G"] for m in el])[mat], lam=np.array([m["lam"] for m in el])[mat],
                     nu=np.array([m.nu for m in mats])[mat],
                     depth=mdl.overburden_depth(model, x, rho, polys),
                     vp=max(m["vp"] for m in el), probes=probes, lo=[x0 - pad, y0 - pad],
                     hi=[x1 + pad, y1 + 0.5 * (y1 - y0) + pad],
                     law=lambda grid: law(model, cfg, grid), region=region,
                     dashpot=dashpot_of(model), sides=sides)


def ground_structure(model: mdl.Model):
    """What ``check`` draws of a fixed-particle model: the ground's lattice (in the model's
    coordinates), its base row and side columns, the probes' particles, the base's dashpots."""
    from types import SimpleNamespace
    from ..particles import FLAG_FIXED, FLAG_ROLLER_X
    from . import ground_2d as g2
    cfg, site, origin, probes = ground_site(model)
    x, _, _ = g2.lattice(cfg, site.height)
    e = 1e-9
    flags = np.zeros(len(x), np.int32)
    flags[(x[:, 0] < e) | (x[:, 0] > cfg.width - e)] |= FLAG_ROLLER_X
    flags[x[:, 1] < e] = FLAG_FIXED
    if probes is None:
        probes = {"B": (cfg.width / 2, site.height)}
    idx = {n: int(np.argmin(np.hypot(x[:, 0] - px, x[:, 1] - py))) for n, (px, py) in probes.items()}
    return SimpleNamespace(x=x + np.asarray(origin), flags=flags, probes=idx,
                           dashpot=site.dashpot, sides=model.sides)


def collapse_structure(model: mdl.Model):
    """What ``check`` draws of a collapse model: the material's and the walls' particles."""
    from types import SimpleNamespace
    from ..particles import FLAG_FIXED
    geo = mdl.collapse_config(model)
    flags = np.where(geo["fixed"], FLAG_FIXED, 0).astype(np.int32)
    return SimpleNamespace(x=geo["x"], flags=flags, probes={}, dashpot=None, sides=None)


def dashpot_of(model: mdl.Model):
    """(rho_b V_s,b, rho_b V_p,b) [Pa s/m] of a compliant base under outcrop input, else None
    (a rigid base; a compliant one under within input is the same: the motion is the base's)."""
    if model.base != "compliant" or model.base_input != "outcrop":
        return None
    from ..materials import lame_from_vs
    vp = lame_from_vs(model.base_vs, model.base_density, model.base_poisson)["vp"]
    return (model.base_density * model.base_vs, model.base_density * vp)


def law(model: mdl.Model, cfg, grid):
    """(material, softening) for the solver: one MohrCoulomb (its strength compiled in) where
    every region has the same strength, LinearElastic where all are elastic, else a
    MaterialSet; the nonlocal softening where any material asks for it."""
    from ..materials import MohrCoulomb
    from ..materials.elastic import LinearElastic
    from ..materials.material_set import MaterialSet
    from ..materials.softening import NonlocalSoftening
    mats = model.materials
    used = {r.material for r in model.regions}
    mats_used = [m for m in mats if m.name in used]
    soft = NonlocalSoftening(cfg.softening_length, grid.lo, grid.hi, m=cfg.nonlocal_m,
                             strain_residual=cfg.softening_strain) \
        if any(m.softening == "nonlocal" for m in mats_used) else None

    def mc(m):
        if m.softening == "none":
            return MohrCoulomb(m.cohesion, m.phi, psi_deg=m.psi, decomposition="plane_strain")
        return MohrCoulomb(m.cohesion, m.phi, psi_deg=m.psi, c_residual=m.cohesion_residual,
                           phi_residual_deg=m.phi_residual, psi_residual_deg=m.psi_residual,
                           decomposition="plane_strain")

    keys = {m.strength_key() for m in mats_used}
    if keys == {("elastic",)}:
        return LinearElastic(), None
    if len(keys) == 1:
        return mc(mats_used[0]), soft
    return MaterialSet([None if m.model == "elastic" else mc(m) for m in mats],
                       nonlocal_ids=[k for k, m in enumerate(mats)
                                     if m.model != "elastic" and m.softening == "nonlocal"]), soft


# ------------------------------------------------------------------ limit equilibrium & Newmark

def surface(model: mdl.Model):
    """The ground surface as a polyline (the top of the regions at every vertex's x)."""
    polys = mdl._polygons(model)
    rhos = [1.0] * len(polys)
    xs = np.unique([p[0] for r in model.regions for p in r.polygon])
    ys = [p[1] for r in model.regions for p in r.polygon]
    top = []
    for x in xs:
        iv = mdl._column_intervals(polys, rhos, x, min(ys), max(ys))
        # a column of no height (a face running down to a corner of the section) is the
        # vertex's own height
        top.append(max(s[1] for s in iv) if iv else
                   max(p[1] for r in model.regions for p in r.polygon if p[0] == x))
    return np.column_stack([xs, top])


def downslope(model: mdl.Model) -> int:
    """-1 where the ground is lower at the left end (the structure faces -x, as the paper's
    slope), +1 where lower at the right; -1 for a symmetric one (its left face is analysed)."""
    s = surface(model)
    return 1 if s[-1, 1] < s[0, 1] else -1


def lem_section(model: mdl.Model, gravity=9.80665):
    """The model's limit-equilibrium section (peak strengths; elastic regions do not yield:
    cohesion ELASTIC_LEM_COHESION)."""
    from ..reference import limit_equilibrium as lem
    regions = []
    for r in model.regions:
        m = model.material(r.material)
        soil = lem.Soil(m.name, ELASTIC_LEM_COHESION if m.model == "elastic" else m.cohesion,
                        0.0 if m.model == "elastic" else m.phi, m.density * gravity)
        regions.append((np.asarray(r.polygon), soil))
    ys = [p[1] for r in model.regions for p in r.polygon]
    return lem.polygon_section(surface(model), regions, base_y=min(ys))


_KY_CACHE: dict = {}


def _yield_acceleration(model: mdl.Model, gravity: float, direction: int) -> float:
    """Bishop's k_y of the section (peak strength), computed once per section and process: the
    circular search takes seconds to tens of seconds, and every run of an ensemble on the same
    section (other records, other intensities) asks for the same number."""
    from ..reference import limit_equilibrium as lem
    key = json.dumps([[dataclasses.asdict(m) for m in model.materials],
                      [dataclasses.asdict(r) for r in model.regions], gravity, direction],
                     sort_keys=True, default=str)
    if key not in _KY_CACHE:
        _KY_CACHE[key] = float(lem.yield_acceleration(lem_section(model, gravity),
                                                      method="bishop", direction=direction)["ky_g"])
    return _KY_CACHE[key]


def newmark_estimates(model: mdl.Model, cfg, motion) -> dict:
    """Rigid-block Newmark and the Jibson (2007) median for this record, with the
    limit-equilibrium k_y of the model (simplified Bishop, peak strength)."""
    from ..reference import newmark as nm
    s = downslope(model)
    ky = _yield_acceleration(model, cfg.gravity, s)
    acc_g = np.asarray(motion.acc) / nm.G
    pad = np.concatenate([acc_g, np.zeros(int(10.0 / motion.dt))])
    im = nm.intensity_measures(acc_g, motion.dt)
    src = Path(motion.source).name if motion.source not in ("default", "<memory>") else \
        "NIS090.AT2" if motion.source == "default" else motion.name
    mag = nm.magnitude_for(src)
    out = dict(ky_g=float(ky), ky_source="limit equilibrium (simplified Bishop, peak strength)",
               downslope=s,
               newmark_rigid_m=float(nm.rigid_block(pad, motion.dt, ky, downslope=s)["displacement_m"]),
               record=motion.name, magnitude=mag, pga_g=im["pga_g"], arias_m_s=im["arias_m_s"])
    j = nm.jibson_2007(ky, pga_g=im["pga_g"], arias_m_s=im["arias_m_s"], magnitude=mag)
    out["jibson_2007_m"] = {k: float(v["median_m"]) for k, v in j.items()}
    return out


def summarize(model: mdl.Model, cfg, res, motion) -> dict:
    """summary.json of a model run: every probe's final displacement, the run's figures and
    the Newmark estimates (their failure is recorded, never fatal)."""
    final = res["final"]["displacement"]
    st = res["structure"]
    probes = {}
    for name, i in st.probes.items():
        d = final[i]
        probes[name] = dict(x=float(st.x[i, 0]), y=float(st.x[i, 1]), dx_m=float(d[0]),
                            dy_m=float(d[1]), displacement_m=float(np.hypot(d[0], d[1])))
    out = dict(model=model.name, source=model.source, n_particles=int(res["n_particles"]),
               dp=cfg.dp, kh=cfg.kh, method=cfg.method, softening=cfg.softening,
               t_end_s=float(res["hist"]["t"][-1]), probes=probes,
               max_displacement_m=float(np.linalg.norm(final, axis=1).max()),
               wall_time_s=round(float(res.get("total_s", res["wall_s"])), 2),
               simulation_s=round(float(res["wall_s"]), 2), compile_s=round(float(res["compile_s"]), 2))
    try:
        out.update(newmark_estimates(model, cfg, motion))
    except Exception as e:            # the headline numbers are written whatever the estimate does
        out["newmark_error"] = f"{type(e).__name__}: {e}"
    return out


# ------------------------------------------------------------------------------ fixed particles

def ground_site(model: mdl.Model):
    """(Ground2DConfig, Site, origin, probes) of a fixed-particle model
    (:func:`taichi_sph.model.ground_config`)."""
    from . import ground_2d as g2
    gc = mdl.ground_config(model)
    cfg, pr = gc["cfg"], gc["profile"]
    site = g2.Site(cfg.height) if pr is None else g2.site_of(cfg, pr, model.source)
    return cfg, site, gc["origin"], gc["probes"] or None


def ground_motion(model: mdl.Model, cfg):
    """The record a fixed-particle model is shaken with (its Arias window unless ``whole``)."""
    from .common import load_motion
    m = load_motion(cfg.motion, cfg.motion_format, cfg.motion_units, cfg.motion_dt, cfg.pga)
    if model.window == "arias":
        t5, t95 = m.significant_duration(0.05, 0.95)
        m = m.window(t5, t95)
    return m


#: [output] field -> the run file's field :func:`~taichi_sph.render.render_run` colours by
VIDEO_FIELD = {"plastic_strain": "plastic_strain", "displacement": "displacement_mag",
               "softening": "plastic_strain", "v": "speed"}


def render_video(model: mdl.Model, out: Path, res: dict, render: bool):
    """NAME.mp4 beside the output folder ``out`` (as a shaken section's) from the run file's
    frames, coloured by ``[output] field`` (the speed where the run has no such field: an
    elastic ground has no plastic strain); None when not rendered."""
    if not render or res["stopped"] is not None:
        return None
    from ..io import read_run
    from ..render import available_fields, render_run
    names = available_fields(read_run(res["path"], frames=slice(0, 1)))
    field = VIDEO_FIELD[model.field]
    field = field if field in names else "speed"
    fps = max(1.0, min(30.0, 1.0 / model.frame_dt))
    return render_run(res["path"], Path(out).parent / f"{model.name}.mp4", field=field, fps=fps,
                      title=f"{model.name}, {model.method.upper()} dp={model.dp:g} m")


def _ground_run_class():
    from .ground_2d import GroundRun, scheme_of, base_of

    class ModelGround(GroundRun):
        """A fixed-particle model on the 2D ground's solver (:mod:`.ground_2d`): OUT/NAME.h5
        (+ XDMF), OUT/NAME.png (the first probe's velocity and the plastic zone), the video
        and OUT/summary.json (each probe's peak velocity relative to the base, peak absolute
        acceleration and final displacement; the exact 1D column's eta where it applies)."""

        def __init__(self, model: mdl.Model, render: bool, **cfg_over):
            cfg, site, origin, probes = ground_site(model)
            if cfg_over:
                cfg = dataclasses.replace(cfg, **cfg_over)
            super().__init__(cfg, site=site, motion=ground_motion(model, cfg), name=model.name,
                             probes=probes, origin=origin, config=dict(model=model_dict(model)))
            self.model, self.render = model, render

        def finish(self, res, out):
            super().finish(res, out)
            res["video"] = render_video(self.model, out, res, self.render)

        def summary(self, res):
            model, cfg, site, motion, origin = (self.model, self.cfg, self.site, self.motion,
                                                self.origin)
            if res["frames"]:
                t_last, snap = res["frames"][-1]
            else:                                  # resumed at its last step: the file's
                from ..io import read_run
                last = read_run(res["path"], frames=slice(-1, None))
                snap = {k: v[-1] for k, v in last.frames.items()}
            out = dict(model=model.name, source=model.source, particles="fixed",
                       n_particles=int(res["n_particles"]), dp=cfg.dp, kh=cfg.kh,
                       method=cfg.method, scheme=scheme_of(cfg), base=base_of(site),
                       input=cfg.input, t_end_s=float(res["n_steps"] * res["dt"]),
                       record=motion.name, pga_g=float(motion.pga_g), probes={},
                       wall_time_s=round(float(res["wall_s"] + res["compile_s"]), 2),
                       simulation_s=round(float(res["wall_s"]), 2),
                       compile_s=round(float(res["compile_s"]), 2))
            x0 = np.asarray(res["x0"])
            for name, p in res["probes"].items():
                i = int(np.argmin(np.hypot(x0[:, 0] + origin[0] - p["x"][0],
                                           x0[:, 1] + origin[1] - p["x"][1])))
                d = snap["displacement"][i]
                out["probes"][name] = dict(x=p["x"][0], y=p["x"][1],
                                           peak_v_rel_m_s=float(np.abs(p["v"][:, 0]).max()),
                                           peak_a_abs_m_s2=float(np.abs(p["a"][:, 0]).max()),
                                           dx_m=float(d[0]), dy_m=float(d[1]))
            if "plastic_strain" in snap:
                out["max_plastic_strain"] = float(np.max(snap["plastic_strain"]))
            if "eta_exact" in res:
                out["eta_exact_1d"] = float(res["eta_exact"])
            if res["balance"] is not None:
                out["balance_max_g"] = float(res["balance"]["max_g"])
            return out
    return ModelGround


def run_ground(model: mdl.Model, opts: RunOptions, checkpoint_every=None, resume=None,
               **cfg_over) -> dict:
    """Run a fixed-particle model (``ModelGround``, a :class:`~.ground_2d.GroundRun`) through
    :func:`taichi_sph.driver.drive`."""
    from ..driver import drive
    render = cfg_over.pop("render", model.render)
    scene = _ground_run_class()(model, render, **cfg_over)
    return drive(scene, opts, checkpoint_every=checkpoint_every, resume=resume)


# ------------------------------------------------------------------------------ collapse

def _collapse_run_class():
    from . import granular_collapse as gc

    class ModelCollapse(gc.CollapseRun):
        """A collapse model on the granular collapse's solver (:mod:`.granular_collapse`):
        OUT/NAME.h5 (+ XDMF), OUT/NAME.png (the deposit and the kinetic energy), the video
        and OUT/summary.json (run-out, final height, flat top, thrown-out particles, rest
        time, energies)."""

        def __init__(self, model: mdl.Model, render: bool, **cfg_over):
            geo = mdl.collapse_config(model)
            cfg = geo["cfg"] if not cfg_over else dataclasses.replace(geo["cfg"], **cfg_over)
            super().__init__(cfg, geometry=geo, name=model.name,
                             config=dict(model=model_dict(model)))
            self.model, self.render = model, render

        def finish(self, res, out):
            super().finish(res, out)
            res["video"] = render_video(self.model, out, res, self.render)

        def summary(self, res):
            model, cfg = self.model, self.cfg
            me = res["measures"]
            law = gc.scaling_laws(cfg.aspect_ratio)
            return dict(model=model.name, source=model.source, analysis="collapse",
                        n_particles=int(res["n_particles"]), n_material=int(res["n_column"]),
                        dp=cfg.dp, kh=cfg.kh, method=cfg.method,
                        t_end_s=float(res["n_steps"] * res["dt"]),
                        runout_m=me["runout"], final_height_m=me["height"],
                        flat_top_m=me["flat_top"], n_thrown=me["n_thrown"],
                        at_rest=bool(res["at_rest"]), t_rest_s=res["t_rest"],
                        ke_final_j_m=float(res["hist"]["ke"][-1]), pe_drop_j_m=res["pe_drop"],
                        aspect_ratio=cfg.aspect_ratio,
                        normalised_runout=(me["runout"] - cfg.width) / cfg.width,
                        lube2005_normalised_runout=law["lube2005"]["runout"],
                        wall_time_s=round(float(res["wall_s"] + res["compile_s"]), 2),
                        simulation_s=round(float(res["wall_s"]), 2),
                        compile_s=round(float(res["compile_s"]), 2))
    return ModelCollapse


def run_collapse(model: mdl.Model, opts: RunOptions, checkpoint_every=None, resume=None,
                 **cfg_over) -> dict:
    """Run a collapse model (``ModelCollapse``, a :class:`~.granular_collapse.CollapseRun`)
    through :func:`taichi_sph.driver.drive`."""
    from ..driver import drive
    render = cfg_over.pop("render", model.render)
    scene = _collapse_run_class()(model, render, **cfg_over)
    return drive(scene, opts, checkpoint_every=checkpoint_every, resume=resume)


# ------------------------------------------------------------------------------ run & check

def run(model: mdl.Model, opts: RunOptions, checkpoint_every=None, resume=None,
        **cfg_over) -> dict:
    """Run a model (``cfg_over``: SlopeConfig fields to override, e.g. t_end; Ground2DConfig
    fields for a fixed-particle one); restart (``checkpoint_every``, ``resume``) as
    :func:`~taichi_sph.scenes.slope_collapse.run`, for every kind of model."""
    from . import slope_collapse as sc
    if model.particles == "fixed":
        return run_ground(model, opts, checkpoint_every=checkpoint_every, resume=resume,
                          **cfg_over)
    if model.analysis == "collapse":
        return run_collapse(model, opts, checkpoint_every=checkpoint_every, resume=resume,
                            **cfg_over)
    cfg = model.slope_config(**cfg_over)
    st = structure(model, cfg)

    def summ(res, motion):
        res["structure"] = st
        return summarize(model, cfg, res, motion)
    res = sc.run(cfg, opts, structure=st, name=model.name,
                 title=f"{model.name}, {cfg.method.upper()} dp={cfg.dp:g} m", summarize=summ,
                 config=dict(model=model_dict(model), numerics=cfg.to_dict()),
                 checkpoint_every=checkpoint_every, resume=resume)
    return res


def model_dict(model: mdl.Model) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(model), default=str))


def model_from_dict(d: dict) -> mdl.Model:
    """The inverse of :func:`model_dict` (a run file's stored model)."""
    d = dict(d)
    d["materials"] = tuple(mdl.Material(**m) for m in d["materials"])
    d["regions"] = tuple(mdl.Region(r["name"], r["material"], tuple(map(tuple, r["polygon"])))
                         for r in d["regions"])
    d["probes"] = tuple(mdl.Probe(**p) for p in d["probes"])
    d["walls"] = tuple(mdl.Wall(w["name"], tuple(map(tuple, w["polygon"])), tuple(w["normal"]))
                       for w in d.get("walls", ()))
    d["numerics"] = tuple(tuple(kv) for kv in d["numerics"])
    return mdl.Model(**d)


def check(model: mdl.Model, png: Path, dp: float | None = None) -> Path:
    """Draw the regions (coloured by material), the particles and the probes to a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as MplPolygon
    if dp is not None:
        model = dataclasses.replace(model, dp=dp)
    if model.particles == "fixed":
        st = ground_structure(model)
    elif model.analysis == "collapse":
        st = collapse_structure(model)
    else:
        st = structure(model, model.slope_config())
    names = [m.name for m in model.materials]
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    for r in model.regions:
        k = names.index(r.material)
        ax.add_patch(MplPolygon(r.polygon, closed=True, fc=f"C{k}", ec="k", alpha=0.35, lw=0.8))
        c = np.mean(r.polygon, axis=0)
        ax.text(c[0], c[1], r.name, ha="center", va="center", fontsize=8)
    ax.plot(st.x[:, 0], st.x[:, 1], ".", ms=1.0, color="0.3")
    from ..particles import FLAG_FIXED, FLAG_ROLLER_X
    fixed = (st.flags & FLAG_FIXED) != 0
    roller = ((st.flags & FLAG_ROLLER_X) != 0) & ~fixed
    ax.plot(st.x[fixed, 0], st.x[fixed, 1], "s", ms=2, color="k",
            label="walls (fixed, with their normals)" if model.analysis == "collapse" else
            "rigid base" if st.dashpot is None else "compliant base (dashpots)")
    for w in model.walls:
        ax.add_patch(MplPolygon(w.polygon, closed=True, fc="0.7", ec="k", alpha=0.5, lw=0.8))
        c = np.mean(w.polygon, axis=0)
        span = np.ptp(np.asarray(w.polygon), axis=0).max()
        ax.annotate("", xy=c + 0.15 * span * np.asarray(w.normal), xytext=c,
                    arrowprops=dict(arrowstyle="->", color="C3"))
    if roller.any():
        ax.plot(st.x[roller, 0], st.x[roller, 1], "|", ms=4, color="C3",
                    label={"free-field": "free-field sides", "mirror": "mirror sides (images beyond)"}
                .get(model.sides, "rollers"))
    for name, i in st.probes.items():
        ax.plot(st.x[i, 0], st.x[i, 1], "*", ms=10, color="gold", mec="k")
        ax.annotate(name, st.x[i], textcoords="offset points", xytext=(4, 6), fontsize=8)
    for k, m in enumerate(model.materials):
        desc = "elastic" if m.model == "elastic" else \
            f"c {m.cohesion / 1e3:g} kPa, phi {m.phi:g} deg, {m.softening}"
        ax.plot([], [], "s", color=f"C{k}", alpha=0.5, label=f"{m.name}: {desc}")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{model.name}: {len(st.x)} {'fixed ' if model.particles == 'fixed' else ''}"
                 f"particles at dp = {model.dp:g} m", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.autoscale_view()
    fig.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, bbox_inches="tight")
    plt.close(fig)
    return png


def parser(prog="taichi-sph run MODEL.toml", restart=False):
    p = argparse.ArgumentParser(prog=prog, description="Run a 2D earth structure from a model file")
    p.add_argument("model", help="model file (TOML), see the README's Model files section")
    if restart:
        from ..runner import add_restart_args
        add_restart_args(p)
    p.add_argument("--dp", type=float, default=None, help="particle spacing [m] (default: the file's)")
    p.add_argument("--no-render", action="store_true", help="no video or snapshots")
    add_backend_args(p, "renders/<model name>", default_precision=None)
    for act in p._actions:
        if act.dest == "precision":
            act.help = ("f32 or f64 (default: f32 for a Lagrangian section, f64 for a "
                        "fixed-particle ground, as the scenes)")
    return p


def _main(argv=None):
    import sys
    from ..runner import stopped_line
    from ..runner import restart_options
    a = parser(restart=True).parse_args(argv)
    every, resume, attrs = restart_options(a)
    if attrs is not None:
        conf = attrs["config"]
        stored = conf.get("scene")
        if isinstance(stored, dict) and "model" in stored:        # a shaken section
            model = model_from_dict(stored["model"])
            over = {k: v for k, v in stored["numerics"].items()
                    if v != model.slope_config().to_dict()[k]}
        elif "model" in conf:                                     # a fixed ground, a collapse
            model = model_from_dict(conf["model"])
            over = {}
        else:
            raise ConfigError(f"{resume}: not a run of a model file")
    else:
        model = mdl.load(a.model)
        over = {}
    if a.dp is not None:
        if not (a.dp > 0 and math.isfinite(a.dp)):
            raise ConfigError(f"--dp must be a positive number, got {a.dp}")
        model = dataclasses.replace(model, dp=a.dp)
        mdl.check_geometry(model)
    if a.no_render:
        over["render"] = False
    out = a.out if a.out != "renders/<model name>" else f"renders/{model.name}"
    opts = RunOptions(arch=a.arch, threads=a.threads, out=out,
                      precision=a.precision or ("f64" if model.particles == "fixed" else "f32"),
                      progress=not a.no_progress)
    res = run(model, opts, checkpoint_every=every, resume=resume, **over)
    if res["stopped"] is not None and (model.analysis == "collapse" or model.particles == "fixed"):
        line, code = stopped_line(res, f"taichi-sph run {a.model} --out {opts.out}")
        print(line, file=sys.stderr)
        return code
    if model.analysis == "collapse":
        sm = res["summary"]
        print(f"{model.name}: collapse of {sm['n_material']} particles ({sm['n_particles']} with "
              f"the walls), {res['n_steps']} steps of dt={res['dt']:.3g} s; compile "
              f"{res['compile_s']:.1f} s, simulation {res['wall_s']:.1f} s")
        print(f"  run-out {sm['runout_m']:.4f} m ((L_f - L0)/L0 = {sm['normalised_runout']:.3f}; "
              f"Lube et al. 2005: {sm['lube2005_normalised_runout']:.3f}), final height "
              f"{sm['final_height_m']:.4f} m, {sm['n_thrown']} thrown out, "
              + (f"at rest from t = {sm['t_rest_s']:.3f} s" if sm["at_rest"] else
                 "not at rest by the end"))
        for p in [res["path"], res["png"], res["video"], res["summary_path"]]:
            if p is not None:
                print(f"  wrote {p} ({Path(p).stat().st_size / 1e6:.1f} MB)")
        return 0
    if model.particles == "fixed":
        sm = res["summary"]
        print(f"{model.name}: {sm['scheme']}, {sm['base']} base")
        print(f"{model.name}: {res['n_particles']} fixed particles, {res['n_steps']} steps of "
              f"dt={res['dt']:.3g} s; compile {res['compile_s']:.1f} s, simulation "
              f"{res['wall_s']:.1f} s")
        for name, p in sm["probes"].items():
            print(f"  {name}: peak v_x {p['peak_v_rel_m_s']:.3f} m/s (relative), peak a_x "
                  f"{p['peak_a_abs_m_s2']:.3f} m/s^2 (absolute)")
        if "eta_exact_1d" in sm:
            print(f"  surface acceleration against the exact 1D column: eta = "
                  f"{sm['eta_exact_1d']:.3g}")
        for p in [res["path"], res["png"], res["video"], res["summary_path"]]:
            if p is not None:
                print(f"  wrote {p} ({Path(p).stat().st_size / 1e6:.1f} MB)")
        return 0
    if res["stopped"] is not None:
        line, code = stopped_line(res, f"taichi-sph run {a.model} --out {opts.out}")
        print(line, file=sys.stderr)
        return code
    sm = res["summary"]
    print(f"{model.name}: {res['n_particles']} particles, {res['n_steps']} steps of "
          f"dt={res['dt']:.3g} s ({res['n_settle']} settling); compile {res['compile_s']:.1f} s, "
          f"simulation {res['wall_s']:.1f} s, total {res['total_s']:.1f} s")
    for name, p in sm["probes"].items():
        print(f"  {name}: dx={p['dx_m']:+.3f} m, dy={p['dy_m']:+.3f} m at the end")
    if "newmark_rigid_m" in sm:
        print(f"  k_y = {sm['ky_g']:.3f} g ({sm['ky_source']}): rigid-block Newmark "
              f"{sm['newmark_rigid_m']:.3f} m for this record")
    for p in [res["path"], res["video"], *res["snapshots"], res["crest_png"], res["summary_path"]]:
        if p is not None and Path(p).exists():
            print(f"  wrote {p} ({Path(p).stat().st_size / 1e6:.1f} MB)")
    return 0


def main(argv=None) -> int:
    return cli_main(_main, argv)


def _check_main(argv=None):
    p = argparse.ArgumentParser(prog="taichi-sph check MODEL.toml",
                                description="Validate a model file and draw it (no run)")
    p.add_argument("model")
    p.add_argument("--dp", type=float, default=None, help="draw at this spacing")
    p.add_argument("--out", default=None, help="PNG path (default: beside the file, NAME_check.png)")
    a = p.parse_args(argv)
    model = mdl.load(a.model)
    if a.dp is not None:
        if not (a.dp > 0 and math.isfinite(a.dp)):
            raise ConfigError(f"--dp must be a positive number, got {a.dp}")
        model = dataclasses.replace(model, dp=a.dp)
        mdl.check_geometry(model)
    png = Path(a.out) if a.out else Path(a.model).with_name(f"{model.name}_check.png")
    check(model, png)
    n = len(ground_structure(model).x if model.particles == "fixed" else
            collapse_structure(model).x if model.analysis == "collapse" else
            structure(model, model.slope_config()).x)
    print(f"{a.model}: ok ({len(model.regions)} regions, {len(model.materials)} materials, "
          f"{n} particles at dp = {model.dp:g} m); wrote {png}")
    return 0


def check_main(argv=None) -> int:
    return cli_main(_check_main, argv)
