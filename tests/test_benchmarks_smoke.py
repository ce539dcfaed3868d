"""Smoke runs of benchmarks (derivative_consistency, stability_eigen, model_parity, ...).

Each benchmark runs once, in its ``--quick`` configuration, as a subprocess writing into a
temporary folder; the tests then check the CSVs it wrote against the numerics they claim.
"""
import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph.kernels import dw_np

ROOT = Path(__file__).resolve().parents[1]


def run_benchmark(name, out, *args):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), "--quick", "--threads", "2",
                        "--no-progress", "--out", str(out), *args],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return list(rows[0].keys()) if rows else [], rows


@pytest.fixture(scope="module")
def derivative_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("derivative")
    run_benchmark("derivative_consistency.py", out)
    return out


@pytest.fixture(scope="module")
def stability_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("stability")
    run_benchmark("stability_eigen.py", out)
    return out


# ------------------------------------------------------------------ derivative_consistency.py

def test_given_quick_derivative_sweep_then_csv_has_the_columns_and_the_marked_kh(derivative_out):
    cols, rows = read_csv(derivative_out / "derivative_consistency.csv")
    assert cols == ["kh", "dp", "h", "n_nbr_interior", "n_nbr_boundary", "det_a_interior",
                    "det_a_boundary", "sph_interior", "cspm_interior", "sph_boundary",
                    "cspm_boundary", "cspm_fallback_interior", "cspm_fallback_boundary",
                    "n_fallback_lattice"]
    kh = [float(r["kh"]) for r in rows]
    assert kh[0] == pytest.approx(1.0) and kh[-1] == pytest.approx(3.0)
    for k in (2.0, 2.5, 2.9):
        assert any(abs(x - k) < 1e-9 for x in kh), k
    assert (derivative_out / "derivative_consistency.png").stat().st_size > 20_000


def test_given_invertible_a_then_cspm_derivative_of_x_is_1_at_every_kh_interior_and_boundary(derivative_out):
    _, rows = read_csv(derivative_out / "derivative_consistency.csv")
    for r in rows:
        kh = float(r["kh"])
        for where in ("interior", "boundary"):
            fell_back = int(r[f"cspm_fallback_{where}"])
            assert fell_back == (abs(float(r[f"det_a_{where}"])) <= 1e-3), (kh, where)
            if not fell_back:
                assert abs(float(r[f"cspm_{where}"]) - 1.0) < 1e-10, (kh, where)
            else:   # the fallback is plain SPH, and only where the support barely exceeds dp
                assert kh < 1.01
                assert float(r[f"cspm_{where}"]) == float(r[f"sph_{where}"])
    assert int(rows[0]["cspm_fallback_interior"]) == 1 and int(rows[0]["n_fallback_lattice"]) > 0


def test_given_uniform_lattice_then_sph_derivative_matches_numpy_and_is_exact_only_near_kh_2_and_2p9(derivative_out):
    _, rows = read_csv(derivative_out / "derivative_consistency.csv")
    for r in rows:
        kh, h, dp = float(r["kh"]), float(r["h"]), float(r["dp"])
        xj = np.arange(-5, 6) * dp                       # neighbours of an interior particle at 0
        ref = np.sum(dp * xj * dw_np(-xj[:, None], h)[:, 0])   # eq. 2.5 for f = x
        assert float(r["sph_interior"]) == pytest.approx(ref, abs=1e-12), kh
        # a 1D uniform lattice: the boundary particle sees exactly the right half of the support
        assert float(r["sph_boundary"]) == pytest.approx(0.5 * float(r["sph_interior"]), abs=1e-12)
        sph = float(r["sph_interior"])
        if abs(kh - 2.0) < 1e-9 or abs(kh - 2.9) < 1e-9:
            assert abs(sph - 1.0) < 1e-3, kh
        elif abs(kh - 2.5) < 1e-9:
            assert abs(sph - 1.0) > 0.01


# ------------------------------------------------------------------ stability_eigen.py

