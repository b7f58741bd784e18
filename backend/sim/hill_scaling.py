"""Scaling a scenario's hill to a chosen peak gradient: the one definition used by the sweep runner
(``backend.sim.sweep``, CLI and API alike) and the API's request bounds.

A scenario's gradient profile is multiplied so that its largest ``|sin α|`` becomes ``sin(peak)``; the
shape of the hill (where it starts, how long it is held) is kept.
"""

from __future__ import annotations

import math

import numpy as np

from backend.sim.scenarios import MAX_GRADE_SIN, Scenario

MAX_PEAK_GRADE_DEG = 20.0
"""Steepest peak a sweep may ask for, degrees (sin 20° = 0.342, within the simulator's |sin α| ≤ 0.35)."""
assert math.sin(math.radians(MAX_PEAK_GRADE_DEG)) <= MAX_GRADE_SIN  # noqa: S101 - a module constant, not input


def scaled_scenario(scenario: Scenario, peak_grade_deg: float) -> Scenario:
    """``scenario`` with its gradient profile scaled to a peak of ``peak_grade_deg`` degrees.

    Parameters
    ----------
    scenario : Scenario
    peak_grade_deg : float
        Wanted peak gradient, degrees, 0 … ``MAX_PEAK_GRADE_DEG``.

    Returns
    -------
    Scenario
        The scenario itself for a flat scenario and a peak of 0.

    Raises
    ------
    ValueError
        The peak is outside 0 … 20°, or the scenario is flat and a hill is asked for.
    """
    peak_grade_deg = float(peak_grade_deg)
    if not math.isfinite(peak_grade_deg) or not (0.0 <= peak_grade_deg <= MAX_PEAK_GRADE_DEG):
        raise ValueError(f"{peak_grade_deg} is outside 0..{MAX_PEAK_GRADE_DEG:g} degrees")
    target = math.sin(math.radians(peak_grade_deg))
    grade = np.asarray(scenario.road_grade.values, dtype=float)  # over time or over distance
    if (float(np.max(np.abs(grade))) if grade.size else 0.0) == 0.0:
        if target == 0.0:
            return scenario
        raise ValueError(f"scenario {scenario.id!r} is flat: it has no hill to scale to {peak_grade_deg:g}°")
    return scenario.with_peak_grade(target)
