"""Summary metrics of the estimators on a trace, against the plant truth in the same trace.

Every metric counts over a stated window (``METRIC_WINDOWS``, also in each run's summary), so that
no figure contradicts the plot beside it:

- *published*: the samples where the estimator says the quantity is known (``mass_est_valid`` /
  ``grade_sin_est_valid`` = 1). Outside them the trace holds NaN ("not yet known"), never a number.
- *after convergence*: from the first time the mass stays within ±2 % of the truth (to the end of
  the run, or to the next load change).
"""

from __future__ import annotations

from typing import Any

import numpy as np

MASS_TOL = 0.02  # relative band that defines convergence
MOVING_KMH = 0.5

METRIC_WINDOWS: dict[str, str] = {
    "mass_convergence_time_s": "time from which the mass stays within ±2 % of the truth until the end of the run "
    "(NaN, not yet known, counts as outside)",
    "mass_time_to_2pct_after_moving_s": "the same, counted from the first time the truck moves (> 0.5 km/h)",
    "mass_valid_from_s": "first time the estimator publishes a mass (mass_est_valid = 1)",
    "mass_refutations": "how often a test refuted the published mass over the run (a shift's, a launch's, the "
    "road test's; summary.warnings says when and which)",
    "mass_error_max_pct": "largest |mass error| after convergence",
    "mass_error_published_max_pct": "largest |mass error| over all published samples (mass_est_valid = 1)",
    "mass_error_final_pct": "signed mass error of the last published sample",
    "mass_relearn_s": "per load change during a stop: time from the next launch until the mass stays within ±2 % "
    "of the new mass (until the next change or the end)",
    "grade_valid_share": "share of the moving time with a published gradient (grade_sin_est_valid = 1)",
    "grade_error_published_max_sin": "largest |gradient error| over all published samples (what the plot shows)",
    "grade_error_published_rms_sin": "RMS gradient error over all published samples",
    "grade_error_model_max_sin": "largest |model gradient error| over published samples after mass convergence",
    "grade_error_model_rms_sin": "RMS model gradient error over published samples after mass convergence",
    "grade_error_table_max_sin": "largest |table-method gradient error| over published samples after mass convergence",
    "grade_error_table_rms_sin": "RMS table-method gradient error over published samples after mass convergence",
    "grade_error_selected_max_sin": "largest |error| of the gradient the TCU uses, published samples after convergence",
    "grade_error_selected_rms_sin": "RMS error of the gradient the TCU uses, published samples after convergence",
    "grade_error_model_max_after_flag_sin": "largest |model gradient error| over published samples after the "
    "estimator's own convergence flag",
}


