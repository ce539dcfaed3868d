"""Model files (taichi_sph.model, scenes/model_2d): reading and checking, the structure they
build, the material set, and the paper's slope as a model file against the scene."""
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_sph import model as mdl
from taichi_sph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"

GOOD = """
[model]
name = "block"
dp = 1.0

[[material]]
name = "soil"
density = 1900.0
vs = 200.0
nu = 0.3
cohesion = 20e3
phi = 30.0

[[material]]
name = "rock"
model = "elastic"
density = 2200.0
vs = 500.0
nu = 0.25

[[region]]
name = "base"
material = "rock"
polygon = [[0.0, 0.0], [20.0, 0.0], [20.0, 4.0], [0.0, 4.0]]

[[region]]
name = "top"
material = "soil"
polygon = [[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]

[output]
[[output.probe]]
name = "surface"
x = 10.0
y = 8.0
"""


def _write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _bad(tmp_path, old, new):
    assert old in GOOD
    return _write(tmp_path, GOOD.replace(old, new))


# ------------------------------------------------------------------------------ reading

def test_given_a_residual_dilation_angle_then_the_solver_material_dilates_to_it(tmp_path, ti64):
    import types
    from taichi_sph.scenes.model_2d import law
    m = mdl.load(_bad(tmp_path, "phi = 30.0", "phi = 30.0\nsoftening = \"nonlocal\"\n"
                      "phi_residual = 20.0\npsi_residual = 0.0"))
    soil = m.material("soil")
    assert soil.psi is None and soil.psi_residual == 0.0
    assert soil.peak().psi_residual is None and soil.reduced(1.5).psi_residual is None
    cfg = types.SimpleNamespace(softening_length=1.0, nonlocal_m=2.0, softening_strain=0.1)
    grid = types.SimpleNamespace(lo=np.zeros(2), hi=np.array([20.0, 8.0]))
    mat, soft = law(m, cfg, grid)
    mc = mat.materials[0]                  # soil and the elastic rock: a material set
    assert mc.psi_deg == 30.0 and mc.psi_residual_deg == 0.0 and soft is not None


def test_given_softening_without_a_residual_dilation_then_nonlocal_flows_at_constant_volume_and_paper_stays_associated(tmp_path):
    soft = mdl.load(_bad(tmp_path, "phi = 30.0", "phi = 30.0\nsoftening = \"nonlocal\"\n"
                         "phi_residual = 20.0")).material("soil")
    assert soft.psi is None and soft.psi_residual == 0.0      # the scenes' default, too
    paper = mdl.load(_bad(tmp_path, "phi = 30.0", "phi = 30.0\nsoftening = \"paper\"\n"
                          "phi_residual = 20.0")).material("soil")
    assert paper.psi is None and paper.psi_residual is None    # associated, as the paper's


def test_given_a_good_model_then_it_reads_with_its_materials_regions_and_probes(tmp_path):
    m = mdl.load(_write(tmp_path, GOOD))
    assert m.name == "block" and m.dp == 1.0 and m.kh == 2.5 and m.method == "cspm"
    assert [x.name for x in m.materials] == ["soil", "rock"]
    assert m.material("rock").model == "elastic"
    assert [r.name for r in m.regions] == ["base", "top"]
    assert m.probes[0] == mdl.Probe("surface", 10.0, 8.0)


