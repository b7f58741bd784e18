"""The signals a real AMT controller reads (issue 30, item 1 and 2): input- and output-shaft speeds from tone
wheels, a longitudinal accelerometer in the TCU's housing, and the TCU reading only those, never the plant."""

from __future__ import annotations

import ast
import inspect
import textwrap

import numpy as np
import pytest

from backend.sim import kernel, simulate
from backend.tcu.calibration import default_calibration
from backend.truck.motor import RPM_PER_RADPS
from backend.truck.sensors import (
    DEFAULT_SENSORS,
    NOISE_CHANNELS,
    accel_reading_mps2,
    noise_samples,
    shaft_speed_reading_rpm,
)
from backend.truck.vehicle import G_MPS2, PAPER_VEHICLE

RNG = np.random.default_rng(7)


def test_a_shaft_speed_reads_in_steps_of_its_resolution_with_its_noise():
    p = DEFAULT_SENSORS
    z = RNG.standard_normal(20_000)
    r = np.array([shaft_speed_reading_rpm(p, 1000.0, zi) for zi in z])
    assert np.allclose(r / 0.125, np.round(r / 0.125))  # J1939 ETC1: 0.125 rpm/bit
    sd = np.hypot(p.shaft_speed_noise_rpm, p.shaft_speed_noise_rel * 1000.0)
    assert np.std(r) == pytest.approx(np.sqrt(sd**2 + 0.125**2 / 12), rel=0.05)
    assert np.mean(r) == pytest.approx(1000.0, abs=0.02)
    # the direction (two Hall elements) or a magnitude, and nothing below the tone wheel's lowest speed
    assert shaft_speed_reading_rpm(p, -1000.0, 0.0) == -1000.0
    assert shaft_speed_reading_rpm(p._replace(shaft_speed_signed=False), -1000.0, 0.0) == 1000.0
    assert shaft_speed_reading_rpm(p, p.shaft_speed_min_rpm * 0.99, 3.0) == 0.0
    assert shaft_speed_reading_rpm(p, p.shaft_speed_min_rpm * 1.5, 0.0) > 0.0


def test_the_accelerometer_reads_specific_force_with_bias_mounting_angle_and_speed_dependent_noise():
    p = DEFAULT_SENSORS._replace(accel_mount_deg=1.0, accel_resolution_mps2=0.0)
    sin_a = 0.1
    alpha = np.arcsin(sin_a)
    th = np.deg2rad(1.0)
    want = 0.4 * np.cos(th) + G_MPS2 * np.sin(alpha + th) + 0.03
    assert accel_reading_mps2(p, 0.4, sin_a, 0.0, 0.03, 0.0) == pytest.approx(want, abs=1e-12)
    z = RNG.standard_normal(20_000)
    sd0 = np.std([accel_reading_mps2(p, 0.0, 0.0, 0.0, 0.0, zi) for zi in z])
    sd20 = np.std([accel_reading_mps2(p, 0.0, 0.0, 20.0, 0.0, zi) for zi in z])
    assert sd0 == pytest.approx(p.accel_noise_mps2, rel=0.03)
    assert sd20 == pytest.approx(p.accel_noise_mps2 + 20.0 * p.accel_vibration_mps2_per_mps, rel=0.03)
    assert np.isnan(accel_reading_mps2(p._replace(accel_on=False), 0.4, sin_a, 0.0, 0.03, 0.0))


def test_in_a_run_the_readings_follow_the_plant_over_their_window():
    """Ideal sensors (noise off) read the mean of the plant's shaft speed over the last 10 ms window (its
    ends: this step's start and the last one's); the accelerometer the last step's acceleration plus g·sin α."""
    tr = simulate("hill-10deg", strategy="baseline", noise=False).trace
    veh = PAPER_VEHICLE
    out_true = tr["speed_kmh"] / 3.6 * veh.final_drive / veh.wheel_radius_m * RPM_PER_RADPS
    k = np.arange(1, tr["t_s"].size)
    window = 0.5 * (out_true[k] + out_true[k - 1])
    moving = np.abs(window) >= DEFAULT_SENSORS.shaft_speed_min_rpm
    np.testing.assert_allclose(tr["output_speed_meas_rpm"][k][moving], window[moving], atol=1e-9)
    assert np.all(tr["output_speed_meas_rpm"][k][~moving] == 0.0)
    a = tr["accel_meas_mps2"][k]
    want = tr["accel_mps2"][k - 1] + G_MPS2 * tr["grade_sin"][k]
    np.testing.assert_allclose(a, want, atol=1e-9)
    # noise on: the mounting angle and the bias show as an offset, the noise as a spread
    trn = simulate("hill-10deg", strategy="baseline", seed=4).trace
    resid = trn["accel_meas_mps2"][k] - (trn["accel_mps2"][k - 1] + G_MPS2 * trn["grade_sin"][k])
    offset = DEFAULT_SENSORS.accel_bias_mps2 + G_MPS2 * np.sin(np.deg2rad(DEFAULT_SENSORS.accel_mount_deg))
    assert np.median(resid) == pytest.approx(offset, abs=0.01)


