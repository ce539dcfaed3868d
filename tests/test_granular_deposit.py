"""benchmarks/granular_deposit.py: the deposit's edges by thickness, on a deposit of known shape."""
import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import granular_deposit  # noqa: E402

DP = 0.01


def _deposit():
    """A 3-particle (30 mm) thick body to x = 0.3 m and a one-particle (10 mm) layer to 0.4 m."""
    body = [(x, y) for x in np.arange(0.005, 0.3, DP) for y in (0.005, 0.015, 0.025)]
    layer = [(x, 0.005) for x in np.arange(0.305, 0.4, DP)]
    return np.array(body + layer)


def test_given_a_body_and_a_thin_layer_then_each_thickness_finds_its_own_edge():
    e = granular_deposit.deposit_edges(_deposit(), DP, [0.005, 0.012, 0.025, 0.05])
    assert e["front"] == pytest.approx(0.4)
    assert e["0.005"] == pytest.approx(0.4)      # the layer counts
    assert e["0.012"] == pytest.approx(0.3)      # only the body
    assert e["0.025"] == pytest.approx(0.3)
    assert e["0.05"] == 0.0                      # nothing that thick


def test_given_a_top_row_moving_more_with_distance_then_the_undisturbed_length_is_where_it_passes_each_displacement():
    x0 = np.array([(x, y) for x in np.arange(0.005, 0.2, DP) for y in (0.085, 0.095)])
    u = np.zeros_like(x0)
    u[:, 0] = np.maximum(x0[:, 0] - 0.05, 0.0) * 0.1      # 0 up to 50 mm, then 1 mm per 10 mm
    top = granular_deposit.undisturbed_top(x0, u, DP, [0.0005, 0.0025, 1.0])
    assert top["0.0005"] == pytest.approx(0.06)           # the 55 mm particle moved 0.5 mm
    assert top["0.0025"] == pytest.approx(0.08)           # the 75 mm particle moved 2.5 mm
    assert top["1"] == pytest.approx(0.2)                 # the whole top


def test_given_a_run_file_then_it_prints_the_edges_and_a_bad_file_exits_2(tmp_path, capsys):
    x = _deposit()
    wall = np.array([[-0.005, 0.05]])            # a fixed particle: ignored
    run = tmp_path / "granular_collapse.h5"
    u = np.zeros((len(x) + 1, 2))
    top = np.r_[np.isclose(x[:, 1], 0.025), False]
    u[top, 0] = x[top[:-1], 0] * 0.01             # the top row moves 1 % of its distance from the wall
    with h5py.File(run, "w") as f:
        f.attrs["config"] = json.dumps({"scene": {"dp": DP}})
        f["frames/x"] = np.stack([np.vstack([x, wall]) + u] * 2)
        f["frames/displacement"] = np.stack([u] * 2)
        f["particles/fixed"] = np.r_[np.zeros(len(x), bool), True]
    assert granular_deposit.main([str(run), "--thickness", "0.012", "--moved", "0.002"]) == 0
    out = capsys.readouterr().out
    assert "front 0.4000 m" in out and ">= 12 mm: 0.300 m" in out
    assert "< 2 mm: 200.0 mm" in out             # the 195 mm particle of the top row moved 1.95 mm
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.zeros(3)
    assert granular_deposit.main([str(other)]) == 2
    assert "not a granular_collapse run file" in capsys.readouterr().err
    assert granular_deposit.main([str(run), "--thickness", "-1"]) == 2
    assert granular_deposit.main([str(run), "--moved", "nan"]) == 2


def test_given_a_straight_failure_edge_then_the_line_is_found_with_its_toe_and_angle():
    """A 0.2 m x 0.1 m column whose particles beyond the line x = 0.2 - 1.8 y (29.1 deg from the
    floor) moved 50 mm and the rest not at all: the fitted edge runs from the toe at 0.2 m at
    that angle, to the particle spacing it is sampled at, and the line is straight."""
    x0 = np.array([(x, y) for x in np.arange(0.005, 0.2, DP) for y in np.arange(0.005, 0.1, DP)])
    u = np.zeros_like(x0)
    u[x0[:, 0] >= 0.2 - 1.8 * x0[:, 1], 0] = 0.05
    line = granular_deposit.failure_line(x0, u, DP, 0.005)
    print(line)
    assert abs(line["toe"] - 0.2) <= DP
    assert abs(line["angle_deg"] - np.degrees(np.arctan(1 / 1.8))) < 3.0
    assert line["r2"] > 0.98 and line["max_dev"] <= DP
    # nothing moved: every row's edge is its far end, a vertical line at the column's face
    flat = granular_deposit.failure_line(x0, 0 * u, DP, 0.005)
    assert flat["toe"] == pytest.approx(0.2) and flat["angle_deg"] == pytest.approx(90.0)
