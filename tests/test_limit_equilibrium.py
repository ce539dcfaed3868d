"""Tests of the limit-equilibrium slope-stability reference (taichi_sph.reference.limit_equilibrium).

Benchmarks: Griffiths & Lane (1999) Example 1 and the ACADS (Giam & Donald 1989) problem EX1(a);
closed forms for phi = 0 (Bishop and Spencer are exact moment equilibrium there), computed here
independently with adaptive quadrature; the pseudo-static load, the yield coefficient, mirror
symmetry, several materials and bad input.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from taichi_sph.reference import limit_equilibrium as le

G = 9.80665
SLOPE_2_1 = math.degrees(math.atan(0.5))      # a 2:1 (horizontal:vertical) face, 26.57 deg


def package_slope(c=60e3, phi_deg=20.0):
    """The package's slope scene (left-facing), peak strength by default."""
    return le.homogeneous_slope(length=45, foundation_height=6, toe_x=14, face_angle_deg=60,
                                slope_height=12, c=c, phi_deg=phi_deg, gamma=1900 * G, base_y=0)


def griffiths_lane(extra=0.0):
    """Griffiths & Lane (1999) Example 1: H = 10 m, 2:1, depth factor D = 1.2 (rigid base 2 m
    below the toe), c'/(gamma H) = 0.05, phi' = 20 deg, gamma = 20 kN/m^3; ``extra`` metres of
    ground added on both sides."""
    return le.homogeneous_slope(length=55 + 2 * extra, foundation_height=2.0, toe_x=20 + extra,
                                face_angle_deg=SLOPE_2_1, slope_height=10.0,
                                c=0.05 * 20e3 * 10.0, phi_deg=20.0, gamma=20e3)


def acads_ex1a():
    """ACADS EX1(a) in its published coordinates: ground (20,25)-(30,25)-(50,35)-(70,35), base
    y = 20; c' = 3 kPa, phi' = 19.6 deg, gamma = 20 kN/m^3."""
    soil = le.Soil("EX1a", 3e3, 19.6, 20e3)
    surface = np.array([(20.0, 25.0), (30.0, 25.0), (50.0, 35.0), (70.0, 35.0)])
    return le.Section(surface, (soil,), lambda x, y: np.zeros(np.shape(x), int), 20.0)


@pytest.fixture(scope="module")
def gl_critical():
    return le.critical_circle(griffiths_lane())


@pytest.fixture(scope="module")
def acads_critical():
    return le.critical_circle(acads_ex1a())


@pytest.fixture(scope="module")
def package_static():
    return {name: le.critical_circle(package_slope(*cp))
            for name, cp in (("peak", (60e3, 20.0)), ("residual", (30e3, 10.0)))}


@pytest.fixture(scope="module")
def package_pseudo():
    """Critical circles of the package slope under k_h > 0: {(strength, k_h): result}."""
    runs = [("peak", 0.1), ("peak", 0.2), ("peak", 0.3), ("residual", 0.1), ("residual", 0.3)]
    strength = dict(peak=(60e3, 20.0), residual=(30e3, 10.0))
    return {(name, k): le.critical_circle(package_slope(*strength[name]), k_h=k)
            for name, k in runs}


@pytest.fixture(scope="module")
def package_yield():
    return le.yield_acceleration(package_slope())


# ---------------------------------------------------------------------------------------------
# independent phi = 0 closed form: F = (resisting moment) / (driving moment), by quadrature
# ---------------------------------------------------------------------------------------------

def exits_by_scan(surface, xc, yc, R):
    """Entry and exit of the lower arc through the surface, by a fine scan and Brent."""
    sx, sy = surface[:, 0], surface[:, 1]
    f = lambda x: np.interp(x, sx, sy) - (yc - math.sqrt(max(R * R - (x - xc) ** 2, 0.0)))
    lo, hi = max(sx[0], xc - R), min(sx[-1], xc + R)
    xs = np.linspace(lo, hi, 20001)
    fs = np.array([f(x) for x in xs])
    roots = [brentq(f, xs[i], xs[i + 1], xtol=1e-13) for i in np.flatnonzero(fs[:-1] * fs[1:] < 0)]
    assert len(roots) == 2, roots
    return roots


