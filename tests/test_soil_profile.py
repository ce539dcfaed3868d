"""Soil profiles from TOML (taichi_sph.soil_profile)."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_sph.errors import ConfigError, TaichiSPHError
from taichi_sph.soil_profile import (DEFAULT_POISSON, Base, Layer, SoilProfile, default_profile,
                                load_profile, profile_from_dict, profile_from_toml)

GOOD = {
    "name": "two layers",
    "layers": [
        {"thickness": 10.0, "vs": 150.0, "density": 2000.0, "poisson": 0.4, "damping": 0.02},
        {"thickness": 5.0, "vs": 300.0, "density": 1900.0},
        {"thickness": 5.0, "vs": 400.0, "density": 2100.0, "poisson": 0.3},
    ],
    "base": {"type": "elastic", "vs": 600.0, "density": 2200.0, "damping": 0.01},
}

GOOD_TOML = """\
name = "column"

[[layers]]
thickness = 10.0
vs = 150.0
density = 2000.0

[[layers]]
thickness = 10.0
vs = 250.0
density = 2000.0

[base]
type = "rigid"
"""


def with_change(path, value):
    """A deep copy of GOOD with ``path`` (keys / indices) set to value, or deleted if
    value is DELETE."""
    d = copy.deepcopy(GOOD)
    target = d
    for key in path[:-1]:
        target = target[key]
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return d


DELETE = object()


# --------------------------------------------------------------------------------------
# the default profile and the basic geometry
# --------------------------------------------------------------------------------------
def test_given_the_packaged_default_when_loaded_then_it_is_the_papers_two_layer_column():
    p = default_profile()
    assert p.name == "default"
    assert p.depth == pytest.approx(20.0)
    assert [layer.thickness for layer in p.layers] == [10.0, 10.0]
    assert [layer.vs for layer in p.layers] == [150.0, 250.0]
    assert all(layer.density == 2000.0 and layer.poisson == 0.40 and layer.damping == 0.0
               for layer in p.layers)
    assert p.base == Base("rigid")
    np.testing.assert_allclose(p.tops, [0.0, 10.0])
    np.testing.assert_allclose(p.bottoms, [10.0, 20.0])
    # f0 = 1 / (4 Σ h/Vs)
    assert p.fundamental_frequency_estimate() == pytest.approx(1.0 / (4 * (10 / 150 + 10 / 250)))


def test_given_depths_on_interfaces_when_indexed_then_they_belong_to_the_layer_below():
    p = profile_from_dict(GOOD)                      # interfaces at 10, 15; base at 20
    assert p.layer_index_at(0.0) == 0
    assert p.layer_index_at(9.999) == 0
    assert p.layer_index_at(10.0) == 1
    assert p.layer_index_at(15.0) == 2
    assert p.layer_index_at(20.0) == 2                # the base depth: the last layer
    idx = p.layer_index_at(np.array([[0.0, 10.0], [14.9, 20.0]]))
    assert idx.shape == (2, 2)
    np.testing.assert_array_equal(idx, [[0, 1], [1, 2]])
    assert isinstance(p.layer_index_at(3.0), int)
    for bad in (-0.1, 20.5, math.nan):
        with pytest.raises(ConfigError):
            p.layer_index_at(bad)


def test_given_a_profile_when_properties_are_asked_by_depth_then_the_layer_values_return():
    p = profile_from_dict(GOOD)
    np.testing.assert_allclose(p.property_at([1.0, 10.0, 19.0], "vs"), [150.0, 300.0, 400.0])
    assert p.property_at(12.0, "density") == 1900.0
    assert p.property_at(12.0, "poisson") == DEFAULT_POISSON
    assert p.property_at(1.0, "damping") == 0.02
    assert p.property_at(1.0, "shear_modulus") == pytest.approx(2000.0 * 150.0 ** 2)
    lay = p.layers[2]
    assert lay.youngs_modulus == pytest.approx(2 * lay.shear_modulus * 1.3)
    assert lay.vp == pytest.approx(400.0 * math.sqrt(2 * 0.7 / 0.4))
    assert lay.bulk_modulus == pytest.approx(lay.youngs_modulus / (3 * (1 - 0.6)))
    with pytest.raises(ConfigError, match="did you mean 'density'"):
        p.property_at(1.0, "densty")


def test_given_a_uniform_layer_when_f0_is_estimated_then_it_is_vs_over_4h():
    p = profile_from_dict({"layers": [{"thickness": 25.0, "vs": 200.0, "density": 1800.0}]})
    assert p.fundamental_frequency_estimate() == pytest.approx(200.0 / 100.0)
    assert p.average_vs() == pytest.approx(200.0)
    assert p.base.type == "rigid" and p.name == "profile"


def test_given_a_profile_when_round_tripped_through_to_dict_then_it_is_unchanged():
    p = profile_from_dict(GOOD, source="good")
    assert profile_from_dict(p.to_dict()) == p
    d = default_profile()
    assert profile_from_dict(d.to_dict()) == d
    assert p.base.impedance == pytest.approx(600.0 * 2200.0)


def test_given_a_toml_file_when_loaded_then_name_and_layers_are_read(tmp_path):
    path = tmp_path / "column.toml"
    path.write_text(GOOD_TOML)
    p = load_profile(path)
    assert p.name == "column" and p.depth == 20.0 and p.layers[1].vs == 250.0
    path.write_text(GOOD_TOML.replace('name = "column"\n', ""))
    assert load_profile(path).name == "column"      # the file stem


def test_given_explicit_contiguous_depths_when_loaded_then_they_are_accepted():
    d = {"layers": [{"top": 0.0, "bottom": 4.0, "vs": 100.0, "density": 1800.0},
                    {"top": 4.0, "thickness": 6.0, "bottom": 10.0, "vs": 200.0,
                     "density": 1900.0}]}
    p = profile_from_dict(d)
    assert [layer.thickness for layer in p.layers] == [4.0, 6.0]


# --------------------------------------------------------------------------------------
# validation names the field
# --------------------------------------------------------------------------------------
INVALID = [
    ("thickness missing", (("layers", 1, "thickness"), DELETE), "src: layers[2].thickness is missing"),
    ("thickness zero", (("layers", 0, "thickness"), 0.0), "layers[1].thickness must be > 0"),
    ("thickness negative", (("layers", 2, "thickness"), -1.0), "layers[3].thickness must be > 0"),
    ("vs missing", (("layers", 1, "vs"), DELETE), "src: layers[2].vs is missing"),
    ("density missing", (("layers", 0, "density"), DELETE), "layers[1].density is missing"),
    ("vs zero", (("layers", 0, "vs"), 0), "layers[1].vs must be > 0"),
    ("density negative", (("layers", 1, "density"), -5.0), "layers[2].density must be > 0"),
    ("vs a string", (("layers", 0, "vs"), "fast"), "layers[1].vs must be a number"),
    ("vs a bool", (("layers", 0, "vs"), True), "layers[1].vs must be a number"),
    ("vs nan", (("layers", 0, "vs"), math.nan), "layers[1].vs must be finite"),
    ("poisson 0.5", (("layers", 0, "poisson"), 0.5), "layers[1].poisson must be < 0.5"),
    ("poisson 0", (("layers", 0, "poisson"), 0.0), "layers[1].poisson must be > 0"),
    ("damping 1", (("layers", 1, "damping"), 1.0), "layers[2].damping must be < 1"),
    ("damping negative", (("layers", 1, "damping"), -0.1), "layers[2].damping must be >= 0"),
    ("no layers", (("layers",), []), "layers is empty"),
    ("layers missing", (("layers",), DELETE), "layers is missing"),
    ("layers a table", (("layers",), {"thickness": 1.0}), "array of tables"),
    ("layer not a table", (("layers", 0), 3.0), "layers[1] must be a table"),
    ("unknown top key", (("nmae",), "x"), "nmae is not a valid key (did you mean 'name'?)"),
    ("unknown layer key", (("layers", 1, "densty"), 1.0),
     "layers[2].densty is not a valid key (did you mean 'density'?)"),
    ("unknown base key", (("base", "vss"), 1.0), "base.vss is not a valid key (did you mean 'vs'?)"),
    ("unknown base type", (("base", "type"), "rigd"), "base.type 'rigd' is not known"),
    ("base type missing", (("base", "type"), DELETE), "base.type is missing"),
    ("elastic base without vs", (("base", "vs"), DELETE), "base.vs is missing"),
    ("elastic base without density", (("base", "density"), DELETE), "base.density is missing"),
    ("base not a table", (("base",), "rigid"), "base must be a table"),
    ("name not a string", (("name",), 3), "name must be a string"),
    ("top gap", (("layers", 1, "top"), 12.0), "layers[2].top = 12 m leaves a gap of 2 m with the "
                                              "bottom of layers[1]"),
    ("top overlap", (("layers", 2, "top"), 14.0), "layers[3].top = 14 m leaves an overlap of 1 m "
                                                  "with the bottom of layers[2]"),
    ("first top below surface", (("layers", 0, "top"), 1.0), "layers[1].top = 1 m leaves a gap"),
    ("bottom inconsistent", (("layers", 0, "bottom"), 11.0), "layers[1].bottom = 11 m disagrees"),
]


@pytest.mark.parametrize("case,change,message", INVALID, ids=[c[0] for c in INVALID])
def test_given_an_invalid_profile_when_validated_then_the_error_names_source_and_field(
        case, change, message):
    path, value = change
    with pytest.raises(ConfigError) as e:
        profile_from_dict(with_change(path, value), source="src")
    assert message in str(e.value)
    assert str(e.value).startswith("src: ")


def test_given_a_rigid_base_with_elastic_values_when_validated_then_it_refuses():
    d = with_change(("base", "type"), "rigid")
    with pytest.raises(ConfigError, match="base.vs is only used with type = 'elastic'"):
        profile_from_dict(d, source="p.toml")


def test_given_bad_toml_when_loaded_then_the_error_names_file_and_line(tmp_path):
    path = tmp_path / "profile.toml"
    path.write_text(GOOD_TOML.replace("vs = 250.0", "vs = = 250.0"))
    with pytest.raises(ConfigError) as e:
        load_profile(path)
    assert str(e.value).startswith(f"{path}:10: TOML syntax error")
    path.write_text(GOOD_TOML.replace("vs = 250.0\n", ""))
    with pytest.raises(ConfigError, match=r"profile\.toml: layers\[2\]\.vs is missing"):
        load_profile(path)
    path.write_bytes(b"name = \"x\"\n\xff\n")
    with pytest.raises(ConfigError, match=r"profile\.toml:2: not UTF-8"):
        load_profile(path)
    with pytest.raises(ConfigError, match="cannot read"):
        load_profile(tmp_path / "missing.toml")


def test_given_dataclasses_built_directly_when_invalid_then_they_refuse():
    with pytest.raises(ConfigError):
        Layer(thickness=1.0, vs=-1.0, density=2000.0)
    with pytest.raises(ConfigError):
        Base("elastic", vs=100.0)
    with pytest.raises(ConfigError):
        SoilProfile(layers=(), base=Base("rigid"))
    lay = Layer(2.0, 100.0, 1800.0)
    assert lay.poisson == DEFAULT_POISSON and lay.damping == 0.0


# --------------------------------------------------------------------------------------
# fuzz: only TaichiSPHError subclasses ever escape
# --------------------------------------------------------------------------------------
_KEYS = st.sampled_from(["name", "layers", "base", "thickness", "vs", "density", "poisson",
                         "damping", "top", "bottom", "type", "rigid", "elastic", "x"])
_SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
                     st.sampled_from(["rigid", "elastic"]))
_VALUES = st.recursive(_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(_KEYS, inner, max_size=5)), max_leaves=20)
_NUM = st.one_of(st.floats(-1, 600), st.floats(-1, 600), _SCALARS)
_LAYER = st.fixed_dictionaries(
    {"thickness": _NUM, "vs": _NUM, "density": _NUM},
    optional={"poisson": st.one_of(st.floats(-0.1, 0.6), _SCALARS),
              "damping": st.one_of(st.floats(-0.1, 1.1), _SCALARS),
              "top": _NUM, "bottom": _NUM, "name": _SCALARS, "densty": _SCALARS})
_LAYERS = st.lists(_LAYER, min_size=1, max_size=4)
_BASE = st.dictionaries(st.sampled_from(["type", "vs", "density", "damping"]),
                        st.one_of(st.sampled_from(["rigid", "elastic"]), st.floats(0, 900),
                                  _SCALARS), max_size=4)
_PROFILE = st.fixed_dictionaries(
    {"layers": st.one_of(_LAYERS, _LAYERS, _VALUES)},
    optional={"name": st.one_of(st.text(max_size=8), _SCALARS),
              "base": st.one_of(_BASE, _VALUES)})


@settings(max_examples=200, deadline=None)
@given(d=st.one_of(_PROFILE, _VALUES))
def test_given_random_dicts_when_validated_then_only_package_errors_escape(d):
    try:
        p = profile_from_dict(d, source="fuzz")
    except TaichiSPHError as exc:
        assert isinstance(exc, ConfigError) and str(exc).startswith("fuzz")
    else:
        assert p.depth > 0 and len(p.layers) >= 1
        assert p.layer_index_at(p.depth) == len(p.layers) - 1


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_given_random_or_mutated_toml_when_parsed_then_only_package_errors_escape(data):
    if data.draw(st.booleans()):
        text = data.draw(st.text(max_size=200))
    else:
        lines = GOOD_TOML.split("\n")
        i = data.draw(st.integers(0, len(lines) - 1))
        lines[i] = data.draw(st.one_of(st.text(max_size=30), st.sampled_from(
            ["vs = -1", "poisson = 0.6", "[[layers]]", "[base]", "type = 'elastic'",
             "thickness = nan", "top = 3.0", "densty = 1", "layers = 3", "[x]"])))
        text = "\n".join(lines)
    try:
        profile_from_toml(text, source="fuzz.toml")
    except TaichiSPHError as exc:
        assert isinstance(exc, ConfigError) and str(exc).startswith("fuzz.toml")


_VALID_LAYER = st.fixed_dictionaries(
    {"thickness": st.floats(0.01, 100.0), "vs": st.floats(1.0, 2000.0),
     "density": st.floats(100.0, 3000.0)},
    optional={"poisson": st.floats(0.01, 0.49), "damping": st.floats(0.0, 0.99),
              "name": st.text(max_size=5)})


@settings(max_examples=100, deadline=None)
@given(layers=st.lists(_VALID_LAYER, min_size=1, max_size=6), frac=st.floats(0.0, 1.0))
def test_given_random_valid_layers_when_built_then_they_round_trip_and_index_consistently(
        layers, frac):
    p = profile_from_dict({"layers": layers})
    assert profile_from_dict(p.to_dict()) == p
    assert p.depth == pytest.approx(sum(d["thickness"] for d in layers))
    z = frac * p.depth
    i = p.layer_index_at(z)
    assert p.tops[i] <= z <= p.bottoms[i]
    assert p.property_at(z, "vs") == layers[i]["vs"]
    # f0 from the travel time
    assert p.fundamental_frequency_estimate() == pytest.approx(
        1.0 / (4.0 * sum(d["thickness"] / d["vs"] for d in layers)))


def test_given_a_subnormal_layer_thickness_then_it_is_refused_naming_it():
    """A value below the smallest normal float (here the fuzzing's find) is no physical value;
    it is refused where it is read, not left to break the profile's depth checks."""
    d = {"layers": [{"thickness": 2.225073858507e-311, "vs": 200.0, "density": 1900.0}]}
    with pytest.raises(ConfigError, match=r"fuzz: layers\[1\]\.thickness must be at least 2.23e-308"):
        profile_from_dict(d, source="fuzz")
