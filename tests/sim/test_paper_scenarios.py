"""The paper's section 2 and experiment 1 (baseline), reproduced by the simulator."""

import numpy as np
import pytest

from backend.sim import get_scenario, list_scenarios, simulate
from backend.tcu.shift_execution import DISENGAGE, ENGAGE, SELECT


def shifts_of(result):
    return [(s["from_gear"], s["to_gear"]) for s in result.summary["shifts"]]


@pytest.fixture(scope="module")
def ramp():
    return simulate("throttle-ramp")


@pytest.fixture(scope="module")
def hill_baseline():
    return simulate("hill-10deg", strategy="baseline")


def test_builtin_scenarios_hill_first_and_profiles():
    ids = [s.id for s in list_scenarios()]
    assert ids[0] == "hill-10deg"
    assert {"throttle-ramp", "estimator-hill", "estimator-flat"} <= set(ids)
    hill = get_scenario("hill-10deg")
    t = np.array([0.0, 5.0, 12.5, 20.0, 25.0, 32.5, 40.0, 50.0])
    np.testing.assert_allclose(hill.grade.sample(t), [0, 0, 0.0872, 0.1744, 0.1744, 0.0872, 0, 0], atol=1e-9)
    assert hill.mass_kg == 22_000.0
    est = get_scenario("estimator-hill")
    np.testing.assert_allclose(est.grade.sample(np.array([30.0, 40.0, 59.0])), [0.1744, 0.0872, 0.0872])
    with pytest.raises(KeyError, match="unknown scenario"):
        get_scenario("nope")


def test_throttle_ramp_shift_times_match_fig2(ramp):
    sh = ramp.summary["shifts"]
    assert shifts_of(ramp) == [(1, 2), (2, 3), (3, 2), (2, 1)]
    for s, paper_t in zip(sh, (30.0, 52.0, 92.0, 100.0), strict=True):
        assert abs(s["t_s"] - paper_t) <= 3.0, (s, paper_t)
    pedal = ramp.trace["pedal_pct"]
    t = ramp.trace["t_s"]
    release_t = t[np.argmax(pedal)]
    assert sh[0]["t_s"] < sh[1]["t_s"] < release_t < sh[2]["t_s"] < sh[3]["t_s"]


def _window(result, index):
    """Trace slice of shift ``index`` (from its start until back in gear)."""
    tr = result.trace
    start = int(np.searchsorted(tr["t_s"], result.summary["shifts"][index]["t_s"]))
    end = start + int(np.argmax(tr["shift_phase"][start:] == 0))
    return {k: v[start - 1 : end + 1] for k, v in tr.items()}


def _distinct(values):
    out = [values[0]]
    for v in values[1:]:
        if v != out[-1]:
            out.append(v)
    return out


def test_lever_and_valves_follow_the_i_gate_sequences(ramp):
    """1→2: 10→0 mm, select 0→11.5 mm, then −10 mm; 2→3: −10→10 mm, no select; downshifts reversed."""
    expected = {
        (1, 2): ((10.0, 0.0, -10.0), (0.0, 11.5)),
        (2, 3): ((-10.0, 0.0, 10.0), (11.5,)),
        (3, 2): ((10.0, 0.0, -10.0), (11.5,)),
        (2, 1): ((-10.0, 0.0, 10.0), (11.5, 0.0)),
    }
    for i, pair in enumerate(shifts_of(ramp)):
        w = _window(ramp, i)
        push_path, select_path = expected[pair]
        push = w["lever_push_mm"]
        sel = w["lever_select_mm"]
        assert push[0] == push_path[0] and push[-1] == push_path[-1]
        assert np.isclose(push, 0.0).any()
        assert sel[0] == select_path[0] and sel[-1] == select_path[-1]
        if len(select_path) == 1:
            assert np.all(sel == select_path[0]) and np.all(w["valve_select_ma"] == 0)
        phase = w["shift_phase"]
        # select moves only while the push lever sits in neutral
        moving_select = np.diff(sel) != 0
        assert np.all(np.isclose(push[1:][moving_select], 0.0))
        # valves: 625 mA while their stage moves, 0 otherwise
        assert set(np.unique(w["valve_push_ma"])) <= {0.0, 625.0}
        assert np.all(w["valve_push_ma"][np.isin(phase, (DISENGAGE, ENGAGE))] == 625.0)
        assert np.all(w["valve_select_ma"][phase == SELECT] == (625.0 if len(select_path) == 2 else 0.0))
        assert np.all(w["valve_push_ma"][~np.isin(phase, (DISENGAGE, ENGAGE))] == 0.0)
        # torque is interrupted while in neutral, and the phase sequence is ordered
        assert np.all(w["motor_torque_nm"][np.isin(phase, (DISENGAGE, SELECT))] == 0.0)
        seq = [int(p) for p in _distinct(list(phase[1:-1]))]
        assert seq == sorted(seq) and seq[0] == 1 and seq[-1] == 6
        assert (SELECT in seq) == (len(select_path) == 2)