def phi0_closed_form(surface, xc, yc, R, k_h, layers):
    """F for phi = 0 on a circle of a left-facing slope (the mass moves to -x).

    ``layers``: list of (y_bottom, gamma, c) from the top down, the last with y_bottom = -inf.
    F = resisting / driving moment about the centre: resisting = R^2 * integral of c d(theta)
    along the arc (c of the layer the arc runs in); driving = integral of gamma (x - xc) dA
    + k_h * integral of gamma (yc - y) dA over the sliding mass.
    """
    xl, xr = exits_by_scan(surface, xc, yc, R)
    sx, sy = surface[:, 0], surface[:, 1]
    tops = [np.inf] + [b for b, _, _ in layers[:-1]]

    def column(x, antiderivative):
        """integral of gamma(y) * w(y) dy up the column at x, given the antiderivative of w."""
        top, bot = np.interp(x, sx, sy), yc - math.sqrt(max(R * R - (x - xc) ** 2, 0.0))
        total = 0.0
        for t, (b, gam, _) in zip(tops, layers):
            hi, lo = min(top, t), max(bot, b)
            if hi > lo:
                total += gam * (antiderivative(hi) - antiderivative(lo))
        return total

    def c_at(y):
        return next(c for b, _, c in layers if y >= b)

    # break points: surface vertices and where the arc crosses a layer boundary
    theta_breaks, x_breaks = [], list(sx[(sx > xl) & (sx < xr)])
    for b, _, _ in layers[:-1]:
        if yc - R < b < yc:
            t = math.acos((yc - b) / R)
            theta_breaks += [-t, t]
            x_breaks += [xc - R * math.sin(t), xc + R * math.sin(t)]
    th_l, th_r = math.asin((xl - xc) / R), math.asin((xr - xc) / R)
    opts = dict(limit=400, epsabs=0.0, epsrel=1e-12)
    xb = sorted(x for x in x_breaks if xl < x < xr) or None
    tb = sorted(t for t in theta_breaks if th_l < t < th_r) or None
    m_gravity = quad(lambda x: (x - xc) * column(x, lambda y: y), xl, xr, points=xb, **opts)[0]
    m_seismic = quad(lambda x: column(x, lambda y: yc * y - 0.5 * y * y), xl, xr, points=xb,
                     **opts)[0]
    resist = R * R * quad(lambda t: c_at(yc - R * math.cos(t)), th_l, th_r, points=tb, **opts)[0]
    return resist / (m_gravity + k_h * m_seismic)


# ---------------------------------------------------------------------------------------------
# 1-2: published benchmarks
# ---------------------------------------------------------------------------------------------

def test_given_griffiths_lane_example1_when_bishop_search_then_within_3_percent_of_chart_1_38(
        gl_critical):
    # Bishop & Morgenstern charts: 1.38 (their FE: 1.4)
    assert gl_critical["fos"] == pytest.approx(1.38, rel=0.03)


def test_given_griffiths_lane_when_section_extended_sideways_then_critical_fos_unchanged(
        gl_critical):
    wider = le.critical_circle(griffiths_lane(extra=10.0))
    assert wider["fos"] == pytest.approx(gl_critical["fos"], rel=1e-3)
    assert wider["xc"] - 10.0 == pytest.approx(gl_critical["xc"], abs=0.1)


def test_given_acads_ex1a_when_bishop_search_then_within_3_percent_of_referee_1_00(acads_critical):
    assert acads_critical["fos"] == pytest.approx(1.00, rel=0.03)


