"""Estimation on the drives trucks really do (issue 10): gentle and driver launches, braking, load
changes at stops, an unknown torque delay, rotating masses. Noise on, several seeds."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.scenarios import Scenario, get_scenario
from backend.tcu.calibration import default_calibration
from backend.tcu.delay_ident import identify_torque_delay
from backend.tcu.estimators import rotating_mass_kg
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS


def _published(tr, col="grade_sin_est", flag="grade_sin_est_valid"):
    return tr[flag] > 0.5, tr[col]


def test_rotating_masses_per_gear_are_the_rotor_and_wheels_referred_to_the_wheel():
    veh = default_calibration().vehicle
    wheels = veh.wheel_inertia_kgm2 / veh.wheel_radius_m**2
    rotor = [veh.rotor_inertia_kgm2 * (r * veh.final_drive) ** 2 / veh.wheel_radius_m**2 for r in veh.gear_ratios]
    assert rotor == pytest.approx([4150.0, 1430.0, 250.0], rel=0.01)  # DOMAIN.md: ≈ 4,150 / 1,430 / 250 kg
    for g in (1, 2, 3):
        assert rotating_mass_kg(veh, g, False) == pytest.approx(rotor[g - 1] + wheels)
        assert rotating_mass_kg(veh, g, True) == pytest.approx(wheels)  # neutral: the rotor is decoupled


@pytest.mark.parametrize("mass", [6800.0, 14400.0, 22000.0])
def test_hill_10deg_publishes_no_gradient_derived_from_a_wrong_mass(mass):
    """The paper's hill with its gentle pedal: whatever is published is right, before it NaN."""
    for seed in (0, 1):
        r = simulate("hill-10deg", strategy="adaptive", mass_kg=mass, seed=seed)
        tr, m = r.trace, r.metrics
        known, g = _published(tr)
        assert np.all(np.isnan(g[~known])) and np.all(np.isfinite(g[known]))
        err = np.abs(g[known] - tr["grade_sin"][known])
        assert err.max() <= 0.015, (mass, seed, err.max())
        # the metric says the same as the plot: the largest error over what the trace shows
        assert m["grade_error_published_max_sin"] == pytest.approx(err.max(), abs=1e-5)
        # the mass is never published before the gradient can be, nor far off
        mk = tr["mass_est_valid"] > 0.5
        assert np.all(mk[known])
        assert m["mass_error_published_max_pct"] <= 6.0, (mass, seed, m)
    # experiment 2 keeps its outcome: 1st gear through the hill
    if mass == 22000.0:
        assert [(s.from_gear, s.to_gear) for s in r.shifts][0] == (1, 2) and r.shifts[0].t_s > 34.0
        assert r.metrics["hunting_count"] == 0


def test_gentle_pedal_launch_publishes_the_mass_by_the_first_shift_and_nothing_wrong_before():
    """0→20 % pedal in 5 s on the flat: the first metres carry part of the mass, the first shift the
    rest; the mass is known within 10 s, and what is published is right."""
    times = []
    for mass in (8000.0, 12500.0, 19000.0):
        for seed in (0, 1):
            scn = Scenario.custom(
                duration_s=30.0,
                mass_kg=mass,
                grade_t_s=(0.0,),
                grade_sin=(0.0,),
                pedal_t_s=(0.0, 5.0, 12.0),
                pedal_pct=(0.0, 20.0, 80.0),
            )
            m = simulate(scn, seed=seed).metrics
            assert m["mass_valid_from_s"] is not None and m["mass_valid_from_s"] <= 10.0, (mass, seed, m)
            assert abs(m["mass_error_final_pct"]) <= 3.0
            assert m["mass_error_published_max_pct"] <= 5.0
            assert m["grade_error_published_max_sin"] <= 0.012, (mass, seed, m)
            times.append(m["mass_valid_from_s"])
    assert np.median(times) <= 9.0, times


