"""Ensembles (taichi-sph sweep): the sweep file, run keys, soil samples, the fragility fit, the
report, and sweeps on a local cluster and on a scheduler + workers started as processes."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_sph import sweep as swp
from taichi_sph.fragility import fit_lognormal, probability

SUITE = Path(__file__).resolve().parents[1].parent / "shared" / "motions" / "suite"
RECORDS = sorted(SUITE.glob("*.csv"))

TINY = """
[model]
name = "tiny_slope"
dp = 1.0
kh = 2.5
method = "cspm"

[[material]]
name = "soil"
density = 1900.0
vs = 120.0
nu = 0.3
cohesion = 10e3
phi = 25.0

[[region]]
name = "ground"
material = "soil"
polygon = [[0.0, 0.0], [16.0, 0.0], [16.0, 3.0], [0.0, 3.0]]

[[region]]
name = "slope"
material = "soil"
polygon = [[4.0, 3.0], [16.0, 3.0], [16.0, 7.0], [8.0, 7.0]]

[motion]
t_end = 1.0

[analysis]
settle = 0.5
after = 0.25

[output]
render = false
[[output.probe]]
name = "crest"
x = 8.0
y = 7.0
"""

needs_suite = pytest.mark.skipif(len(RECORDS) < 3, reason="../shared/motions/suite not found")


def _files(tmp_path, sweep_text, model=TINY):
    (tmp_path / "tiny.toml").write_text(model)
    p = tmp_path / "sweep.toml"
    p.write_text(sweep_text)
    return p


def _sweep_text(records, pga="[0.3, 0.6]", extra=""):
    recs = ", ".join(json.dumps(str(r)) for r in records)
    return f'model = "tiny.toml"\nrecords = [{recs}]\nunits = "g"\npga = {pga}\n{extra}\n' \
           f'[output]\ndir = "out"\nthreshold_m = [0.01, 0.05]\n'


# ------------------------------------------------------------------------------ fragility

@pytest.mark.parametrize("theta,beta", [(0.4, 0.5), (1.2, 0.3)])
def test_fragility_fit_recovers_a_known_curve(theta, beta):
    """Synthetic runs drawn from a known lognormal fragility: the MLE finds its median and
    dispersion within four standard errors, and the standard errors are small enough for
    that to mean something."""
    rng = np.random.default_rng(11)
    im = np.exp(rng.uniform(np.log(theta / 5), np.log(theta * 5), 3000))
    y = rng.random(im.size) < probability(im, theta, beta)
    f = fit_lognormal(im, y)
    assert f["status"] == "ok"
    assert f["se_ln_theta"] < 0.05 and f["se_beta"] < 0.05
    assert abs(np.log(f["theta"] / theta)) < 4 * f["se_ln_theta"]
    assert abs(f["beta"] - beta) < 4 * f["se_beta"]


def test_fragility_fit_on_grouped_levels_matches_the_binomial_likelihood():
    """Runs at a few IM levels (as a sweep gives them): the fit maximises the binomial
    likelihood, so a nearby (theta, beta) never has a larger one."""
    from scipy.stats import binom
    levels = np.array([0.1, 0.2, 0.4, 0.8])
    n = np.array([10, 10, 10, 10])
    k = np.array([1, 3, 6, 9])
    im = np.repeat(levels, n)
    y = np.concatenate([np.arange(nn) < kk for nn, kk in zip(n, k)])
    f = fit_lognormal(im, y)
    assert f["status"] == "ok"

    def ll(t, b):
        return binom.logpmf(k, n, probability(levels, t, b)).sum()
    best = ll(f["theta"], f["beta"])
    for dt in (0.97, 1.03):
        for db in (0.97, 1.03):
            assert ll(f["theta"] * dt, f["beta"] * db) < best


@pytest.mark.parametrize("y,status", [([0, 0, 0, 0], "none exceeded"),
                                      ([1, 1, 1, 1], "all exceeded"),
                                      ([0, 0, 1, 1], "separated")])
def test_fragility_fit_says_when_no_estimate_exists(y, status):
    f = fit_lognormal([0.1, 0.2, 0.3, 0.4], np.array(y, bool))
    assert f["status"] == status and f["theta"] is None


def test_fragility_fit_refuses_non_positive_intensity():
    with pytest.raises(ValueError):
        fit_lognormal([0.0, 0.2], [False, True])


# ------------------------------------------------------------------------------ the file

BAD = [
    ("unknown key", 'modle = "tiny.toml"\n', "unknown key 'modle' (did you mean 'model'?)"),
    ("empty glob", None, "matches no file"),
    ("negative pga", None, "must be > 0 g"),
    ("unknown distribution", None, "[samples].cohesion.dist"),
    ("pga and scale", None, "exactly one of pga"),
    ("unknown override", None, "[overrides]: unknown key 'dpp'"),
    ("missing model", None, "no such file"),
]


@needs_suite
@pytest.mark.parametrize("what,text,msg", BAD, ids=[b[0] for b in BAD])
def test_bad_sweep_file_is_one_error_line(tmp_path, capsys, what, text, msg):
    good = _sweep_text(RECORDS[:1])
    text = text or {
        "empty glob": good.replace(str(RECORDS[0]), str(tmp_path / "none" / "*.AT2")),
        "negative pga": good.replace("[0.3, 0.6]", "[0.3, -0.6]"),
        "unknown distribution": good + '[samples]\nn = 3\ncohesion = { dist = "lognorm", '
                                       'median = 10e3, cov = 0.3 }\n',
        "pga and scale": good.replace("pga = [0.3, 0.6]", "pga = [0.3]\nscale = [1.0]"),
        "unknown override": good + "[overrides]\ndpp = 2.0\n",
        "missing model": good.replace("tiny.toml", "nope.toml"),
    }[what]
    p = _files(tmp_path, text)
    from taichi_sph.cli import main
    assert main(["sweep", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    assert msg in err[0], err[0]
    assert not (tmp_path / "out").exists()


@needs_suite
def test_run_keys_follow_the_configuration_not_the_path(tmp_path):
    p = _files(tmp_path, _sweep_text(RECORDS[:2]))
    a = swp.expand(swp.load(p))
    assert len(a) == 4 and len({s["key"] for s in a}) == 4
    assert [s["key"] for s in swp.expand(swp.load(p))] == [s["key"] for s in a]
    copy = tmp_path / "copy" / RECORDS[0].name          # same record elsewhere: same key
    copy.parent.mkdir()
    copy.write_bytes(RECORDS[0].read_bytes())
    p2 = _files(tmp_path, _sweep_text([copy]))
    assert {s["key"] for s in swp.expand(swp.load(p2))} == {a[0]["key"], a[1]["key"]}
    p3 = _files(tmp_path, _sweep_text(RECORDS[:1], pga="[0.3, 0.7]"))
    keys3 = [s["key"] for s in swp.expand(swp.load(p3))]
    assert keys3[0] == a[0]["key"] and keys3[1] != a[1]["key"]


@needs_suite
def test_samples_are_seeded_and_follow_their_distribution(tmp_path):
    text = _sweep_text(RECORDS[:1], pga="[0.3]") + \
        '[samples]\nn = 4\nseed = 7\ncohesion = { dist = "lognormal", median = 10e3, cov = 0.3 }' \
        '\nphi = { dist = "normal", mean = 25.0, sd = 2.0 }\n'
    sw = swp.load(_files(tmp_path, text))
    s1, s2 = swp.samples(sw), swp.samples(sw)
    assert s1 == s2 and len(s1) == 4 and len({x["cohesion"] for x in s1}) == 4
    specs = swp.expand(sw)
    mats = [s["target"]["materials"][0] for s in specs]
    assert [m["cohesion"] for m in mats] == [x["cohesion"] for x in s1]
    assert [m["phi"] for m in mats] == [x["phi"] for x in s1]
    rng = np.random.default_rng(0)
    d = swp.Dist("lognormal", 10e3, 0.3)
    v = np.array([d.draw(rng, 0.0, np.inf) for _ in range(20000)])
    assert abs(np.median(v) / 10e3 - 1) < 0.02
    assert abs(v.std() / v.mean() - 0.3) < 0.02


# ------------------------------------------------------------------------------ report

def test_report_from_a_results_table(tmp_path):
    import pandas as pd
    rng = np.random.default_rng(2)
    rows = []
    for r in range(4):
        for pga in (0.1, 0.2, 0.4, 0.8):
            d = float(np.exp(rng.normal(np.log(0.05 * (pga / 0.2) ** 2), 0.5)))
            rows.append(dict(key=f"{r}{pga}", record=f"rec{r}", level="pga", level_value=pga,
                             sample_id=None, status="ok", error=None, pga_g=pga,
                             arias_m_s=2.0 * pga ** 2, displacement_m=d,
                             newmark_rigid_m=d * 0.5, jibson_eq6_m=d * 2.0))
    rows.append(dict(key="bad", record="bad", level="pga", level_value=0.1, sample_id=None,
                     status="failed", error="boom", displacement_m=np.nan))
    df = pd.DataFrame(rows)
    frag = swp_report().fragilities(df, (0.05,))
    assert frag["n_ok"] == 16 and len(frag["curves"]) == 2
    c = frag["curves"][0]
    assert c["im"] == "pga_g" and sum(x["n"] for x in c["counts"]) == 16
    paths = swp_report().report(df, frag, tmp_path)
    assert all(Path(p).stat().st_size > 1000 for p in paths)
    assert "boom" in (tmp_path / "report.html").read_text()


def swp_report():
    from taichi_sph import sweep_report
    return sweep_report


# ------------------------------------------------------------------------------ on a cluster

def test_bad_record_is_a_failed_row_not_a_crashed_sweep(tmp_path):
    """A record that cannot be read fails its run, on a real local cluster; the sweep ends,
    writes the row with the reader's error, and a second start runs nothing."""
    bad = tmp_path / "records" / "broken.csv"
    bad.parent.mkdir()
    bad.write_text("0.0, 0.1\n0.01, oops\n")
    p = _files(tmp_path, _sweep_text([bad], pga="[0.3]") + "[cluster]\nworkers = 1\n")
    sw = swp.load(p)
    r = swp.run_sweep(sw, progress=False, log=lambda *a: None)
    assert r["ran"] == 1 and r["failed"] == 1
    import pandas as pd
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(df["status"]) == ["failed"] and "broken.csv:2" in df["error"][0]
    before = (tmp_path / "out" / "results.parquet").read_bytes()
    r2 = swp.run_sweep(sw, progress=False, log=lambda *a: None)
    assert r2["ran"] == 0 and r2["skipped"] == 1
    assert (tmp_path / "out" / "results.parquet").read_bytes() == before


