"""Mass and gradient estimators against the plant truth in the trace (issue 3)."""

import numpy as np
import pytest

from backend.sim import simulate
from backend.sim.estimation_metrics import mass_convergence_index
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import default_calibration, from_dataset
from backend.tcu.defaults import paper_default_dataset
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.estimators import E_MASS, EST_STATE_SIZE, estimator_init, estimator_step
from backend.tcu.measurement import TcuMeasurement, measurement_log, measurements_from_trace


def _mass_err(tr):
    return (tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_kg"]


@pytest.mark.parametrize(
    "scenario, mass", [("estimator-hill", 6800.0), ("estimator-flat", 22000.0), ("estimator-hill", 18000.0)]
)
def test_noise_off_mass_converges_well_under_one_percent(scenario, mass):
    tr = simulate(scenario, mass_kg=mass, noise=False).trace
    err = _mass_err(tr)
    assert np.all(np.abs(err[tr["t_s"] >= 6.0]) < 0.005)
    i0 = mass_convergence_index(tr["mass_est_kg"], tr["mass_kg"], tol=0.01)
    assert i0 is not None and i0 * 0.01 < 6.0
    # with the right mass the model-based gradient follows the true one closely
    g_err = tr["grade_sin_est_model"] - tr["grade_sin"]
    assert np.max(np.abs(g_err[tr["t_s"] >= 6.0])) < 0.010


def test_estimate_log_runs_the_same_code_as_the_kernel():
    tr = simulate("estimator-hill", mass_kg=9000.0, seed=3).trace
    out = estimate_log(measurements_from_trace(tr))
    for col in ("mass_est_kg", "grade_sin_est_table", "grade_sin_est_model", "grade_sin_est"):
        np.testing.assert_array_equal(out[col], tr[col])


def test_estimator_sees_only_measurements():
    """Identical measurement records give identical estimates whatever the plant's truth was."""
    cal = default_calibration()
    tr = simulate("estimator-flat", mass_kg=14000.0, seed=2).trace
    log = measurements_from_trace(tr)
    state = np.zeros(EST_STATE_SIZE)
    estimator_init(state, cal.estimator, cal.vehicle)
    for k in range(len(log)):
        estimator_step(state, cal.estimator, cal.vehicle, log.record(k), 0.01)
    assert state[E_MASS] == tr["mass_est_kg"][-1]
    assert isinstance(log.record(0), TcuMeasurement)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_light_truck_mass_within_two_percent_after_convergence(seed):
    tr = simulate("estimator-hill", mass_kg=6800.0, seed=seed).trace
    i0 = mass_convergence_index(tr["mass_est_kg"], tr["mass_kg"])
    assert i0 is not None and i0 * 0.01 <= 4.5
    assert abs(_mass_err(tr)[-1]) < 0.02


def test_table_method_within_paper_band_on_the_estimator_hill():
    tr = simulate("estimator-hill", mass_kg=14400.0, seed=0).trace
    sel = tr["t_s"] >= 6.0
    err = tr["grade_sin_est_table"][sel] - tr["grade_sin"][sel]
    assert np.max(np.abs(err)) < 0.015
    assert np.sqrt(np.mean(err**2)) < 0.006


def test_a_shift_does_not_disturb_the_mass_estimate():
    tr = simulate("estimator-hill", mass_kg=6800.0, seed=0).trace
    t = tr["t_s"]
    starts = np.nonzero((tr["shift_phase"][1:] != 0) & (tr["shift_phase"][:-1] == 0))[0] + 1
    assert starts.size >= 1
    for k in starts:
        if t[k] < 4.0 or k + 150 >= t.size:
            continue
        before = tr["mass_est_kg"][k - 5]
        after = tr["mass_est_kg"][k + 150]  # 1.5 s later, after the torque interruption
        assert abs(after - before) / tr["mass_kg"][k] < 0.005
        assert abs(after - tr["mass_kg"][k]) / tr["mass_kg"][k] < 0.025


def test_a_braking_phase_does_not_disturb_the_mass_estimate():
    scn = Scenario.custom(
        duration_s=40.0,
        mass_kg=12000.0,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        pedal_t_s=(0.0, 4.0, 15.0, 15.5, 19.0, 20.0),
        pedal_pct=(0.0, 40.0, 40.0, 0.0, 0.0, 50.0),
        brake_t_s=(0.0, 15.5, 16.0, 18.5, 19.0),
        brake_pct=(0.0, 0.0, 25.0, 25.0, 0.0),
    )
    tr = simulate(scn, seed=4).trace
    t = tr["t_s"]
    assert tr["brake_pct"].max() > 0 and tr["speed_kmh"][int(19.0 / 0.01)] > 1.0  # still rolling
    before = tr["mass_est_kg"][int(15.0 / 0.01)]
    after = tr["mass_est_kg"][-1]
    assert abs(before - 12000.0) / 12000.0 < 0.04  # accuracy of this launch; the point is below
    assert abs(after - before) / 12000.0 < 0.01
    # and the gradient goes on through the braking (brake-pressure signal) instead of reading the
    # brake as a hill; what is published there is right
    sel = (t >= 15.5) & (t <= 20.0)
    pub = sel & (tr["grade_sin_est_valid"] > 0)
    assert pub.sum() > 0.5 * sel.sum()
    assert np.max(np.abs(tr["grade_sin_est_model"][pub])) < 0.015


def test_mismatched_plant_errors_stay_bounded():
    from backend.truck.vehicle import PAPER_VEHICLE

    veh = PAPER_VEHICLE._replace(
        roll_coeff=PAPER_VEHICLE.roll_coeff * 1.2, driveline_eff=PAPER_VEHICLE.driveline_eff - 0.02
    )
    tr = simulate("estimator-hill", mass_kg=10000.0, seed=2, vehicle=veh).trace
    assert abs(_mass_err(tr)[-1]) < 0.06  # the force is 2.2 % too high for the TCU: the mass follows
    sel = tr["t_s"] >= 8.0
    assert np.sqrt(np.mean((tr["grade_sin_est_model"][sel] - tr["grade_sin"][sel]) ** 2)) < 0.01


def test_grade_source_selects_the_gradient_the_tcu_uses():
    ds = paper_default_dataset()
    ds.parameters["GEST_Source"] = ds.parameters["GEST_Source"].model_copy(update={"values": 0.0})
    tr = simulate("estimator-hill", mass_kg=9000.0, calibration=ds).trace
    np.testing.assert_array_equal(tr["grade_sin_est"], tr["grade_sin_est_table"])
    tr1 = simulate("estimator-hill", mass_kg=9000.0).trace
    np.testing.assert_array_equal(tr1["grade_sin_est"], tr1["grade_sin_est_model"])


def test_summary_has_the_estimation_metrics():
    m = simulate("estimator-hill", mass_kg=6800.0, seed=1).summary["metrics"]
    for key in (
        "mass_convergence_time_s",
        "mass_error_max_kg",
        "mass_error_max_pct",
        "mass_error_final_kg",
        "mass_error_final_pct",
        "grade_error_model_max_sin",
        "grade_error_model_rms_sin",
        "grade_error_table_max_sin",
        "grade_error_table_rms_sin",
    ):
        assert key in m
    assert m["mass_error_max_pct"] <= 2.0
    assert abs(m["mass_error_final_kg"]) <= 0.02 * 6800.0


def test_bad_tables_are_rejected_naming_the_parameter():
    ds = paper_default_dataset()
    p = ds.parameters["GEST_GradeTable_sin"]
    ds.parameters["GEST_GradeTable_sin"] = p.model_copy(update={"x": [0.0, 0.0] + p.x[2:]})
    with pytest.raises(ValueError, match="GEST_GradeTable_sin"):
        from_dataset(ds)
    ds = paper_default_dataset()
    p = ds.parameters["GEST_DaccComp_mps2"]
    ds.parameters["GEST_DaccComp_mps2"] = p.model_copy(update={"values": p.values[:-1]})
    with pytest.raises(ValueError, match="GEST_DaccComp_mps2"):
        from_dataset(ds)


def test_measurement_log_validation_names_the_field():
    with pytest.raises(ValueError, match="gear"):
        measurement_log([1.0, 2.0], [0.0, 0.0], [1, 4], [0, 0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="torque_nm"):
        measurement_log([1.0, 2.0], [0.0], [1, 1], [0, 0], [0.0, 0.0], [0.0, 0.0])


def test_published_model_gradient_is_within_0_010_from_the_first_published_sample():
    """Whatever the estimator publishes (grade_sin_est_valid = 1) is within 0.010 sin α of the truth;
    before that the trace says "not yet known" (NaN), never a number."""
    for mass in (6800.0, 10000.0, 14400.0):
        r = simulate("estimator-hill", mass_kg=mass, seed=7)
        m, tr = r.metrics, r.trace
        assert m["mass_valid_from_s"] is not None and m["mass_valid_from_s"] < 4.0
        assert m["grade_error_published_max_sin"] <= 0.010, (mass, m)
        assert abs(m["mass_error_final_pct"]) < 1.5
        unknown = tr["grade_sin_est_valid"] == 0
        assert np.all(np.isnan(tr["grade_sin_est"][unknown])) and np.all(np.isfinite(tr["grade_sin_est"][~unknown]))
        assert np.all(np.isnan(tr["mass_est_kg"][tr["mass_est_valid"] == 0]))


@pytest.mark.parametrize("mass", [8000.0, 12000.0, 20000.0])
def test_model_gradient_within_0_010_from_mass_convergence_on_masses_the_paper_does_not_have(mass):
    """Issue 3's goal counted from the mass convergence time (±2 %), on masses and seeds not tuned for."""
    for seed in (21, 22):
        m = simulate("estimator-hill", mass_kg=mass, seed=seed).metrics
        # 3.0 s before the shaft-speed sensors; the shift decided on the output shaft's 10 ms window comes a
        # step later, and with it the convergence (12 t seed 21: 3.01 s)
        assert m["mass_convergence_time_s"] is not None and m["mass_convergence_time_s"] <= 3.05, (seed, m)
        assert m["grade_error_model_max_sin"] <= 0.010, (seed, m)
        assert m["grade_error_model_rms_sin"] <= 0.005, (seed, m)


def test_hill_start_mass_and_gradient_are_published_together():
    """Launching on a 5° hill: once the mass is published (and within 2 %), the model gradient is the
    hill's, not the flat road the estimator starts from."""
    s5, s10 = float(np.sin(np.radians(5))), float(np.sin(np.radians(10)))
    scn = Scenario.custom(
        duration_s=30.0,
        mass_kg=8000.0,
        grade_t_s=(0, 10, 20, 30),
        grade_sin=(s5, s5, s10, s10),
        pedal_t_s=(0.0, 1.0),
        pedal_pct=(0.0, 100.0),
    )
    for seed in (0, 1):
        r = simulate(scn, seed=seed)
        tr = r.trace
        published = int(np.argmax(tr["mass_est_valid"] > 0))
        assert tr["grade_sin_est_valid"][published] == 1 and np.all(tr["grade_sin_est_valid"][:published] == 0)
        assert abs(tr["grade_sin_est_model"][published] - s5) < 0.010
        assert r.metrics["mass_convergence_time_s"] <= 3.5  # 3.2 s with the rotating masses (δ) in 1st gear
        assert r.metrics["grade_error_model_max_sin"] <= 0.010


def test_light_truck_mass_is_published_precise_enough_for_the_gradient():
    """A mass error δ tilts the model gradient by δ·a/g: at a light truck's 4–9 m/s² launch the mass is
    published only once its share in the gradient (1σ) is within MEST_OutputGradeStd_sin, where the old
    4 % output threshold let 2 % through at any acceleration."""
    errs = []
    for seed in range(4):
        tr = simulate("estimator-hill", mass_kg=10000.0, seed=seed).trace
        published = int(np.argmax(tr["mass_est_valid"] > 0))
        errs.append(abs(_mass_err(tr)[published]))
        # what the mass error makes of the gradient, from publication on, while the truck accelerates
        model = tr["grade_sin_est_model"][published:]
        assert np.nanmax(np.abs(model - tr["grade_sin"][published:])) <= 0.010
    assert max(errs) < 0.02, errs
    # the filter's own rule (launch fit off): without it the filter publishes earlier, at 4 %
    ds = paper_default_dataset()
    ds.parameters["MEST_LaunchFitStd"].values = 0.0
    later = []
    for seed in range(4):
        tr = simulate("estimator-hill", mass_kg=10000.0, seed=seed, calibration=ds).trace
        later.append(int(np.argmax(tr["mass_est_valid"] > 0)))
    ds.parameters["MEST_OutputGradeStd_sin"].values = 0.0  # off: publication at 4 % relative std
    early = []
    for seed in range(4):
        tr = simulate("estimator-hill", mass_kg=10000.0, seed=seed, calibration=ds).trace
        early.append(int(np.argmax(tr["mass_est_valid"] > 0)))
    assert all(a < b for a, b in zip(early, later, strict=True))


def test_speed_noise_is_learnt_from_the_innovations_and_keeps_the_gradient_under_twice_the_noise():
    """The TCU is calibrated for σ 0.05 km/h; with twice that on the sensor the estimator learns it
    (GEST_NoiseAdapt_s) instead of trusting every sample as much as its calibration says."""
    from backend.truck.sensors import DEFAULT_SENSORS

    for scale in (1.0, 2.0):
        tr = simulate("estimator-hill", mass_kg=14400.0, seed=3, sensors=DEFAULT_SENSORS.scaled(scale)).trace
        sig = estimate_log(measurements_from_trace(tr))
        learnt = float(np.median(sig["speed_noise_est_kmh"][tr["t_s"] > 5.0]))
        assert learnt == pytest.approx(0.05 * scale, rel=0.1)
    ds = paper_default_dataset()
    ds.parameters["GEST_NoiseAdapt_s"].values = 0.0  # off: the calibrated noise is taken as given
    worse, better = [], []
    for mass in (6800.0, 10000.0, 14400.0):
        for seed in (0, 1):
            kw = {"mass_kg": mass, "seed": seed, "sensors": DEFAULT_SENSORS.scaled(2.0)}
            better.append(simulate("estimator-hill", **kw).metrics["grade_error_published_max_sin"])
            worse.append(simulate("estimator-hill", calibration=ds, **kw).metrics["grade_error_published_max_sin"])
    # with the noise learnt, what is published is within 0.010 (at 6.8 t the mass, which must be known to
    # about 1 % for a light truck's launch, may stay unpublished: nothing wrong is shown); without, it is not
    published = [b for b in better if b is not None]
    assert len(published) >= 4 and max(published) <= 0.010 < max(w for w in worse if w is not None), (better, worse)