@pytest.mark.slow
def test_given_quick_eigen_table_then_viscosity_moves_every_eigenvalue_into_the_left_half_plane(stability_out):
    cols, rows = read_csv(stability_out / "stability_eigen.csv")
    assert cols == ["method", "kh", "alpha", "dp", "n_particles", "max_re", "efold_time_s",
                    "n_growing", "max_abs_lambda"]
    assert len(rows) == 2 * 3 * 4
    table = {(r["method"], float(r["kh"]), float(r["alpha"])): r for r in rows}
    for (method, kh, alpha), r in table.items():
        max_re = float(r["max_re"])
        assert math.isfinite(max_re) and float(r["max_abs_lambda"]) > 1.0
        if alpha > 0:
            assert max_re < 0.0, (method, kh, alpha)
            assert int(r["n_growing"]) == 0 and math.isinf(float(r["efold_time_s"]))
    # without viscosity: plain SPH and CSPM kh=2 are neutral, CSPM kh=2.5 and 2.9 grow
    for key in (("sph", 2.0), ("sph", 2.5), ("sph", 2.9), ("cspm", 2.0)):
        assert abs(float(table[key + (0.0,)]["max_re"])) < 1e-8, key
    for kh in (2.5, 2.9):
        r = table["cspm", kh, 0.0]
        assert float(r["max_re"]) > 1e-3 and int(r["n_growing"]) > 0
        assert float(r["efold_time_s"]) == pytest.approx(1.0 / float(r["max_re"]))
    assert (stability_out / "stability_spectrum.png").stat().st_size > 20_000


@pytest.mark.slow
def test_given_quick_energy_runs_then_viscosity_dissipates_and_the_csv_is_complete(stability_out):
    cols, rows = read_csv(stability_out / "stability_energy.csv")
    assert cols == ["t", "alpha", "energy", "work", "energy_minus_work", "vmax"]
    by_alpha = {}
    for r in rows:
        by_alpha.setdefault(float(r["alpha"]), []).append(r)
    assert set(by_alpha) == {0.0, 0.05}
    for alpha, rs in by_alpha.items():
        t = np.array([float(r["t"]) for r in rs])
        e = np.array([float(r["energy"]) for r in rs])
        emw = np.array([float(r["energy_minus_work"]) for r in rs])
        assert t[0] == 0.0 and t[-1] == pytest.approx(60.0)
        assert np.all(np.isfinite(e)) and np.all(e >= 0.0) and e.max() > 0.0
        assert emw[0] == 0.0
        if alpha > 0:
            assert emw[-1] < 0.0   # the viscosity only removes energy
    assert float(by_alpha[0.05][-1]["energy_minus_work"]) < float(by_alpha[0.0][-1]["energy_minus_work"])
    assert (stability_out / "stability_energy.png").stat().st_size > 20_000


# ------------------------------------------------------------------ bar_errors.py, slope_gravity.py
def test_given_quick_bar_errors_then_cspm_is_below_sph_and_small(tmp_path):
    run_benchmark("bar_errors.py", tmp_path)
    cols, rows = read_csv(tmp_path / "bar_errors.csv")
    assert cols == ["load", "method", "kh", "t", "l1_error"]
    err = {(r["method"], float(r["t"])): float(r["l1_error"]) for r in rows}
    for t in (1.0, 2.0):
        assert 0 < err["cspm", t] < err["sph", t] < 0.015


@pytest.mark.slow
def test_given_quick_slope_gravity_then_every_case_has_a_history_and_the_weak_one_moves_most(tmp_path):
    run_benchmark("slope_gravity.py", tmp_path)
    cols, rows = read_csv(tmp_path / "slope_gravity.csv")
    assert cols == ["case", "fos", "dp", "t", "crest_u"]
    last = {}
    for r in rows:
        last[r["case"]] = float(r["crest_u"])
    assert set(last) == {"peak", "residual", "weak"}
    assert last["peak"] < last["residual"] < last["weak"]
    assert (tmp_path / "slope_gravity.png").stat().st_size > 10_000


