"""The fuzzy shift-point offset (section 4): Table 2, monotonicity, the compiled map against scikit-fuzzy."""

from __future__ import annotations

import numpy as np
import pytest
from skfuzzy import control as ctrl

from backend.tcu import fuzzy
from backend.tcu.adaptive import from_dataset, interp2, offset_kmh
from backend.tcu.defaults import paper_default_dataset

# Table 2 of the paper, rows = gradient level, columns = mass level (written out independently of the code)
TABLE_2 = {
    ("S", "S"): "VS",
    ("S", "M"): "S",
    ("S", "B"): "M",
    ("M", "S"): "S",
    ("M", "M"): "M",
    ("M", "B"): "B",
    ("B", "S"): "M",
    ("B", "M"): "B",
    ("B", "B"): "VB",
}


@pytest.fixture(scope="module")
def fs():
    return fuzzy.default_fuzzy_system()


@pytest.fixture(scope="module")
def sim(fs):
    return ctrl.ControlSystemSimulation(fuzzy.control_system(fs))


@pytest.fixture(scope="module")
def compiled(fs):
    return fuzzy.compile_offset_map(fs)


def _peak(var, name):
    return next(s.b for s in var.sets if s.name == name)


def test_default_system_has_the_papers_structure(fs):
    assert fs.mass.universe == (6800.0, 22000.0) and fs.grade.universe == (0.0, 0.2)
    assert [s.name for s in fs.mass.sets] == ["S", "M", "B"] == [s.name for s in fs.grade.sets]
    assert [s.name for s in fs.offset.sets] == ["VS", "S", "M", "B", "VB"]
    assert fs.defuzzify == "centroid"
    for i, g in enumerate(("S", "M", "B")):
        for j, m in enumerate(("S", "M", "B")):
            assert fs.rules[i][j] == TABLE_2[(g, m)]


@pytest.mark.parametrize(("grade_level", "mass_level"), list(TABLE_2))
def test_rule_table_maps_each_level_pair_to_its_output_set(fs, sim, grade_level, mass_level):
    # at the peak of a mass set and of a gradient set only that rule fires fully; the offset is the
    # centroid of Table 2's output set (the default sets are symmetric: their peak)
    m = _peak(fs.mass, mass_level)
    g = _peak(fs.grade, grade_level)
    expected = _peak(fs.offset, TABLE_2[(grade_level, mass_level)])
    assert fuzzy.evaluate(fs, m, g) == pytest.approx(expected, abs=1e-9)
    assert fuzzy.compute_reference(sim, m, g) == pytest.approx(expected, abs=1e-3)
    cuts = fuzzy.rule_strengths(fs, m, g)
    assert cuts[TABLE_2[(grade_level, mass_level)]][0] == 1.0


def test_corners_of_the_grid(fs, compiled):
    mass_axis, grade_axis, table = compiled
    corners = {(0, 0): "VS", (0, -1): "M", (-1, 0): "M", (-1, -1): "VB"}  # [grade, mass]
    for (ig, im), name in corners.items():
        assert table[ig, im] == pytest.approx(_peak(fs.offset, name), abs=1e-9)
    assert (mass_axis[0], mass_axis[-1], grade_axis[0], grade_axis[-1]) == (6800.0, 22000.0, 0.0, 0.2)


