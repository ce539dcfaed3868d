"""Ensembles: records x intensities x soil samples, run on Dask's distributed scheduler.

``taichi-sph sweep SWEEP.toml`` expands a sweep file into runs (every record, scaled to every
intensity, for every soil sample), runs each as one Dask task and gathers the results into
``DIR/results.parquet`` (and ``results.csv``), the fragility fits into ``DIR/fragility.json``
and the plots into ``DIR/report.png`` / ``report.html`` (:mod:`taichi_sph.sweep_report`).
The format is in the README's "Ensembles" section; :func:`load` checks every key.

Why Dask's distributed scheduler and not a process pool: the same sweep runs on a laptop (a
``LocalCluster`` of worker processes) and on a cluster (``[cluster] address``, or workers
started by dask-jobqueue), a worker process that dies mid-run has its task rescheduled on
another worker, and the dashboard and ``as_completed`` give the progress for free. The table
is a pandas DataFrame written by pyarrow: Parquet keeps each column's type and missing values
and opens in one call from pandas, polars, R's arrow or DuckDB; the CSV beside it is for a
spreadsheet.

Runs and their files. Each run is keyed by the SHA-256 of its full configuration (the model or
scene settings after the overrides and the sample, the record's content hash, the target
intensity, the precision and the package version), so that a changed run gets a new key and an
unchanged one is found again. It writes ``DIR/runs/KEY/``: the run's HDF5 (+ XDMF), its
``summary.json``, and ``result.json`` (the table row), written last and atomically, the marker
of a finished run. A sweep started again skips every run with a ``result.json`` (failed ones
too, unless ``--retry-failed``) and rewrites the same table; a run whose worker was killed has
no ``result.json`` and its task is rescheduled by the scheduler (up to its
``allowed-failures``), starting again in a clean folder.

A run that fails (a record that cannot be read, a diverged run) is a row with ``status =
"failed"`` and its ``error``; the sweep goes on.

Workers: each task holds a per-process lock, so one worker process runs one simulation at a
time whatever its Dask thread count, and Taichi runs on the worker's thread count
(``[cluster] threads_per_worker``). Each run calls :func:`taichi_sph.backend.init` in its worker
process, as every scene does, so no run sees the fields of the run before it (Taichi's offline
cache keeps the recompilation short: the ``compile_s`` column). Thread pinning is off in the
workers (several single-thread workers on one machine must not pin to the same CPU).
"""
from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import math
import os
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np

from .errors import ConfigError, TaichiSPHError
from .model import _closest, _one_of, _Table

SWEEP_KEYS = ("model", "scene", "overrides", "records", "format", "units", "pga", "scale",
              "precision", "samples", "cluster", "output")
SCENES = ("slope_collapse",)
DISTRIBUTIONS = ("lognormal", "normal", "uniform")
#: soil parameters a [samples] table may draw, with their valid range (a draw outside is
#: redrawn: a truncated distribution)
SAMPLED = {"cohesion": (0.0, math.inf), "phi": (0.0, 89.0)}
#: model-file fields [overrides] may set (besides the [numerics] keys)
MODEL_OVERRIDES = ("dp", "kh", "method", "settle", "after", "damping", "t_end", "window",
                   "frame_dt")
G = 9.80665