def test_given_critical_circles_then_they_stay_above_the_base_and_inside_the_section(
        gl_critical, acads_critical):
    for sec, r in ((griffiths_lane(), gl_critical), (acads_ex1a(), acads_critical)):
        assert r["yc"] - r["R"] >= sec.base_y - 1e-9
        xl, xr = exits_by_scan(sec.surface, r["xc"], r["yc"], r["R"])
        assert sec.surface[0, 0] < xl < xr < sec.surface[-1, 0]


# ---------------------------------------------------------------------------------------------
# 3: phi = 0 against the independent closed form
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("k_h", [0.0, 0.2])
def test_given_phi0_base_circle_then_bishop_and_spencer_equal_moment_closed_form(k_h):
    sec = le.homogeneous_slope(length=55, foundation_height=2, toe_x=20, face_angle_deg=SLOPE_2_1,
                               slope_height=10, c=25e3, phi_deg=0.0, gamma=19e3)
    circle = (24.0, 21.0, 20.5)    # through the foundation: enters at x = 16.3, exits at 42.4
    exact = phi0_closed_form(sec.surface, *circle, k_h, [(-np.inf, 19e3, 25e3)])
    assert le.bishop_fos(sec, *circle, k_h=k_h, n_slices=400) == pytest.approx(exact, rel=2e-4)
    F, _ = le.spencer_fos(sec, *circle, k_h=k_h, n_slices=400)
    assert F == pytest.approx(exact, rel=2e-4)


def test_given_phi0_two_layers_then_weight_and_base_cohesion_follow_the_layers():
    """Layer boundary at y = 5: upper gamma 18 kN/m^3, c 30 kPa; lower 21 kN/m^3, c 15 kPa."""
    surface = np.array([(0.0, 2.0), (20.0, 2.0), (40.0, 12.0), (55.0, 12.0)])
    upper, lower = le.Soil("upper", 30e3, 0.0, 18e3), le.Soil("lower", 15e3, 0.0, 21e3)
    sec = le.layered_section(surface, [(None, upper), (5.0, lower)], 0.0)
    circle = (30.0, 22.0, 20.0)
    exact = phi0_closed_form(surface, *circle, 0.1, [(5.0, 18e3, 30e3), (-np.inf, 21e3, 15e3)])
    n_v = 64
    F = le.bishop_fos(sec, *circle, k_h=0.1, n_slices=400, n_v=n_v)
    # the column weight is a midpoint rule over n_v points: each column's error is at most
    # half a point's share of the layer contrast, |d gamma| / (2 n_v gamma)
    assert F == pytest.approx(exact, rel=(21e3 - 18e3) / (2 * n_v * 18e3))


# ---------------------------------------------------------------------------------------------
# 4: Spencer beside Bishop
# ---------------------------------------------------------------------------------------------

def test_given_homogeneous_benchmarks_then_spencer_within_3_percent_of_bishop(gl_critical,
                                                                               acads_critical):
    for sec, r in ((griffiths_lane(), gl_critical), (acads_ex1a(), acads_critical)):
        F, theta = le.spencer_fos(sec, r["xc"], r["yc"], r["R"])
        assert F == pytest.approx(r["fos"], rel=0.03)
        assert -90.0 < theta < 90.0


def test_given_acads_when_spencer_search_then_minimum_within_3_percent_of_bishop_minimum(
        acads_critical):
    rs = le.critical_circle(acads_ex1a(), "spencer")
    assert rs["fos"] == pytest.approx(acads_critical["fos"], rel=0.03)
    assert rs["fos_bishop"] == pytest.approx(rs["fos"], rel=0.03)


# ---------------------------------------------------------------------------------------------
# 5: pseudo-static load, yield coefficient, mirror symmetry
# ---------------------------------------------------------------------------------------------

def test_given_increasing_kh_then_minimum_fos_decreases_strictly(package_static, package_pseudo):
    for name, ks in (("peak", (0.1, 0.2, 0.3)), ("residual", (0.1, 0.3))):
        fos = [package_static[name]["fos"]] + [package_pseudo[name, k]["fos"] for k in ks]
        assert np.all(np.diff(fos) < 0), (name, fos)