BAD = [
    # (what, old, new, the error names)
    ("overlap", "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]",
     "[[0.0, 3.0], [20.0, 3.0], [20.0, 8.0], [0.0, 8.0]]", r"regions 'base' and 'top' overlap .* e\.g\. at \("),
    ("self-intersecting", "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]",
     "[[0.0, 4.0], [20.0, 8.0], [20.0, 4.0], [0.0, 8.0]]", r"region 'top': the polygon is not simple: Self-intersection"),
    ("two vertices", "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]",
     "[[0.0, 4.0], [20.0, 4.0]]", r"region 'top'.polygon: a polygon needs at least three vertices"),
    ("missing material", 'material = "soil"\npolygon', 'material = "sand"\npolygon',
     r"region 'top'.material: no material named 'sand'"),
    ("unknown key", "nu = 0.3\ncohesion", "nu = 0.3\ncohesoin = 1.0\ncohesion",
     r"material 'soil': unknown key 'cohesoin' \(did you mean 'cohesion'\?\)"),
    ("unknown table", "[output]", "[outputs]", r"unknown table \[outputs\] \(did you mean 'output'\?\)"),
    ("wrong type", "density = 1900.0", 'density = "heavy"', r"material 'soil'.density: must be a number"),
    ("negative density", "density = 1900.0", "density = -1900.0", r"material 'soil'.density: must be > 0"),
    ("phi 90", "phi = 30.0", "phi = 90.0", r"material 'soil'.phi: must be in \[0, 90\)"),
    ("nu 0.5", "nu = 0.3\ncohesion", "nu = 0.5\ncohesion", r"material 'soil'.nu: must be in \[0, 0.5\)"),
    ("probe outside", "x = 10.0\ny = 8.0", "x = 10.0\ny = 30.0",
     r"probe 'surface' at \(10, 30\) is outside every region"),
    ("too thin", "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]",
     "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]\n\n[[region]]\nname = \"sliver\"\nmaterial = \"soil\"\n"
     "polygon = [[2.2, 8.2], [2.8, 8.2], [2.8, 8.6]]", r"region 'sliver' holds no particle at dp = 1 m"),
    ("no dp", "dp = 1.0", "", r"\[model\].dp: missing"),
    ("vertex not a pair", "[[0.0, 0.0], [20.0, 0.0]", "[[0.0, 0.0, 1.0], [20.0, 0.0]",
     r"region 'base'.polygon: vertex 0 must be \[x, y\]"),
    ("unknown side", "[output]", "[sides]\ntype = \"periodic\"\n\n[output]", r"\[sides\].type: must be one of 'roller'"),
    ("outcrop on a rigid base", "[output]", "[base]\ntype = \"rigid\"\ninput = \"outcrop\"\n\n[output]",
     r"\[base\].input: 'outcrop' needs a compliant base"),
    ("compliant without vs", "[output]", "[base]\ntype = \"compliant\"\ndensity = 2300.0\n\n[output]",
     r"\[base\].vs: missing: a compliant base needs"),
    ("compliant vs <= 0", "[output]", "[base]\ntype = \"compliant\"\nvs = 0.0\ndensity = 2300.0\n\n[output]",
     r"\[base\].vs: must be > 0"),
    ("compliant density <= 0", "[output]",
     "[base]\ntype = \"compliant\"\nvs = 760.0\ndensity = -1.0\n\n[output]", r"\[base\].density: must be > 0"),
    ("rigid with vs", "[output]", "[base]\ntype = \"rigid\"\nvs = 760.0\n\n[output]",
     r"\[base\].vs: only with type = 'compliant'"),
    ("unknown base", "[output]", "[base]\ntype = \"elastic\"\n\n[output]",
     r"\[base\].type: must be one of 'rigid', 'compliant'"),
    ("psi_residual without softening", "phi = 30.0", "phi = 30.0\npsi_residual = 0.0",
     r"material 'soil'.psi_residual: a residual strength needs softening"),
    ("psi_residual above phi_residual", "phi = 30.0",
     "phi = 30.0\nsoftening = \"nonlocal\"\nphi_residual = 20.0\npsi_residual = 25.0",
     r"material 'soil'.psi_residual: the residual dilation angle must not exceed phi_residual = 20"),
]


@pytest.mark.parametrize("what,old,new,msg", BAD, ids=[b[0] for b in BAD])
def test_given_a_bad_model_file_then_load_names_the_key_or_region(tmp_path, what, old, new, msg):
    with pytest.raises(ConfigError, match=msg):
        mdl.load(_bad(tmp_path, old, new))


