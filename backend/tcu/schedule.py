"""Baseline "dual-parameter economic" shift schedule: speed thresholds over pedal opening.

Four curves over the accelerator pedal (%): upshift 1→2 and 2→3, downshift 2→1 and 3→2 (km/h).
A downshift line lies below its upshift line (hysteresis), and a gear is held for a minimum time
after each shift. The TCU decides on its own measured, low-pass-filtered vehicle speed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.truck.lookup import interp1
from backend.truck.params import axis, curve, scalar, value, values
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
        curve(
            name,
            _PEDAL_PCT,
            vals,
            unit="km/h",
            unit_x="%",
            x_label="pedal",
            group=GROUP,
            description=desc,
            min=0.0,
            max=120.0,
        )
        for name, (vals, desc) in _CURVES.items()
    ]
    out.append(
        scalar(
            "SHFT_MinTimeInGear_s",
            2.0,
            unit="s",
            group=GROUP,
            min=0.0,
            max=30.0,
            description="minimum time in a gear after a shift before the next one",
        )
    )
    out.append(
        scalar(
            "SHFT_SpeedFilter_s",
            0.1,
            unit="s",
            group=GROUP,
            min=0.0,
            max=5.0,
            description="time constant of the speed low-pass filter for shift decisions",
        )
    )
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
    return (
        interp1(pedal_pct, s.pedal_pct, s.up12_kmh),
        interp1(pedal_pct, s.pedal_pct, s.up23_kmh),
        interp1(pedal_pct, s.pedal_pct, s.dn21_kmh),
        interp1(pedal_pct, s.pedal_pct, s.dn32_kmh),
    )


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


# ---- overspeed protection (issue 11) -------------------------------------------------------------
GROUP_OVERSPEED = "OverspeedProtection"


class OverspeedGuard(NamedTuple):
    """Overspeed protection of the TCU: keeps the motor below its maximum speed.

    Attributes
    ----------
    downshift_max_rpm : float
        A downshift is not started if the motor would turn faster than this in the target gear.
    upshift_rpm : float
        Above this motor speed the TCU upshifts at once (also within the minimum time in gear).
    hold_rpm : float
        Above this motor speed in the top gear (or while no upshift is possible) the TCU asks for a
        braking force that holds the truck: regeneration first, the friction brake for the rest.
    hold_gain_n_per_rpm : float
        Braking force asked per rpm above ``hold_rpm``, N/rpm.
    """

    downshift_max_rpm: float
    upshift_rpm: float
    hold_rpm: float
    hold_gain_n_per_rpm: float


_OVERSPEED = [
    (
        "OVS_DownshiftMax_rpm",
        "downshift_max_rpm",
        10_500.0,
        "rpm",
        "no downshift that would turn the motor faster than this",
    ),
    ("OVS_Upshift_rpm", "upshift_rpm", 11_000.0, "rpm", "forced upshift above this motor speed"),
    (
        "OVS_Hold_rpm",
        "hold_rpm",
        11_200.0,
        "rpm",
        "above this motor speed the TCU asks for a holding brake force (regeneration first)",
    ),
]


def overspeed_parameters() -> list[Parameter]:
    """The overspeed protection's calibration parameters with their defaults (motor limit 12,000 rpm)."""
    out = [
        scalar(n, v, unit=u, group=GROUP_OVERSPEED, min=1000.0, max=30_000.0, description=d)
        for n, _, v, u, d in _OVERSPEED
    ]
    out.append(
        scalar(
            "OVS_HoldGain_Nprpm",
            150.0,
            unit="N/rpm",
            group=GROUP_OVERSPEED,
            min=0.0,
            max=10_000.0,
            description="holding brake force per rpm above OVS_Hold_rpm",
        )
    )
    return out


def overspeed_from_dataset(ds: Dataset) -> OverspeedGuard:
    """The typed overspeed guard from a dataset."""
    return OverspeedGuard(
        hold_gain_n_per_rpm=value(ds, "OVS_HoldGain_Nprpm"), **{f: value(ds, n) for n, f, *_ in _OVERSPEED}
    )


@njit(cache=True, error_model="numpy")
def guard_gear(g, gear, target, motor_rpm_per_kmh, speed_kmh):
    """The target gear after the overspeed guard.

    ``motor_rpm_per_kmh[i]`` is the motor speed per km/h in gear ``i + 1`` (TCU's nominal ratios).
    A downshift that would exceed ``downshift_max_rpm`` is not started; above ``upshift_rpm`` in a
    gear below the top one the TCU upshifts.
    """
    n_gears = motor_rpm_per_kmh.size
    if target < gear and speed_kmh * motor_rpm_per_kmh[target - 1] > g.downshift_max_rpm:
        target = gear
    if gear < n_gears and speed_kmh * motor_rpm_per_kmh[gear - 1] > g.upshift_rpm:
        target = gear + 1
    return target


@njit(cache=True, error_model="numpy")
def hold_force_n(g, motor_rpm):
    """Holding brake force (N, ≥ 0) the TCU asks for at ``motor_rpm``."""
    return max(0.0, (motor_rpm - g.hold_rpm) * g.hold_gain_n_per_rpm)
