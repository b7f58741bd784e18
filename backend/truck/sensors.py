"""Sensors as the TCU sees them: the vehicle speed, the gearbox's input- and output-shaft speeds, a
longitudinal accelerometer (inclination sensor) in the TCU's housing, the motor torque and the brake pressure
from the vehicle network.  Defaults and where they come from: ``docs/SENSORS.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.truck.vehicle import G_MPS2


class SensorParams(NamedTuple):
    """Noise, resolution and delay of the TCU's inputs.

    Attributes
    ----------
    speed_noise_kmh : float
        Standard deviation of the vehicle speed from the output shaft, per sample, km/h.
    speed_resolution_kmh : float
        Quantisation of that speed, km/h.
    torque_noise_nm, torque_resolution_nm : float
        Noise (σ) and quantisation of the motor torque signal on the network, Nm.
    torque_gain_error : float
        Relative gain error of the inverter's torque estimate on the network, constant over a drive: it reads
        ``T·(1 + e + c·θ)``.  Default 0 (the estimators do not yet count it; issue 30, item 3).
    torque_gain_per_theta : float
        Its temperature-dependent part ``c`` per unit of the motor's normalised winding temperature θ.
    torque_delay_s : float
        Network delay of the torque signal, s. Any value within 0…1 s: a delay between two steps reads
        the motor's torque interpolated between them (the network samples the motor at its own
        instants); below one step it counts as one.
    brake_gain_npbar : float
        Nominal friction-brake force at the wheels per bar of brake pressure, N/bar: the
        36,000 Nm of Table 1 at 10 bar and rw 0.512 m (7,031 N/bar). The TCU is calibrated with it.
    brake_gain_error : float
        Relative deviation of the real brake from that gain (lining friction, temperature): the
        pressure signal reads ``F_brake / (gain·(1 + error))``. Default +5 %.
    brake_pressure_noise_bar : float
        Noise σ of the brake-pressure signal, bar.
    shaft_speed_resolution_rpm : float
        Resolution of the input- and output-shaft speeds, rpm (J1939 ETC1, SPN 161 and 191: 0.125 rpm/bit).
    shaft_speed_noise_rpm, shaft_speed_noise_rel : float
        Noise σ of a shaft speed: a floor (rpm) and a share of the speed (tooth-to-tooth spacing and edge
        timing of a Hall tone wheel), added in quadrature.
    shaft_speed_window_s : float
        A shaft speed is the mean over its measuring window (teeth counted over it), s: the mean of the
        speeds at the window's ends; a whole number of 10 ms steps (0: the speed at the instant).
    shaft_speed_delay_s : float
        Age of the window's end when the TCU reads it, s (whole steps; 0: the window just ended).
    shaft_speed_min_rpm : float
        Lowest shaft speed a tone wheel reads, rpm: below it the period between two teeth exceeds the
        sensor's timeout and the speed reads 0.
    shaft_speed_signed : bool
        Direction-detecting sensors (two Hall elements: an AMT must tell a truck rolling back); ``False``:
        magnitudes only.
    accel_on : bool
        The TCU carries a longitudinal accelerometer (an inclination sensor); ``False``: the signal is NaN.
    accel_bias_mps2 : float
        This sensor's bias at the start of a drive, m/s².
    accel_drift_mps2_per_sqrt_s : float
        Random walk of the bias (temperature drift), m/s² per √s.
    accel_mount_deg : float
        Mounting pitch of the sensor against the vehicle's longitudinal axis, degrees (nose up > 0): it reads
        ``a·cos θ + g·sin(α + θ)``.
    accel_noise_mps2 : float
        Noise σ of a sample at standstill, m/s².
    accel_vibration_mps2_per_mps : float
        Vibration noise σ per m/s of vehicle speed, m/s² (road and driveline excitation; added to the noise).
    accel_resolution_mps2 : float
        Quantisation of the accelerometer signal, m/s².
    """

    speed_noise_kmh: float = 0.05
    speed_resolution_kmh: float = 0.01
    torque_noise_nm: float = 5.0
    torque_resolution_nm: float = 1.0
    torque_delay_s: float = 0.02
    torque_gain_error: float = 0.0
    torque_gain_per_theta: float = 0.0
    brake_gain_npbar: float = 36_000.0 / 0.512 / 10.0
    brake_gain_error: float = 0.05
    brake_pressure_noise_bar: float = 0.02
    shaft_speed_resolution_rpm: float = 0.125
    shaft_speed_noise_rpm: float = 0.25
    shaft_speed_noise_rel: float = 2e-4
    shaft_speed_window_s: float = 0.01
    shaft_speed_delay_s: float = 0.0
    shaft_speed_min_rpm: float = 3.0
    shaft_speed_signed: bool = True
    accel_on: bool = True
    accel_bias_mps2: float = 0.02
    accel_drift_mps2_per_sqrt_s: float = 2e-4
    accel_mount_deg: float = 0.3
    accel_noise_mps2: float = 0.02
    accel_vibration_mps2_per_mps: float = 0.002
    accel_resolution_mps2: float = 0.001

    def scaled(self, factor: float) -> SensorParams:
        """These sensors with ``factor`` times the noise (resolution and delay unchanged)."""
        return self._replace(
            speed_noise_kmh=self.speed_noise_kmh * factor,
            torque_noise_nm=self.torque_noise_nm * factor,
            shaft_speed_noise_rpm=self.shaft_speed_noise_rpm * factor,
            shaft_speed_noise_rel=self.shaft_speed_noise_rel * factor,
            accel_noise_mps2=self.accel_noise_mps2 * factor,
            accel_vibration_mps2_per_mps=self.accel_vibration_mps2_per_mps * factor,
        )

    def ideal(self) -> SensorParams:
        """These sensors without noise, resolution or bias (delays and the tone wheel's limit unchanged)."""
        return self._replace(
            speed_noise_kmh=0.0,
            speed_resolution_kmh=0.0,
            torque_noise_nm=0.0,
            torque_resolution_nm=0.0,
            shaft_speed_resolution_rpm=0.0,
            shaft_speed_noise_rpm=0.0,
            shaft_speed_noise_rel=0.0,
            accel_bias_mps2=0.0,
            accel_drift_mps2_per_sqrt_s=0.0,
            accel_mount_deg=0.0,
            accel_noise_mps2=0.0,
            accel_vibration_mps2_per_mps=0.0,
            accel_resolution_mps2=0.0,
        )


DEFAULT_SENSORS = SensorParams()
NOISELESS = DEFAULT_SENSORS.ideal()._replace(
    torque_delay_s=0.0,
    brake_gain_error=0.0,
    brake_pressure_noise_bar=0.0,
    shaft_speed_window_s=0.0,
    shaft_speed_delay_s=0.0,
    shaft_speed_min_rpm=0.0,
)
"""Ideal sensors without delays, windows or the tone wheels' lowest speed either."""


NOISE_CHANNELS = 7
"""Rows of :func:`noise_samples`: vehicle speed, torque, brake pressure, input-shaft speed, output-shaft speed,
accelerometer, the accelerometer's bias drift."""
N_SPEED, N_TORQUE, N_PRESSURE, N_INPUT_SPEED, N_OUTPUT_SPEED, N_ACCEL, N_ACCEL_DRIFT = range(NOISE_CHANNELS)


def noise_samples(seed: int, n_steps: int) -> np.ndarray:
    """Standard-normal samples ``(NOISE_CHANNELS, n_steps)``, reproducible from ``seed``.  Rows are filled in
    order, so the first rows (speed, torque, brake pressure) are those of earlier releases with fewer."""
    return np.random.default_rng(seed).standard_normal((NOISE_CHANNELS, n_steps))


def shaft_window_steps(p: SensorParams, dt_s: float) -> tuple[int, int]:
    """``(delay, window)`` of the shaft speeds in whole steps; ``ValueError`` naming a value outside 0..0.1 s."""
    out = []
    for name in ("shaft_speed_delay_s", "shaft_speed_window_s"):
        d = float(getattr(p, name))
        if not (np.isfinite(d) and 0.0 <= d <= 0.1):
            raise ValueError(f"sensors.{name} must be within 0..0.1 s, got {d}")
        out.append(int(round(d / dt_s)))
    return out[0], out[1]


@njit(cache=True, error_model="numpy")
def quantize(x, step):
    """``x`` to the nearest multiple of ``step`` (unchanged for ``step`` ≤ 0)."""
    return x if step <= 0.0 else np.round(x / step) * step


@njit(cache=True, error_model="numpy")
def shaft_speed_reading_rpm(p, true_rpm, z):
    """A shaft speed as the TCU reads it: noise on its magnitude (floor and share in quadrature, standard
    normal ``z``), resolution, the direction if the sensor tells it; 0 below the tone wheel's lowest speed."""
    n = abs(true_rpm)
    if n < p.shaft_speed_min_rpm:
        return 0.0
    sd = np.sqrt(p.shaft_speed_noise_rpm**2 + (p.shaft_speed_noise_rel * n) ** 2)
    r = max(quantize(n + sd * z, p.shaft_speed_resolution_rpm), 0.0)
    return -r if (p.shaft_speed_signed and true_rpm < 0.0) else r


# inlined into the loop, where the mounting angle's cosine and sine are the same every step (hoisted)
@njit(cache=True, error_model="numpy", inline="always")
def accel_reading_mps2(p, accel_mps2, sin_grade, speed_mps, bias_mps2, z):
    """The accelerometer's signal: ``a·cos θ + g·sin(α + θ) + b`` with noise growing with speed (standard
    normal ``z``) and resolution; NaN without the sensor."""
    if not p.accel_on:
        return np.nan
    th = np.deg2rad(p.accel_mount_deg)
    cos_th, sin_th = np.cos(th), np.sin(th)
    s = min(max(sin_grade, -1.0), 1.0)
    sd = p.accel_noise_mps2 + p.accel_vibration_mps2_per_mps * abs(speed_mps)
    # sin(α + θ) = sin α·cos θ + cos α·sin θ, with cos α ≥ 0 on a road
    f = accel_mps2 * cos_th + G_MPS2 * (s * cos_th + np.sqrt(1.0 - s * s) * sin_th) + bias_mps2 + sd * z
    return quantize(f, p.accel_resolution_mps2)