@dataclasses.dataclass(frozen=True)
class Dist:
    kind: str
    a: float          # lognormal: median; normal: mean; uniform: low
    b: float          # lognormal: cov;    normal: sd;   uniform: high

    def draw(self, rng, lo, hi):
        for _ in range(10000):
            if self.kind == "lognormal":
                s = math.sqrt(math.log1p(self.b ** 2))
                v = float(self.a * math.exp(s * rng.standard_normal()))
            elif self.kind == "normal":
                v = float(self.a + self.b * rng.standard_normal())
            else:
                v = float(rng.uniform(self.a, self.b))
            if lo <= v <= hi:
                return v
        raise ConfigError(f"{self}: no draw fell in [{lo}, {hi}] in 10000 tries")


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A sweep file's content (see the module doc); ``source`` is the file."""
    source: str
    kind: str                      # "model" or "scene"
    target: str                    # the model file's path or the scene's name
    overrides: tuple
    records: tuple                 # ((path, format, units), ...), sorted, unique
    pga: tuple | None
    scale: tuple | None
    precision: str = "f64"
    n_samples: int = 0
    seed: int = 1
    dists: tuple = ()              # ((param, Dist), ...)
    sample_materials: tuple | None = None
    address: str = ""
    workers: int = 2
    threads_per_worker: int = 1
    out: str = "renders/sweep"
    thresholds: tuple = (0.05, 0.15, 0.5)
    probe: str | None = None


# ------------------------------------------------------------------------------ reading

def _float_list(t, key, check):
    if key not in t.data:
        t.taken.add(key)
        return None
    v = t.get(key, list)
    if not isinstance(v, list) or not v:
        raise t.err(key, f"must be a non-empty list of numbers, got {v!r}")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise t.err(key, f"must hold numbers, got {x!r}")
        msg = check(float(x))
        if msg:
            raise t.err(key, msg)
        out.append(float(x))
    if len(set(out)) != len(out):
        raise t.err(key, f"holds a value twice: {out}")
    return tuple(out)


def _dist(t, key):
    raw = t.data[key]
    where = f"{t.where}.{key}"
    d = _Table(t.src, where, raw)
    kind = d.get("dist", str, check=_one_of(DISTRIBUTIONS))
    if kind is None:
        raise d.err("dist", f"missing: one of {', '.join(DISTRIBUTIONS)}")
    names = {"lognormal": ("median", "cov"), "normal": ("mean", "sd"),
             "uniform": ("low", "high")}[kind]
    vals = []
    for nm in names:
        v = d.get(nm, float)
        if v is None:
            raise d.err(nm, f"missing: a {kind} distribution needs {' and '.join(names)}")
        vals.append(v)
    d.done()
    a, b = vals
    if kind == "lognormal" and not (a > 0 and b > 0):
        raise d.err("median" if a <= 0 else "cov", "must be > 0")
    if kind == "normal" and not b > 0:
        raise d.err("sd", "must be > 0")
    if kind == "uniform" and not a < b:
        raise d.err("high", f"must be > low ({a:g}), got {b:g}")
    lo, hi = SAMPLED[key]
    if kind == "uniform" and (b < lo or a > hi):
        raise d.err("low", f"the range [{a:g}, {b:g}] lies outside {key}'s [{lo:g}, {hi:g}]")
    return Dist(kind, a, b)


def load(path) -> Sweep:
    """Read and check a sweep file (one :class:`ConfigError` naming the key on bad input)."""
    import tomllib
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise ConfigError(f"{src}: no such sweep file")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{src}: not valid TOML: {e}") from None
    return from_dict(data, src, p.parent.resolve())


