"""Driver inputs: piecewise-linear pedal and brake profiles over time, or a driver who follows a
target speed (:class:`DriverParams`, :func:`driver_step`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit


@dataclass(frozen=True)
class Profile:
    """A piecewise-linear signal: breakpoints ``t_s`` (strictly increasing) and ``values``.

    Held constant before the first and after the last breakpoint.
    """

    t_s: tuple[float, ...]
    values: tuple[float, ...]

    @classmethod
    def of(
        cls,
        t_s: Sequence[float],
        values: Sequence[float],
        *,
        name: str = "profile",
        lo: float | None = None,
        hi: float | None = None,
    ) -> Profile:
        """Validated profile; ``ValueError`` naming ``name`` and the offending point."""
        t = np.asarray(t_s, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f"{name}: needs at least one breakpoint")
        if t.shape != v.shape:
            raise ValueError(f"{name}: {t.size} time points but {v.size} values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError(f"{name}: values must be finite")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise ValueError(f"{name}: time must increase strictly (point {int(bad[0]) + 1})")
        check_bounds(name, v, lo, hi)
        return cls(tuple(t.tolist()), tuple(v.tolist()))

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """The profile at the times ``t_s``."""
        return np.interp(t_s, np.asarray(self.t_s), np.asarray(self.values))


def check_bounds(name: str, values: np.ndarray, lo: float | None, hi: float | None) -> None:
    """``ValueError`` naming ``name`` and the first point of ``values`` below ``lo`` or above ``hi``."""
    for limit, test, word in (
        (lo, values < (lo if lo is not None else 0), "below"),
        (hi, values > (hi if hi is not None else 0), "above"),
    ):
        if limit is not None and np.any(test):
            i = int(np.nonzero(test)[0][0])
            raise ValueError(f"{name}: value {values[i]:g} at point {i} is {word} {limit:g}")


def constant(value: float) -> Profile:
    """A constant profile."""
    return Profile((0.0,), (float(value),))


# ---------------------------------------------------------------- speed-following driver
class DriverParams(NamedTuple):
    """A driver who follows a target speed with the accelerator and the brake (PI with preview).

    The driver reads the speedometer (the measured speed) damped by ``speed_lag_s`` and aims at
    the target ``preview_s`` ahead. A driver does not answer the speed sensor's 100 Hz noise: the
    display is damped and perception is slow. Without the lag the pedal chattered at the noise (on
    ``stop-and-go`` and the VECTO urban cycle the pedal travelled 53–56 %/s on average; 5 %/s with
    0.3 s), and the torque asked carried the sensor's noise into the measured torque, which biased
    the identification of the torque signal's delay (``bench/delay_resolution.py``).

    The control action is ``u = kp·e + I`` with ``e`` the speed error in km/h. A positive ``u`` is
    accelerator pedal in %; a negative one is brake, ``brake_gain`` times ``-u``. The integral ``I``
    stops growing while the action is saturated (anti-windup). The pedals move at most
    ``pedal_rate_pct_s``, and with one foot: the brake is released before the accelerator is
    pressed, and the other way round.

    Attributes
    ----------
    kp_pct_per_kmh : float
        Proportional gain, % per km/h of speed error.
    ki_pct_per_kmh_s : float
        Integral gain, % per (km/h·s).
    preview_s : float
        Look-ahead on the target speed, s.
    brake_gain : float
        Brake % per % of negative control action.
    brake_deadband_kmh : float
        Speed excess tolerated before braking, km/h. Up to it the driver only lifts off; once braking,
        the driver holds and modulates the brake until the control action asks for the accelerator
        (on a long downhill a steady brake, not a cycle of coasting and braking hard).
    pedal_rate_pct_s : float
        Largest pedal (and brake) change per second, %/s.
    hold_brake_pct : float
        Brake held at standstill while the target is zero, %.
    speed_lag_s : float
        Time constant of the first-order lag between the measured speed and the speed the driver
        acts on (speedometer damping and perception), s; 0: the raw measured speed.
    """

    kp_pct_per_kmh: float = 20.0
    ki_pct_per_kmh_s: float = 5.0
    preview_s: float = 0.3
    brake_gain: float = 0.6
    brake_deadband_kmh: float = 0.8
    pedal_rate_pct_s: float = 150.0
    hold_brake_pct: float = 30.0
    speed_lag_s: float = 0.3


DEFAULT_DRIVER = DriverParams()
DRIVER_STATE_SIZE = 4  # integral, last pedal, last brake, perceived speed


@njit(cache=True, error_model="numpy")
def driver_step(state, drv, target_kmh, speed_kmh, dt_s):
    """Pedal and brake (%, %) for one step towards ``target_kmh`` (already ``preview_s`` ahead)."""
    if drv.speed_lag_s > 0.0:
        state[3] += (speed_kmh - state[3]) * dt_s / (drv.speed_lag_s + dt_s)
        speed_kmh = state[3]
    e = target_kmh - speed_kmh
    if target_kmh <= 0.05 and speed_kmh < 1.0:
        # stopping or stopped: no throttle, hold the truck on the brake
        state[0] = 0.0
        ped_cmd = 0.0
        brk_cmd = drv.hold_brake_pct
    else:
        u = drv.kp_pct_per_kmh * e + state[0]
        sat_hi = u >= 100.0
        sat_lo = u <= -100.0 / max(drv.brake_gain, 1e-6)
        if not ((sat_hi and e > 0.0) or (sat_lo and e < 0.0)):
            state[0] += drv.ki_pct_per_kmh_s * e * dt_s
            state[0] = min(max(state[0], -100.0), 100.0)
        if u >= 0.0:
            ped_cmd = min(u, 100.0)
            brk_cmd = 0.0
        elif -e <= drv.brake_deadband_kmh and state[2] <= 0.0:
            ped_cmd = 0.0
            brk_cmd = 0.0
        else:
            ped_cmd = 0.0
            brk_cmd = min(-u * drv.brake_gain, 100.0)
    step = drv.pedal_rate_pct_s * dt_s
    if ped_cmd > 0.0 and state[2] > 0.0:  # one foot: off the brake before the accelerator
        ped = 0.0
        brk = max(state[2] - step, 0.0)
    elif brk_cmd > 0.0 and state[1] > 0.0:  # ... and off the accelerator before the brake
        ped = max(state[1] - step, 0.0)
        brk = 0.0
    else:
        ped = min(max(ped_cmd, state[1] - step), state[1] + step)
        brk = min(max(brk_cmd, state[2] - step), state[2] + step)
    state[1] = ped
    state[2] = brk
    return ped, brk