def _r(x: float | None, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def mass_convergence_index(
    mass_est_kg: np.ndarray, mass_kg: np.ndarray, tol: float = MASS_TOL, moving: np.ndarray | None = None
) -> int | None:
    """First sample from which the relative mass error stays within ``tol`` to the end (None: never).

    A NaN estimate (not yet known) counts as outside the band until the first published sample;
    after it, NaN stretches (the mass to be confirmed after a stop) are not counted either way, except
    the moving samples (``moving``, if given) of one that lasts to the end: a mass refuted while driving
    and not known again by the end has not converged (a truck that ends standing, its mass to be
    confirmed at the next launch, has).
    """
    est = np.asarray(mass_est_kg, dtype=float)
    err = np.abs(est - mass_kg) / mass_kg
    outside = ~(err <= tol)
    known = np.isfinite(est)
    if known.any():
        first = int(np.argmax(known))
        last = int(known.size - 1 - np.argmax(known[::-1]))
        outside[first : last + 1] &= known[first : last + 1]
        if moving is None:
            outside[last + 1 :] = False
        else:
            outside[last + 1 :] &= np.asarray(moving, dtype=bool)[last + 1 :]
    bad = np.nonzero(outside)[0]
    if bad.size == 0:
        return 0
    if bad[-1] == err.size - 1:
        return None
    return int(bad[-1] + 1)


def _max_rms(e: np.ndarray) -> tuple[float | None, float | None]:
    e = e[np.isfinite(e)]
    if e.size == 0:
        return None, None
    return _r(np.max(np.abs(e)), 5), _r(np.sqrt(np.mean(e * e)), 5)


def _relearn_times(t_s: np.ndarray, speed: np.ndarray, m_est: np.ndarray, m: np.ndarray) -> list[float | None]:
    """Per change of the true mass: seconds from the next launch to lasting ±2 % (None: never)."""
    changes = np.nonzero(np.abs(np.diff(m)) > 1e-6 * m[:-1])[0] + 1
    out: list[float | None] = []
    ends = list(changes[1:]) + [m.size]
    for c, end in zip(changes, ends, strict=True):
        moving = np.nonzero(speed[c:end] > MOVING_KMH)[0]
        if moving.size == 0:
            out.append(None)
            continue
        i_move = c + int(moving[0])
        k = mass_convergence_index(m_est[i_move:end], m[i_move:end], moving=speed[i_move:end] > MOVING_KMH)
        out.append(None if k is None else _r(float(t_s[i_move + k] - t_s[i_move]), 3))
    return out


def estimation_metrics(trace: dict[str, np.ndarray], dt_s: float) -> dict[str, Any]:
    """Mass and gradient estimation metrics of a run; the window of each is in ``METRIC_WINDOWS``."""
    if "mass_est_kg" not in trace or "mass_kg" not in trace:
        return {}
    m_est = np.asarray(trace["mass_est_kg"], dtype=float)
    m = np.asarray(trace["mass_kg"], dtype=float)
    t_s = np.asarray(trace["t_s"], dtype=float)
    speed = np.asarray(trace["speed_kmh"], dtype=float)
    n = m.size
    m_valid = np.asarray(trace.get("mass_est_valid", np.isfinite(m_est)), dtype=float) > 0.5
    g_valid = (
        np.asarray(trace.get("grade_sin_est_valid", np.isfinite(trace.get("grade_sin_est", m_est))), dtype=float) > 0.5
    )
    out: dict[str, Any] = {}
    # the mass to the end of the run, or from the last load change on
    changes = np.nonzero(np.abs(np.diff(m)) > 1e-6 * m[:-1])[0] + 1
    seg0 = int(changes[0]) if changes.size else n
    i0 = mass_convergence_index(m_est[:seg0], m[:seg0], moving=speed[:seg0] > MOVING_KMH) if seg0 else None
    out["mass_convergence_time_s"] = None if i0 is None else _r(i0 * dt_s, 3)
    moving = np.nonzero(speed[:seg0] > MOVING_KMH)[0]
    out["mass_time_to_2pct_after_moving_s"] = (
        None if i0 is None or moving.size == 0 else _r(max(i0 - int(moving[0]), 0) * dt_s, 3)
    )
    out["mass_valid_from_s"] = _r(float(np.argmax(m_valid)) * dt_s, 3) if m_valid.any() else None
    if "mass_refuted_by" in trace:
        out["mass_refutations"] = int(np.count_nonzero(np.asarray(trace["mass_refuted_by"]) > 0))
    conv = trace.get("mass_converged")
    if conv is not None and np.any(conv > 0):
        out["mass_converged_flag_s"] = _r(float(np.argmax(conv > 0)) * dt_s, 3)
    else:
        out["mass_converged_flag_s"] = None
    err = m_est - m
    sel = np.zeros(n, dtype=bool)
    if i0 is not None:
        sel[i0:seg0] = True
    sel &= m_valid
    if sel.any():
        k = int(np.argmax(np.where(sel, np.abs(err), -1.0)))
        out["mass_error_max_kg"] = _r(abs(err[k]), 1)
        out["mass_error_max_pct"] = _r(abs(err[k]) / m[k] * 100.0, 3)
    else:
        out["mass_error_max_kg"] = None
        out["mass_error_max_pct"] = None
    if m_valid.any():
        rel = np.where(m_valid, np.abs(err) / m, -1.0)
        out["mass_error_published_max_pct"] = _r(float(np.max(rel)) * 100.0, 3)
        last = int(np.nonzero(m_valid)[0][-1])
        out["mass_error_final_kg"] = _r(err[last], 1)
        out["mass_error_final_pct"] = _r(err[last] / m[last] * 100.0, 3)
    else:
        out["mass_error_published_max_pct"] = None
        out["mass_error_final_kg"] = None
        out["mass_error_final_pct"] = None
    if changes.size:
        out["mass_relearn_s"] = _relearn_times(t_s, speed, m_est, m)
    truth = np.asarray(trace["grade_sin"], dtype=float)
    mv = speed > MOVING_KMH
    out["grade_valid_share"] = _r(float(np.sum(g_valid & mv)) / max(int(np.sum(mv)), 1), 4)
    if "grade_sin_est" in trace:
        e = np.where(g_valid, np.asarray(trace["grade_sin_est"], dtype=float) - truth, np.nan)
        out["grade_error_published_max_sin"], out["grade_error_published_rms_sin"] = _max_rms(e)
    after = np.zeros(n, dtype=bool)
    if i0 is not None:
        after[i0:] = True
    for which, col in (
        ("table", "grade_sin_est_table"),
        ("model", "grade_sin_est_model"),
        ("selected", "grade_sin_est"),
    ):
        if col not in trace or i0 is None:
            out[f"grade_error_{which}_max_sin"] = None
            out[f"grade_error_{which}_rms_sin"] = None
            continue
        e = np.asarray(trace[col], dtype=float) - truth
        out[f"grade_error_{which}_max_sin"], out[f"grade_error_{which}_rms_sin"] = _max_rms(e[after])
    # the model gradient after the estimator's own convergence flag (the mass is held from there)
    if "grade_sin_est_model" in trace and conv is not None and out["mass_converged_flag_s"] is not None:
        j0 = int(np.argmax(conv > 0))
        e = np.asarray(trace["grade_sin_est_model"], dtype=float)[j0:] - truth[j0:]
        out["grade_error_model_max_after_flag_sin"] = _max_rms(e)[0]
    else:
        out["grade_error_model_max_after_flag_sin"] = None
    return out