def from_dict(data: dict, src="<sweep>", base: Path | None = None) -> Sweep:
    base = Path(".") if base is None else base
    top = _Table(src, "sweep file", data)
    for key in data:
        if key not in SWEEP_KEYS:
            raise ConfigError(f"{src}: unknown key {key!r}{_closest(key, SWEEP_KEYS)}")
    kw = dict(source=src)
    model, scene = top.get("model", str), top.get("scene", str)
    if (model is None) == (scene is None):
        raise ConfigError(f"{src}: give exactly one of model = \"FILE.toml\" and scene = "
                          f"\"{SCENES[0]}\"")
    if model is not None:
        mp = Path(model) if Path(model).is_absolute() else base / model
        if not mp.is_file():
            raise top.err("model", f"no such file: {mp}")
        kw.update(kind="model", target=str(mp))
    else:
        if scene not in SCENES:
            raise top.err("scene", f"must be one of {', '.join(SCENES)}, got {scene!r}"
                                   f"{_closest(scene, SCENES)}")
        kw.update(kind="scene", target=scene)
    over = data.get("overrides", {})
    top.taken.add("overrides")
    if not isinstance(over, dict):
        raise top.err("overrides", "must be a table")
    kw["overrides"] = tuple(sorted(over.items()))

    fmt = top.get("format", str, "auto")
    units = top.get("units", str)
    recs = top.get("records", list)
    if not recs:
        raise top.err("records", "missing or empty: a list of file globs")
    files = {}
    for k, r in enumerate(recs):
        rf, ru = fmt, units
        if isinstance(r, dict):
            rt = _Table(src, f"records[{k}]", r)
            g = rt.get("glob", str)
            if g is None:
                raise rt.err("glob", "missing")
            rf = rt.get("format", str, fmt)
            ru = rt.get("units", str, units)
            rt.done()
        elif isinstance(r, str):
            g = r
        else:
            raise top.err("records", f"entry {k} must be a glob string or a table "
                                     f"{{glob, format, units}}, got {r!r}")
        pat = g if Path(g).is_absolute() else str(base / g)
        hits = sorted(h for h in glob.glob(pat, recursive=True) if Path(h).is_file())
        if not hits:
            raise top.err("records", f"{g!r} matches no file (looked for {pat})")
        for h in hits:
            files.setdefault(str(Path(h).resolve()), (rf, ru))
    kw["records"] = tuple((f, *files[f]) for f in sorted(files))
    pga = _float_list(top, "pga", lambda v: None if v > 0 else f"must be > 0 g, got {v:g}")
    scale = _float_list(top, "scale", lambda v: None if v > 0 else f"must be > 0, got {v:g}")
    if (pga is None) == (scale is None):
        raise ConfigError(f"{src}: give exactly one of pga = [...] (g) and scale = [...]")
    kw.update(pga=pga, scale=scale)
    kw["precision"] = top.get("precision", str, "f64", check=_one_of(("f32", "f64")))

    if "samples" in data:
        t = _Table(src, "[samples]", data["samples"])
        kw["n_samples"] = t.get("n", int, check=lambda v: None if v >= 1 else
                                f"must be >= 1, got {v}")
        if kw["n_samples"] is None:
            raise t.err("n", "missing: the number of soil samples")
        kw["seed"] = t.get("seed", int, 1)
        mats = t.get("materials", list)
        if mats is not None:
            if not mats or not all(isinstance(m, str) for m in mats):
                raise t.err("materials", "must be a non-empty list of material names")
            kw["sample_materials"] = tuple(mats)
        dists = []
        for key in t.data:
            if key in ("n", "seed", "materials"):
                continue
            if key not in SAMPLED:
                raise t.err(key, f"cannot be sampled; sample one of {', '.join(SAMPLED)}"
                                 f"{_closest(key, SAMPLED)}")
            t.taken.add(key)
            dists.append((key, _dist(t, key)))
        if not dists:
            raise ConfigError(f"{src}: [samples] draws nothing: give cohesion and/or phi")
        t.done()
        kw["dists"] = tuple(dists)
    if "cluster" in data:
        t = _Table(src, "[cluster]", data["cluster"])
        kw["address"] = t.get("address", str, "")
        kw["workers"] = t.get("workers", int, 2, check=lambda v: None if v >= 1 else
                              f"must be >= 1, got {v}")
        kw["threads_per_worker"] = t.get("threads_per_worker", int, 1,
                                         check=lambda v: None if v >= 1 else
                                         f"must be >= 1, got {v}")
        t.done()
    if "output" in data:
        t = _Table(src, "[output]", data["output"])
        d = t.get("dir", str, "renders/sweep")
        kw["out"] = d if Path(d).is_absolute() else str(base / d)
        th = _float_list(t, "threshold_m", lambda v: None if v > 0 else
                         f"must be > 0 m, got {v:g}")
        if th is not None:
            kw["thresholds"] = tuple(sorted(th))
        kw["probe"] = t.get("probe", str)
        t.done()
    else:
        kw["out"] = str(base / "renders/sweep")
    sw = Sweep(**kw)
    _check_target(sw)
    return sw