def test_a_truck_without_an_accelerometer_records_none():
    tr = simulate("hill-10deg", sensors=DEFAULT_SENSORS._replace(accel_on=False)).trace
    assert np.all(np.isnan(tr["accel_meas_mps2"]))


def test_the_synchronisation_waits_for_the_measured_speed():
    """The AMT meshes when the *measured* input speed matches the target from the *measured* output speed: with
    noisy tone wheels (σ 60 rpm, beyond the 30 rpm tolerance) it waits longer and meshes with more true error."""

    def sync_steps(sens):
        tr = simulate("throttle-ramp", strategy="baseline", seed=1, sensors=sens).trace
        return int(np.sum(tr["shift_phase"] == 4))

    quiet = sync_steps(DEFAULT_SENSORS)
    noisy = sync_steps(DEFAULT_SENSORS._replace(shaft_speed_noise_rpm=60.0))
    assert noisy > quiet


def test_the_tcu_is_handed_measured_signals_only():
    """In the loop, the TCU's signals are built from the sensor readings alone: each argument of TcuSignals is
    a name assigned from a sensor reading, the driver or the pedal profiles, never the plant's state."""
    src = textwrap.dedent(inspect.getsource(kernel._loop.py_func))
    tree = ast.parse(src)
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "TcuSignals")
    names = [a.id for a in call.args]
    assert names == ["v_meas", "torque_meas", "ped", "brk", "press", "n_in_meas", "n_out_meas", "accel_meas"]
    plant_state = {"v", "x", "motor_w", "motor_torque", "acc", "acc_prev", "sin_a", "m", "theta", "soc"}
    sources: dict[str, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            targets = [t for t in node.targets if isinstance(t, ast.Name)]
            targets += [e for t in node.targets if isinstance(t, ast.Tuple) for e in t.elts if isinstance(e, ast.Name)]
            for t in targets:
                if t.id in names:
                    sources.setdefault(t.id, set()).add(ast.unparse(node.value))
    for name, exprs in sources.items():
        for e in exprs:
            direct = {n.id for n in ast.walk(ast.parse(e)) if isinstance(n, ast.Name)} & plant_state
            # a reading may take the plant's state only inside a sensor function or _quantize
            if direct:
                assert any(f in e for f in ("quantize(", "shaft_speed_reading_rpm(", "accel_reading_mps2(", "max(")), (
                    name,
                    e,
                )


def test_noise_rows_of_earlier_releases_are_kept():
    n = noise_samples(3, 500)
    assert n.shape == (NOISE_CHANNELS, 500)
    old = np.random.default_rng(3).standard_normal((3, 500))
    np.testing.assert_array_equal(n[:3], old)


def test_the_tcu_reads_the_shaft_speeds_not_the_truth():
    """Signals from the trace alone (no plant column) replay the run: the TCU's gears, phases and estimates."""
    from backend.tcu.controller import replay
    from backend.tcu.measurement import signals_from_trace

    tr = simulate("throttle-ramp", strategy="adaptive", seed=2).trace
    out = replay(signals_from_trace(tr), default_calibration(), strategy="adaptive")
    np.testing.assert_array_equal(out["shift_phase"], tr["shift_phase"].astype(int))
    np.testing.assert_array_equal(out["mass_kg"], tr["mass_est_kg"])


def test_the_torque_signal_carries_its_gain_error():
    """A gain error of the inverter's torque estimate scales the signal (delay and noise aside)."""
    ideal = DEFAULT_SENSORS.ideal()
    a = simulate("hill-10deg", noise=False, sensors=ideal).trace
    b = simulate("hill-10deg", noise=False, sensors=ideal._replace(torque_gain_error=0.04)).trace
    held = (a["torque_meas_nm"] > 100.0) & (a["t_s"] < 12.0)  # before the first shift both drive alike
    np.testing.assert_allclose(b["torque_meas_nm"][held], 1.04 * a["torque_meas_nm"][held], rtol=1e-9)
