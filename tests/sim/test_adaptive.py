"""The adaptive strategy in the loop: the paper's experiment 2, no hunting over masses × gradients,
the economy schedule left alone for an unloaded truck on a flat road, the offset filter."""

from __future__ import annotations

import numpy as np
import pytest

from backend.sim.result import HILL_GRADE_SIN
from backend.sim.scenarios import get_scenario
from backend.sim.simulation import simulate
from backend.tcu import adaptive, fuzzy
from backend.tcu.defaults import paper_default_dataset

HILL = get_scenario("hill-10deg")


def _hill(peak_deg: float):
    return HILL.with_peak_grade(float(np.sin(np.radians(peak_deg))))


def _shifts(res):
    return [(s.t_s, s.from_gear, s.to_gear, round(s.speed_kmh, 2)) for s in res.shifts]


@pytest.fixture(scope="module")
def hill_runs():
    return {s: simulate("hill-10deg", strategy=s, seed=0) for s in ("baseline", "adaptive")}


def test_experiment_2_adaptive_holds_first_gear_through_the_hill(hill_runs):
    base, adp = hill_runs["baseline"], hill_runs["adaptive"]
    tr = adp.trace
    steep = tr["grade_sin"] > HILL_GRADE_SIN
    assert np.all(tr["gear"][steep] == 1), "adaptive left 1st gear while sin α > 0.067"
    ups = [s for s in adp.shifts if (s.from_gear, s.to_gear) == (1, 2)]
    assert len(ups) == 1, _shifts(adp)
    up = ups[0]
    # after the hill has eased (true sin α back below 0.067), about 38 s in the paper
    k = int(round(up.t_s / adp.summary["dt_s"]))
    assert tr["grade_sin"][k] < HILL_GRADE_SIN and 34.0 <= up.t_s <= 42.0, _shifts(adp)
    # ... when the speed reaches the offset upshift point, which lies above the economic one (18 km/h at 80 %)
    assert tr["upshift_point_kmh"][k - 1] > 18.0 + 2.0
    assert up.speed_kmh == pytest.approx(tr["upshift_point_kmh"][k - 1], abs=1.0)
    assert adp.metrics["hunting_count"] == 0
    assert not any(s.to_gear < s.from_gear for s in adp.shifts)
    # the baseline still shows experiment 1 on the same run, and the adaptive truck climbs faster
    assert base.metrics["hunting_count"] >= 1
    assert any((s.from_gear, s.to_gear) == (2, 1) for s in base.shifts)
    assert adp.metrics["min_speed_kmh"] > base.metrics["min_speed_kmh"] + 5.0


def test_trace_columns_of_the_adaptive_strategy(hill_runs):
    tr = hill_runs["adaptive"].trace
    for col in ("shift_offset_kmh", "upshift_point_kmh", "downshift_point_kmh", "mass_level", "grade_level"):
        assert col in tr and tr[col].shape == tr["t_s"].shape
    cal = paper_default_dataset()
    w = np.asarray(cal.parameters["ADP_LineWeight"].values)
    ped = np.asarray(cal.parameters["SHFT_Up12_kmh"].x)
    up12 = np.interp(tr["pedal_pct"], ped, cal.parameters["SHFT_Up12_kmh"].values)
    in_first = (tr["gear"] == 1) & (tr["shift_phase"] == 0)
    # the final 1→2 point is the economic point plus the weighted offset (below the 1st-gear cap here)
    np.testing.assert_allclose(
        tr["upshift_point_kmh"][in_first], (up12 + w[0] * tr["shift_offset_kmh"])[in_first], atol=1e-9
    )
    # levels follow the estimates and the documented bounds
    mb = np.asarray(cal.parameters["LVL_MassBounds_kg"].values)
    known = np.isfinite(tr["mass_est_kg"])
    np.testing.assert_array_equal(tr["mass_level"][known], np.searchsorted(mb, tr["mass_est_kg"][known], side="right"))
    assert np.all(np.isnan(tr["mass_level"][~known]))  # not yet known: no level either
    gb = np.asarray(cal.parameters["LVL_GradeBounds_sin"].values)
    gk = np.isfinite(tr["grade_sin_est"])
    np.testing.assert_array_equal(tr["grade_level"][gk], np.searchsorted(gb, tr["grade_sin_est"][gk], side="right"))
    assert np.all(np.isnan(tr["grade_level"][~gk]))
    # the baseline carries no offset
    assert np.all(hill_runs["baseline"].trace["shift_offset_kmh"] == 0.0)