def _check_target(sw: Sweep):
    """The model or scene with the overrides applied, and the sample's materials, must be valid
    before anything runs."""
    if sw.kind == "model":
        m = _model(sw)
        names = [x.name for x in m.materials]
        for nm in sw.sample_materials or ():
            if nm not in names:
                raise ConfigError(f"{sw.source}: [samples].materials: no material {nm!r} in "
                                  f"{sw.target}{_closest(nm, names)}")
        if sw.dists and not _sampled_materials(sw, m):
            raise ConfigError(f"{sw.source}: [samples]: {sw.target} has no Mohr-Coulomb "
                              f"material to sample")
        if sw.probe is not None and sw.probe not in [p.name for p in m.probes]:
            raise ConfigError(f"{sw.source}: [output].probe: {sw.target} has no probe "
                              f"{sw.probe!r} (it has {', '.join(p.name for p in m.probes) or 'none'})")
    else:
        _scene_config(sw)
        if sw.sample_materials is not None:
            raise ConfigError(f"{sw.source}: [samples].materials: only with a model file (the "
                              f"scene has one strength)")
        if sw.probe not in (None, "crest"):
            raise ConfigError(f"{sw.source}: [output].probe: the scene's probe is 'crest'")


def _model(sw: Sweep):
    from . import model as mdl
    m = mdl.load(sw.target)
    over = dict(sw.overrides)
    fields = {k: over.pop(k) for k in list(over) if k in MODEL_OVERRIDES}
    nums = dict(m.numerics)
    for k in list(over):
        if k not in mdl.NUMERICS:
            raise ConfigError(f"{sw.source}: [overrides]: unknown key {k!r} for a model file"
                              f"{_closest(k, MODEL_OVERRIDES + mdl.NUMERICS)}")
        nums[k] = over.pop(k)
    fields["render"] = False
    try:
        m = dataclasses.replace(m, numerics=tuple(sorted(nums.items())), **fields)
        mdl.check_geometry(m)
        m.slope_config()
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{sw.source}: [overrides]: {e}") from None
    return m


def _scene_config(sw: Sweep):
    from .config import SlopeConfig
    over = dict(sw.overrides)
    names = [f.name for f in dataclasses.fields(SlopeConfig)]
    for k in over:
        if k not in names:
            raise ConfigError(f"{sw.source}: [overrides]: unknown key {k!r} for "
                              f"{sw.target}{_closest(k, names)}")
    over.update(render=False)
    try:
        return SlopeConfig(**over)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{sw.source}: [overrides]: {e}") from None


def _sampled_materials(sw, m):
    return [x.name for x in m.materials if x.model != "elastic"
            and (sw.sample_materials is None or x.name in sw.sample_materials)]


# ------------------------------------------------------------------------------ expansion

def samples(sw: Sweep) -> list[dict | None]:
    """The soil samples: ``n`` dicts {param: value} drawn with the seed (None: no sampling)."""
    if not sw.n_samples:
        return [None]
    rng = np.random.default_rng(sw.seed)
    out = []
    for _ in range(sw.n_samples):
        out.append({k: d.draw(rng, *SAMPLED[k]) for k, d in sw.dists})
    return out


def _with_strength(obj, s: dict, fields=("cohesion", "phi")):
    """``obj`` (a Material or SlopeConfig) with the sample's peak strength; a residual strength
    keeps its ratio to the peak."""
    kw = {}
    for f in fields:
        if f not in s:
            continue
        old = getattr(obj, f)
        kw[f] = s[f]
        res = getattr(obj, f + "_residual", None)
        if res is not None:
            kw[f + "_residual"] = res * s[f] / old if old > 0 else res
    return dataclasses.replace(obj, **kw)


