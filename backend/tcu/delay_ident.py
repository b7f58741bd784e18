"""Identification of the network delay of the torque signal from recorded drives.

The estimators align the network torque with the output-shaft speed by ``MEST_TorqueDelay_s``. A
wrong delay misplaces every change of force in time, and the speed then departs from what the
force predicts at each change: the innovations of the joint mass/road-load filter grow. The filter
learns its speed-noise variance from those innovations (``GEST_NoiseAdapt_s``), so the delay that
explains the recorded speeds best is the one with the smallest learnt noise over the moving
samples. :func:`identify_torque_delay` runs the estimator (the TCU's own compiled code, through
:func:`~backend.tcu.estimator_replay.estimate_log`) over the logs once per candidate delay and returns
that minimum, with the cost of every candidate so that its sharpness can be judged.

Two stages (see :func:`identify_torque_delay`): a search on a 10 ms grid of candidates, then a fine
stage that places the delay between the grid's points from the curvature of the filter's likelihood.
Measured on simulated drives (``bench/delay_resolution.py``; three logs: stop-and-go, estimator hill,
estimator flat; seeds 0–2): for true delays of 20, 25, 28, 33 and 37 ms the delay is found within
0.05–1.4 ms, with a stated 1σ of 0.85–0.98 ms (15 cases: errors within 1.4σ, RMS 0.65σ, mean
−0.4σ). The grid stage alone knew it to Δ/√12 = 2.9 ms.

**Its uncertainty** (``DelayResult.delay_std_s``, what ``MEST_TorqueDelayStd_s`` may then be set to):
the fine stage's Fisher information, widened by the logs' disagreement beyond it (a single log
counts twice its own variance, as it cannot confirm itself); where the fine stage finds no minimum,
the grid's Δ/√12 and the logs' spread over √n (a single log: Δ). ``shiftcal delay --save NAME`` stores
both parameters as a new version of the calibration: with the delay known to about 1 ms instead of
the default's 20 ms, the launch fit and the filter trust the changes of force more
(``docs/LAUNCH_CLASSES.md``). The default keeps 20 ms, so that a delay 10 ms longer than calibrated is
tolerated (issue 10, item 6).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from backend.tcu.measurement import MeasurementLog
from backend.truck.params import scalar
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
    grid_delay_s : float
        The coarse search's delay on ``candidates_s``, s (``delay_s`` refines it between the grid's
        points when the fine stage ran and found a minimum).
    nll_by_delay : dict[float, float]
        The fine stage: −2 ln L of the filter's speed innovations summed over all logs, per delay on a
        1 ms grid around ``grid_delay_s`` (empty when it did not run).
    curvature_std_s : float
        1σ of the delay from the logs' Fisher information alone (the curvature of their −2 ln L),
        s, before the logs' disagreement widens it into ``delay_std_s``; NaN without the fine stage.
    """

    delay_s: float
    cost_by_delay: dict[float, float] = field(default_factory=dict)
    calibrated_delay_s: float = float("nan")
    per_log_delay_s: tuple[float, ...] = ()
    delay_std_s: float = float("nan")
    calibrated_delay_std_s: float = float("nan")
    grid_delay_s: float = float("nan")
    nll_by_delay: dict[float, float] = field(default_factory=dict)
    curvature_std_s: float = float("nan")

    def parameter(self) -> Parameter:
        """``MEST_TorqueDelay_s`` set to the identified delay (to apply to a dataset)."""
        from backend.tcu.estimator_params import GROUP_MASS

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
            f"delay identified from {len(self.per_log_delay_s)} log(s): {self.delay_s * 1000:.1f} ms "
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
            "grid_delay_s": self.grid_delay_s,
            "curvature_std_s": None if not np.isfinite(self.curvature_std_s) else round(self.curvature_std_s, 6),
            "nll_by_delay": {f"{d:.4f}": round(c, 3) for d, c in self.nll_by_delay.items()},
        }


