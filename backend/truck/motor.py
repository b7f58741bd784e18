"""Drive motor: torque/speed envelope and rotor dynamics during synchronisation."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

RPM_PER_RADPS = 30.0 / np.pi


class MotorParams(NamedTuple):
    """Permanent-magnet drive motor.

    The paper gives 350 Nm rated and 580 Nm peak torque only. Chosen here: 180 kW peak power
    (base speed 2,964 rpm, where 580 Nm meets the power hyperbola), a maximum speed of
    12,000 rpm (1st gear tops out at 41.5 km/h, 2nd at 70.8 km/h), with the torque tapering
    linearly to zero over the last 3 % below the maximum speed, and a rotor inertia of
    0.35 kg·m² (seen only while the motor synchronises in neutral).

    Attributes
    ----------
    peak_torque_nm, peak_power_w, max_speed_rpm : float
        The envelope: ``T(ω) = min(T_peak, P_peak/ω)`` up to the taper.
    taper_fraction : float
        Fraction of the maximum speed over which torque falls to zero.
    inertia_kgm2 : float
        Rotor inertia.
    """

    peak_torque_nm: float = 580.0
    peak_power_w: float = 180_000.0
    max_speed_rpm: float = 12_000.0
    taper_fraction: float = 0.03
    inertia_kgm2: float = 0.35


PAPER_MOTOR = MotorParams()


@njit(cache=True, error_model="numpy")
def max_torque_nm(p, speed_radps):
    """Largest motor torque available at ``speed_radps`` (rad/s, either sign), in Nm (≥ 0)."""
    w = abs(speed_radps)
    w_max = p.max_speed_rpm / RPM_PER_RADPS
    if w >= w_max:
        return 0.0
    t = p.peak_torque_nm
    if w * t > p.peak_power_w:
        t = p.peak_power_w / w
    w_taper = w_max * (1.0 - p.taper_fraction)
    if w > w_taper:
        t *= (w_max - w) / (w_max - w_taper)
    return t