def test_given_yield_coefficient_then_minimum_fos_there_is_one(package_yield):
    r = package_yield
    assert 0.0 < r["ky_g"] < 1.0
    assert r["fos_at_ky"] == pytest.approx(1.0, abs=1e-3)
    # an independent search (no seed) at k_y
    assert le.critical_circle(package_slope(), k_h=r["ky_g"])["fos"] == pytest.approx(1.0, abs=1e-3)
    # Bishop with F = 1 is linear in k_h: the direct minimum of k_h(F = 1) agrees
    assert r["ky_direct_g"] == pytest.approx(r["ky_g"], abs=1e-4)


def test_given_mirrored_slope_then_same_fos_and_yield_coefficient(package_static, package_yield):
    left, right = package_slope(), le.mirror_section(package_slope())
    assert right.surface[0, 1] > right.surface[-1, 1]          # it faces right now
    circle = (14.0, 35.0, 29.0)
    mirrored = (45.0 - 14.0, 35.0, 29.0)
    for k in (0.0, 0.25):
        assert le.bishop_fos(right, *mirrored, k_h=k) == pytest.approx(
            le.bishop_fos(left, *circle, k_h=k), rel=1e-10)
        assert le.spencer_fos(right, *mirrored, k_h=k)[0] == pytest.approx(
            le.spencer_fos(left, *circle, k_h=k)[0], rel=1e-8)
    crit = le.critical_circle(right)
    assert crit["fos"] == pytest.approx(package_static["peak"]["fos"], rel=1e-4)
    assert crit["xc"] > 22.5                                  # on the mirrored side
    ky = le.yield_acceleration(right)
    assert ky["ky_g"] == pytest.approx(package_yield["ky_g"], abs=1e-4)


def test_given_direction_against_gravity_then_circle_rejected_and_given_direction_matches_auto():
    sec = package_slope()
    circle = (13.0, 24.0, 18.0)
    assert le.bishop_fos(sec, *circle, direction="left") == le.bishop_fos(sec, *circle)
    with pytest.raises(le.InadmissibleCircle, match="drives"):
        le.bishop_fos(sec, *circle, direction="right")


# ---------------------------------------------------------------------------------------------
# 6: the package's slope
# ---------------------------------------------------------------------------------------------

def test_given_package_slope_then_residual_strength_fos_below_peak(package_static, package_pseudo):
    assert package_static["residual"]["fos"] < package_static["peak"]["fos"]
    for k in (0.0, 0.1, 0.3):
        r = package_static["residual"] if k == 0.0 else package_pseudo["residual", k]
        peak = package_static["peak"] if k == 0.0 else package_pseudo["peak", k]
        assert r["fos"] < peak["fos"]
        # on the residual critical circle the peak strength gives more, as it must
        assert r["fos"] < le.bishop_fos(package_slope(), r["xc"], r["yc"], r["R"], k_h=k)


@pytest.mark.parametrize("name, strength", [("peak", (60e3, 20.0)), ("residual", (30e3, 10.0))])
def test_given_package_slope_circles_spencer_solves_then_bishop_within_5_percent(
        name, strength, package_pseudo):
    sec = package_slope(*strength)
    circles = [(14.0, 35.0, 29.0), (12.5, 41.9, 35.9), (10.0, 30.0, 24.5)]
    for k in (0.1, 0.3):      # Bishop's critical circles under a pseudo-static load
        r = package_pseudo[name, k]
        circles.append((r["xc"], r["yc"], r["R"], k))
    for c in circles:
        xc, yc, R, k = (*c, 0.0) if len(c) == 3 else c
        F_b = le.bishop_fos(sec, xc, yc, R, k_h=k)
        F_s, _ = le.spencer_fos(sec, xc, yc, R, k_h=k)
        assert F_s == pytest.approx(F_b, rel=0.05)