@pytest.mark.slow
def test_given_the_gradient_experiment_at_dp_1m_then_it_reports_eta_for_the_cubic_interior():
    """benchmarks/ground_gradient_experiment.py (the dispersion experiment), 1 s at
    dp = 1 m: the cubic weights go to the interior rows only and eta comes out finite; a bad
    kh is refused with one error line."""
    import re
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ground_gradient_experiment.py"),
                        "--dp", "1", "--t-end", "1", "--threads", "2", "--no-progress"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"cubic gradient weights on (\d+) of (\d+) particles", r.stdout)
    assert m and 0 < int(m.group(1)) < int(m.group(2))
    e = re.search(r"eta (\S+) \[0,0.25\] (\S+) \[0,0.5\] (\S+) \[0,1\]", r.stdout)
    assert e and all(math.isfinite(float(g)) for g in e.groups()), r.stdout
    bad = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "ground_gradient_experiment.py"),
                          "--kh", "2.0"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "kh >= 2.5" in bad.stderr and "Traceback" not in bad.stderr


# ------------------------------------------------------------------ slope_resolution.py
@pytest.mark.slow
def test_given_quick_slope_resolution_then_the_table_has_each_variant_and_its_measures(tmp_path):
    run_benchmark("slope_resolution.py", tmp_path, "--variants", "default,none")
    cols, rows = read_csv(tmp_path / "slope_resolution.csv")
    assert cols[:4] == ["variant", "overrides", "dp", "n_particles"]
    assert [r["variant"] for r in rows] == ["default", "none"]
    assert rows[1]["overrides"] == "softening=none"
    for r in rows:
        assert float(r["u_end"]) >= 0 and float(r["displaced_area_m2"]) >= 0
        assert float(r["t_end_s"]) == pytest.approx(1.0, abs=0.26)
        assert np.isfinite([float(r[k]) for k in ("patch_u_end", "mass_shift_m", "front_m",
                                                   "rigid_rms_m")]).all()
    fin = np.load(tmp_path / "final_default_dp2.npz")
    assert fin["x"].shape == fin["u"].shape and len(fin["t"]) == len(fin["crest_disp"])
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "slope_resolution.py"),
                        "--out", str(tmp_path), "--strain-map", "default"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "strain_map_default.png").stat().st_size > 10_000


def test_given_a_rotated_block_and_a_sheared_one_then_only_the_shear_is_off_a_rigid_motion():
    """slope_resolution.rigid_rms: a lattice turned by 5 degrees and moved by (-1.5, -0.7) m is
    a rigid motion (0 to round-off); the same lattice in simple shear u_x = 0.2 y is not, by
    the RMS of the best fit's residual (> 0.1 m on this 4 m block). shear_strain of that shear
    is 0.2 at every particle whose neighbours span the plane."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from slope_resolution import rigid_rms, shear_strain
    g = np.arange(0.0, 4.01, 0.25)
    x0 = np.array([[a, b] for a in g for b in g])
    c, s = np.cos(np.radians(5.0)), np.sin(np.radians(5.0))
    moved = x0 @ np.array([[c, s], [-s, c]]) + [-1.5, -0.7]
    assert rigid_rms(x0, moved) < 1e-12
    u = np.stack([0.2 * x0[:, 1], np.zeros(len(x0))], 1)
    assert rigid_rms(x0, x0 + u) > 0.1
    gam = shear_strain(x0, u, 0.25)
    assert np.isfinite(gam).all() and gam == pytest.approx(0.2, abs=1e-12)


def test_given_a_slid_block_then_the_patch_centroid_and_front_measures_follow_it():
    """slope_resolution.measure on a made-up final state: four particles near the crest move by
    (-2, -1) m, one far one by (-0.1, 0) and the rest not at all. The crest patch (within 1 m)
    and the displaced mass's centroid both moved sqrt(5) m; the front is how far the moved
    particles' 1st-percentile x lies beyond the toe (downslope is -x)."""
    import types
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from slope_resolution import measure
    cfg = types.SimpleNamespace(foundation_height=6.0, slope_height=12.0, dp=0.5, toe_x=14.0)
    x0 = np.array([[20.0, 18.0], [20.5, 18.0], [20.0, 17.5], [20.5, 17.5], [40.0, 18.0],
                   [30.0, 3.0], [5.0, 3.0]])
    u = np.zeros_like(x0)
    u[:4] = [-2.0, -1.0]
    u[4] = [-0.1, 0.0]
    t = np.array([0.0, 1.0])
    res = dict(hist=dict(t=t, crest_disp=np.array([[0.0, 0.0], [-2.0, -1.0]])),
               final=dict(x=x0 + u, displacement=u), crest=0)
    m = measure(res, cfg)
    assert m["patch_u_end"] == pytest.approx(np.sqrt(5.0))
    assert m["mass_shift_m"] == pytest.approx(np.sqrt(5.0))
    assert m["displaced_area_m2"] == pytest.approx(4 * 0.25)
    front = cfg.toe_x - np.quantile((x0 + u)[:4, 0], 0.01)
    assert m["front_m"] == pytest.approx(front) and m["front_m"] < 0   # still above the toe