def test_braking_keeps_estimating_the_gradient_from_the_brake_pressure():
    """−3° with brake dabs: the gradient goes on (brake-pressure signal, its gain 5 % off and known
    to 10 %), and 2 s after each release it is within 0.015 sin α."""
    g = float(np.sin(np.radians(-3.0)))
    scn = Scenario.custom(
        duration_s=50.0,
        mass_kg=14400.0,
        grade_t_s=(0, 12, 16),
        grade_sin=(0, 0, g),
        pedal_t_s=(0, 1, 12, 13),
        pedal_pct=(0, 60, 60, 0),
        brake_t_s=(0, 20, 20.3, 22, 22.3, 30, 30.3, 31, 31.3, 40, 40.3, 43, 43.3),
        brake_pct=(0, 0, 12, 12, 0, 0, 20, 20, 0, 0, 8, 8, 0),
    )
    for seed in (0, 1, 2):
        tr = simulate(scn, seed=seed).trace
        t = tr["t_s"]
        e = np.abs(tr["grade_sin_est"] - tr["grade_sin"])
        braking = tr["brake_pct"] > 0
        assert np.mean(tr["grade_sin_est_valid"][braking] > 0) > 0.9  # estimated through the braking
        for release in (22.3, 31.3, 43.3):
            sel = (t >= release + 2.0) & (t <= release + 6.0)
            assert np.nanmax(e[sel]) <= 0.015, (seed, release, np.nanmax(e[sel]))
        assert np.nanmax(e[tr["grade_sin_est_valid"] > 0]) <= 0.02
    # without a brake signal the gradient is marked not known while braking, never frozen as known
    ds_cal = default_calibration()
    cal = ds_cal._replace(estimator=ds_cal.estimator._replace(brake_gain_npbar=0.0))
    tr = simulate(scn, seed=0, calibration=cal).trace
    b = tr["brake_pct"] > 0
    settled = b & np.roll(b, 3)  # the estimator works 20 ms behind (the torque's network delay)
    assert np.all(tr["grade_sin_est_valid"][settled] == 0)


@pytest.mark.parametrize("mass", [6800.0, 14400.0, 22000.0])
def test_the_gradient_band_while_braking_holds_the_brake_gains_error(mass):
    """Braking to each stop of ``stop-and-go`` (1.2 m/s²): the brake gain is 5 % off and known to 10 %
    (``MEST_BrakeGainStd``), an error that is one over a braking, not white force noise. The road load
    takes it whole, so the stated σ of the gradient counts it (and the road load's variance takes it when
    the brake is released). Without that, the published gradient was beyond 3 of its stated σ in 5.3–6.6 %
    of its samples (0.010 off at σ 0.002, held through the stop); with it, in none of them, and it is
    not published while the friction brake decelerates by more than 0.5 m/s² (its σ then above
    ``GEST_OutputStd_sin``)."""
    from tests.tcu.helpers import calibration

    gain_std_default = default_calibration().estimator.brake_gain_std
    for seed in (0, 1):
        beyond = {}
        for gain_std in (gain_std_default, 0.0):  # 0: the gain taken as exact (the band without its error)
            tr = simulate(
                "stop-and-go", mass_kg=mass, seed=seed, calibration=calibration(MEST_BrakeGainStd=gain_std)
            ).trace
            v = tr["grade_sin_est_valid"] > 0
            e = np.abs(tr["grade_sin_est"] - tr["grade_sin"])[v]
            beyond[gain_std] = float(np.mean(e > 3.0 * tr["grade_sin_est_std"][v]))
            if gain_std > 0.0:
                assert np.max(e) <= 0.008
                hard = tr["brake_force_n"] / mass > 0.5  # the friction brake's share (regeneration takes the rest)
                assert np.mean(v[hard]) < 0.2
        assert beyond[gain_std_default] <= 0.001, beyond
        if mass > 7000.0:
            assert beyond[0.0] > 0.03, "the case needs the gain's error in the band (else it proves nothing)"


def test_a_load_change_at_a_stop_is_relearnt_and_not_taken_for_a_hill():
    for scn_id, before, after in (("delivery-stop", 22000.0, 8000.0), ("pickup-stop", 8000.0, 22000.0)):
        scn = get_scenario(scn_id)
        ((t_change, m_new),) = scn.load_changes
        assert m_new == after
        for seed in (0, 1, 2):
            r = simulate(scn_id, seed=seed)
            tr, m = r.trace, r.metrics
            t = tr["t_s"]
            assert np.all(tr["mass_kg"][t < t_change] == before) and np.all(tr["mass_kg"][t >= t_change] == after)
            # during the stop the mass is not known (a load change is possible)
            assert np.all(tr["mass_est_valid"][(t > t_change) & (t < t_change + 5.0)] == 0)
            relearn = m["mass_relearn_s"][0]
            assert relearn is not None and relearn <= 30.0, (scn_id, seed, m)
            # what is published after the relaunch is the new load, within 8 %; the gradient on the
            # flat stays the flat (the load change is not read as a hill)
            launch = t_change + 10.0
            sel = (t > launch) & (t < 68.0) & (tr["mass_est_valid"] > 0)
            assert np.max(np.abs(tr["mass_est_kg"][sel] - after) / after) <= 0.08
            gsel = (t > launch) & (t < 68.0) & (tr["grade_sin_est_valid"] > 0)
            assert np.max(np.abs(tr["grade_sin_est"][gsel])) <= 0.015, (scn_id, seed)
    # ... nor a hill for a load change: pickup-stop climbs 6° from 70 s with the mass unchanged
    tr = simulate("pickup-stop", seed=0).trace
    t = tr["t_s"]
    m_before_hill = tr["mass_est_kg"][int(69.0 / 0.01)]
    on_hill = (t > 80.0) & (tr["mass_est_valid"] > 0)
    assert np.max(np.abs(tr["mass_est_kg"][on_hill] - m_before_hill)) / m_before_hill < 0.01