def _file_hash(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def expand(sw: Sweep) -> list[dict]:
    """Every run of the sweep, in a fixed order (record, intensity, sample), each a JSON-able
    spec with its ``key``."""
    from . import __version__
    from .scenes import model_2d
    base = _model(sw) if sw.kind == "model" else _scene_config(sw)
    drawn = samples(sw)                      # once: the same samples for every record and level
    keep = _sampled_materials(sw, base) if sw.kind == "model" else ()
    levels = [("pga", v) for v in sw.pga] if sw.pga else [("scale", v) for v in sw.scale]
    specs = []
    for path, fmt, units in sw.records:
        rec = dict(path=path, name=Path(path).name, format=fmt, units=units,
                   sha256=_file_hash(path))
        for how, level in levels:
            for k, s in enumerate(drawn):
                if sw.kind == "model":
                    m = base
                    if s is not None:
                        m = m.with_materials(lambda x: _with_strength(x, s)
                                             if x.name in keep else x)
                    m = dataclasses.replace(m, motion=path, motion_format=fmt,
                                            motion_units=units,
                                            pga=level if how == "pga" else None)
                    target = model_2d.model_dict(m)
                else:
                    cfg = base if s is None else _with_strength(base, s)
                    cfg = dataclasses.replace(cfg, motion=path, motion_format=fmt,
                                              motion_units=units,
                                              pga=level if how == "pga" else None)
                    target = cfg.to_dict()
                spec = dict(kind=sw.kind, target=target, record=rec, level=how,
                            level_value=level, sample_id=None if s is None else k,
                            sample=s, precision=sw.precision, version=__version__,
                            probe=sw.probe)
                ident = json.loads(json.dumps(spec, default=str))
                ident["record"] = {k2: v for k2, v in rec.items() if k2 != "path"}
                if sw.kind == "model":
                    ident["target"] = {k2: v for k2, v in ident["target"].items()
                                       if k2 not in ("source", "motion")}
                else:
                    ident["target"] = {k2: v for k2, v in ident["target"].items()
                                       if k2 != "motion"}
                spec["key"] = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()
                                             ).hexdigest()[:16]
                specs.append(spec)
    return specs


# ------------------------------------------------------------------------------ one run

_LOCK = threading.Lock()


def _write_json(path: Path, obj):
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1, default=str))
    os.replace(tmp, path)


def _record_measures(spec) -> dict:
    """The scaled record's PGA [g], PGV [m/s], Arias intensity [m/s] and 5-95 % duration [s]
    (the whole record, before the run's Arias window), and its magnitude when known."""
    from .motion import read_motion
    from .reference import newmark as nm
    r = spec["record"]
    m = read_motion(r["path"], fmt=r["format"], units=r["units"])
    pga0 = m.pga_g
    if spec["level"] == "pga":
        m = m.scaled_to_pga(spec["level_value"])
        factor = spec["level_value"] / pga0
    else:
        factor = spec["level_value"]
        m = m.scaled_to_pga(pga0 * factor)
    im = nm.intensity_measures(np.asarray(m.acc) / G, m.dt)
    return dict(record_pga_g=pga0, scale_factor=factor, pga_g=im["pga_g"],
                pgv_m_s=im["pgv_m_s"], arias_m_s=im["arias_m_s"], d5_95_s=im["d5_95_s"],
                magnitude=nm.magnitude_for(r["name"]))


