"""Free-field sides for the 2D ground with truncated supports (``--boundary paper --sides
free-field``), and the refusal of free-field sides on the mirror ground."""
import sys
from pathlib import Path

import pytest

from taichi_sph.config import Ground2DConfig, RunOptions
from taichi_sph.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bad_input import failed_clearly, scene  # noqa: E402


def test_free_field_sides_on_a_mirror_ground_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="needs boundary = 'paper'"):
        Ground2DConfig(sides="free-field")
    out = tmp_path / "out"
    r = scene("ground_2d", "--t-end", "0.1", "--sides", "free-field", "--out", out)
    failed_clearly(r, "sides", "boundary = 'paper'")
    assert not (out / "ground_2d.h5").exists()


@pytest.fixture(scope="module")
def cpu():
    from taichi_sph import backend
    return backend.init("cpu", threads=2, precision="f64")


@pytest.mark.slow
def test_free_field_sides_bring_the_truncated_ground_closer_to_the_free_field(cpu):
    """A 30 m x 10 m elastic level ground, 5 s of the Kobe record, dp 1 m: the mirror ground is
    the laterally repeating ground, i.e. the free field itself. With truncated supports, the
    surface velocity in the middle (B) and 2 m inside the left side (L) follow it more closely
    with free-field sides than with the paper's rollers (measured 2026-12-21: B 0.035 against
    0.087, L 0.055 against 0.073)."""
    from taichi_sph.metrics import eta
    from taichi_sph.scenes import ground_2d as g
    kw = dict(dp=1.0, material="elastic", damping=0.0, t_end=5.0, width=30.0)
    ref = g.simulate(Ground2DConfig(**kw), RunOptions(threads=2))["probes"]["B"]
    err = {}
    for sides in ("free-field", "roller"):
        p = g.simulate(Ground2DConfig(boundary="paper", sides=sides, **kw),
                       RunOptions(threads=2))["probes"]
        err[sides] = {s: eta(ref["t"], ref["v"][:, 0], p[s]["t"], p[s]["v"][:, 0])
                      for s in ("B", "L", "R")}
    ff, ro = err["free-field"], err["roller"]
    assert ff["B"] < 0.6 * ro["B"] and ff["L"] < ro["L"], err
    assert abs(ff["L"] - ff["R"]) < 1e-6 * ff["L"], err        # symmetric ground, symmetric sides
