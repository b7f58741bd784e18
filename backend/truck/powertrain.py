"""Drive calibration: motor and inverter efficiency maps, the motor's peak/rated torque over time, and
regenerative braking (coast regeneration, brake blending).

These are the calibration data of the motor controller and the vehicle controller beside the TCU; the
simulator's drive runs on them (the efficiency maps describe the drive the dataset is calibrated for).

Efficiency maps ``MOT_EffMotor`` and ``MOT_EffInverter`` (fractions) over motor speed (rpm, x) and signed
torque (Nm, y: negative generating, positive motoring; no 0 Nm row, where an efficiency is undefined), and
the zero-torque losses ``MOT_SpinLossMotor_W`` / ``MOT_SpinLossInverter_W`` over speed. Defaults: the
physics-based loss model of ``backend.truck.efficiency`` (see ``docs/ENERGY.md``).

Peak torque over time: a normalised winding temperature θ with dθ/dt = ((T/T_rated)² − θ)/τ (an I²t model
with cooling). From cold, the peak torque lasts ``MOT_PeakTorqueTime_s``; the limit then falls linearly to
the rated torque while θ rises by another 11 % (to θ_max), and comes back when θ has cooled again.

Regeneration: with the accelerator released, the motor brakes with the wheel torque of the coast curve
``REG_CoastWheelTorque_Nm`` over vehicle speed. A brake-pedal demand is met by the motor first, within its
torque envelope, the thermal limit and the battery's charge limit (``REG_BrakeBlendShare`` of the demand at
most), and the friction brake gives the rest. Below ``REG_FadeStart_kmh`` regeneration fades out, reaching
zero at ``REG_FadeEnd_kmh``. No regeneration in neutral (the shift phases disengage, select, sync).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from backend.truck.efficiency import (
    EFF_SPEED_RPM,
    EFF_TORQUE_NM,
    efficiency_maps,
    interp2,
    loss_grid_w,
    spin_losses_w,
)
from backend.truck.lookup import interp1
from backend.truck.params import axis, curve, scalar, table_map, value, values
from calib_store.model import Dataset, Parameter

GROUP_EFF = "MotorEfficiency"
GROUP_THERMAL = "MotorTorqueLimit"
GROUP_REGEN = "RegenBraking"


class PowertrainCalibration(NamedTuple):
    """Typed drive calibration (see the module docstring).

    Attributes
    ----------
    loss_speed_rpm, loss_torque_nm : numpy.ndarray
        Axes of the loss grids (torque with a 0 Nm row).
    motor_loss_w, inverter_loss_w : numpy.ndarray
        Losses ``[i_torque, i_speed]``, W, derived from the efficiency maps and spin losses.
    rated_torque_nm, peak_torque_time_s, thermal_tau_s : float
        Continuous torque, time at peak torque from cold, thermal time constant τ.
    coast_speed_kmh, coast_wheel_torque_nm : numpy.ndarray
        Coast regeneration curve (wheel torque ≥ 0 over vehicle speed).
    blend_share : float
        Largest share of a brake demand the motor takes.
    fade_start_kmh, fade_end_kmh : float
        Regeneration fades out between these speeds.
    """

    loss_speed_rpm: np.ndarray
    loss_torque_nm: np.ndarray
    motor_loss_w: np.ndarray
    inverter_loss_w: np.ndarray
    rated_torque_nm: float
    peak_torque_time_s: float
    thermal_tau_s: float
    coast_speed_kmh: np.ndarray
    coast_wheel_torque_nm: np.ndarray
    blend_share: float
    fade_start_kmh: float
    fade_end_kmh: float


_COAST_KMH = [0.0, 4.0, 10.0, 20.0, 40.0, 90.0]
_COAST_NM = [0.0, 0.0, 1000.0, 1500.0, 1500.0, 1500.0]
_SCALARS = [
    (
        "MOT_RatedTorque_Nm",
        "rated_torque_nm",
        350.0,
        "Nm",
        10.0,
        2000.0,
        GROUP_THERMAL,
        "continuous (rated) motor torque the limit falls back to (Table 1: 350 Nm)",
    ),
    (
        "MOT_PeakTorqueTime_s",
        "peak_torque_time_s",
        60.0,
        "s",
        1.0,
        3600.0,
        GROUP_THERMAL,
        "time the peak torque lasts from cold before the limit falls to the rated torque",
    ),
    (
        "MOT_ThermalTau_s",
        "thermal_tau_s",
        300.0,
        "s",
        10.0,
        7200.0,
        GROUP_THERMAL,
        "thermal time constant of the winding (I²t model with cooling)",
    ),
    (
        "REG_BrakeBlendShare",
        "blend_share",
        1.0,
        "-",
        0.0,
        1.0,
        GROUP_REGEN,
        "largest share of the brake demand taken by regeneration (regeneration first)",
    ),
    (
        "REG_FadeStart_kmh",
        "fade_start_kmh",
        5.0,
        "km/h",
        0.0,
        30.0,
        GROUP_REGEN,
        "regeneration starts to fade out below this speed",
    ),
    (
        "REG_FadeEnd_kmh",
        "fade_end_kmh",
        2.0,
        "km/h",
        0.0,
        30.0,
        GROUP_REGEN,
        "no regeneration below this speed (the friction brake stops the truck)",
    ),
]


def parameters() -> list[Parameter]:
    """The drive calibration parameters with their defaults (the loss model's maps)."""
    eta_m, eta_i = (np.round(e, 3) for e in efficiency_maps())
    spin_m, spin_i = (np.round(x, 0) for x in spin_losses_w())
    kw: dict[str, Any] = dict(  # the keywords both efficiency maps share
        unit="-",
        unit_x="rpm",
        unit_y="Nm",
        x_label="motor speed",
        y_label="motor torque",
        group=GROUP_EFF,
        min=0.05,
        max=1.0,
    )
    out = [
        table_map(
            "MOT_EffMotor",
            EFF_SPEED_RPM,
            EFF_TORQUE_NM,
            eta_m,
            description="motor efficiency over speed and torque (negative torque: generating)",
            **kw,
        ),
        table_map(
            "MOT_EffInverter",
            EFF_SPEED_RPM,
            EFF_TORQUE_NM,
            eta_i,
            description="inverter efficiency over motor speed and torque (negative torque: generating)",
            **kw,
        ),
        curve(
            "MOT_SpinLossMotor_W",
            EFF_SPEED_RPM,
            spin_m,
            unit="W",
            unit_x="rpm",
            x_label="motor speed",
            group=GROUP_EFF,
            min=0.0,
            max=50_000.0,
            description="motor losses at zero torque (iron, friction, windage, field weakening)",
        ),
        curve(
            "MOT_SpinLossInverter_W",
            EFF_SPEED_RPM,
            spin_i,
            unit="W",
            unit_x="rpm",
            x_label="motor speed",
            group=GROUP_EFF,
            min=0.0,
            max=50_000.0,
            description="inverter losses at zero torque (field-weakening current)",
        ),
        curve(
            "REG_CoastWheelTorque_Nm",
            _COAST_KMH,
            _COAST_NM,
            unit="Nm",
            unit_x="km/h",
            x_label="vehicle speed",
            group=GROUP_REGEN,
            min=0.0,
            max=20_000.0,
            description="regenerative wheel torque with the accelerator released (coast regeneration)",
        ),
    ]
    out += [scalar(n, v, unit=u, group=g, min=lo, max=hi, description=d) for n, _, v, u, lo, hi, g, d in _SCALARS]
    return out


def from_dataset(ds: Dataset) -> PowertrainCalibration:
    """Typed drive calibration from a dataset; ``ValueError`` naming a map of the wrong shape."""
    speed = axis(ds, "MOT_EffMotor")
    torque = axis(ds, "MOT_EffMotor", "y")
    eta_m = values(ds, "MOT_EffMotor")
    eta_i = values(ds, "MOT_EffInverter")
    for name, arr in (("MOT_EffMotor", eta_m), ("MOT_EffInverter", eta_i)):
        if arr.shape != (torque.size, speed.size):
            raise ValueError(
                f"parameter {name!r} must be {torque.size}×{speed.size} (torque × speed), is "
                f"{'×'.join(map(str, arr.shape))}"
            )
    if not (
        np.array_equal(axis(ds, "MOT_EffInverter"), speed) and np.array_equal(axis(ds, "MOT_EffInverter", "y"), torque)
    ):
        raise ValueError("parameter 'MOT_EffInverter' must share the axes of 'MOT_EffMotor'")
    if torque[0] >= 0 or torque[-1] <= 0 or np.any(torque == 0):
        raise ValueError(
            "parameter 'MOT_EffMotor': the torque axis must span negative and positive torques without 0 Nm"
        )
    spin_m = np.interp(speed, axis(ds, "MOT_SpinLossMotor_W"), values(ds, "MOT_SpinLossMotor_W"))
    spin_i = np.interp(speed, axis(ds, "MOT_SpinLossInverter_W"), values(ds, "MOT_SpinLossInverter_W"))
    s_axis, t_axis, loss_m, loss_i = loss_grid_w(speed, torque, eta_m, eta_i, spin_m, spin_i)
    scal = {f: value(ds, n) for n, f, *_ in _SCALARS}
    if scal["fade_end_kmh"] > scal["fade_start_kmh"]:
        raise ValueError("parameter 'REG_FadeEnd_kmh' must not exceed 'REG_FadeStart_kmh'")
    return PowertrainCalibration(
        loss_speed_rpm=s_axis,
        loss_torque_nm=t_axis,
        motor_loss_w=loss_m,
        inverter_loss_w=loss_i,
        coast_speed_kmh=axis(ds, "REG_CoastWheelTorque_Nm"),
        coast_wheel_torque_nm=values(ds, "REG_CoastWheelTorque_Nm"),
        **scal,
    )


@njit(cache=True, error_model="numpy")
def drive_losses_w(p, speed_rpm, torque_nm):
    """``(motor_loss_w, inverter_loss_w)`` at ``speed_rpm`` and signed ``torque_nm``."""
    s = abs(speed_rpm)
    return (
        interp2(s, torque_nm, p.loss_speed_rpm, p.loss_torque_nm, p.motor_loss_w),
        interp2(s, torque_nm, p.loss_speed_rpm, p.loss_torque_nm, p.inverter_loss_w),
    )


@njit(cache=True, error_model="numpy")
def thermal_budget(p, peak_torque_nm):
    """θ at which the limit reaches the rated torque: θ_max = θ_derate / 0.9 with θ_derate the temperature the
    peak torque reaches from cold in ``peak_torque_time_s``, (T_peak/T_rated)²·(1 − exp(−t_peak/τ))."""
    r2 = (peak_torque_nm / p.rated_torque_nm) ** 2
    return r2 * (1.0 - np.exp(-p.peak_torque_time_s / p.thermal_tau_s)) / 0.9


@njit(cache=True, error_model="numpy")
def thermal_limit_nm(p, theta, peak_torque_nm, theta_max):
    """Torque limit (Nm) at the normalised winding temperature ``theta``: the peak torque up to 90 % of the
    budget ``theta_max`` (``thermal_budget``), falling linearly to the rated torque at ``theta_max``."""
    theta_derate = 0.9 * theta_max
    if theta <= theta_derate:
        return peak_torque_nm
    if theta >= theta_max:
        return p.rated_torque_nm
    return peak_torque_nm + (p.rated_torque_nm - peak_torque_nm) * (theta - theta_derate) / (theta_max - theta_derate)


@njit(cache=True, error_model="numpy")
def thermal_step(p, theta, torque_nm, decay):
    """Advance θ one step at ``torque_nm``: dθ/dt = ((T/T_rated)² − θ)/τ, exact for a held torque with
    ``decay`` = exp(−dt/τ)."""
    target = (torque_nm / p.rated_torque_nm) ** 2
    return target + (theta - target) * decay


@njit(cache=True, error_model="numpy")
def regen_fade(p, speed_kmh):
    """Share of regeneration allowed at ``speed_kmh`` (0 below the fade end, 1 above the fade start)."""
    v = abs(speed_kmh)
    if v >= p.fade_start_kmh:
        return 1.0
    if v <= p.fade_end_kmh:
        return 0.0
    return (v - p.fade_end_kmh) / (p.fade_start_kmh - p.fade_end_kmh)


@njit(cache=True, error_model="numpy")
def coast_wheel_torque_nm(p, speed_kmh):
    """Coast regeneration wheel torque (≥ 0) at ``speed_kmh``."""
    return interp1(abs(speed_kmh), p.coast_speed_kmh, p.coast_wheel_torque_nm)