def identify_torque_delay(
    logs: list[MeasurementLog],
    cal=None,
    veh=None,
    *,
    candidates_s: tuple[float, ...] = DEFAULT_CANDIDATES_S,
    dt_s: float = 0.01,
    refine: bool = True,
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
    refine : bool
        Refine the grid's delay between its points (the fine stage below); ``False``: the grid's.

    Notes
    -----
    Two stages. The **grid** stage runs the estimator as calibrated (its noise adaptation on) once
    per candidate and takes the delay with the smallest learnt speed noise: robust over the whole
    range, and known to the grid's ±Δ/2. The **fine** stage runs the filter on a 1 ms grid within
    ±Δ of it, with what makes its likelihood a smooth function of the delay: the noise adaptation,
    the delay's own uncertainty and the discrete tests (launch fit, shift and road tests, road modes)
    off, and the same samples for every candidate (moving in all of them, and not in a launch's
    first 2 s). Per log, −2 ln L = Σ ν²/S + ln S is fitted by a parabola around its minimum; the
    vertex is that log's delay and the curvature its Fisher information, σ² = 1/a for
    −2 ln L ≈ a·(d − d₀)², scaled by the mean normalised innovation square when above 1 (a
    calibrated speed noise that is too small makes the curvature too large). The delay is the logs'
    weighted mean; its variance 1/Σa, times the Birge ratio Σ a·(dⱼ − d)²/(n − 1) when the logs
    disagree by more than their curvature allows, and twice its own for a single log. When no log
    has a minimum inside the window (drives without changes of force), the grid's result stands.

    What it rests on, measured (``bench/delay_resolution.py``):

    - a torque that does not carry the speed sensor's noise. The driver who answered the raw
      measured speed (``DriverParams.speed_lag_s`` 0) put the noise into the torque asked, and the
      likelihood favoured a shorter delay (25 ms found as 20 ms in every seed);
    - the same samples for every candidate. Which samples count as moving shifts by one where the
      delay crosses a step (the speeds are paired ⌈delay⌉ steps back), and the sum jumped there by
      a sample's ln S: on the pedal drives the minimum fell on the grid point (20 ms for 25 ms);
    - launches left out: on ``stop-and-go``'s launches, their first 2 s alone, the minimum was
      15–21 ms for a true 25 ms (the filter's start from standstill; the breakaway is the launch
      fit's), while without them every drive gave 22–26 ms.

    Raises
    ------
    ValueError
        No logs, no moving samples, or a candidate outside 0 … 0.14 s.
    """
    from backend.tcu.estimator_replay import estimate_log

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
    grid = DelayResult(
        delay_s=best,
        cost_by_delay=costs,
        calibrated_delay_s=float(cal.torque_delay_s),
        per_log_delay_s=per_log,
        delay_std_s=float(np.sqrt(res_var + spread_var)),
        calibrated_delay_std_s=float(cal.torque_delay_std_s),
        grid_delay_s=best,
    )
    if not refine:
        return grid
    fine = _fine_stage(logs, cal, veh, best, spacing, dt_s)
    if fine is None:
        return grid
    delay, std, curvature_std, nll, per_log_fine = fine
    return replace(
        grid,
        delay_s=round(delay, 6),
        per_log_delay_s=tuple(round(d, 6) for d in per_log_fine),
        delay_std_s=std,
        nll_by_delay=nll,
        curvature_std_s=curvature_std,
    )


FINE_STEP_S = 0.001
FINE_LAUNCH_SKIP_S = 2.0  # the fine stage leaves out each launch's first 2 s of moving


def after_launch_mask(moving: np.ndarray, dt_s: float) -> np.ndarray:
    """False for the first ``FINE_LAUNCH_SKIP_S`` of each stretch of moving samples, else True.

    The filter's start from standstill (the breakaway is the launch fit's, which the fine stage turns
    off) favours a shorter delay: on ``stop-and-go``'s launches alone the likelihood's minimum was
    15–21 ms for a true 25 ms (``bench/delay_resolution.py``)."""
    keep = np.ones(moving.size, dtype=bool)
    n_skip = int(round(FINE_LAUNCH_SKIP_S / dt_s))
    starts = np.nonzero(np.diff(np.concatenate(([0], moving.astype(np.int8)))) == 1)[0]
    for k in starts:
        keep[k : k + n_skip] = False
    return keep


def smooth_calibration(cal):
    """``cal`` with what makes the filter's likelihood a smooth function of the delay: the noise
    adaptation, the delay's own uncertainty and the discrete tests (launch fit, shift and road tests,
    road modes) off."""
    return cal._replace(
        noise_adapt_s=0.0,
        torque_delay_std_s=0.0,
        launch_fit_std=0.0,
        shift_check_z=0.0,
        road_check_llr=0.0,
        fast_road_rate_ps=0.0,
    )


def likelihood_runs(log: MeasurementLog, cal, veh, delays_s, dt_s: float = 0.01, *, skip_launches: bool = True):
    """The smooth filter (:func:`smooth_calibration`) run over ``log`` once per delay in ``delays_s``:
    ``(runs, use)``, with ``use`` the samples that count in every run — moving, with a speed
    innovation, and (``skip_launches``) not in a launch's first ``FINE_LAUNCH_SKIP_S``.

    The same samples for every candidate: which ones count as moving shifts by a sample where the
    delay crosses a step (the speeds are paired ⌈delay⌉ steps back), and a sum over each run's own
    samples would jump there by a sample's ln S."""
    from backend.tcu.estimator_replay import estimate_log

    smooth = smooth_calibration(cal)
    runs = [estimate_log(log, cal=smooth._replace(torque_delay_s=float(d)), veh=veh, dt_s=dt_s) for d in delays_s]
    use = np.ones(log.speed_kmh.size, dtype=bool)
    for sig in runs:
        mv = sig["moving"] > 0
        use &= mv & (sig["speed_innovation_var"] > 0.0) & np.isfinite(sig["speed_innovation_nis"])
        if skip_launches:
            use &= after_launch_mask(mv, dt_s)
    return runs, use


