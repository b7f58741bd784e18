"""Sensors as the TCU sees them: output-shaft speed and the motor torque from the vehicle network."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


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
    """

    speed_noise_kmh: float = 0.05
    speed_resolution_kmh: float = 0.01
    torque_noise_nm: float = 5.0
    torque_resolution_nm: float = 1.0
    torque_delay_s: float = 0.02
    brake_gain_npbar: float = 36_000.0 / 0.512 / 10.0
    brake_gain_error: float = 0.05
    brake_pressure_noise_bar: float = 0.02

    def scaled(self, factor: float) -> SensorParams:
        """These sensors with ``factor`` times the noise (resolution and delay unchanged)."""
        return self._replace(
            speed_noise_kmh=self.speed_noise_kmh * factor, torque_noise_nm=self.torque_noise_nm * factor
        )


DEFAULT_SENSORS = SensorParams()
NOISELESS = SensorParams(
    speed_noise_kmh=0.0,
    speed_resolution_kmh=0.0,
    torque_noise_nm=0.0,
    torque_resolution_nm=0.0,
    torque_delay_s=0.0,
    brake_gain_error=0.0,
    brake_pressure_noise_bar=0.0,
)


NOISE_CHANNELS = 3  # speed, torque, brake pressure


def noise_samples(seed: int, n_steps: int) -> np.ndarray:
    """Standard-normal samples ``(3, n_steps)`` for speed, torque and brake pressure, reproducible
    from ``seed`` (the speed and torque rows are those of earlier releases with two channels)."""
    return np.random.default_rng(seed).standard_normal((NOISE_CHANNELS, n_steps))