def test_baseline_ignores_the_adaptive_calibration():
    ds = paper_default_dataset()
    fz = ds.fuzzy.model_copy(deep=True)
    fz.rules = [["VB"] * 3 for _ in range(3)]
    edited = fuzzy.with_compiled_offset_map(ds.model_copy(update={"fuzzy": fz}))
    a = simulate("hill-10deg", strategy="baseline", calibration=edited)
    b = simulate("hill-10deg", strategy="baseline")
    np.testing.assert_array_equal(a.trace["gear"], b.trace["gear"])
    np.testing.assert_array_equal(a.trace["speed_kmh"], b.trace["speed_kmh"])


@pytest.mark.parametrize("seed", [0, 7])
def test_no_hunting_anywhere_on_a_dense_grid(seed):
    # 7 masses × 11 peak gradients of the 10° hill's shape (the robustness claim)
    bad = []
    for m in np.linspace(6800.0, 22000.0, 7):
        for deg in np.linspace(0.0, 10.0, 11):
            res = simulate(_hill(deg), strategy="adaptive", mass_kg=float(m), seed=seed)
            if res.metrics["hunting_count"]:
                bad.append((float(m), float(deg), _shifts(res)))
    assert bad == []


def test_no_hunting_in_random_cells_with_other_seeds():
    rng = np.random.default_rng(4242)
    bad = []
    for _ in range(60):
        m = float(rng.uniform(6800.0, 22000.0))
        deg = float(rng.uniform(0.0, 10.0))
        seed = int(rng.integers(1, 100_000))
        res = simulate(_hill(deg), strategy="adaptive", mass_kg=m, seed=seed)
        if res.metrics["hunting_count"]:
            bad.append((m, deg, seed, _shifts(res)))
    assert bad == []