def test_offset_grows_with_mass_and_with_gradient(fs):
    m = np.linspace(6800, 22000, 305)
    g = np.linspace(0.0, 0.2, 401)
    surf = fuzzy.evaluate(fs, m[None, :], g[:, None])
    # A min–max–centroid system is monotone only up to a ripple where a set's foot lies on another
    # set's slope (the dead-band feet at 9,000 kg / 0.03 and 19,800 kg / 0.17): at most 0.003 km/h
    # here, far below the 0.05 km/h the compiled map may miss by.
    ripple = 0.005
    assert np.all(np.diff(surf, axis=1) >= -ripple), "offset must not fall with mass"
    assert np.all(np.diff(surf, axis=0) >= -ripple), "offset must not fall with gradient"
    # from one level to the next it strictly grows (level centres of the paper)
    levels_m = np.array([6800.0, 14400.0, 22000.0])
    levels_g = np.array([0.0, 0.1, 0.2])
    coarse = fuzzy.evaluate(fs, levels_m[None, :], levels_g[:, None])
    assert np.all(np.diff(coarse, axis=1) >= 4.0 - 1e-9) and np.all(np.diff(coarse, axis=0) >= 4.0 - 1e-9)
    # and it does grow: heavier → later upshift, steeper → later upshift
    assert np.all(surf[:, -1] - surf[:, 0] >= 8.0 - 1e-9)
    assert np.all(surf[-1, :] - surf[0, :] >= 8.0 - 1e-9)


def test_unloaded_flat_corner_is_exactly_zero(fs):
    # the mass estimate at 6.8 t is within ±200 kg and the gradient within ±0.015 sin α: the corner
    # below 9,000 kg and 0.03 sin α fires S/S alone, and the offset is exactly the centroid of VS
    rng = np.random.default_rng(11)
    m = rng.uniform(6000, 9000, 2000)
    g = rng.uniform(-0.05, 0.03, 2000)
    assert np.all(np.abs(fuzzy.evaluate(fs, m, g)) < 1e-9)
    a = from_dataset(paper_default_dataset())
    assert max(abs(offset_kmh(a, float(x), float(y))) for x, y in zip(m[:200], g[:200], strict=True)) < 1e-9


def test_vectorised_evaluation_agrees_with_skfuzzy_control(fs, sim):
    rng = np.random.default_rng(1)
    m = rng.uniform(6800, 22000, 150)
    g = rng.uniform(0.0, 0.2, 150)
    ref = np.array([fuzzy.compute_reference(sim, a, b) for a, b in zip(m, g, strict=True)])
    assert np.max(np.abs(fuzzy.evaluate(fs, m, g) - ref)) < 1e-3


def test_control_system_clips_inputs_like_the_evaluation(fs, sim):
    for m, g in ((3000.0, -0.1), (30000.0, 0.5), (6800.0, 0.3)):
        assert fuzzy.compute_reference(sim, m, g) == pytest.approx(float(fuzzy.evaluate(fs, m, g)), abs=1e-3)


def test_compiled_map_within_005_kmh_of_skfuzzy_at_random_points(fs, sim, compiled):
    mass_axis, grade_axis, table = compiled
    rng = np.random.default_rng(20240545)
    m = rng.uniform(6800, 22000, 250)
    g = rng.uniform(0.0, 0.2, 250)
    ref = np.array([fuzzy.compute_reference(sim, a, b) for a, b in zip(m, g, strict=True)])
    got = np.array([interp2(mass_axis, grade_axis, table, a, b) for a, b in zip(m, g, strict=True)])
    assert np.max(np.abs(got - ref)) < 0.05
    # denser, against the exact surface (compute() agrees with it to 1e-3)
    m = rng.uniform(6800, 22000, 30000)
    g = rng.uniform(0.0, 0.2, 30000)
    pts = np.array([interp2(mass_axis, grade_axis, table, a, b) for a, b in zip(m, g, strict=True)])
    assert np.max(np.abs(pts - fuzzy.evaluate(fs, m, g))) < 0.05


def test_a_coarse_map_would_miss_the_tolerance(fs):
    # why the map is as fine as it is: the surface has kinks inside the cells
    mx, gx = fuzzy._axis_points(fs.mass, 21), fuzzy._axis_points(fs.grade, 21)
    assert fuzzy.map_check_error(fs, mx, gx) > 0.05
    mx, gx = fuzzy.map_axes(fs)
    assert fuzzy.map_check_error(fs, mx, gx) <= fuzzy.MAP_TOLERANCE_KMH