def neg2_log_likelihood(runs, use: np.ndarray) -> np.ndarray:
    """−2 ln L = Σ ν²/S + ln S of the speed innovations over the samples ``use``, per run."""
    return np.array(
        [float(np.sum(sig["speed_innovation_nis"][use] + np.log(sig["speed_innovation_var"][use]))) for sig in runs]
    )


FINE_FIT_HALF_POINTS = 3  # the parabola is fitted to the minimum and 3 points each side


def _vertex(d: np.ndarray, nll: np.ndarray) -> tuple[float, float] | None:
    """The parabola's vertex and its quadratic coefficient around the minimum of ``nll`` over ``d``;
    None when the minimum is at the window's edge or the curve is not convex there."""
    k = int(np.argmin(nll))
    if k == 0 or k == d.size - 1:
        return None
    lo, hi = max(k - FINE_FIT_HALF_POINTS, 0), min(k + FINE_FIT_HALF_POINTS + 1, d.size)
    x = d[lo:hi] - d[k]
    a, b, _ = np.polyfit(x, nll[lo:hi], 2)
    if not (a > 0.0):
        return None
    v = d[k] - b / (2.0 * a)
    if not (d[0] < v < d[-1]):
        return None
    return float(v), float(a)


def _fine_stage(logs, cal, veh, best_s: float, spacing_s: float, dt_s: float):
    """The fine stage of :func:`identify_torque_delay`: (delay, stated σ, σ from the curvature alone,
    −2 ln L per delay summed over the logs, per log delays), or None."""
    half = max(spacing_s, 2.0 * FINE_STEP_S * FINE_FIT_HALF_POINTS)
    d = np.round(np.arange(max(best_s - half, 0.0), min(best_s + half, 0.14) + 1e-9, FINE_STEP_S), 6)
    if d.size < 2 * FINE_FIT_HALF_POINTS + 1:
        return None
    nll = np.zeros((d.size, len(logs)))
    nis_sum = np.zeros(d.size)
    n_use = 0.0
    for j, log in enumerate(logs):
        runs, use = likelihood_runs(log, cal, veh, d, dt_s)
        nll[:, j] = neg2_log_likelihood(runs, use)
        nis_sum += [float(np.sum(sig["speed_innovation_nis"][use])) for sig in runs]
        n_use += float(np.sum(use))
    total = nll.sum(axis=1)
    k = int(np.argmin(total))
    scale = max(nis_sum[k] / max(n_use, 1.0), 1.0)
    # each log's vertex and Fisher information; the delay is their weighted mean
    verts, weights = [], []
    for j in range(len(logs)):
        vj = _vertex(d, nll[:, j])
        if vj is not None:
            verts.append(vj[0])
            weights.append(vj[1] / scale)
    if not verts:
        return None
    v = np.asarray(verts)
    w = np.asarray(weights)
    delay = float(np.sum(w * v) / np.sum(w))
    var = 1.0 / float(np.sum(w))
    curvature_std = float(np.sqrt(var))
    if v.size >= 2:
        # the logs' disagreement beyond their σ widens it (Birge ratio): a log whose delay differs by
        # more than its curvature allows has a cause the likelihood does not see
        birge2 = float(np.sum(w * (v - delay) ** 2)) / (v.size - 1)
        var *= max(birge2, 1.0)
    else:
        var *= 2.0  # a single log cannot confirm itself
    nll_by_delay = {float(x): float(y) for x, y in zip(d, total - total.min(), strict=True)}
    return delay, float(np.sqrt(var)), curvature_std, nll_by_delay, verts


__all__ = [
    "DelayResult",
    "identify_torque_delay",
    "DEFAULT_CANDIDATES_S",
    "after_launch_mask",
    "likelihood_runs",
    "neg2_log_likelihood",
    "smooth_calibration",
]