@pytest.mark.parametrize("scenario", ["estimator-flat", "throttle-ramp", "hill-10deg@0"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unloaded_on_a_flat_road_keeps_the_economic_shift_points(scenario, seed):
    scn = _hill(0.0) if scenario == "hill-10deg@0" else get_scenario(scenario)
    base = simulate(scn, strategy="baseline", mass_kg=6800.0, seed=seed)
    adp = simulate(scn, strategy="adaptive", mass_kg=6800.0, seed=seed)
    assert [(s.from_gear, s.to_gear) for s in adp.shifts] == [(s.from_gear, s.to_gear) for s in base.shifts]
    assert len(base.shifts) >= 2
    for sb, sa in zip(base.shifts, adp.shifts, strict=True):
        assert abs(sa.speed_kmh - sb.speed_kmh) <= 0.5, (_shifts(base), _shifts(adp))


def test_a_loaded_truck_on_a_flat_road_shifts_later():
    base = simulate("estimator-flat", strategy="baseline", mass_kg=22000.0)
    adp = simulate("estimator-flat", strategy="adaptive", mass_kg=22000.0)
    assert adp.shifts[0].speed_kmh > base.shifts[0].speed_kmh + 2.0


def test_an_edited_rule_changes_the_map_and_the_run(hill_runs):
    ds = paper_default_dataset()
    default = hill_runs["adaptive"]
    tr = default.trace
    # the rule that drives this run most (by firing strength over the climb, 5–35 s, at the truck's
    # true mass and gradient: the mass is known only from the 1→2 shift on, and until then the
    # offset is the map's smallest over the states the observables allow, the truth among them)
    on = (tr["t_s"] > 5.0) & (tr["t_s"] < 35.0)
    fz = ds.fuzzy
    mu_m = fuzzy._memberships(fz.mass, tr["mass_kg"][on])
    mu_g = fuzzy._memberships(fz.grade, tr["grade_sin"][on])
    strength = np.array([[np.minimum(mu_g[i], mu_m[j]).sum() for j in range(3)] for i in range(3)])
    i, j = np.unravel_index(np.argmax(strength), strength.shape)
    assert fz.rules[i][j] != "VS"
    edited_fz = fz.model_copy(deep=True)
    edited_fz.rules[i][j] = "VS"
    edited = fuzzy.with_compiled_offset_map(ds.model_copy(update={"fuzzy": edited_fz}))
    # the map changes at that rule's peak, by the distance between the two output sets' centres
    old_map = ds.parameters[fuzzy.OFFSET_MAP]
    new_map = edited.parameters[fuzzy.OFFSET_MAP]
    m_peak, g_peak = fz.mass.sets[j].b, fz.grade.sets[i].b

    def at(p, x, y):  # the map's value at a grid point (its grid may be finer after the edit)
        ix, iy = int(np.argmin(np.abs(np.asarray(p.x) - x))), int(np.argmin(np.abs(np.asarray(p.y) - y)))
        assert p.x[ix] == pytest.approx(x, abs=1e-9) and p.y[iy] == pytest.approx(y, abs=1e-9)
        return p.values[iy][ix]

    old_value = at(old_map, m_peak, g_peak)
    new_value = at(new_map, m_peak, g_peak)
    old_centre = next(s.b for s in fz.offset.sets if s.name == fz.rules[i][j])
    assert old_value - new_value == pytest.approx(old_centre, abs=1e-6)
    # and the run: the shift points move and the shifts change
    run = simulate("hill-10deg", strategy="adaptive", seed=0, calibration=edited)
    d_up = tr["upshift_point_kmh"] - run.trace["upshift_point_kmh"]
    assert np.nanmax(d_up) > 2.0
    assert _shifts(run) != _shifts(default)


# ---------------------------------------------------------------- the offset filter and the clamps
def _cal(**kw):
    a = adaptive.from_dataset(paper_default_dataset())
    return a._replace(**kw)


def test_offset_rate_limits_and_enable_delay():
    a = _cal(
        rise_kmhps=4.0,
        fall_kmhps=2.0,
        hold_after_shift_s=1.0,
        enable_speed_kmh=2.0,
        enable_delay_s=1.0,
        enable_timeout_s=6.0,
    )
    st = np.zeros(adaptive.ADP_STATE_SIZE)
    adaptive.adaptive_init(st, a)
    dt = 0.01
    target = adaptive.offset_kmh(a, 22000.0, 0.2)  # VB: 16 km/h
    assert target == pytest.approx(16.0, abs=1e-6)
    # standing: no offset, whatever the estimates say
    for _ in range(300):
        assert adaptive.offset_step(st, a, 14400.0, 0.2, 0.0, True, dt) == 0.0
    # driving, but the mass is not yet known (before the timeout): no offset either
    for _ in range(200):
        assert adaptive.offset_step(st, a, np.nan, np.nan, 5.0, True, dt, False, False) == 0.0
    # the estimate moves: the offset rises at 4 km/h/s at most
    out = [adaptive.offset_step(st, a, 22000.0, 0.2, 5.0, True, dt) for _ in range(500)]
    assert np.max(np.diff(out)) <= 4.0 * dt + 1e-12
    assert out[99] == pytest.approx(4.0, abs=0.05) and out[-1] == pytest.approx(16.0)
    # a gradient glitch of 0.3 s (0.2 → 0) moves it by 0.6 km/h only (fall 2 km/h/s)
    glitch = [adaptive.offset_step(st, a, 22000.0, 0.0, 5.0, True, dt) for _ in range(30)]
    assert glitch[-1] == pytest.approx(16.0 - 0.6, abs=0.03)


def test_offset_enabled_after_the_timeout_from_the_observables_while_the_mass_is_unknown():
    """Mass not known after ADP_EnableTimeout_s: the target is the smallest map offset over the (mass,
    gradient) pairs the force and acceleration allow (what every explanation asks for)."""
    a = _cal(enable_speed_kmh=2.0, enable_delay_s=1.0, enable_timeout_s=6.0, rise_kmhps=1e6)
    st = np.zeros(adaptive.ADP_STATE_SIZE)
    adaptive.adaptive_init(st, a)
    f_n, acc, m_rot, f = 40_000.0, 0.2, 4531.0, 0.0041
    out = [
        adaptive.offset_step(st, a, np.nan, np.nan, 5.0, True, 0.01, False, False, f_n, acc, m_rot, f)
        for _ in range(700)
    ]
    first = int(np.argmax(np.asarray(out) > 0.0))
    assert 598 <= first <= 601
    # what each candidate mass implies: (m + m_rot)·a = F − m·g·(f·cos α + sin α)
    from backend.tcu.grade_estimator import sin_from_load

    masses = np.linspace(a.mass_axis_kg[0], a.mass_axis_kg[-1], adaptive.OBSERVABLE_MASS_POINTS)
    offsets = [adaptive.offset_kmh(a, m, sin_from_load((f_n - m_rot * acc) / m - acc, f)) for m in masses]
    assert out[-1] == pytest.approx(min(offsets))
    # 40 kN and 0.2 m/s²: at 22 t that is a 9.4 % slope, at 6.8 t a 56 % one: every explanation is heavy
    # or steep, so even the smallest offset is well above the unloaded truck's on the flat
    assert out[-1] > adaptive.offset_kmh(a, 6800.0, 0.0) + 2.0
    # a light truck accelerating briskly under the same force: the flat, light explanation wins
    st2 = np.zeros(adaptive.ADP_STATE_SIZE)
    adaptive.adaptive_init(st2, a)
    out3 = [
        adaptive.offset_step(st2, a, np.nan, np.nan, 5.0, True, 0.01, False, False, f_n, 3.5, m_rot, f)
        for _ in range(700)
    ]
    assert out3[-1] == pytest.approx(adaptive.offset_kmh(a, 6800.0, 0.0), abs=0.3)
    # once the mass is known the map is read at the estimates
    out2 = [adaptive.offset_step(st, a, 6800.0, 0.0, 5.0, True, 0.01, True, True) for _ in range(2000)]
    assert out2[-1] == pytest.approx(adaptive.offset_kmh(a, 6800.0, 0.0), abs=1e-6)


def test_offset_is_held_during_and_after_a_shift():
    a = _cal(hold_after_shift_s=1.0, enable_delay_s=0.0, rise_kmhps=1e6, fall_kmhps=1e6)
    st = np.zeros(adaptive.ADP_STATE_SIZE)
    adaptive.adaptive_init(st, a)
    adaptive.offset_step(st, a, 14400.0, 0.0, 10.0, True, 0.01)  # initial estimate
    assert adaptive.offset_step(st, a, 22000.0, 0.2, 10.0, True, 0.01) == pytest.approx(16.0)
    for _ in range(50):  # shifting: held although the estimate says "light and flat"
        assert adaptive.offset_step(st, a, 6800.0, 0.0, 10.0, False, 0.01) == pytest.approx(16.0)
    held = [adaptive.offset_step(st, a, 6800.0, 0.0, 10.0, True, 0.01) for _ in range(150)]
    assert held[95] == pytest.approx(16.0) and held[-1] == pytest.approx(0.0)


def test_apply_offset_keeps_gear_speed_margin_and_hysteresis():
    a = _cal(line_weights=np.array([1.0, 1.0, 0.25, 0.25]), gear_speed_margin=0.95, min_hysteresis_kmh=4.0)
    top = np.array([41.5, 70.8, 169.4])
    up12, up23, dn21, dn32 = adaptive.apply_offset(a, 8.0, 18.0, 46.0, 6.0, 31.0, top)
    assert (up12, up23, dn21, dn32) == pytest.approx((26.0, 54.0, 8.0, 33.0))
    up12, up23, dn21, dn32 = adaptive.apply_offset(a, 40.0, 18.0, 46.0, 6.0, 31.0, top)
    assert up12 == pytest.approx(0.95 * 41.5) and up23 == pytest.approx(0.95 * 70.8)
    a = a._replace(line_weights=np.array([0.0, 0.0, 1.0, 1.0]))
    up12, up23, dn21, dn32 = adaptive.apply_offset(a, 20.0, 18.0, 46.0, 6.0, 31.0, top)
    assert dn21 == pytest.approx(18.0 - 4.0) and dn32 == pytest.approx(46.0 - 4.0)
    # no offset: the economic lines untouched
    assert adaptive.apply_offset(a, 0.0, 18.0, 46.0, 6.0, 31.0, top) == pytest.approx((18.0, 46.0, 6.0, 31.0))


def test_from_dataset_rejects_bad_adaptive_parameters():
    ds = paper_default_dataset()
    ds.parameters["ADP_LineWeight"] = ds.parameters["ADP_LineWeight"].model_copy(update={"values": [1.0, 1.0]})
    with pytest.raises(ValueError, match="ADP_LineWeight"):
        adaptive.from_dataset(ds)
    ds = paper_default_dataset()
    ds.parameters["LVL_MassBounds_kg"] = ds.parameters["LVL_MassBounds_kg"].model_copy(
        update={"values": [17000.0, 12000.0]}
    )
    with pytest.raises(ValueError, match="LVL_MassBounds_kg"):
        adaptive.from_dataset(ds)