def test_given_package_slope_static_critical_circle_then_spencer_reports_no_solution(
        package_static):
    """The static Bishop minimum ends vertically at the crest (strong tension up there): Spencer's
    force and moment equations have no common solution there, and it says so."""
    r = package_static["peak"]
    assert r["yc"] == pytest.approx(18.0, abs=0.05)            # the exit is at centre height
    with pytest.raises(le.InadmissibleCircle):
        le.spencer_fos(package_slope(), r["xc"], r["yc"], r["R"])


# ---------------------------------------------------------------------------------------------
# several materials
# ---------------------------------------------------------------------------------------------

def test_given_layers_or_polygons_of_one_soil_then_same_as_homogeneous():
    hom = griffiths_lane()
    soil = hom.soils[0]
    lay = le.layered_section(hom.surface, [(None, soil), (5.0, soil), (1.0, soil)], hom.base_y)
    box = np.array([(-1.0, -1.0), (56.0, -1.0), (56.0, 13.0), (-1.0, 13.0)])
    poly = le.polygon_section(hom.surface, [(box, soil)], hom.base_y)
    circle = (24.0, 21.0, 20.5)
    ref = le.bishop_fos(hom, *circle, k_h=0.1)
    assert le.bishop_fos(lay, *circle, k_h=0.1) == pytest.approx(ref, rel=1e-12)
    assert le.bishop_fos(poly, *circle, k_h=0.1) == pytest.approx(ref, rel=1e-12)


def test_given_polygons_matching_layers_then_same_fos_and_weak_layer_lowers_minimum():
    surface = griffiths_lane().surface
    strong, weak = le.Soil("strong", 10e3, 20.0, 20e3), le.Soil("weak", 4e3, 10.0, 18e3)
    lay = le.layered_section(surface, [(None, strong), (4.0, weak)], 0.0)
    below = np.array([(-1.0, -1.0), (56.0, -1.0), (56.0, 4.0), (-1.0, 4.0)])
    above = np.array([(-1.0, 4.0), (56.0, 4.0), (56.0, 13.0), (-1.0, 13.0)])
    poly = le.polygon_section(surface, [(below, weak), (above, strong)], 0.0)
    circle = (24.0, 21.0, 20.5)
    assert le.bishop_fos(poly, *circle) == pytest.approx(le.bishop_fos(lay, *circle), rel=1e-9)
    weak_min = le.critical_circle(lay, grid=(13, 10, 12))["fos"]
    assert weak_min < le.critical_circle(griffiths_lane(), grid=(13, 10, 12))["fos"]


# ---------------------------------------------------------------------------------------------
# m_alpha guard and bad input
# ---------------------------------------------------------------------------------------------

def test_given_steep_toe_exit_and_low_fos_then_m_alpha_guard_rejects_circle():
    sec = le.homogeneous_slope(length=55, foundation_height=2, toe_x=20, face_angle_deg=SLOPE_2_1,
                               slope_height=10, c=0.0, phi_deg=35.0, gamma=20e3)
    circle, k = (40.2, 12.5, 6.0), 0.8
    F = le.bishop_fos(sec, *circle, k_h=k, m_alpha_min=0.0)
    # m_alpha at the lower exit, from the geometry alone
    xl, _ = exits_by_scan(sec.surface, *circle)
    alpha = math.asin((xl - circle[0]) / circle[2])           # negative: the toe side
    assert math.cos(alpha) + math.sin(alpha) * math.tan(math.radians(35.0)) / F < 0.2
    with pytest.raises(le.InadmissibleCircle, match="m_alpha"):
        le.bishop_fos(sec, *circle, k_h=k)


def test_given_circle_missing_the_ground_then_inadmissible():
    with pytest.raises(le.InadmissibleCircle, match="does not cut"):
        le.bishop_fos(griffiths_lane(), 30.0, 40.0, 5.0)