def test_given_a_column_that_slipped_above_a_depth_then_the_slip_surface_is_found_there():
    """slope_resolution.slip_depth: |u| = 1 m above 3.2 m depth and 0 below, on a 0.5 m
    column: the half-displacement crossing lies between the last moved and the first still
    particle (3.0 and 3.5 m), at 3.25 m by linear interpolation."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from slope_resolution import slip_depth
    y = np.arange(0.0, 10.01, 0.5)
    x0 = np.stack([np.full_like(y, 5.0), y], 1)
    u = np.zeros_like(x0)
    u[y > 10.0 - 3.2, 0] = 1.0
    off = np.array([[7.0, 9.0]])                     # not on the crest's vertical: ignored
    d = slip_depth(np.vstack([x0, off]), np.vstack([u, [[5.0, 0.0]]]), (5.0, 10.0), 0.5)
    assert d == pytest.approx(3.25)


@pytest.mark.slow
def test_given_the_model_parity_benchmark_at_dp_1m_then_case3_and_the_layers_are_the_scenes(tmp_path):
    """benchmarks/model_parity.py, 0.5 s of each ground at dp 1 m: the scene's and the model
    file's run files equal in every dataset (its exit status says so; the CSV too)."""
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "model_parity.py"), "--dp", "1",
                        "--t-end", "0.5", "--cases", "case3,layers", "--threads", "2",
                        "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    _, rows = read_csv(tmp_path / "model_parity.csv")
    assert [row["case"] for row in rows] == ["case3", "layers"]
    assert all(row["differ"] == "none" and row["steps_scene"] == row["steps_model"] != "0"
               for row in rows)


# ------------------------------------------------------------------ capture_skin.py
@pytest.mark.slow
def test_given_capture_skin_at_dp_1_then_the_kept_surface_holds_the_face_the_stress_free_does_not(
        tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "capture_skin.py"), "--dp", "1",
                        "--variants", "default,kept", "--threads", "2", "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    cols, rows = read_csv(tmp_path / "capture_skin.csv")
    assert cols[:3] == ["variant", "dp", "face_angle_deg"] and "skin_max_u_m" in cols
    by = {row["variant"]: row for row in rows}
    assert float(by["default"]["motion_ratio"]) >= 1.0 > float(by["kept"]["motion_ratio"])
    assert float(by["kept"]["skin_max_u_m"]) < 0.01 < float(by["default"]["skin_max_u_m"])


# ------------------------------------------------------------------ softened_band.py
@pytest.mark.slow
def test_given_a_slope_run_file_then_softened_band_tables_its_band_and_draws_it(tmp_path):
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", "slope_collapse", "--dp", "2",
                        "--t-settle", "0.2", "--t-end", "1.0", "--frame-dt", "0.5", "--no-render",
                        "--threads", "2", "--no-progress", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    run = tmp_path / "run" / "slope_collapse.h5"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "softened_band.py"), str(run),
                        "--every", "0.5", "--t", "1", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    cols, rows = read_csv(tmp_path / "o" / "softened_band.csv")
    assert cols == ["dp", "t", "softened_m2", "plastic_m2", "moved_m2", "off_rigid_m"]
    assert [float(x["t"]) for x in rows] == pytest.approx([0.0, 0.5, 1.0])
    for x in rows:
        assert float(x["dp"]) == 2.0
        assert all(float(x[k]) >= 0.0 for k in cols[2:])
    assert (tmp_path / "o" / "softened_band.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "softened_band.py"),
                          str(tmp_path / "missing.h5"), "--out", str(tmp_path / "o2")],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert [ln for ln in bad.stderr.splitlines() if ln.startswith("error: ")]
