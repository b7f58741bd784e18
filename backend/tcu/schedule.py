"""Baseline "dual-parameter economic" shift schedule: speed thresholds over pedal opening.

Four curves over the accelerator pedal (%): upshift 1→2 and 2→3, downshift 2→1 and 3→2 (km/h).
A downshift line lies below its upshift line (hysteresis), and a gear is held for a minimum time
after each shift. The TCU decides on its own measured, low-pass-filtered vehicle speed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.lookup import interp1
from backend.tcu.params import axis, curve, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP = "ShiftSchedule"


class ShiftSchedule(NamedTuple):
    """Calibration of the economic schedule.

    Attributes
    ----------
    pedal_pct : numpy.ndarray
        Common pedal axis of the four curves, %.
    up12_kmh, up23_kmh, dn21_kmh, dn32_kmh : numpy.ndarray
        Shift speeds over ``pedal_pct``, km/h.
    min_time_in_gear_s : float
        No new shift until this long after the last one ended.
    speed_filter_s : float
        Time constant of the TCU's low-pass filter on the measured speed used for decisions.
    """

    pedal_pct: np.ndarray
    up12_kmh: np.ndarray
    up23_kmh: np.ndarray
    dn21_kmh: np.ndarray
    dn32_kmh: np.ndarray
    min_time_in_gear_s: float
    speed_filter_s: float


_PEDAL_PCT = [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
_CURVES = {
    "SHFT_Up12_kmh": ([10.0, 12.0, 14.0, 16.0, 18.0, 20.0], "upshift 1→2 speed over pedal"),
    "SHFT_Up23_kmh": ([26.0, 30.0, 35.0, 40.0, 46.0, 52.0], "upshift 2→3 speed over pedal"),
    "SHFT_Dn21_kmh": ([4.0, 4.5, 5.0, 5.5, 6.0, 6.5], "downshift 2→1 speed over pedal"),
    "SHFT_Dn32_kmh": ([16.0, 19.0, 23.0, 27.0, 31.0, 35.0], "downshift 3→2 speed over pedal"),
}


def parameters() -> list[Parameter]:
    """The schedule's calibration parameters with their documented defaults."""
    out = [
        curve(name, _PEDAL_PCT, vals, unit="km/h", unit_x="%", x_label="pedal", group=GROUP,
              description=desc, min=0.0, max=120.0)
        for name, (vals, desc) in _CURVES.items()
    ]
    out.append(scalar("SHFT_MinTimeInGear_s", 2.0, unit="s", group=GROUP, min=0.0, max=30.0,
                      description="minimum time in a gear after a shift before the next one"))
    out.append(scalar("SHFT_SpeedFilter_s", 0.1, unit="s", group=GROUP, min=0.0, max=5.0,
                      description="time constant of the speed low-pass filter for shift decisions"))
    return out


def from_dataset(ds: Dataset) -> ShiftSchedule:
    """The typed schedule from a calibration dataset (the curves must share one pedal axis)."""
    pedal = axis(ds, "SHFT_Up12_kmh")
    curves = {}
    for name in _CURVES:
        x = axis(ds, name)
        y = values(ds, name)
        curves[name] = np.interp(pedal, x, y) if not np.array_equal(x, pedal) else y
    return ShiftSchedule(
        pedal_pct=pedal,
        up12_kmh=curves["SHFT_Up12_kmh"],
        up23_kmh=curves["SHFT_Up23_kmh"],
        dn21_kmh=curves["SHFT_Dn21_kmh"],
        dn32_kmh=curves["SHFT_Dn32_kmh"],
        min_time_in_gear_s=value(ds, "SHFT_MinTimeInGear_s"),
        speed_filter_s=value(ds, "SHFT_SpeedFilter_s"),
    )


@njit(cache=True, error_model="numpy")
def shift_points_kmh(s, pedal_pct):
    """Economic shift points at ``pedal_pct``: ``(up12, up23, dn21, dn32)`` in km/h."""
    return (interp1(pedal_pct, s.pedal_pct, s.up12_kmh), interp1(pedal_pct, s.pedal_pct, s.up23_kmh),
            interp1(pedal_pct, s.pedal_pct, s.dn21_kmh), interp1(pedal_pct, s.pedal_pct, s.dn32_kmh))


@njit(cache=True, error_model="numpy")
def decide_gear(gear, speed_kmh, up12, up23, dn21, dn32):
    """Target gear of the schedule for the engaged ``gear`` at ``speed_kmh`` (one step at a time)."""
    if gear == 1:
        return 2 if speed_kmh > up12 else 1
    if gear == 2:
        if speed_kmh > up23:
            return 3
        if speed_kmh < dn21:
            return 1
        return 2
    return 2 if speed_kmh < dn32 else 3
