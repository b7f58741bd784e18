"""The TCU as one controller: its whole 10 ms step, compiled, with one entry point.

:func:`tcu_step` takes what the TCU reads (:class:`~backend.tcu.measurement.TcuSignals`) and returns what it
commands (:class:`TcuCommand`).  In one step, in this order:

1. the estimators (mass and road gradient) on the measurement record, with the gear and shift phase the
   TCU itself knows (``backend.tcu.estimator_step.estimator_step``);
2. the economic shift points at the pedal (``schedule.shift_points_kmh``) and, with the adaptive strategy,
   the fuzzy offset from the estimates (``adaptive.offset_step`` / ``apply_offset``);
3. the speed filter, the minimum time in gear, the schedule's decision (``schedule.decide_gear``) and the
   overspeed guard (``schedule.guard_gear``); a new target starts a shift;
4. the overspeed hold's braking request (``schedule.hold_force_n``);
5. the AMT's shift state machine (``shift_execution.amt_step``): the torque interruption, the valves, the
   synchronisation request and the engagement.

What the TCU publishes for the trace and the network (estimates, their 1σ, the shift points, the offset,
the fuzzy levels) goes into the array ``published`` (slots ``P_*``).

The state of the TCU is one float64 array (:data:`TCU_STATE_SIZE`, :func:`tcu_init` first): the AMT, the
estimators, the adaptive offset and the controller's own scalars, each in its slice.  The simulator's loop
(``backend.sim.kernel``) calls :func:`tcu_step` once per step with the sensors' readings and acts on the
command; :func:`replay` runs the same step on recorded signals, without the plant.

The controller reads the calibration's TCU parts only (``schedule``, ``amt``, ``vehicle``, ``estimator``,
``adaptive``, ``overspeed``), never ``powertrain`` (the drive's data, which the plant runs on).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.adaptive import ADP_STATE_SIZE, adaptive_init, apply_offset, level, offset_step
from backend.tcu.estimators import (
    E_ACC,
    E_FNET,
    E_GRADE,
    E_GRADE_MODEL,
    E_GRADE_STD,
    E_GRADE_TABLE,
    E_GRADE_VALID,
    E_MASS,
    E_MASS_CONVERGED,
    E_MASS_VALID,
    EST_STATE_SIZE,
    estimator_init,
    estimator_step,
    mass_published_rel_std,
    refutations,
    rotating_mass_kg,
)
from backend.tcu.measurement import SignalLog, TcuMeasurement, TcuSignals
from backend.tcu.schedule import decide_gear, guard_gear, hold_force_n, shift_points_kmh
from backend.tcu.shift_execution import (
    A_FROM,
    A_PHASE,
    A_PUSH,
    A_SEL,
    A_TO,
    AMT_STATE_SIZE,
    IN_GEAR,
    amt_init,
    amt_start_shift,
    amt_step,
    phase_in_neutral,
)
from backend.truck.motor import RPM_PER_RADPS

REFUTED_BY_TEST, REFUTED_BY_ROAD = 1, 2
"""``P_REFUTED_BY``: at the step a test refuted the published mass, which (a shift's or launch's test, the
road test), else 0."""

# ---- the state layout: one slice per component, then the controller's own values ----
O_AMT = 0
O_EST = O_AMT + AMT_STATE_SIZE
O_ADP = O_EST + EST_STATE_SIZE
O_OWN = O_ADP + ADP_STATE_SIZE
S_SPEED_F, S_T_IN_GEAR, S_N_TEST, S_N_ROAD = O_OWN, O_OWN + 1, O_OWN + 2, O_OWN + 3
S_TOP_KMH = O_OWN + 4  # 3 values: each gear's top speed at the motor's maximum, km/h (nominal ratios)
S_RPM_PER_KMH = S_TOP_KMH + 3  # 3 values: motor speed per km/h in each gear, rpm/(km/h)
S_K_SPEED = S_RPM_PER_KMH + 3  # the speed filter's gain per step
S_SYNC_RATE = S_K_SPEED + 1  # the synchronisation's slew rate, rad/s²
TCU_STATE_SIZE = S_SYNC_RATE + 1

PUBLISHED = (
    "mass_kg",
    "mass_valid",
    "mass_std_kg",
    "mass_converged",
    "mass_refuted_by",
    "grade_sin",
    "grade_valid",
    "grade_std_sin",
    "grade_table_sin",
    "grade_model_sin",
    "mass_level",
    "grade_level",
    "offset_kmh",
    "upshift_point_kmh",
    "downshift_point_kmh",
)
"""What the TCU publishes each step, in the slots ``P_*`` of the ``published`` array: the mass (kg, NaN
while not known) and its 1σ, whether the filter converged, which test refuted it this step; the gradient
(sin α; its band 1σ NaN while not known), the table's and the model's; the fuzzy levels of mass and gradient;
the applied offset; the up- and downshift points of the engaged gear (NaN where there is none), km/h."""
(
    P_MASS,
    P_MASS_VALID,
    P_MASS_STD,
    P_MASS_CONVERGED,
    P_REFUTED_BY,
    P_GRADE,
    P_GRADE_VALID,
    P_GRADE_STD,
    P_GRADE_TABLE,
    P_GRADE_MODEL,
    P_MASS_LEVEL,
    P_GRADE_LEVEL,
    P_OFFSET,
    P_UP,
    P_DN,
) = range(len(PUBLISHED))
N_PUBLISHED = len(PUBLISHED)


class TcuCommand(NamedTuple):
    """What the TCU commands in one step.

    Attributes
    ----------
    gear : int
        The gear engaged after this step (the dog clutch that meshes), 1..3: the plant's ratio.
    target_gear : int
        The gear the TCU is shifting to (the engaged one when not shifting).
    shift_started : bool
        A shift was started this step.
    shift_phase : int
        The shift phase this step executes (``shift_execution``: 0 in gear .. 6 torque up); 2..4 leave the
        gearbox in neutral.
    torque_factor : float
        The share of the driver's torque the motor may deliver (the shift's torque ramp), 0..1.
    sync_speed_radps : float
        The motor speed the synchronisation steers to (the target gear's synchronous speed), rad/s.
    sync_rate_radps2 : float
        The largest motor speed slew rate the synchronisation asks for, rad/s².
    hold_force_n : float
        The braking force of the overspeed hold, N (≥ 0).
    valve_push_ma, valve_select_ma : float
        Solenoid currents, mA.
    lever_push_mm, lever_select_mm : float
        Shift lever positions the actuator moved to, mm.
    """

    gear: int
    target_gear: int
    shift_started: bool
    shift_phase: int
    torque_factor: float
    sync_speed_radps: float
    sync_rate_radps2: float
    hold_force_n: float
    valve_push_ma: float
    valve_select_ma: float
    lever_push_mm: float
    lever_select_mm: float


# ``_nrt=False`` like the loop that calls them (``backend.sim.kernel``): compiled with numba's runtime, every
# call would raise and lower the reference count of each array inside the calibration, atomically (it made
# the whole loop 1.6-1.8 times slower); without it they allocate nothing (numba refuses to compile them if
# they do)
@njit(cache=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # _nrt: private numba option
def tcu_init(state, cal, dt_s):
    """Reset the TCU for steps of ``dt_s`` (s): 1st gear engaged, estimators and offset at their start, the
    timers full."""
    state[:] = 0.0
    amt_init(state[O_AMT:O_EST], cal.amt, 1)
    estimator_init(state[O_EST:O_ADP], cal.estimator, cal.vehicle)
    adaptive_init(state[O_ADP:O_OWN], cal.adaptive)
    state[S_T_IN_GEAR] = cal.schedule.min_time_in_gear_s
    veh = cal.vehicle
    for g in range(3):
        state[S_TOP_KMH + g] = (
            veh.motor_max_speed_rpm / RPM_PER_RADPS * veh.wheel_radius_m / (veh.gear_ratios[g] * veh.final_drive) * 3.6
        )
        state[S_RPM_PER_KMH + g] = veh.gear_ratios[g] * veh.final_drive / veh.wheel_radius_m / 3.6 * RPM_PER_RADPS
    state[S_K_SPEED] = dt_s / (cal.schedule.speed_filter_s + dt_s)
    state[S_SYNC_RATE] = cal.amt.sync_rate_rpmps / RPM_PER_RADPS


# inlined into the loop: a call would pass the whole calibration, flattened into hundreds of arguments, every
# step (measured: 13-24 % of the loop's time)
@njit(cache=True, error_model="numpy", _nrt=False, inline="always")  # type: ignore[call-overload]  # _nrt: private
def tcu_step(state, cal, adaptive_on, sig, dt_s, published):
    """One 10 ms step of the TCU.

    Parameters
    ----------
    state : numpy.ndarray
        The TCU's state (``TCU_STATE_SIZE``; :func:`tcu_init` with the same ``dt_s`` first), updated in place.
    cal : TcuCalibration
        The calibration (its ``powertrain`` is not read).
    adaptive_on : bool
        The adaptive strategy: the fuzzy offset moves the shift points (else the economic schedule).
    sig : TcuSignals
        What the TCU reads this step.
    dt_s : float
        Step, s.
    published : numpy.ndarray
        ``N_PUBLISHED`` values, written: what the TCU publishes (slots ``P_*``, see :data:`PUBLISHED`).

    Returns
    -------
    TcuCommand
    """
    amt = state[O_AMT:O_EST]
    est = state[O_EST:O_ADP]
    adp = state[O_ADP:O_OWN]
    rpm_per_kmh = state[S_RPM_PER_KMH : S_RPM_PER_KMH + 3]
    sched = cal.schedule
    veh = cal.vehicle
    adp_cal = cal.adaptive
    ped = sig.pedal_pct
    v_meas = sig.speed_kmh
    # the speed of the shift decisions: the output shaft's, through the TCU's nominal axle and wheel
    v_shaft_kmh = sig.output_speed_rpm / RPM_PER_RADPS * veh.wheel_radius_m / veh.final_drive * 3.6
    # ---- estimators ----
    phase = int(amt[A_PHASE])
    gear = int(amt[A_FROM])
    meas = TcuMeasurement(v_meas, sig.torque_nm, gear, phase, ped, sig.brake_pct, sig.brake_pressure_bar)
    estimator_step(est, cal.estimator, veh, meas, dt_s)
    mass_valid = est[E_MASS_VALID] > 0.0
    grade_valid = est[E_GRADE_VALID] > 0.0
    mass_est = est[E_MASS] if mass_valid else np.nan
    grade_est = est[E_GRADE]
    # ---- shift points and decision ----
    up12, up23, dn21, dn32 = shift_points_kmh(sched, ped)
    offset = 0.0
    if adaptive_on:
        offset = offset_step(
            adp,
            adp_cal,
            mass_est,
            grade_est,
            v_meas,
            phase == IN_GEAR,
            dt_s,
            mass_valid,
            grade_valid,
            est[E_FNET],
            est[E_ACC],
            rotating_mass_kg(veh, gear, phase_in_neutral(phase)),
            veh.roll_coeff,
        )
        up12, up23, dn21, dn32 = apply_offset(adp_cal, offset, up12, up23, dn21, dn32, state[S_TOP_KMH : S_TOP_KMH + 3])
    speed_f = state[S_SPEED_F] + state[S_K_SPEED] * (v_shaft_kmh - state[S_SPEED_F])
    state[S_SPEED_F] = speed_f
    started = False
    if phase == IN_GEAR:
        state[S_T_IN_GEAR] += dt_s
        target = gear
        if state[S_T_IN_GEAR] >= sched.min_time_in_gear_s:
            target = decide_gear(gear, speed_f, up12, up23, dn21, dn32)
        # overspeed protection: no downshift that overspeeds, a forced upshift near the limit
        target = guard_gear(cal.overspeed, gear, target, rpm_per_kmh, speed_f)
        if target != gear:
            amt_start_shift(amt, target)
            state[S_T_IN_GEAR] = 0.0
            started = True
    # the overspeed hold: a braking force above the hold speed (in the gear that is, or will be, engaged)
    hold_n = hold_force_n(cal.overspeed, abs(speed_f) * rpm_per_kmh[max(gear, int(amt[A_TO])) - 1])
    # ---- the AMT's shift execution ----
    to_gear = int(amt[A_TO])
    # the target gear's synchronous speed from the output shaft's, the error from the input shaft's
    sync_rpm = sig.output_speed_rpm * veh.gear_ratios[to_gear - 1]
    sync_w = sync_rpm / RPM_PER_RADPS
    sync_err_rpm = abs(sig.input_speed_rpm - sync_rpm)
    phase_exec = int(amt[A_PHASE])  # the phase this step executes
    factor, valve_push, valve_sel = amt_step(amt, cal.amt, dt_s, sync_err_rpm)
    gear_now = int(amt[A_FROM])
    # ---- what the TCU publishes ----
    published[P_MASS] = mass_est
    published[P_MASS_VALID] = est[E_MASS_VALID]
    published[P_MASS_STD] = mass_est * mass_published_rel_std(est, cal.estimator) if mass_valid else np.nan
    published[P_MASS_CONVERGED] = est[E_MASS_CONVERGED]
    r_test, r_road = refutations(est)
    refuted = 0
    if r_road > state[S_N_ROAD]:
        refuted = REFUTED_BY_ROAD
    elif r_test > state[S_N_TEST]:
        refuted = REFUTED_BY_TEST
    published[P_REFUTED_BY] = refuted
    state[S_N_TEST] = r_test
    state[S_N_ROAD] = r_road
    published[P_GRADE] = grade_est
    published[P_GRADE_VALID] = est[E_GRADE_VALID]
    published[P_GRADE_STD] = est[E_GRADE_STD] if grade_valid else np.nan
    published[P_GRADE_TABLE] = est[E_GRADE_TABLE]
    published[P_GRADE_MODEL] = est[E_GRADE_MODEL]
    published[P_MASS_LEVEL] = level(adp_cal.mass_bounds_kg, mass_est)
    published[P_GRADE_LEVEL] = level(adp_cal.grade_bounds_sin, grade_est)
    published[P_OFFSET] = offset
    published[P_UP] = up12 if gear_now == 1 else (up23 if gear_now == 2 else np.nan)
    published[P_DN] = np.nan if gear_now == 1 else (dn21 if gear_now == 2 else dn32)
    return TcuCommand(
        gear_now,
        to_gear,
        started,
        phase_exec,
        factor,
        sync_w,
        state[S_SYNC_RATE],
        hold_n,
        valve_push,
        valve_sel,
        amt[A_PUSH],
        amt[A_SEL],
    )


REPLAY_COLUMNS = ("gear", "target_gear", "shift_phase", "torque_factor", "hold_force_n", *PUBLISHED)
"""The arrays of :func:`replay`: the command's gear, target gear, executed phase, torque factor and hold force,
then everything the TCU publishes (:data:`PUBLISHED`)."""


@njit(cache=True, error_model="numpy")
def _replay(state, cal, adaptive_on, log, dt_s, out):
    published = np.empty(N_PUBLISHED)
    for k in range(log.speed_kmh.size):
        sig = TcuSignals(
            log.speed_kmh[k],
            log.torque_nm[k],
            log.pedal_pct[k],
            log.brake_pct[k],
            log.brake_pressure_bar[k],
            log.input_speed_rpm[k],
            log.output_speed_rpm[k],
            log.accel_mps2[k],
        )
        cmd = tcu_step(state, cal, adaptive_on, sig, dt_s, published)
        out[0, k] = cmd.gear
        out[1, k] = cmd.target_gear
        out[2, k] = cmd.shift_phase
        out[3, k] = cmd.torque_factor
        out[4, k] = cmd.hold_force_n
        out[5:, k] = published


def replay(log: SignalLog, calibration=None, *, strategy: str = "baseline", dt_s: float = 0.01) -> dict:
    """Run the TCU alone on recorded signals (no plant): its decisions and estimates per step.

    The controller is open loop here: what it commands does not change the recorded signals.  On the
    signals of a simulated run with the same calibration (``signals_from_trace``) it makes the run's
    decisions again.

    Parameters
    ----------
    log : SignalLog
        The TCU's inputs per step (``backend.tcu.measurement.signal_log`` or ``signals_from_trace``).
    calibration : TcuCalibration or Dataset, optional
        Default: ``paper-default``.
    strategy : {"baseline", "adaptive"}
    dt_s : float
        The log's step, s (the TCU runs every 10 ms).

    Returns
    -------
    dict of numpy.ndarray
        One array per name of :data:`REPLAY_COLUMNS`, ``len(log)`` long.

    Raises
    ------
    ValueError
        An unknown strategy or a step that is not positive and finite.
    """
    from backend.tcu.calibration import TcuCalibration, default_calibration, from_dataset

    if strategy not in ("baseline", "adaptive"):
        raise ValueError(f"strategy must be 'baseline' or 'adaptive', got {strategy!r}")
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
    if calibration is None:
        cal = default_calibration()
    elif isinstance(calibration, TcuCalibration):
        cal = calibration
    else:
        cal = from_dataset(calibration)
    state = np.zeros(TCU_STATE_SIZE)
    tcu_init(state, cal, float(dt_s))
    out = np.empty((len(REPLAY_COLUMNS), len(log)))
    _replay(state, cal, strategy == "adaptive", log, float(dt_s), out)
    res = dict(zip(REPLAY_COLUMNS, out, strict=True))
    for name in ("gear", "target_gear", "shift_phase"):
        res[name] = res[name].astype(np.int64)
    return res


__all__ = [
    "N_PUBLISHED",
    "PUBLISHED",
    "REFUTED_BY_ROAD",
    "REFUTED_BY_TEST",
    "REPLAY_COLUMNS",
    "TCU_STATE_SIZE",
    "TcuCommand",
    "replay",
    "tcu_init",
    "tcu_step",
]