def test_the_forgetting_factor_acts_only_on_a_changed_load():
    """λ falls below 1 at the relaunch after the delivery when the change is beyond the relaunch prior
    (here a prior of 1,000 kg: 22 → 8 t is far outside it, so the innovations show it), and stays 1
    after stops without a change. (With the default prior of 10,000 kg the delivery lies within it and
    is learnt without forgetting: tests/tcu/test_load_change_relaunch.py.)"""
    from backend.tcu.estimator_replay import estimate_log

    dc = default_calibration()
    narrow = dc.estimator._replace(load_change_std_kg=1000.0)
    cal = dc._replace(estimator=narrow)
    for seed in (0, 1, 2):
        tr = simulate("delivery-stop", seed=seed, calibration=cal).trace
        changed = estimate_log(measurements_from_trace(tr), cal=narrow)
        assert changed["mass_lambda"].min() < 0.995
        tr = simulate("stop-and-go", seed=seed, calibration=cal).trace
        same = estimate_log(measurements_from_trace(tr), cal=narrow)
        assert same["mass_lambda"].min() == 1.0


def test_ten_ms_more_torque_delay_than_calibrated_keeps_the_model_gradient_within_0_010():
    sens = DEFAULT_SENSORS._replace(torque_delay_s=0.03)  # calibrated: 0.02 s
    for scn_id, mass in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0)):
        for seed in (0, 1):
            m = simulate(scn_id, mass_kg=mass, seed=seed, sensors=sens).metrics
            assert m["grade_error_published_max_sin"] <= 0.010, (scn_id, mass, seed, m)


def test_the_torque_delay_is_identified_from_recorded_drives():
    for true_s in (0.03, 0.05):
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        logs = [
            measurements_from_trace(simulate(sc, mass_kg=m, seed=s, sensors=sens).trace)
            for sc, m, s in (("estimator-hill", 14400.0, 5), ("estimator-flat", 22000.0, 6))
        ]
        res = identify_torque_delay(logs)
        assert res.grid_delay_s == pytest.approx(true_s, abs=1e-9), res.as_dict()
        assert abs(res.delay_s - true_s) <= max(2.0 * res.delay_std_s, 0.001), res.as_dict()
        assert res.parameter().values == pytest.approx(res.delay_s)
    with pytest.raises(ValueError, match="logs"):
        identify_torque_delay([])


def test_every_estimation_metric_names_its_window():
    r = simulate("hill-10deg", strategy="adaptive")
    windows = r.summary["metric_windows"]
    est_keys = [k for k in r.metrics if k.startswith(("mass_", "grade_error", "grade_valid"))]
    missing = [
        k
        for k in est_keys
        if k not in windows and k not in ("mass_error_max_kg", "mass_error_final_kg", "mass_converged_flag_s")
    ]
    assert not missing, missing


@pytest.mark.slow
@pytest.mark.parametrize(
    ("cycle", "kind", "seed"),
    [("vecto-regional-delivery", "drop", 0), ("vecto-urban-delivery", "pick", 1)],
)
def test_a_delivery_round_on_a_rolling_road_shows_only_true_numbers(cycle, kind, seed):
    """A whole VECTO delivery (or collection) round on a rolling road, the load changed by 1.5 t at
    every stop of 15 s or more (the TCU is not told): what is published is right within its stated σ,
    and every change is re-learnt on the launch after it."""
    from bench.real_drives import round_of

    scn, changes = round_of(cycle, kind, True, seed)
    assert len(changes) >= 4 and np.ptp(scn.mass_schedule_kg(np.array([0.0, scn.duration_s]))) >= 4 * 1500.0
    tr = simulate(scn, seed=seed).trace
    moving = np.abs(tr["speed_kmh"]) > 1.0
    assert np.ptp(tr["grade_sin"][moving]) > 0.08  # a road that rises and falls
    mv = tr["mass_est_valid"] > 0
    err_kg = tr["mass_est_kg"] - tr["mass_kg"]
    assert np.all(np.isnan(tr["mass_est_kg"][~mv]))
    assert mv[moving].mean() >= 0.90
    assert np.max(np.abs(err_kg[mv]) / tr["mass_kg"][mv]) <= 0.04
    assert np.mean(np.abs(err_kg[mv]) > 3.0 * tr["mass_est_std_kg"][mv]) <= 0.003
    gv = tr["grade_sin_est_valid"] > 0
    ge = np.abs(tr["grade_sin_est"] - tr["grade_sin"])
    assert gv[moving].mean() >= 0.85
    assert ge[gv].max() <= 0.015
    assert np.mean(ge[gv] > 3.0 * tr["grade_sin_est_std"][gv]) <= 0.003
    # each change the truck drives off from: within ±2 % (published) within 10 s of moving off again
    t = tr["t_s"]
    checked = 0
    for tc, m_kg in changes:
        k0 = int(np.searchsorted(t, tc))
        if not moving[k0:].any():
            continue  # the round's last stop
        km = k0 + int(np.argmax(moving[k0:]))
        win = slice(km, km + 1000)
        ok = mv[win] & (np.abs(tr["mass_est_kg"][win] - m_kg) <= 0.02 * m_kg)
        assert ok.any(), (tc, m_kg)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("seed", [0, 1])
