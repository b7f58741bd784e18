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
        Network delay of the torque signal, s.
    """

    speed_noise_kmh: float = 0.05
    speed_resolution_kmh: float = 0.01
    torque_noise_nm: float = 5.0
    torque_resolution_nm: float = 1.0
    torque_delay_s: float = 0.02

    def scaled(self, factor: float) -> SensorParams:
        """These sensors with ``factor`` times the noise (resolution and delay unchanged)."""
        return self._replace(speed_noise_kmh=self.speed_noise_kmh * factor,
                             torque_noise_nm=self.torque_noise_nm * factor)


DEFAULT_SENSORS = SensorParams()
NOISELESS = SensorParams(speed_noise_kmh=0.0, speed_resolution_kmh=0.0, torque_noise_nm=0.0,
                         torque_resolution_nm=0.0, torque_delay_s=0.0)


def noise_samples(seed: int, n_steps: int) -> np.ndarray:
    """Standard-normal samples ``(2, n_steps)`` for speed and torque, reproducible from ``seed``."""
    return np.random.default_rng(seed).standard_normal((2, n_steps))
