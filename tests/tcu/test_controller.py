"""The TCU as one controller (``backend.tcu.controller``): run alone on made-up signals, replayed on a run's
recorded signals, and the loop's boundary (the plant reads no TCU calibration)."""

from __future__ import annotations

import ast
import inspect
import textwrap

import numpy as np
import pytest

from backend.sim import kernel, simulate
from backend.tcu.calibration import default_calibration
from backend.tcu.controller import (
    N_PUBLISHED,
    P_MASS,
    P_UP,
    REPLAY_COLUMNS,
    TCU_STATE_SIZE,
    replay,
    tcu_init,
    tcu_step,
)
from backend.tcu.measurement import TcuSignals, signal_log, signals_from_trace
from backend.tcu.schedule import shift_points_kmh
from backend.tcu.shift_execution import DISENGAGE, ENGAGE, IN_GEAR, SYNC, TORQUE_DOWN, TORQUE_UP
from backend.truck.motor import RPM_PER_RADPS

DT_S = 0.01
CAL = default_calibration()


def _output_rpm(v_mps: float) -> float:
    veh = CAL.vehicle
    return v_mps * veh.final_drive / veh.wheel_radius_m * RPM_PER_RADPS


def _input_rpm(gear: int, v_mps: float) -> float:
    """The input shaft's speed in ``gear`` (the synchronous speed)."""
    return _output_rpm(v_mps) * CAL.vehicle.gear_ratios[gear - 1]


def _drive_alone(speeds_kmh, pedal_pct=50.0, motor_follows=True):
    """The controller alone: a speed ramp fed to it step by step, the motor speed following whatever gear
    it engages (a perfect synchronisation when ``motor_follows``), no plant."""
    state = np.zeros(TCU_STATE_SIZE)
    tcu_init(state, CAL, DT_S)
    pub = np.empty(N_PUBLISHED)
    cmds, ups = [], []
    gear = 1
    for v_kmh in speeds_kmh:
        v = v_kmh / 3.6
        n_in = _input_rpm(cmds[-1].target_gear if cmds and motor_follows else gear, v)
        sig = TcuSignals(v_kmh, 500.0, pedal_pct, 0.0, 0.0, n_in, _output_rpm(v))
        cmd = tcu_step(state, CAL, False, sig, DT_S, pub)
        gear = cmd.gear
        cmds.append(cmd)
        ups.append(pub[P_UP])
    return cmds, np.asarray(ups)


def test_the_controller_shifts_up_at_the_schedules_point_without_the_plant():
    up12 = shift_points_kmh(CAL.schedule, 50.0)[0]
    speeds = np.linspace(5.0, up12 + 8.0, 1500)  # 15 s of steady acceleration through the 1->2 point
    cmds, ups = _drive_alone(speeds)
    started = [k for k, c in enumerate(cmds) if c.shift_started]
    assert len(started) == 1, started
    k0 = started[0]
    # the speed filter lags the ramp: the shift starts after the measured speed passed the point, not before
    assert speeds[k0] > up12
    assert speeds[k0] - up12 < 2.0
    assert np.all(ups[:k0] == pytest.approx(up12))
    phases = [c.shift_phase for c in cmds[k0:]]
    # the shift runs through its phases in order: torque down, disengage, (select), sync, engage, torque up
    seen = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seen[:2] == [TORQUE_DOWN, DISENGAGE] and seen[-3:] == [ENGAGE, TORQUE_UP, IN_GEAR] and SYNC in seen
    # no torque reaches the wheels from the end of the ramp-down to the start of the ramp-up
    neutral = [c.torque_factor for c in cmds[k0:] if c.shift_phase in (DISENGAGE, SYNC, ENGAGE)]
    assert neutral and max(neutral) == 0.0
    assert cmds[-1].gear == 2 and cmds[-1].torque_factor == 1.0 and cmds[-1].target_gear == 2
    # the synchronisation asks for the target gear's synchronous speed (from the output shaft's), at the
    # calibrated rate
    k_sync = next(k for k, c in enumerate(cmds) if c.shift_phase == SYNC)
    sync = cmds[k_sync]
    assert sync.sync_rate_radps2 == pytest.approx(CAL.amt.sync_rate_rpmps / RPM_PER_RADPS)
    assert sync.sync_speed_radps * RPM_PER_RADPS == pytest.approx(_input_rpm(2, speeds[k_sync] / 3.6))


def test_without_synchronisation_the_dog_clutch_never_meshes():
    """The AMT waits in SYNC while the motor speed it reads stays off the target gear's synchronous speed."""
    up12 = shift_points_kmh(CAL.schedule, 50.0)[0]
    speeds = np.linspace(5.0, up12 + 8.0, 1500)
    cmds, _ = _drive_alone(speeds, motor_follows=False)
    k0 = next(k for k, c in enumerate(cmds) if c.shift_started)
    assert all(c.gear == 1 for c in cmds)
    assert cmds[-1].shift_phase == SYNC and cmds[-1].target_gear == 2
    assert len(cmds) - k0 > 300  # still waiting seconds later


