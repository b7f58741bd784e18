"""The AMT's shift execution, part of the TCU: its calibration (phase durations, gate geometry, valve
current) and the state machine of timed phases and lever/valve motion that runs on it
(``backend.tcu.controller`` steps it).

Phases (``shift_phase`` in the trace)::

    0 IN_GEAR      gear engaged, torque follows the driver
    1 TORQUE_DOWN  motor torque ramps to zero (old gear still engaged)
    2 DISENGAGE    push valve moves the lever to neutral (0 mm)
    3 SELECT       select valve moves to the target gate (only when the gate changes: 1↔2)
    4 SYNC         motor speed-controlled to the synchronous speed of the target gear
    5 ENGAGE       push valve moves the lever into the target gear
    6 TORQUE_UP    motor torque ramps back to the driver's demand (new gear engaged)

The I-shaped gate of section 2: 1st = push +10 mm / select 0 mm, 2nd = −10 mm / 11.5 mm,
3rd = +10 mm / 11.5 mm. So 1→2 is 10→0 mm, select 0→11.5 mm, then 0→−10 mm; 2→3 is −10→0→10 mm with
no select; downshifts run the same path backwards. A valve draws its working current (625 mA)
while its stage moves. The motor torque is interrupted from the end of TORQUE_DOWN to the start of
TORQUE_UP.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.truck.params import array, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP = "ShiftExecution"


class AmtCalibration(NamedTuple):
    """Timing and geometry of a shift (the phases: see this module).

    Attributes
    ----------
    torque_down_s, disengage_s, select_s, engage_s, torque_up_s : float
        Phase durations, s.
    sync_min_s : float
        Shortest synchronisation phase, s.
    sync_rate_rpmps : float
        Motor speed slew rate while synchronising, rpm/s.
    sync_tolerance_rpm : float
        Speed difference below which the dog clutch may engage, rpm.
    valve_current_ma : float
        Solenoid working current, mA (625 in the paper).
    push_pos_mm, select_pos_mm : numpy.ndarray
        Lever push and select positions of gears 1..3, mm.
    """

    torque_down_s: float
    disengage_s: float
    select_s: float
    sync_min_s: float
    sync_rate_rpmps: float
    sync_tolerance_rpm: float
    engage_s: float
    torque_up_s: float
    valve_current_ma: float
    push_pos_mm: np.ndarray
    select_pos_mm: np.ndarray


_SCALARS = [
    ("AMT_TorqueDown_s", "torque_down_s", 0.15, "s", 0.0, 2.0, "motor torque ramp-down before disengaging"),
    ("AMT_Disengage_s", "disengage_s", 0.10, "s", 0.01, 2.0, "push valve: lever to neutral"),
    ("AMT_Select_s", "select_s", 0.15, "s", 0.01, 2.0, "select valve: lever to the target gate"),
    ("AMT_SyncMin_s", "sync_min_s", 0.05, "s", 0.0, 2.0, "shortest motor speed synchronisation"),
    (
        "AMT_SyncRate_rpmps",
        "sync_rate_rpmps",
        12_000.0,
        "rpm/s",
        100.0,
        100_000.0,
        "motor speed slew rate while synchronising",
    ),
    (
        "AMT_SyncTolerance_rpm",
        "sync_tolerance_rpm",
        30.0,
        "rpm",
        1.0,
        500.0,
        "speed difference at which the dog clutch may engage",
    ),
    ("AMT_Engage_s", "engage_s", 0.10, "s", 0.01, 2.0, "push valve: lever into the target gear"),
    ("AMT_TorqueUp_s", "torque_up_s", 0.20, "s", 0.0, 2.0, "motor torque ramp-up after engaging"),
    ("AMT_ValveCurrent_mA", "valve_current_ma", 625.0, "mA", 0.0, 2000.0, "solenoid working current"),
]


def parameters() -> list[Parameter]:
    """Shift-execution parameters with their documented defaults."""
    out = [scalar(n, v, unit=u, group=GROUP, min=lo, max=hi, description=d) for n, _, v, u, lo, hi, d in _SCALARS]
    out.append(
        array(
            "AMT_LeverPushPos_mm",
            [10.0, -10.0, 10.0],
            unit="mm",
            group=GROUP,
            x_label="gear",
            min=-20.0,
            max=20.0,
            description="shift lever push position of gears 1, 2, 3",
        )
    )
    out.append(
        array(
            "AMT_LeverSelectPos_mm",
            [0.0, 11.5, 11.5],
            unit="mm",
            group=GROUP,
            x_label="gear",
            min=-20.0,
            max=20.0,
            description="select position (gate) of gears 1, 2, 3",
        )
    )
    return out


def from_dataset(ds: Dataset) -> AmtCalibration:
    """Typed shift-execution calibration from a dataset."""
    kw = {field: value(ds, name) for name, field, *_ in _SCALARS}
    push = values(ds, "AMT_LeverPushPos_mm")
    sel = values(ds, "AMT_LeverSelectPos_mm")
    for name, arr in (("AMT_LeverPushPos_mm", push), ("AMT_LeverSelectPos_mm", sel)):
        if arr.shape != (3,):
            raise ValueError(f"parameter {name!r} needs 3 values (gears 1..3), has {arr.size}")
    return AmtCalibration(push_pos_mm=push, select_pos_mm=sel, **kw)


# ---- the state machine ----
IN_GEAR, TORQUE_DOWN, DISENGAGE, SELECT, SYNC, ENGAGE, TORQUE_UP = 0, 1, 2, 3, 4, 5, 6
PHASE_NAMES = ("in_gear", "torque_down", "disengage", "select", "sync", "engage", "torque_up")

# state vector layout
A_PHASE, A_T, A_FROM, A_TO, A_PUSH, A_SEL, A_PUSH0, A_SEL0 = 0, 1, 2, 3, 4, 5, 6, 7
AMT_STATE_SIZE = 8


@njit(cache=True, error_model="numpy")
def amt_init(state, cal, gear):
    """Reset ``state`` to ``gear`` engaged."""
    state[:] = 0.0
    state[A_PHASE] = IN_GEAR
    state[A_FROM] = gear
    state[A_TO] = gear
    state[A_PUSH] = cal.push_pos_mm[gear - 1]
    state[A_SEL] = cal.select_pos_mm[gear - 1]


@njit(cache=True, error_model="numpy")
def amt_start_shift(state, to_gear):
    """Begin a shift from the engaged gear to ``to_gear``."""
    state[A_TO] = to_gear
    state[A_PHASE] = TORQUE_DOWN
    state[A_T] = 0.0


@njit(cache=True, error_model="numpy")
def _move(start, end, t, duration):
    if duration <= 0.0 or t >= duration:
        return end
    return start + (end - start) * t / duration


@njit(cache=True, error_model="numpy")
def amt_step(state, cal, dt_s, sync_error_rpm):
    """Advance the shift state machine by ``dt_s``.

    Parameters
    ----------
    state : numpy.ndarray
        AMT state vector (see the layout constants).
    cal : AmtCalibration
        Phase durations, gate positions, valve current.
    dt_s : float
        Time step, s.
    sync_error_rpm : float
        |motor speed − synchronous speed of the target gear|, rpm; SYNC ends below the tolerance.

    Returns
    -------
    torque_factor : float
        Fraction of the driver's torque the motor may deliver (0 while interrupted).
    valve_push_ma, valve_select_ma : float
        Solenoid currents.
    """
    phase = int(state[A_PHASE])
    state[A_T] += dt_s
    t = state[A_T]
    frm = int(state[A_FROM])
    to = int(state[A_TO])
    push_ma = 0.0
    sel_ma = 0.0
    factor = 1.0
    if phase == IN_GEAR:
        return 1.0, 0.0, 0.0
    if phase == TORQUE_DOWN:
        factor = 1.0 - min(t / cal.torque_down_s, 1.0) if cal.torque_down_s > 0 else 0.0
        if t >= cal.torque_down_s:
            state[A_PHASE] = DISENGAGE
            state[A_T] = 0.0
            state[A_PUSH0] = state[A_PUSH]
        return factor, 0.0, 0.0
    if phase == DISENGAGE:
        state[A_PUSH] = _move(state[A_PUSH0], 0.0, t, cal.disengage_s)
        push_ma = cal.valve_current_ma
        if t >= cal.disengage_s:
            state[A_T] = 0.0
            state[A_SEL0] = state[A_SEL]
            if cal.select_pos_mm[to - 1] != cal.select_pos_mm[frm - 1]:
                state[A_PHASE] = SELECT
            else:
                state[A_PHASE] = SYNC
        return 0.0, push_ma, 0.0
    if phase == SELECT:
        state[A_SEL] = _move(state[A_SEL0], cal.select_pos_mm[to - 1], t, cal.select_s)
        sel_ma = cal.valve_current_ma
        if t >= cal.select_s:
            state[A_PHASE] = SYNC
            state[A_T] = 0.0
        return 0.0, 0.0, sel_ma
    if phase == SYNC:
        if sync_error_rpm <= cal.sync_tolerance_rpm and t >= cal.sync_min_s:
            state[A_PHASE] = ENGAGE
            state[A_T] = 0.0
            state[A_PUSH0] = state[A_PUSH]
            state[A_FROM] = to  # the dog clutch of the target gear now meshes
        return 0.0, 0.0, 0.0
    if phase == ENGAGE:
        state[A_PUSH] = _move(state[A_PUSH0], cal.push_pos_mm[to - 1], t, cal.engage_s)
        push_ma = cal.valve_current_ma
        if t >= cal.engage_s:
            state[A_PHASE] = TORQUE_UP
            state[A_T] = 0.0
        return 0.0, push_ma, 0.0
    # TORQUE_UP
    factor = min(t / cal.torque_up_s, 1.0) if cal.torque_up_s > 0 else 1.0
    if t >= cal.torque_up_s:
        state[A_PHASE] = IN_GEAR
        state[A_T] = 0.0
    return factor, 0.0, 0.0


@njit(cache=True, error_model="numpy")
def phase_in_neutral(phase):
    """True for the phases in which no gear transmits torque (DISENGAGE through SYNC)."""
    p = int(phase)
    return p == DISENGAGE or p == SELECT or p == SYNC