def _row_from_summary(spec, sm) -> dict:
    out = dict(n_particles=sm.get("n_particles"), t_end_s=sm.get("t_end_s"),
               compile_s=sm.get("compile_s"), simulation_s=sm.get("simulation_s"),
               ky_g=sm.get("ky_g"), newmark_rigid_m=sm.get("newmark_rigid_m"),
               newmark_error=sm.get("newmark_error"))
    for k, v in (sm.get("jibson_2007_m") or {}).items():
        out[f"jibson_{k}_m"] = v
    if spec["kind"] == "model":
        probes = sm.get("probes", {})
        name = spec["probe"] or (next(iter(probes)) if probes else None)
        if name is not None:
            p = probes[name]
            out.update(probe=name, displacement_m=p["displacement_m"], dx_m=p["dx_m"],
                       dy_m=p["dy_m"])
        else:
            out.update(probe="max", displacement_m=sm["max_displacement_m"])
        out["max_displacement_m"] = sm.get("max_displacement_m")
    else:
        out.update(probe="crest", displacement_m=sm["crest_displacement_m"],
                   dx_m=sm["crest_dx_m"], dy_m=sm["crest_dy_m"])
    return out


def run_target(spec: dict, measures: dict) -> dict:
    """The model (or scene configuration) the run executes: the spec's, scaled to its target
    PGA (with ``scale`` levels: the record's own PGA times the factor)."""
    target = dict(spec["target"])
    target["pga"] = spec["level_value"] if spec["level"] == "pga" else \
        measures["record_pga_g"] * spec["level_value"]
    return target


def run_one(spec: dict, run_dir, threads: int | None = None) -> dict:
    """Run one spec into ``run_dir`` (emptied first) and return its table row (also written
    to ``run_dir/result.json``). Never raises for a failed run: the row says why."""
    from .config import RunOptions
    run_dir = Path(run_dir)
    if threads is None:
        try:
            from distributed import get_worker
            w = get_worker()
            threads = int(getattr(getattr(w, "state", None), "nthreads", None) or w.nthreads)
        except (ImportError, ValueError, AttributeError):
            threads = 1
    with _LOCK:
        os.environ["TAICHI_SPH_PIN"] = "off"
        if run_dir.exists():
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        _write_json(run_dir / "running.json", dict(pid=os.getpid(), host=socket.gethostname(),
                                                   started=time.time(), threads=threads))
        t0 = time.perf_counter()
        row = dict(key=spec["key"], record=spec["record"]["name"],
                   record_file=spec["record"]["path"], level=spec["level"],
                   level_value=spec["level_value"], sample_id=spec["sample_id"])
        for k, v in (spec["sample"] or {}).items():
            row[f"sample_{k}"] = v
        try:
            row.update(_record_measures(spec))
            opts = RunOptions(threads=threads, precision=spec["precision"], out=str(run_dir),
                              progress=False)
            target = run_target(spec, row)
            if spec["kind"] == "model":
                from .scenes import model_2d
                res = model_2d.run(model_2d.model_from_dict(target), opts)
            else:
                from .config import SlopeConfig
                from .scenes import slope_collapse as sc
                res = sc.run(SlopeConfig(**target), opts)
            if res.get("stopped") is not None:
                raise TaichiSPHError("the run was stopped")
            row.update(_row_from_summary(spec, res["summary"]))
            row.update(status="ok", error=None)
        except TaichiSPHError as e:
            row.update(status="failed", error=str(e))
        except Exception as e:          # noqa: BLE001 - a failed run is a row, not a crash
            row.update(status="failed", error=f"{type(e).__name__}: {e}")
        row["wall_s"] = round(time.perf_counter() - t0, 3)
        row["threads"] = threads
        _write_json(run_dir / "result.json", row)
        (run_dir / "running.json").unlink(missing_ok=True)
        return row


# ------------------------------------------------------------------------------ the sweep