SAME = ["key", "record", "level", "level_value", "status", "error", "pga_g", "arias_m_s",
        "displacement_m", "dx_m", "dy_m", "ky_g", "newmark_rigid_m", "n_particles"]


def _h5_equal(a, b):
    import h5py
    with h5py.File(a) as fa, h5py.File(b) as fb:
        names = []
        fa.visit(lambda n: names.append(n) if isinstance(fa[n], h5py.Dataset) else None)
        assert names
        for n in names:
            assert np.array_equal(fa[n][()], fb[n][()]), n


def _dask(*args):
    return [str(Path(sys.executable).with_name("dask")), *args]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """3 records x 2 intensities on a local cluster of 2 workers."""
    if len(RECORDS) < 3:
        pytest.skip("../shared/motions/suite not found")
    d = tmp_path_factory.mktemp("local")
    p = _files(d, _sweep_text(RECORDS[:3]))
    sw = swp.load(p)
    r = swp.run_sweep(sw, progress=False, log=lambda *a: None)
    return d, sw, r


@pytest.mark.slow
def test_local_cluster_sweep_is_complete_and_restartable(local_sweep):
    d, sw, r = local_sweep
    df = r["table"]
    assert r["ran"] == 6 and r["failed"] == 0 and len(df) == 6, df[["status", "error"]]
    assert np.all(np.isfinite(df["displacement_m"])) and np.all(df["displacement_m"] > 0)
    before = (d / "out" / "results.parquet").read_bytes()
    r2 = swp.run_sweep(sw, progress=False, log=lambda *a: None)
    assert r2["ran"] == 0 and r2["skipped"] == 6
    assert (d / "out" / "results.parquet").read_bytes() == before
    for f in ("report.png", "report.html", "fragility.json", "results.csv"):
        assert (d / "out" / f).stat().st_size > 0