def test_the_overspeed_hold_brakes_above_the_hold_speed():
    ovs = CAL.overspeed
    rpm_per_kmh_3 = CAL.vehicle.gear_ratios[2] * CAL.vehicle.final_drive / CAL.vehicle.wheel_radius_m / 3.6
    v_hold_kmh = ovs.hold_rpm / (rpm_per_kmh_3 * RPM_PER_RADPS)
    state = np.zeros(TCU_STATE_SIZE)
    tcu_init(state, CAL, DT_S)
    pub = np.empty(N_PUBLISHED)
    holds = []
    for v_kmh in np.concatenate([np.linspace(10, v_hold_kmh + 6, 6000), np.full(300, v_hold_kmh + 6)]):
        v = v_kmh / 3.6
        sig = TcuSignals(v_kmh, 0.0, 0.0, 0.0, 0.0, _input_rpm(3, v), _output_rpm(v))
        cmd = tcu_step(state, CAL, False, sig, DT_S, pub)
        holds.append(cmd.hold_force_n)
    assert holds[0] == 0.0
    assert holds[-1] > 0.0


def test_replay_makes_the_runs_decisions_again_shift_logic_included():
    """On a run's recorded signals, the controller alone gives the run's gears, phases, shift points, offset
    and estimates, step for step."""
    for scenario, strategy in (("hill-10deg", "adaptive"), ("stop-and-go", "baseline")):
        res = simulate(scenario, strategy=strategy, seed=1)
        tr = res.trace
        out = replay(signals_from_trace(tr), strategy=strategy)
        assert set(out) == set(REPLAY_COLUMNS)
        np.testing.assert_array_equal(out["gear"], tr["gear"].astype(int))
        np.testing.assert_array_equal(out["target_gear"], tr["target_gear"].astype(int))
        np.testing.assert_array_equal(out["shift_phase"], tr["shift_phase"].astype(int))
        for mine, theirs in (
            ("mass_kg", "mass_est_kg"),
            ("grade_sin", "grade_sin_est"),
            ("offset_kmh", "shift_offset_kmh"),
            ("upshift_point_kmh", "upshift_point_kmh"),
            ("mass_std_kg", "mass_est_std_kg"),
        ):
            np.testing.assert_array_equal(out[mine], tr[theirs], err_msg=f"{scenario}: {mine}")
        assert len(res.summary["shifts"]) >= 2


def test_replay_with_another_calibration_decides_otherwise():
    """Open loop: the same signals, a later 1->2 point, a later shift (the signals do not follow)."""
    from backend.tcu.defaults import paper_default_dataset

    tr = simulate("hill-10deg", strategy="baseline", seed=0).trace
    ds = paper_default_dataset()
    p = ds.parameters["SHFT_Up12_kmh"]
    later = ds.model_copy(deep=True)
    later.parameters["SHFT_Up12_kmh"] = p.model_copy(update={"values": [v + 5.0 for v in p.values]})
    base = replay(signals_from_trace(tr))
    moved = replay(signals_from_trace(tr), later)
    first = [int(np.argmax(o["target_gear"] == 2)) for o in (base, moved)]
    assert first[1] > first[0]


def test_signal_log_names_the_bad_field():
    with pytest.raises(ValueError, match="input_speed_rpm"):
        signal_log([1.0, 2.0], [0, 0], [0, 0], [0, 0], [0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="output_speed_rpm: sample 1"):
        signal_log([1.0, 2.0], [0, 0], [0, 0], [0, 0], [0.0, 0.0], [0.0, np.nan])
    with pytest.raises(ValueError, match="strategy"):
        replay(signal_log([1.0], [0], [0], [0], [0.0], [0.0]), strategy="fast")


def test_the_plant_reads_no_tcu_calibration_and_calls_the_controller():
    """In the loop, the calibration is read only as its ``powertrain`` (the drive's data) and handed whole to
    the controller; the kernel imports from ``backend.tcu`` only the controller, its signal type and the
    shift phases."""
    src = textwrap.dedent(inspect.getsource(kernel._loop.py_func))
    tree = ast.parse(src)
    reads = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and getattr(n.value, "id", None) == "cal"}
    assert reads == {"powertrain"}, reads
    calls = {
        n.func.id
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
        and isinstance(n.func, ast.Name)
        and any(getattr(a, "id", None) == "cal" for a in n.args)
    }
    assert calls == {"tcu_init", "tcu_step"}, calls
    mod = ast.parse(inspect.getsource(kernel))
    tcu_modules = {
        n.module for n in ast.walk(mod) if isinstance(n, ast.ImportFrom) and (n.module or "").startswith("backend.tcu")
    }
    assert tcu_modules == {"backend.tcu.controller", "backend.tcu.measurement", "backend.tcu.shift_execution"}


def test_the_published_mass_is_unknown_at_the_start():
    state = np.zeros(TCU_STATE_SIZE)
    tcu_init(state, CAL, DT_S)
    pub = np.empty(N_PUBLISHED)
    tcu_step(state, CAL, True, TcuSignals(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.nan), DT_S, pub)
    assert np.isnan(pub[P_MASS])