def _client(sw: Sweep, address=None, workers=None, scheduler_file=None):
    from dask.distributed import Client, LocalCluster
    if scheduler_file:
        return Client(scheduler_file=str(scheduler_file), timeout="30s"), None
    address = sw.address if address is None else address
    if address:
        return Client(address, timeout="30s"), None
    import logging
    cluster = LocalCluster(n_workers=workers or sw.workers, threads_per_worker=sw.threads_per_worker,
                           processes=True, dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _has_dashboard():
    import importlib.util
    return importlib.util.find_spec("bokeh") is not None


COLUMNS_FIRST = ("key", "record", "level", "level_value", "scale_factor", "sample_id", "status",
                 "error", "pga_g", "pgv_m_s", "arias_m_s", "d5_95_s", "magnitude",
                 "displacement_m", "ky_g", "newmark_rigid_m")


def table(specs, runs_dir: Path):
    """The results as a pandas DataFrame, one row per finished run, in the sweep's order."""
    import pandas as pd
    rows = []
    for s in specs:
        f = runs_dir / s["key"] / "result.json"
        if f.is_file():
            rows.append(json.loads(f.read_text()))
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    first = [c for c in COLUMNS_FIRST if c in df.columns]
    return df[first + [c for c in df.columns if c not in first]]


def write_table(df, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    pq, csv = out / "results.parquet", out / "results.csv"
    tmp = pq.with_name("results.parquet.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, pq)
    df.to_csv(csv, index=False)
    return [pq, csv]


def _lost_row(spec, e) -> dict:
    """The row of a run whose task never returned: its worker died on every try (the
    scheduler's ``distributed.scheduler.allowed-failures``, 3 by default)."""
    row = dict(key=spec["key"], record=spec["record"]["name"],
               record_file=spec["record"]["path"], level=spec["level"],
               level_value=spec["level_value"], sample_id=spec["sample_id"], status="failed",
               error=f"the worker running it died on every try ({type(e).__name__}: {e})")
    for k, v in (spec["sample"] or {}).items():
        row[f"sample_{k}"] = v
    return row


def run_sweep(sw: Sweep, *, retry_failed=False, progress=True, address=None, workers=None,
              scheduler_file=None, log=print) -> dict:
    """Run every unfinished run of ``sw`` on the cluster, then write the table, the fragility
    fits and the report. Returns dict(ran, skipped, failed, table, paths, stopped)."""
    from .runner import stop_on_signals, stop_requested
    out = Path(sw.out)
    runs_dir = out / "runs"
    specs = expand(sw)
    runs_dir.mkdir(parents=True, exist_ok=True)
    _write_json(out / "sweep.json", dict(source=sw.source, n_runs=len(specs),
                                         runs=[dict(key=s["key"], record=s["record"]["name"],
                                                    level=s["level"], value=s["level_value"],
                                                    sample=s["sample"]) for s in specs]))

    def done(s):
        f = runs_dir / s["key"] / "result.json"
        if not f.is_file():
            return False
        return not (retry_failed and json.loads(f.read_text()).get("status") != "ok")
    pending = [s for s in specs if not done(s)]
    log(f"sweep {Path(sw.source).name}: {len(specs)} runs, {len(specs) - len(pending)} already "
        f"finished, {len(pending)} to run")
    stopped = None
    t0 = time.perf_counter()
    if pending:
        from dask.distributed import as_completed
        from tqdm import tqdm
        try:
            client, cluster = _client(sw, address, workers, scheduler_file)
        except OSError as e:
            where = scheduler_file or address or sw.address
            raise ConfigError(f"cannot reach the Dask scheduler at {where}: {e}") from None
        try:
            nw = len(client.scheduler_info()["workers"])
            log(f"  on {'a local cluster' if cluster is not None else client.scheduler.address}"
                f" of {nw} worker(s)" + (f"; dashboard {client.dashboard_link}"
                                         if _has_dashboard() else ""))
            futs = [client.submit(run_one, s, str(runs_dir / s["key"]),
                                  key=f"sph-run-{s['key']}", pure=False) for s in pending]
            by_key = {f"sph-run-{s['key']}": s for s in pending}
            bar = tqdm(total=len(futs), desc="runs", unit="run", disable=not progress)
            with stop_on_signals():
                ac = as_completed(futs)
                while not ac.is_empty():
                    if stop_requested() is not None:      # SIGTERM / SIGINT: stop cleanly
                        stopped = stop_requested()
                        break
                    if not ac.has_ready():
                        time.sleep(0.2)
                        continue
                    for f in ac.next_batch(block=False):
                        try:
                            row = f.result()
                        except Exception as e:      # noqa: BLE001 - e.g. KilledWorker
                            row = _lost_row(by_key[f.key], e)
                        mine = runs_dir / row["key"] / "result.json"
                        if not mine.is_file():      # a worker without this file system
                            mine.parent.mkdir(parents=True, exist_ok=True)
                            _write_json(mine, row)
                        if row["status"] != "ok":
                            bar.write(f"  run {row['key']} ({row['record']}, {row['level']} "
                                      f"{row['level_value']:g}) failed: {row['error']}")
                        bar.update(1)
            bar.close()
            if stopped is not None:
                for f in futs:
                    f.cancel()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    df = table(specs, runs_dir)
    paths = write_table(df, out) if not df.empty else []
    from . import sweep_report
    frag = sweep_report.fragilities(df, sw.thresholds) if not df.empty else {}
    _write_json(out / "fragility.json", frag)
    paths.append(out / "fragility.json")
    if not df.empty:
        paths += sweep_report.report(df, frag, out, title=Path(sw.source).stem)
    failed = int((df["status"] != "ok").sum()) if not df.empty else 0
    return dict(n_runs=len(specs), ran=len(pending), skipped=len(specs) - len(pending),
                failed=failed, table=df, paths=paths, stopped=stopped, wall_s=wall)


def main(argv=None) -> int:
    import argparse
    import sys
    from .runner import cli_main, signal_name

    def _main(argv):
        p = argparse.ArgumentParser(prog="taichi-sph sweep",
                                    description="Run an ensemble of records x intensities x "
                                                "soil samples on a Dask cluster")
        p.add_argument("sweep", help="sweep file (TOML), see the README's Ensembles section")
        p.add_argument("--retry-failed", action="store_true",
                       help="run the failed runs again (finished ones are always skipped)")
        p.add_argument("--address", default=None,
                       help="a running scheduler, e.g. tcp://host:8786 (default: the file's)")
        p.add_argument("--scheduler-file", default=None,
                       help="the JSON file a running scheduler wrote (dask scheduler "
                            "--scheduler-file, dask-jobqueue, dask-mpi)")
        p.add_argument("--workers", type=int, default=None,
                       help="local cluster size (default: the file's [cluster].workers)")
        p.add_argument("--no-progress", action="store_true")
        p.add_argument("--list", action="store_true", help="list the runs and exit")
        a = p.parse_args(argv)
        if a.workers is not None and a.workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {a.workers}")
        sw = load(a.sweep)
        if a.list:
            for s in expand(sw):
                print(f"{s['key']}  {s['record']['name']}  {s['level']}={s['level_value']:g}"
                      f"  sample={s['sample_id']}")
            return 0
        r = run_sweep(sw, retry_failed=a.retry_failed, progress=not a.no_progress,
                      address=a.address, workers=a.workers, scheduler_file=a.scheduler_file)
        print(f"{r['n_runs']} runs: {r['ran']} run now ({r['wall_s']:.1f} s), {r['skipped']} "
              f"skipped (finished before), {r['failed']} failed")
        for pth in r["paths"]:
            print(f"  wrote {pth}")
        if r["stopped"] is not None:
            print(f"stopped by {signal_name(r['stopped'])}: the finished runs are kept; run "
                  f"`taichi-sph sweep {a.sweep}` again to go on", file=sys.stderr)
            return 128 + int(r["stopped"])
        return 0
    return cli_main(_main, argv)