def test_a_truck_rolling_back_is_not_stopped_so_its_mass_is_not_withdrawn(seed):
    """A gentle pedal on a 5 % grade without the brake: the truck rolls back for longer than
    MEST_Relearn_s before the pedal holds it. Nobody loads a rolling truck, so the mass the launch fit
    published is not withdrawn as after a stop (before, it was, and re-learnt from scratch across
    whatever road followed: on a crest that ends at the 1→2 shift, 11.7 % off at 11σ to the end)."""
    relearn_s = default_calibration().estimator.relearn_s
    scn = Scenario.custom(
        duration_s=30.0,
        mass_kg=14000.0,
        grade_t_s=(0.0,),
        grade_sin=(0.05,),
        pedal_t_s=(0.0, 1.0, 6.0, 13.0),
        pedal_pct=(0.0, 0.0, 20.0, 80.0),
        id="rollback-5pct",
    )
    tr = simulate(scn, seed=seed).trace
    back = tr["speed_kmh"] < -0.5
    assert back.sum() * 0.01 > relearn_s + 1.0  # the precondition: it rolls back longer than a stop takes
    mv = tr["mass_est_valid"] > 0
    first = int(np.argmax(mv))
    assert mv.any() and mv[first:].all(), "the published mass was withdrawn"
    err = np.abs(tr["mass_est_kg"][mv] - tr["mass_kg"][mv])
    assert np.all(err <= 3.0 * tr["mass_est_std_kg"][mv]) and np.all(err <= 0.03 * tr["mass_kg"][mv])

    # the crest that ends at the 1→2 shift (5 % over 5 m from 5 m), which the withdrawal made wrong
    road = scn.with_grade_over_distance((0.0, 5.0, 10.0), (0.05, 0.05, 0.0))
    tr = simulate(road, seed=2).trace
    mv = tr["mass_est_valid"] > 0
    err = np.abs(tr["mass_est_kg"][mv] - tr["mass_kg"][mv])
    assert np.all(err <= 3.0 * tr["mass_est_std_kg"][mv]), float(np.max(err / tr["mass_est_std_kg"][mv]))


@pytest.mark.parametrize("mass_kg", [3000.0, 32_000.0])
def test_a_truck_outside_the_calibrated_mass_range_is_not_shown_at_its_bound(mass_kg):
    """MEST_MassMin_kg … MEST_MassMax_kg (4–30 t) bound the estimate. A truck outside them was shown at
    the bound as known (32 t published at 30,000 kg, 6.25 % off at z 5.3 on stop-and-go); now a mass
    beyond the range by more than its 2σ is not known, nor the gradient with it, and the run says why."""
    cal = default_calibration().estimator
    assert not (cal.mass_min_kg <= mass_kg <= cal.mass_max_kg)
    for scn in ("stop-and-go", "estimator-hill"):
        r = simulate(scn, mass_kg=mass_kg, seed=0)
        tr = r.trace
        mv = tr["mass_est_valid"] > 0
        assert mv.mean() <= 0.02, (scn, mv.mean())
        z = np.abs(tr["mass_est_kg"][mv] - mass_kg) / tr["mass_est_std_kg"][mv]
        assert np.all(z <= 3.0), (scn, z.max())
        gv = tr["grade_sin_est_valid"] > 0
        assert np.all(np.abs(tr["grade_sin_est"] - tr["grade_sin"])[gv] <= 0.015)
        codes = [w["code"] for w in r.summary["warnings"]]
        assert "mass_outside_the_estimators_range" in codes
    # inside the range: estimated and published as before, no warning
    r = simulate("stop-and-go", mass_kg=27_000.0, seed=0)
    assert (r.trace["mass_est_valid"] > 0).mean() > 0.7
    assert "mass_outside_the_estimators_range" not in [w["code"] for w in r.summary["warnings"]]