@pytest.mark.slow
def test_each_run_alone_equals_the_sweep_run(local_sweep, tmp_path):
    """Every run of the sweep, done alone (one after the other in a fresh process, no
    cluster), writes the same HDF5, bitwise, and the same row."""
    d, sw, r = local_sweep
    specs = swp.expand(sw)
    (tmp_path / "specs.json").write_text(json.dumps(specs))
    code = ("import json, sys, pathlib; from taichi_sph import sweep\n"
            "for s in json.load(open(sys.argv[1])):\n"
            "    sweep.run_one(s, pathlib.Path(sys.argv[2]) / s['key'], threads=1)\n")
    subprocess.run([sys.executable, "-c", code, str(tmp_path / "specs.json"),
                    str(tmp_path / "alone")], check=True, capture_output=True)
    rows = r["table"].set_index("key")
    for spec in specs:
        _h5_equal(d / "out" / "runs" / spec["key"] / "tiny_slope.h5",
                  tmp_path / "alone" / spec["key"] / "tiny_slope.h5")
        alone = json.loads((tmp_path / "alone" / spec["key"] / "result.json").read_text())
        assert alone["displacement_m"] == rows.loc[spec["key"], "displacement_m"]


class _Cluster:
    """``dask scheduler`` and two ``dask worker`` processes on localhost, as a user starts
    them."""

    def __init__(self, tmp):
        self.file = tmp / "scheduler.json"
        self.procs = [subprocess.Popen(_dask("scheduler", "--scheduler-file", str(self.file),
                                             "--port", "0", "--no-dashboard",
                                             "--host", "127.0.0.1"),
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        for _ in range(60):
            if self.file.exists() and self.file.stat().st_size > 0:
                break
            time.sleep(0.5)
        self.address = json.loads(self.file.read_text())["address"]
        for k in range(2):
            self.procs.append(subprocess.Popen(
                _dask("worker", self.address, "--nthreads", "1", "--no-dashboard",
                      "--name", f"w{k}"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client
        with Client(self.address) as c:
            c.wait_for_workers(2, timeout=120)

    def close(self):
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_scheduler_and_workers_as_processes_give_the_same_results(local_sweep, tmp_path):
    d, sw, r = local_sweep
    p = _files(tmp_path, _sweep_text(RECORDS[:3]))
    cl = _Cluster(tmp_path)
    try:
        r2 = swp.run_sweep(swp.load(p), progress=False, log=lambda *a: None,
                           address=cl.address)
    finally:
        cl.close()
    assert r2["ran"] == 6
    a, b = r["table"][SAME], r2["table"][SAME]
    assert a.equals(b), (a, b)
    for key in a["key"]:
        _h5_equal(d / "out" / "runs" / key / "tiny_slope.h5",
                  tmp_path / "out" / "runs" / key / "tiny_slope.h5")


@pytest.mark.slow
def test_a_killed_worker_is_retried_and_the_results_are_identical(local_sweep, tmp_path):
    d, sw, r = local_sweep
    p = _files(tmp_path, _sweep_text(RECORDS[:3]))
    cl = _Cluster(tmp_path)
    killed = []

    def killer():
        for _ in range(600):
            for f in (tmp_path / "out" / "runs").glob("*/running.json"):
                try:
                    pid = json.loads(f.read_text())["pid"]
                except (OSError, ValueError):
                    continue
                time.sleep(1.0)             # into the run
                try:
                    os.kill(pid, signal.SIGKILL)
                    killed.append((f.parent.name, pid))
                except ProcessLookupError:
                    continue
                return
            time.sleep(0.2)
    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        r2 = swp.run_sweep(swp.load(p), progress=False, log=lambda *a: None,
                           address=cl.address)
    finally:
        th.join(timeout=5)
        cl.close()
    assert killed, "no run was seen running"
    assert r2["ran"] == 6 and r2["failed"] == 0
    a, b = r["table"][SAME], r2["table"][SAME]
    assert a.equals(b), (a, b)
    _h5_equal(d / "out" / "runs" / killed[0][0] / "tiny_slope.h5",
              tmp_path / "out" / "runs" / killed[0][0] / "tiny_slope.h5")


@pytest.mark.slow
@needs_suite
def test_sigterm_stops_the_sweep_and_a_second_start_goes_on(tmp_path):
    """SIGTERM to `taichi-sph sweep`: it stops within seconds with exit 143, the finished runs'
    table is written, and the same command finishes the rest."""
    # runs long enough (6 s of record each) that the signal comes while one is running
    p = _files(tmp_path, _sweep_text(RECORDS[:1], pga="[0.2, 0.3, 0.4]").replace(
        'pga = [0.2, 0.3, 0.4]', 'pga = [0.2, 0.3, 0.4]\n[overrides]\nt_end = 6.0\n[zz]')
        .replace("[zz]\n", "") + "[cluster]\nworkers = 1\n")
    cmd = [sys.executable, "-m", "taichi_sph.cli", "sweep", str(p), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    runs = tmp_path / "out" / "runs"
    for _ in range(1200):
        if list(runs.glob("*/result.json")) or proc.poll() is not None:
            break
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    t0 = time.perf_counter()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert time.perf_counter() - t0 < 30
    assert "stopped by SIGTERM" in err
    import pandas as pd
    done = len(list(runs.glob("*/result.json")))
    assert 1 <= done < 3
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == done
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert f"{3 - done} run now" in r.stdout and f"{done} skipped" in r.stdout
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 3