def test_an_edited_system_gets_a_finer_map_that_still_meets_the_tolerance(fs):
    """Light truck on a steep hill → VB: sharper kinks, so the grid grows (by half per step) until
    the map again agrees with scikit-fuzzy within 0.05 km/h."""
    edited = fs.model_copy(deep=True)
    edited.rules[2][0] = "VB"
    mx, gx, table = fuzzy.compile_offset_map(edited)
    assert mx.size > 101 and gx.size > 101  # the default grid is not enough any more
    assert fuzzy.map_check_error(edited, mx, gx) <= fuzzy.MAP_TOLERANCE_KMH
    # one growth step less would miss it: the grid is the smallest of the sequence that meets it
    sizes = [fuzzy.MAP_MASS_POINTS]
    while fuzzy._axis_points(edited.mass, sizes[-1]).size < mx.size:
        sizes.append((sizes[-1] - 1) * 3 // 2 + 1)
    assert len(sizes) >= 2
    n_less = sizes[-2]
    assert (
        fuzzy.map_check_error(edited, fuzzy._axis_points(edited.mass, n_less), fuzzy._axis_points(edited.grade, n_less))
        > fuzzy.MAP_TOLERANCE_KMH
    )
    sim = ctrl.ControlSystemSimulation(fuzzy.control_system(edited))
    rng = np.random.default_rng(7)
    m, g = rng.uniform(6800, 22000, 200), rng.uniform(0.0, 0.2, 200)
    ref = np.array([fuzzy.compute_reference(sim, a, b) for a, b in zip(m, g, strict=True)])
    got = np.array([interp2(mx, gx, table, a, b) for a, b in zip(m, g, strict=True)])
    assert np.max(np.abs(got - ref)) < 0.05


def test_offset_map_is_a_derived_calibration_table():
    ds = paper_default_dataset()
    p = ds.parameters[fuzzy.OFFSET_MAP]
    assert p.kind == "map" and p.derived and p.unit == "km/h" and p.unit_x == "kg" and p.unit_y == "sin"
    vals = np.asarray(p.values)
    assert vals.shape == (len(p.y), len(p.x))
    assert np.all(np.diff(p.x) > 0) and np.all(np.diff(p.y) > 0)
    # it is the compilation of the dataset's own fuzzy system
    _, _, table = fuzzy.compile_offset_map(ds.fuzzy)
    assert np.max(np.abs(vals - table)) < 1e-4


def test_edited_rule_changes_the_map():
    ds = paper_default_dataset()
    fz = ds.fuzzy.model_copy(deep=True)
    fz.rules[0][0] = "B"  # small mass on a flat road now fires B
    edited = fuzzy.with_compiled_offset_map(ds.model_copy(update={"fuzzy": fz}))
    old = np.asarray(ds.parameters[fuzzy.OFFSET_MAP].values)
    new = np.asarray(edited.parameters[fuzzy.OFFSET_MAP].values)
    assert old[0, 0] == pytest.approx(0.0, abs=1e-9) and new[0, 0] == pytest.approx(12.0, abs=1e-6)
    assert new[-1, -1] == pytest.approx(old[-1, -1])  # the heavy/steep corner is another rule


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda fz: fz.rules[1].__setitem__(2, "XX"), r"fuzzy.rules\[1\]\[2\]"),
        (lambda fz: fz.rules.pop(), "fuzzy.rules"),
        (lambda fz: setattr(fz.mass.sets[1], "a", 15000.0), r"fuzzy.mass.sets\[M\]"),
        (lambda fz: setattr(fz.grade.sets[0], "c", 0.02), "fuzzy.grade.sets"),  # gap between S and M
        (lambda fz: setattr(fz, "output_resolution", 0.0), "fuzzy.output_resolution"),
    ],
)
def test_unusable_fuzzy_systems_are_rejected_by_name(edit, field):
    fz = fuzzy.default_fuzzy_system()
    edit(fz)
    with pytest.raises(ValueError, match=field):
        fuzzy.compile_offset_map(fz)