def test_shift_interrupts_torque_and_vehicle_decelerates(ramp):
    w = _window(ramp, 0)
    neutral = np.isin(w["shift_phase"], (2, 3, 4))
    assert np.all(w["wheel_force_n"][neutral] == 0.0)
    assert np.all(w["accel_mps2"][neutral] < 0.0)


def test_motor_synchronises_to_the_new_gear_before_engaging(ramp):
    tr = ramp.trace
    for i, (_, to) in enumerate(shifts_of(ramp)):
        w = _window(ramp, i)
        engage = np.nonzero(w["shift_phase"] == ENGAGE)[0][0]
        v = w["speed_kmh"][engage] / 3.6
        w_sync = v * (55.75, 32.7, 13.68)[to - 1] / 0.512 * 30 / np.pi
        assert abs(w["motor_speed_rpm"][engage] - w_sync) < 40.0
    assert tr["motor_speed_rpm"].max() < 12_000


def test_hill_10deg_baseline_reproduces_experiment_1(hill_baseline):
    r = hill_baseline
    sh = r.summary["shifts"]
    m = r.metrics
    assert m["shift_count"] >= 3
    assert shifts_of(r)[:3] == [(1, 2), (2, 1), (1, 2)]
    assert 8.0 <= sh[0]["t_s"] <= 14.0  # early upshift (paper: ~11 s)
    assert 20.0 <= sh[1]["t_s"] <= 30.0 and sh[1]["speed_kmh"] < 8.0  # paper: ~26 s near 5 km/h
    assert sh[2]["t_s"] > sh[1]["t_s"]
    assert m["min_speed_kmh"] <= 8.0
    assert m["hunting_count"] >= 1
    # the truck slows markedly in 2nd gear on the hill
    tr = r.trace
    in2 = (tr["gear"] == 2) & (tr["t_s"] > 18) & (tr["t_s"] < sh[1]["t_s"])
    assert tr["accel_mps2"][in2].mean() < -0.3


def test_first_gear_would_climb_the_10deg_hill_at_22t():
    """DOMAIN sanity check: 1st gives ~57 kN at 580 Nm, 2nd only ~33 kN against 37.6 kN of grade."""
    from backend.truck.vehicle import PAPER_VEHICLE, wheel_force_n

    f1 = wheel_force_n(PAPER_VEHICLE, 580.0, 55.75)
    f2 = wheel_force_n(PAPER_VEHICLE, 580.0, 32.7)
    grade = 22_000 * 9.81 * 0.1744
    assert 55e3 < f1 < 60e3 and 32e3 < f2 < 35e3 and f2 < grade < f1


@pytest.mark.parametrize("mass_kg,peak_deg", [(6_800, 10), (14_400, 8), (22_000, 6)])
def test_lighter_loads_and_gentler_hills_need_no_downshift(mass_kg, peak_deg):
    """Where 2nd gear has the force for the hill, the baseline does not hunt."""
    scn = get_scenario("hill-10deg").with_peak_grade(float(np.sin(np.radians(peak_deg))))
    r = simulate(scn, mass_kg=mass_kg)
    assert r.metrics["hunting_count"] == 0
    assert (2, 1) not in shifts_of(r)


def test_summary_is_json_ready_and_complete(hill_baseline):
    import json

    s = json.loads(json.dumps(hill_baseline.summary))
    assert {"scenario", "strategy", "mass_kg", "duration_s", "dt_s", "shifts", "metrics"} <= set(s)
    m = s["metrics"]
    for key in (
        "shift_count",
        "hunting_count",
        "min_speed_kmh",
        "final_speed_kmh",
        "distance_m",
        "energy_kwh",
        "energy_traction_kwh",
        "energy_regen_kwh",
        "time_in_gear_s",
    ):
        assert key in m
    assert sum(m["time_in_gear_s"].values()) == pytest.approx(s["duration_s"], abs=0.02)
    tr = hill_baseline.trace
    assert m["distance_m"] == pytest.approx(np.trapezoid(tr["speed_kmh"] / 3.6, tr["t_s"]), rel=2e-3)
