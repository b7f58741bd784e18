"""Summary metrics of the estimators on a trace, against the plant truth in the same trace."""

from __future__ import annotations

from typing import Any

import numpy as np

MASS_TOL = 0.02  # relative band that defines convergence


def _r(x: float | None, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def mass_convergence_index(mass_est_kg: np.ndarray, mass_kg: np.ndarray, tol: float = MASS_TOL) -> int | None:
    """First sample from which the relative mass error stays within ``tol`` to the end (None: never)."""
    err = np.abs(mass_est_kg - mass_kg) / mass_kg
    bad = np.nonzero(err > tol)[0]
    if bad.size == 0:
        return 0
    if bad[-1] == err.size - 1:
        return None
    return int(bad[-1] + 1)


def estimation_metrics(trace: dict[str, np.ndarray], dt_s: float) -> dict[str, Any]:
    """Mass and gradient estimation metrics of a run.

    Returns
    -------
    dict
        ``mass_convergence_time_s``: first time from which the mass estimate stays within ±2 % of
        the true mass to the end of the run (``None``: never); ``mass_converged_flag_s``: when the
        estimator itself declared convergence (held the estimate); ``mass_error_max_kg`` /
        ``mass_error_max_pct``: largest |error| after convergence; ``mass_error_final_kg`` /
        ``mass_error_final_pct``: signed error at the end; and for ``table``, ``model`` and the
        selected estimate: ``grade_error_<which>_max_sin`` and ``grade_error_<which>_rms_sin``,
        the largest and RMS |sin α error| after the mass has converged;
        ``grade_error_model_max_after_flag_sin``: the largest model-gradient error after the
        estimator's own convergence flag.
    """
    if "mass_est_kg" not in trace or "mass_kg" not in trace:
        return {}
    m_est = np.asarray(trace["mass_est_kg"], dtype=float)
    m = np.asarray(trace["mass_kg"], dtype=float)
    n = m.size
    out: dict[str, Any] = {}
    i0 = mass_convergence_index(m_est, m)
    out["mass_convergence_time_s"] = None if i0 is None else _r(i0 * dt_s, 3)
    conv = trace.get("mass_converged")
    if conv is not None and np.any(conv > 0):
        out["mass_converged_flag_s"] = _r(float(np.argmax(conv > 0)) * dt_s, 3)
    else:
        out["mass_converged_flag_s"] = None
    err = m_est - m
    sel = slice(i0, n) if i0 is not None else slice(n, n)
    if i0 is not None:
        k = int(np.argmax(np.abs(err[sel])))
        out["mass_error_max_kg"] = _r(abs(err[sel][k]), 1)
        out["mass_error_max_pct"] = _r(abs(err[sel][k]) / m[sel][k] * 100.0, 3)
    else:
        out["mass_error_max_kg"] = None
        out["mass_error_max_pct"] = None
    out["mass_error_final_kg"] = _r(err[-1], 1)
    out["mass_error_final_pct"] = _r(err[-1] / m[-1] * 100.0, 3)
    truth = np.asarray(trace["grade_sin"], dtype=float)
    for which, col in (("table", "grade_sin_est_table"), ("model", "grade_sin_est_model"), ("selected", "grade_sin_est")):
        if col not in trace or i0 is None:
            out[f"grade_error_{which}_max_sin"] = None
            out[f"grade_error_{which}_rms_sin"] = None
            continue
        e = np.asarray(trace[col], dtype=float)[sel] - truth[sel]
        out[f"grade_error_{which}_max_sin"] = _r(np.max(np.abs(e)), 5)
        out[f"grade_error_{which}_rms_sin"] = _r(np.sqrt(np.mean(e * e)), 5)
    # the model gradient after the estimator's own convergence flag (the mass is held from there)
    if "grade_sin_est_model" in trace and out["mass_converged_flag_s"] is not None:
        j0 = int(np.argmax(conv > 0))
        e = np.asarray(trace["grade_sin_est_model"], dtype=float)[j0:] - truth[j0:]
        out["grade_error_model_max_after_flag_sin"] = _r(np.max(np.abs(e)), 5)
    else:
        out["grade_error_model_max_after_flag_sin"] = None
    return out