@pytest.mark.parametrize("cmd", ["run", "check", "fos", "yield-acc"])
def test_given_a_bad_model_file_then_the_cli_prints_one_error_line_exits_2_and_writes_nothing(
        tmp_path, cmd, capsys):
    from taichi_sph import cli
    p = _bad(tmp_path, "phi = 30.0", "phi = 95.0")
    out = tmp_path / "out"
    argv = [cmd, str(p)] + (["--out", str(out)])
    rc = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("error: ") and "phi" in err[0], err
    assert not out.exists()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.toml"]


def test_given_a_bad_model_file_then_the_command_line_has_no_traceback(tmp_path):
    p = _bad(tmp_path, 'material = "soil"\npolygon', 'material = "sand"\npolygon')
    r = subprocess.run([sys.executable, "-m", "taichi_sph.cli", "run", str(p), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("[Taichi]")]
    assert r.returncode == 2
    assert len(lines) == 1 and lines[0].startswith("error: ") and "sand" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ geometry

def test_given_two_layers_then_the_particles_fill_each_and_the_shared_edge_goes_to_the_first(tmp_path):
    from taichi_sph.particles import FLAG_FIXED, FLAG_ROLLER_X
    from taichi_sph.scenes import model_2d
    m = mdl.load(_write(tmp_path, GOOD))
    st = model_2d.structure(m, m.slope_config())
    assert len(st.x) == 21 * 9
    assert (st.region[st.x[:, 1] <= 4.0] == 0).all() and (st.region[st.x[:, 1] > 4.0] == 1).all()
    assert (st.mat[st.region == 0] == 1).all() and (st.mat[st.region == 1] == 0).all()
    assert ((st.flags & FLAG_FIXED) != 0).sum() == 21                      # the bottom row
    side = (st.x[:, 0] == 0.0) | (st.x[:, 0] == 20.0)
    assert (((st.flags & FLAG_ROLLER_X) != 0) == (side & (st.x[:, 1] > 0))).all()
    assert st.x[st.probes["surface"]].tolist() == [10.0, 8.0]


def test_given_two_densities_then_the_geostatic_depth_carries_the_overburden_of_both(tmp_path):
    """sigma_v = -g (rho_top h_top + rho_base (4 - y)) in the base; -rho_top g (8 - y) above."""
    from taichi_sph.scenes import model_2d
    m = mdl.load(_write(tmp_path, GOOD))
    st = model_2d.structure(m, m.slope_config())
    y = st.x[:, 1]
    sv = st.rho * st.depth
    expect = np.where(y > 4.0, 1900.0 * (8.0 - y), 1900.0 * 4.0 + 2200.0 * (4.0 - y))
    assert np.allclose(sv, expect, rtol=1e-13, atol=1e-9)
    top = y > 4.0
    assert np.array_equal(st.depth[top], 8.0 - y[top])     # one density above: surface - y


def test_given_a_slope_model_then_the_surface_and_the_facing_come_from_its_regions():
    from taichi_sph.scenes import model_2d
    m = mdl.load(MODELS / "slope_collapse.toml")
    s = model_2d.surface(m)
    assert np.allclose(s, [[0, 6], [14, 6], [14 + 12 / np.tan(np.radians(60)), 18], [45, 18]])
    assert model_2d.downslope(m) == -1
    mirrored = dataclasses.replace(m, regions=tuple(
        dataclasses.replace(r, polygon=tuple((45.0 - x, y) for x, y in r.polygon)) for r in m.regions))
    assert model_2d.downslope(mirrored) == 1


def test_given_the_paper_slope_as_polygons_then_its_limit_equilibrium_matches_the_scene_section():
    """The same section two ways: the scene's homogeneous slope and the model's polygons."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.reference import limit_equilibrium as lem
    from taichi_sph.scenes import model_2d
    from taichi_sph.stability import lem_section
    m = mdl.load(MODELS / "slope_collapse.toml")
    a = lem.bishop_fos(lem_section(SlopeConfig()), 13.5, 18.0, 12.0)
    b = lem.bishop_fos(model_2d.lem_section(m), 13.5, 18.0, 12.0)
    assert a == pytest.approx(b, rel=1e-9)


@pytest.mark.parametrize("name", ["slope_collapse", "embankment_two_layer", "cut_slope",
                                  "slope_on_rock"])
def test_given_a_shipped_model_then_check_draws_it(tmp_path, name, capsys):
    from taichi_sph import cli
    png = tmp_path / f"{name}.png"
    assert cli.main(["check", str(MODELS / f"{name}.toml"), "--dp", "1.0", "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "ok (" in capsys.readouterr().out


# ------------------------------------------------------------------------------ the material set

@pytest.mark.slow
def test_given_a_material_set_then_each_id_returns_as_its_own_mohr_coulomb(ti64):
    """Per particle id: a MaterialSet gives the stress its MohrCoulomb.update gives (the same
    arithmetic with the constants looked up, to round-off), and the elastic id the trial
    stress."""
    import taichi as ti
    from taichi_sph.materials import MohrCoulomb
    from taichi_sph.materials.material_set import MaterialSet
    mats = [MohrCoulomb(20e3, 30.0, decomposition="plane_strain"),
            MohrCoulomb(60e3, 20.0, c_residual=30e3, phi_residual_deg=10.0,
                        decomposition="plane_strain"), None]
    ms = MaterialSet(mats)
    rng = np.random.default_rng(3)
    n = 400
    s0 = np.zeros((n, 3, 3))
    s0[:, 0, 0], s0[:, 1, 1] = -rng.uniform(0, 3e5, n), -rng.uniform(0, 3e5, n)
    s0[:, 0, 1] = s0[:, 1, 0] = rng.uniform(-1e5, 1e5, n)
    s0[:, 2, 2] = 0.5 * (s0[:, 0, 0] + s0[:, 1, 1])
    de = np.zeros((n, 3, 3))
    de[:, 0, 0], de[:, 1, 1] = rng.normal(0, 2e-3, n), rng.normal(0, 2e-3, n)
    de[:, 0, 1] = de[:, 1, 0] = rng.normal(0, 2e-3, n)
    G, lam = 7e7, 1e8
    ids = np.arange(n) % 3
    m0, m1 = mats[0], mats[1]
    sig = ti.Matrix.field(3, 3, float, shape=n)
    dep = ti.Matrix.field(3, 3, float, shape=n)
    mid = ti.field(ti.i32, shape=n)
    out_set = ti.Matrix.field(3, 3, float, shape=n)
    out_one = ti.Matrix.field(3, 3, float, shape=n)
    sig.from_numpy(s0)
    dep.from_numpy(de)
    mid.from_numpy(ids.astype(np.int32))

    @ti.kernel
    def go():
        for i in range(n):
            s, _, _ = ms.update_m(mid[i], sig[i], dep[i], G, lam, 0, 0.0)
            out_set[i] = s
            r = sig[i] + (lam * (dep[i][0, 0] + dep[i][1, 1] + dep[i][2, 2])
                          * ti.Matrix.identity(float, 3) + 2.0 * G * dep[i])
            if mid[i] == 0:
                r, _, _ = m0.update(sig[i], dep[i], G, lam, 0)
            elif mid[i] == 1:
                r, _, _ = m1.update(sig[i], dep[i], G, lam, 0)
            out_one[i] = r
    go()
    a, b = out_set.to_numpy(), out_one.to_numpy()
    # the same arithmetic; LLVM folds the compiled-in constants of MohrCoulomb (a different
    # rounding of products of them): round-off of the stress, measured 2.3e-10 Pa on 3e5 Pa
    assert np.abs(a - b).max() <= 1e-14 * np.abs(b).max()
    assert np.array_equal(a[ids == 1], b[ids == 1])         # the paper's law: bitwise here
    trial = s0 + lam * np.trace(de, axis1=1, axis2=2)[:, None, None] * np.eye(3) + 2 * G * de
    assert np.array_equal(a[ids == 2], b[ids == 2])          # elastic: the kernel's trial
    assert np.allclose(a[ids == 2], trial[ids == 2], rtol=1e-12, atol=1e-12 * np.abs(trial).max())
    assert not np.allclose(a[ids != 2], trial[ids != 2])          # some of them yielded


# ------------------------------------------------------------------------------ runs

def _short(model, **over):
    from taichi_sph.config import RunOptions
    return model.slope_config(**over), RunOptions(progress=False)


@pytest.mark.slow
def test_given_the_paper_slope_as_a_model_file_then_a_short_run_matches_the_scene(ti64):
    """dp 1 m, 0.2 s settling and 1 s of shaking: bitwise the scene's where the geostatic depth
    is the scene's; with the model's own (its surface from GEOS, a few ulp from the scene's
    tan(60 deg) on the face columns) the state agrees to round-off."""
    from taichi_sph.config import SlopeConfig
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    m = dataclasses.replace(mdl.load(MODELS / "slope_collapse.toml"), dp=1.0)
    cfg, opts = _short(m, t_end=1.0, t_settle=0.2, render=False)
    assert cfg == SlopeConfig(dp=1.0, t_end=1.0, t_settle=0.2, render=False)
    st = model_2d.structure(m, cfg)
    ref = sc.slope_structure(cfg)
    for k in ("x", "mat", "flags", "mass", "rho", "G", "lam", "nu"):
        assert np.array_equal(getattr(st, k), getattr(ref, k)), k
    assert st.probes == ref.probes and st.lo == ref.lo and st.hi == ref.hi and st.vp == ref.vp
    assert np.abs(st.depth - ref.depth).max() <= 8 * np.finfo(float).eps * 18.0
    a = sc.simulate(cfg, opts)
    b = sc.simulate(cfg, opts, structure=dataclasses.replace(st, depth=ref.depth))
    c = sc.simulate(cfg, opts, structure=st)
    for k in ("x", "v", "stress", "plastic_strain", "displacement", "boundary"):
        assert np.array_equal(a["final"][k], b["final"][k]), k
    assert np.abs(a["final"]["x"] - c["final"]["x"]).max() < 1e-11
    assert np.abs(a["final"]["stress"] - c["final"]["stress"]).max() < 1e-11 * 4e5
    assert np.abs(a["final"]["displacement"]).max() > 1e-3          # it moved


@pytest.mark.slow
def test_given_the_paper_slope_as_a_model_file_then_the_whole_run_at_dp_1_matches_the_scene(ti64):
    """The whole record (dp 1 m): the crest's collapse through the model file agrees with the
    scene's to round-off (measured 4.3e-13 m on 2026-12-19)."""
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    m = dataclasses.replace(mdl.load(MODELS / "slope_collapse.toml"), dp=1.0)
    cfg, opts = _short(m, render=False)
    a = sc.simulate(cfg, opts)
    c = sc.simulate(cfg, opts, structure=model_2d.structure(m, cfg))
    assert np.linalg.norm(a["hist"]["crest_disp"][-1]) > 0.5        # it collapsed
    assert np.abs(a["final"]["x"] - c["final"]["x"]).max() < 1e-9
    assert np.abs(a["hist"]["crest_disp"] - c["hist"]["crest_disp"]).max() < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", ["embankment_two_layer", "cut_slope"])
def test_given_a_shipped_example_then_it_runs_to_hdf5_xdmf_mp4_and_summary(tmp_path, name):
    """1 m spacing, 0.3 s settling, 1 s of shaking: every output is written and readable."""
    import json
    from taichi_sph.config import RunOptions
    from taichi_sph.io import read_run
    from taichi_sph.scenes import model_2d
    from taichi_sph import backend
    backend.init("cpu", threads=2, precision="f32")
    m = dataclasses.replace(mdl.load(MODELS / f"{name}.toml"), dp=1.0)
    res = model_2d.run(m, RunOptions(out=str(tmp_path / name), progress=False, precision="f32"),
                       t_end=1.0, t_settle=0.3)
    out = tmp_path / name
    assert (out / f"{name}.h5").exists() and (out / f"{name}.xdmf").exists()
    assert (tmp_path / f"{name}.mp4").stat().st_size > 10_000
    run = read_run(out / f"{name}.h5")
    assert run.attrs["n_steps"] == res["n_steps"] > 0 and run.attrs["scene"] == name
    sm = json.loads((out / "summary.json").read_text())
    assert set(sm["probes"]) == {p.name for p in m.probes}
    assert "newmark_error" not in sm and 0 < sm["ky_g"] < 1
    assert all(np.isfinite(p["displacement_m"]) for p in sm["probes"].values())


COMPLIANT = GOOD.replace("[output]", '[base]\ntype = "compliant"\nvs = 760.0\ndensity = 2300.0\n'
                                      'poisson = 0.25\n\n[output]')


def test_given_a_compliant_base_then_the_model_reads_its_half_space_and_the_dashpots_follow(tmp_path):
    from taichi_sph.scenes import model_2d
    m = mdl.load(_write(tmp_path, COMPLIANT))
    assert (m.base, m.base_vs, m.base_density, m.base_poisson, m.base_input) == \
        ("compliant", 760.0, 2300.0, 0.25, "outcrop")
    zs, zp = model_2d.dashpot_of(m)
    assert zs == pytest.approx(2300.0 * 760.0)
    assert zp == pytest.approx(2300.0 * 760.0 * np.sqrt(3.0))        # nu = 1/4: Vp = sqrt(3) Vs
    within = mdl.load(_write(tmp_path, COMPLIANT.replace("poisson = 0.25", 'input = "within"')))
    assert model_2d.dashpot_of(within) is None                     # the base's own motion: rigid
    assert model_2d.dashpot_of(mdl.load(_write(tmp_path, GOOD))) is None


@pytest.mark.slow
def test_given_a_compliant_base_then_the_structure_settles_on_it_rigid_and_then_it_radiates(ti64):
    """The bottom row is fixed while the block settles, then turns into the dashpot row when
    the shaking starts; the block stays at rest across the switch (the rows' reaction is kept)
    and, shaken, the base row moves (a rigid one would not)."""
    import tempfile
    from taichi_sph.motion import GroundMotion
    from taichi_sph.particles import FLAG_DASHPOT, FLAG_FIXED
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    with tempfile.TemporaryDirectory() as d:
        m = mdl.load(_write(Path(d), COMPLIANT))
    cfg, _ = _short(m, render=False)
    st = model_2d.structure(m, cfg)
    t = np.arange(0, 1.0, 0.01)
    quiet = GroundMotion(np.zeros_like(t), 0.01)
    b = sc.build(cfg, quiet, structure=st)
    s, dt = b["solver"], b["dt"]
    bottom = (s.ps.flags.to_numpy() & FLAG_FIXED) != 0
    assert bottom.sum() == 21
    s.begin_stage(-1.0, cfg.settle_damping, recording=False)
    for _ in range(int(1.0 / dt)):
        s.step(dt)
    v_settled = np.abs(s.ps.v.to_numpy()).max()
    s.begin_stage(0.0, 0.0, recording=True, origin=True)
    s.release_base()
    fl = s.ps.flags.to_numpy()
    assert ((fl[bottom] & FLAG_DASHPOT) != 0).all() and not (fl & FLAG_FIXED).any()
    for _ in range(int(0.5 / dt)):
        s.step(dt)
    assert np.abs(s.ps.v.to_numpy()).max() <= max(2 * v_settled, 1e-6)
    # now a pulse: the base row moves relative to the outcrop (a rigid one: exactly 0; here
    # 1.3e-4 m/s against the pulse's 0.03 m/s, the rock being stiffer than the block)
    pulse = np.sin(2 * np.pi * 5 * t) * (t < 0.2)
    b2 = sc.build(cfg, GroundMotion(pulse, 0.01), structure=st)
    s2 = b2["solver"]
    s2.begin_stage(-0.5, cfg.settle_damping, recording=False)
    for _ in range(int(0.5 / dt)):
        s2.step(dt)
    s2.begin_stage(0.0, 0.0, recording=True, origin=True)
    s2.release_base()
    for _ in range(int(0.3 / dt)):
        s2.step(dt)
    v = s2.ps.v.to_numpy()
    assert np.abs(v[bottom, 0]).max() > 1e-5
    assert np.isfinite(v).all()


@pytest.mark.slow
def test_given_the_main_jobs_slope_on_rock_then_the_settled_body_takes_its_base_shares(ti64):
    """The symmetric form's base shares (CompliantBase.setup_shares) found on a section that has
    moved sideways while it settled: each base column carries its interface (the shares add up
    to dp) and the CSPM profile is the lattice's (1.413 / -0.329 / -0.080 / -0.004 dp at kh
    2.5, to the settling's 1e-3)."""
    from taichi_sph.motion import GroundMotion
    from taichi_sph.scenes import model_2d
    from taichi_sph.scenes import slope_collapse as sc
    m = dataclasses.replace(mdl.load(MODELS / "slope_on_rock.toml"), dp=1.0)
    cfg, _ = _short(m, render=False)
    st = model_2d.structure(m, cfg)
    t = np.arange(0, 1.0, 0.01)
    b = sc.build(cfg, GroundMotion(np.zeros_like(t), 0.01), structure=st)
    s, dt = b["solver"], b["dt"]
    x0 = s.ps.x.to_numpy().copy()
    s.begin_stage(-1.0, cfg.settle_damping, recording=False)
    for _ in range(int(0.5 / dt)):
        s.step(dt)
    moved = np.abs(s.ps.x.to_numpy()[:, 0] - x0[:, 0]).max()
    assert moved > 1e-6 * cfg.dp, moved
    s.begin_stage(0.0, 0.0, recording=True, origin=True)
    s.release_base()
    share = s.base.share_rows
    assert np.allclose(share.sum(axis=0), 1.0, atol=1e-3), share
    assert np.allclose(share[:4, 0], [1.413, -0.329, -0.080, -0.004], atol=2e-3), share
    col = s.base.dash_col.to_numpy()[:s.n_own]
    assert s.base.n_col[None] == int(round(cfg.length / cfg.dp)) + 1
    assert (np.bincount(col[col >= 0]) == 4).all()


def test_given_free_field_sides_on_a_broken_side_column_then_the_structure_is_refused(tmp_path):
    """A notch in the left side (no particle at x = 0 between y = 5 and 6 m): one error naming
    the file and the side, before anything is built."""
    from taichi_sph.scenes import model_2d
    text = GOOD.replace("[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0]]",
                        "[[0.0, 4.0], [20.0, 4.0], [20.0, 8.0], [0.0, 8.0], [0.0, 6.5], "
                        "[2.0, 6.5], [2.0, 4.5], [0.0, 4.5]]")
    m = mdl.load(_write(tmp_path, text.replace("[output]", '[sides]\ntype = "free-field"\n\n[output]')))
    with pytest.raises(ConfigError, match=r"m\.toml: free-field sides: the left side column"):
        model_2d.structure(m, m.slope_config())
