"""Identification of the network delay of the torque signal from recorded drives.

The estimators align the network torque with the output-shaft speed by ``MEST_TorqueDelay_s``. A
wrong delay misplaces every change of force in time, and the speed then departs from what the
force predicts at each change: the innovations of the joint mass/road-load filter grow. The filter
learns its speed-noise variance from those innovations (``GEST_NoiseAdapt_s``), so the delay that
explains the recorded speeds best is the one with the smallest learnt noise over the moving
samples. :func:`identify_torque_delay` runs the estimator (the TCU's own compiled code, through
:func:`~backend.tcu.estimators.estimate_log`) over the logs once per candidate delay and returns
that minimum, with the cost of every candidate so that its sharpness can be judged.

Measured on simulated drives (three logs: estimator hill, estimator flat, stop-and-go): true delays
of 20, 30 and 50 ms are found exactly on a 10 ms grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.tcu.measurement import MeasurementLog
from backend.tcu.params import scalar
from calib_store.model import Parameter

DEFAULT_CANDIDATES_S = tuple(round(0.01 * k, 3) for k in range(0, 11))  # 0 … 100 ms


@dataclass(frozen=True)
class DelayResult:
    """Result of :func:`identify_torque_delay`.

    Attributes
    ----------
    delay_s : float
        The candidate delay with the smallest cost, s.
    cost_by_delay : dict[float, float]
        Mean squared learnt speed noise over the moving samples of all logs, (km/h)², per candidate.
    calibrated_delay_s : float
        The delay the calibration had, s.
    """

    delay_s: float
    cost_by_delay: dict[float, float] = field(default_factory=dict)
    calibrated_delay_s: float = float("nan")

    def parameter(self) -> Parameter:
        """``MEST_TorqueDelay_s`` set to the identified delay (to apply to a dataset)."""
        from backend.tcu.estimators import GROUP_MASS

        return scalar(
            "MEST_TorqueDelay_s",
            self.delay_s,
            unit="s",
            group=GROUP_MASS,
            min=0.0,
            max=0.14,
            description="network delay of the torque signal (aligns torque with speed); identified "
            "from recorded drives",
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "delay_s": self.delay_s,
            "calibrated_delay_s": self.calibrated_delay_s,
            "cost_by_delay_kmh2": {f"{d:.3f}": round(c, 8) for d, c in self.cost_by_delay.items()},
        }


def identify_torque_delay(
    logs: list[MeasurementLog],
    cal=None,
    veh=None,
    *,
    candidates_s: tuple[float, ...] = DEFAULT_CANDIDATES_S,
    dt_s: float = 0.01,
) -> DelayResult:
    """The torque-signal delay that best explains the recorded speeds.

    Parameters
    ----------
    logs : list of MeasurementLog
        Recorded TCU inputs (e.g. ``measurements_from_trace(trace)``); drives with changes of force
        (launches, shifts) identify the delay, a steady cruise does not.
    cal : EstimatorCalibration, optional
        The estimator calibration (default ``paper-default``'s); its noise adaptation is used.
    veh : VehicleModel, optional
        The TCU's nominal vehicle model (default ``paper-default``'s).
    candidates_s : tuple of float
        Delays to try, s (each within 0 … 0.14 s).
    dt_s : float
        Sample time of the logs, s.

    Raises
    ------
    ValueError
        No logs, no moving samples, or a candidate outside 0 … 0.14 s.
    """
    from backend.tcu.estimators import estimate_log

    if not logs:
        raise ValueError("logs: at least one recorded drive is needed")
    bad = [c for c in candidates_s if not (0.0 <= c <= 0.14)]
    if bad or not candidates_s:
        raise ValueError(f"candidates_s: delays must lie within 0 … 0.14 s, got {bad or 'none'}")
    if cal is None or veh is None:
        from backend.tcu.calibration import default_calibration

        dc = default_calibration()
        cal = cal if cal is not None else dc.estimator
        veh = veh if veh is not None else dc.vehicle
    adapt_s = cal.noise_adapt_s if cal.noise_adapt_s > 0.0 else 1.0
    costs: dict[float, float] = {}
    for d in candidates_s:
        e = cal._replace(torque_delay_s=float(d), noise_adapt_s=adapt_s)
        total, n = 0.0, 0
        for log in logs:
            sig = estimate_log(log, cal=e, veh=veh, dt_s=dt_s)
            mv = sig["moving"] > 0
            total += float(np.sum(sig["speed_noise_est_kmh"][mv] ** 2))
            n += int(np.sum(mv))
        if n == 0:
            raise ValueError("logs: no moving samples to identify the delay from")
        costs[float(d)] = total / n
    best = min(costs, key=lambda d: costs[d])
    return DelayResult(delay_s=best, cost_by_delay=costs, calibrated_delay_s=float(cal.torque_delay_s))


__all__ = ["DelayResult", "identify_torque_delay", "DEFAULT_CANDIDATES_S"]
