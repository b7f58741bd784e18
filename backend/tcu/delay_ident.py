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
of 20, 30 and 50 ms are found exactly on a 10 ms grid, by every log alone as well.

**Its uncertainty** (``DelayResult.delay_std_s``, what ``MEST_TorqueDelayStd_s`` may then be set to): the
estimator aligns torque and speed on whole samples, so a delay found on a grid of spacing Δ is known
to a uniform ±Δ/2 at best, σ = Δ/√12 (2.9 ms on the 10 ms grid of 10 ms samples). Each log is also
identified alone; where independent drives disagree, the spread of their delays over √n is added,
and a single log (which cannot confirm itself) counts Δ. ``shiftcal delay --save NAME`` stores both
parameters as a new version of the calibration: with the delay known to 3 ms instead of the
default's 20 ms, the launch fit and the filter trust the changes of force more (``docs/LAUNCH_CLASSES.md``).
The default keeps 20 ms, so that a delay 10 ms longer than calibrated is tolerated (issue 10, item 6).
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
    per_log_delay_s : tuple of float
        The delay each log gives alone, s.
    delay_std_s : float
        1σ of the identified delay, s: the grid's resolution (Δ/√12) and the logs' disagreement
        (their spread over √n; Δ for a single log).
    calibrated_delay_std_s : float
        The uncertainty the calibration had (``MEST_TorqueDelayStd_s``), s.
    """

    delay_s: float
    cost_by_delay: dict[float, float] = field(default_factory=dict)
    calibrated_delay_s: float = float("nan")
    per_log_delay_s: tuple[float, ...] = ()
    delay_std_s: float = float("nan")
    calibrated_delay_std_s: float = float("nan")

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

    def changes(self) -> dict[str, dict[str, Any]]:
        """The identified delay and its 1σ as ``calib_store`` changes (``MEST_TorqueDelay_s``,
        ``MEST_TorqueDelayStd_s``)."""
        return {
            "MEST_TorqueDelay_s": {"values": round(self.delay_s, 6)},
            "MEST_TorqueDelayStd_s": {"values": round(self.delay_std_s, 6)},
        }

    def message(self) -> str:
        """A version message: what was identified from how many logs."""
        return (
            f"delay identified from {len(self.per_log_delay_s)} log(s): {self.delay_s * 1000:.0f} ms "
            f"± {self.delay_std_s * 1000:.1f} ms (was {self.calibrated_delay_s * 1000:.0f} ms "
            f"± {self.calibrated_delay_std_s * 1000:.0f} ms)"
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "delay_s": self.delay_s,
            "delay_std_s": round(self.delay_std_s, 6),
            "per_log_delay_s": list(self.per_log_delay_s),
            "calibrated_delay_s": self.calibrated_delay_s,
            "calibrated_delay_std_s": self.calibrated_delay_std_s,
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
    cands = sorted(float(d) for d in candidates_s)
    # per candidate and log: summed squared learnt noise over the moving samples, and their count
    sums = np.zeros((len(cands), len(logs)))
    counts = np.zeros((len(cands), len(logs)))
    for i, d in enumerate(cands):
        e = cal._replace(torque_delay_s=d, noise_adapt_s=adapt_s)
        for j, log in enumerate(logs):
            sig = estimate_log(log, cal=e, veh=veh, dt_s=dt_s)
            mv = sig["moving"] > 0
            sums[i, j] = float(np.sum(sig["speed_noise_est_kmh"][mv] ** 2))
            counts[i, j] = float(np.sum(mv))
    n = counts.sum(axis=1)
    if n[0] == 0:
        raise ValueError("logs: no moving samples to identify the delay from")
    costs = {d: float(sums[i].sum() / n[i]) for i, d in enumerate(cands)}
    best = min(costs, key=lambda d: costs[d])
    per_log = tuple(
        cands[int(np.argmin(sums[:, j] / np.maximum(counts[:, j], 1.0)))] for j in range(len(logs)) if counts[0, j] > 0
    )
    b = cands.index(best)
    spacing = min(
        (abs(cands[k] - best) for k in (b - 1, b + 1) if 0 <= k < len(cands)),
        default=dt_s,
    )
    res_var = spacing * spacing / 12.0
    spread_var = float(np.var(per_log, ddof=1)) / len(per_log) if len(per_log) >= 2 else spacing * spacing
    return DelayResult(
        delay_s=best,
        cost_by_delay=costs,
        calibrated_delay_s=float(cal.torque_delay_s),
        per_log_delay_s=per_log,
        delay_std_s=float(np.sqrt(res_var + spread_var)),
        calibrated_delay_std_s=float(cal.torque_delay_std_s),
    )


__all__ = ["DelayResult", "identify_torque_delay", "DEFAULT_CANDIDATES_S"]
