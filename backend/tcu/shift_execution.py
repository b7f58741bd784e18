"""Calibration of the AMT shift execution (phase durations, gate geometry, valve current)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from backend.tcu.params import array, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP = "ShiftExecution"


class AmtCalibration(NamedTuple):
    """Timing and geometry of a shift (see ``backend.sim.amt`` for the phases).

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