def _soil():
    return le.Soil("s", 10e3, 20.0, 20e3)


@pytest.mark.parametrize("surface, field", [
    ([(0.0, 1.0), (2.0, 1.0), (2.0, 3.0)], "strictly increasing"),
    ([(0.0, 1.0), (3.0, 1.0), (2.0, 3.0)], "strictly increasing"),
    ([(0.0, 1.0)], "at least 2 points"),
    ([0.0, 1.0, 2.0], "shape"),
    ([(0.0, 1.0), (1.0, np.nan)], "non-finite"),
])
def test_given_bad_surface_then_value_error_names_surface(surface, field):
    with pytest.raises(ValueError, match="surface") as e:
        le.Section(np.array(surface), (_soil(),), lambda x, y: np.zeros(np.shape(x), int), 0.0)
    assert field in str(e.value)


@pytest.mark.parametrize("kw, field", [
    (dict(c=-1.0), "c="), (dict(phi_deg=90.0), "phi_deg"), (dict(phi_deg=-1.0), "phi_deg"),
    (dict(gamma=0.0), "gamma"), (dict(c=float("nan")), "c"),
])
def test_given_bad_soil_then_value_error_names_field(kw, field):
    args = dict(name="s", c=10e3, phi_deg=20.0, gamma=20e3) | kw
    with pytest.raises(ValueError, match=field):
        le.Soil(**args)


def test_given_bad_section_parts_then_value_error_says_which():
    surface = np.array([(0.0, 2.0), (10.0, 2.0)])
    ok = lambda x, y: np.zeros(np.shape(x), int)
    with pytest.raises(ValueError, match="base_y"):
        le.Section(surface, (_soil(),), ok, 3.0)
    with pytest.raises(ValueError, match="soils"):
        le.Section(surface, (), ok, 0.0)
    with pytest.raises(ValueError, match="soil_at"):
        le.Section(surface, (_soil(),), lambda x, y: np.ones(np.shape(x), int), 0.0)
    with pytest.raises(ValueError, match="face_angle_deg"):
        le.homogeneous_slope(length=45, foundation_height=6, toe_x=14, face_angle_deg=90,
                             slope_height=12, c=1e3, phi_deg=20, gamma=2e4)
    with pytest.raises(ValueError, match="decrease"):
        le.layered_section(surface, [(None, _soil()), (1.0, _soil()), (1.5, _soil())], 0.0)
    with pytest.raises(ValueError, match="method"):
        le.critical_circle(package_slope(), method="janbu")


def test_given_a_level_ground_then_its_seismic_coefficients_are_the_hand_values():
    """Sand (c = 0, phi = 30 deg, K0 = 0.5): sliding on the base at tan 30 = 0.577, the lower
    bound sin 30 = 0.5, first yield sqrt(0.375^2 - 0.25^2) = 0.2795; clay (phi = 0, c / (gamma
    H) = 0.25) at 0.25 for both bounds, and already at yield at rest with K0 = 0.5."""
    sand = le.level_ground_yield(0.0, 30.0, 18e3, 12.0, k0=0.5)
    assert sand["translation_g"] == pytest.approx(math.tan(math.radians(30)), rel=1e-12)
    assert sand["lower_g"] == pytest.approx(0.5, rel=1e-12)
    assert sand["onset_g"] == pytest.approx(math.sqrt(0.375 ** 2 - 0.25 ** 2), rel=1e-12)
    clay = le.level_ground_yield(50e3, 0.0, 20e3, 10.0, k0=0.5)
    assert clay["translation_g"] == pytest.approx(0.25) and clay["lower_g"] == pytest.approx(0.25)
    assert clay["onset_g"] == 0.0
    assert "onset_g" not in le.level_ground_yield(50e3, 0.0, 20e3, 10.0)
    with pytest.raises(ValueError, match="depth"):
        le.level_ground_yield(50e3, 20.0, 20e3, 0.0)
