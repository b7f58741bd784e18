"""Simulation results: the trace, the shift list and the summary metrics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.sim.estimation_metrics import estimation_metrics
from backend.sim.kernel import REFUTED_BY_ROAD, REFUTED_BY_TEST

HUNTING_WINDOW_S = 20.0
STOP_KMH = 1.0
HILL_GRADE_SIN = 0.067
# the largest change of gradient within a metre of travel a road has: a 6 % ramp over 10 m (steep, a
# depot's) is 0.006 per metre; beyond this a gradient given over time changes under a truck that
# (nearly) stands, which no road does
ROAD_CHANGE_PER_M_MAX_SIN = 0.02
ROAD_WINDOW_M = 1.0


@dataclass(frozen=True)
class Shift:
    """A shift as the TCU commanded it: start time, gears and vehicle speed at the command."""

    t_s: float
    from_gear: int
    to_gear: int
    speed_kmh: float

    def as_dict(self) -> dict[str, Any]:
        return {
            "t_s": round(self.t_s, 4),
            "from_gear": self.from_gear,
            "to_gear": self.to_gear,
            "speed_kmh": round(self.speed_kmh, 3),
        }


@dataclass(frozen=True)
class SimulationResult:
    """What ``backend.sim.simulate`` returns.

    Attributes
    ----------
    trace : dict[str, numpy.ndarray]
        One array per column (``t_s``, ``speed_kmh``, ``gear``...), all of the same length.
    summary : dict
        JSON-ready: ``scenario``, ``strategy``, ``mass_kg``, ``duration_s``, ``dt_s``, ``shifts``,
        ``metrics``.
    shifts : list[Shift]
    energy_j : dict[str, float]
        Energy terms of the run (motor traction and regeneration, losses, potential, kinetic), J.
    """

    trace: dict[str, np.ndarray]
    summary: dict[str, Any]
    shifts: list[Shift] = field(default_factory=list)
    energy_j: dict[str, float] = field(default_factory=dict)

    @property
    def metrics(self) -> dict[str, Any]:
        """``summary["metrics"]``."""
        return self.summary["metrics"]

    def to_csv(self, path, columns: list[str] | None = None) -> None:
        """Write the trace as CSV (one row per step)."""
        cols = columns or list(self.trace)
        data = np.column_stack([self.trace[c] for c in cols])
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.6g")


def detect_shifts(trace: dict[str, np.ndarray]) -> list[Shift]:
    """Shifts from the trace: each start of a shift phase (0 → non-zero)."""
    phase = trace["shift_phase"]
    starts = np.nonzero((phase[1:] != 0) & (phase[:-1] == 0))[0] + 1
    if phase.size and phase[0] != 0:
        starts = np.concatenate([[0], starts])
    return [
        Shift(float(trace["t_s"][i]), int(trace["gear"][i]), int(trace["target_gear"][i]), float(trace["speed_kmh"][i]))
        for i in starts
    ]


def hunting_count(
    shifts: list[Shift], window_s: float = HUNTING_WINDOW_S, trace: dict[str, np.ndarray] | None = None
) -> int:
    """Number of shifts that undo the previous shift within ``window_s`` (e.g. 1→2 then 2→1).

    With ``trace`` (``t_s``, ``speed_kmh``), a pair with a stop in between (below 1 km/h: stop and go,
    not hunting) does not count.
    """
    n = 0
    for prev, cur in zip(shifts, shifts[1:], strict=False):
        if cur.from_gear == prev.to_gear and cur.to_gear == prev.from_gear and cur.t_s - prev.t_s <= window_s:
            if trace is not None:
                between = (trace["t_s"] >= prev.t_s) & (trace["t_s"] <= cur.t_s)
                if between.any() and float(np.min(trace["speed_kmh"][between])) < STOP_KMH:
                    continue
            n += 1
    return n


def _r(x: float, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def grade_change_per_metre_max(trace: dict[str, np.ndarray]) -> tuple[float, float]:
    """The largest change of the gradient the truck saw within ``ROAD_WINDOW_M`` of travel (sin α) and
    when it began (s).

    Travel is the distance rolled either way (``∫|v|dt``), so a truck that stands while a scenario's
    gradient over time changes under it shows the whole change within its first metre.
    """
    # every 5th sample (50 ms at the usual step): the profiles are piecewise linear, and a 30 min run
    # then costs about 7 ms here
    x = np.asarray(trace["distance_m"], dtype=float)[::5]
    rolled = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(x)))))
    g = np.asarray(trace["grade_sin"], dtype=float)[::5]
    t = np.asarray(trace["t_s"], dtype=float)[::5]
    j = np.minimum(np.searchsorted(rolled, rolled + ROAD_WINDOW_M, side="right") - 1, g.size - 1)
    hi, lo = _range_max(g, j), -_range_max(-g, j)
    change = np.maximum(hi - g, g - lo)
    if not change.size:
        return 0.0, 0.0
    k = int(np.argmax(change))
    return float(change[k]), float(t[k])


def _range_max(a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``max(a[k : j[k] + 1])`` for every ``k`` (``j[k] ≥ k``), by a sparse table (O(n log n))."""
    n = a.size
    table = [a]
    while (1 << len(table)) <= n:
        h = 1 << (len(table) - 1)
        prev = table[-1]
        table.append(np.maximum(prev[:-h], prev[h:]))
    k = np.arange(n)
    length = j - k + 1
    level = np.floor(np.log2(np.maximum(length, 1))).astype(int)
    out = np.empty(n)
    for p in np.unique(level):
        sel = level == p
        t = table[p]
        out[sel] = np.maximum(t[k[sel]], t[j[sel] - (1 << p) + 1])
    return out


def road_warnings(trace: dict[str, np.ndarray], over_distance: bool) -> list[dict[str, Any]]:
    """Warnings about the run's road, for its summary: a gradient given over time that changes faster
    per metre of travel than a road can (``ROAD_CHANGE_PER_M_MAX_SIN``). The TCU's estimators take the
    road for a function of position (a truck that has barely moved is on the same road), so on such a
    scenario a mass published early may be wrong; give the gradient over distance instead."""
    if over_distance:
        return []
    change, t_s = grade_change_per_metre_max(trace)
    if change <= ROAD_CHANGE_PER_M_MAX_SIN:
        return []
    return [
        {
            "code": "grade_over_time_under_a_standing_truck",
            "t_s": round(t_s, 2),
            "grade_change_sin": round(change, 4),
            "message": (
                f"from {t_s:.1f} s the gradient changes by {change:.3f} sin α within {ROAD_WINDOW_M:g} m of travel "
                f"(more than {ROAD_CHANGE_PER_M_MAX_SIN:g}; a steep 6 % ramp over 10 m changes 0.006 per metre): the "
                "gradient is given over time and changes under a truck that barely moves, which no road does. The "
                "estimators take the road for a function of position, so on this scenario a mass published before "
                "the first shift may be wrong (a shift tests it). Give the gradient over distance for a road."
            ),
        }
    ]


def mass_range_warnings(trace: dict[str, np.ndarray], mass_min_kg: float, mass_max_kg: float) -> list[dict[str, Any]]:
    """A warning when the truck's mass (the plant's, at any time of the run) lies outside the estimators'
    calibrated range (``MEST_MassMin_kg`` … ``MEST_MassMax_kg``): the estimate is bounded to it, so while
    it lies beyond the range by more than its 2σ the mass (and the gradient with it) is shown as not
    known rather than at the bound."""
    m = trace["mass_kg"]
    lo, hi = float(np.min(m)), float(np.max(m))
    if mass_min_kg <= lo and hi <= mass_max_kg:
        return []
    outside = hi if hi > mass_max_kg else lo
    k = int(np.argmax((m > mass_max_kg) | (m < mass_min_kg)))
    return [
        {
            "code": "mass_outside_the_estimators_range",
            "t_s": round(float(trace["t_s"][k]), 2),
            "mass_kg": round(outside, 1),
            "message": (
                f"the truck's mass {outside:,.0f} kg is outside the estimators' calibrated range "
                f"{mass_min_kg:,.0f}–{mass_max_kg:,.0f} kg (MEST_MassMin_kg, MEST_MassMax_kg): while the estimate lies "
                "beyond that range the mass, and the gradient with it, is shown as not known rather than at the "
                "range's bound. Widen the range in the calibration to estimate this truck."
            ),
        }
    ]


_REFUTED_MESSAGES = {
    REFUTED_BY_TEST: (
        "mass_refuted_by_a_shift_or_launch",
        "at {t:.1f} s a shift or a launch refuted the published mass: through the torque interruption, or from "
        "the standstill, the speed did not follow the force as that mass would (a load change in a short stop, "
        "a road that misled the launch fit). Mass and gradient are shown as not known until confirmed again.",
    ),
    REFUTED_BY_ROAD: (
        "mass_refuted_by_the_road_test",
        "at {t:.1f} s the road test refuted the published mass: while it was learnt, the speed followed a road "
        "that changed faster than the estimator allows (the foot of a steep ramp, a crest), which it may have "
        "taken for mass. Mass and gradient are shown as not known until a later shift or change of force "
        "confirms them.",
    ),
}


def estimate_warnings(trace: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """One warning per refutation of the published mass (trace ``mass_refuted_by``): when, by which test,
    and what it means for the values shown around it."""
    by = trace.get("mass_refuted_by")
    if by is None:
        return []
    out = []
    for k in np.nonzero(by > 0)[0]:
        code, text = _REFUTED_MESSAGES[int(by[k])]
        t_s = float(trace["t_s"][k])
        out.append({"code": code, "t_s": round(t_s, 2), "message": text.format(t=t_s)})
    return out


def compute_metrics(
    trace: dict[str, np.ndarray],
    shifts: list[Shift],
    energy_j: dict[str, float],
    dt_s: float,
    motor_max_speed_rpm: float = 12_000.0,
) -> dict[str, Any]:
    """Summary metrics of a run (see the keys); values are plain floats/ints or ``None``.

    ``energy_kwh`` (and ``energy_traction_kwh`` / ``energy_regen_kwh``) is the motor's shaft work; the
    energy at the battery and the losses by source are in ``energy_metrics``' keys.
    """
    speed = trace["speed_kmh"]
    hill = trace["grade_sin"] > HILL_GRADE_SIN
    gear = trace["gear"]
    j_per_kwh = 3.6e6
    metrics: dict[str, Any] = {
        "shift_count": len(shifts),
        "upshift_count": sum(s.to_gear > s.from_gear for s in shifts),
        "downshift_count": sum(s.to_gear < s.from_gear for s in shifts),
        "hunting_count": hunting_count(shifts, trace=trace),
        "min_speed_kmh": _r(speed[hill].min()) if hill.any() else None,
        "hill_time_s": _r(hill.sum() * dt_s, 3),
        "climb_distance_m": _r(float(np.sum(trace["speed_kmh"][hill] / 3.6) * dt_s), 2) if hill.any() else None,
        "final_speed_kmh": _r(speed[-1]),
        "grade_change_per_m_max_sin": _r(grade_change_per_metre_max(trace)[0], 5),
        "max_speed_kmh": _r(speed.max()),
        "distance_m": _r(trace["distance_m"][-1] + speed[-1] / 3.6 * dt_s, 2),
        "energy_kwh": _r((energy_j["motor_traction_j"] + energy_j["motor_regen_j"]) / j_per_kwh, 5),
        "energy_traction_kwh": _r(energy_j["motor_traction_j"] / j_per_kwh, 5),
        "energy_regen_kwh": _r(energy_j["motor_regen_j"] / j_per_kwh, 5),
        "time_in_gear_s": {str(g): _r(float(np.sum(gear == g)) * dt_s, 3) for g in (1, 2, 3)},
        "first_upshift_12_s": next((_r(s.t_s, 3) for s in shifts if (s.from_gear, s.to_gear) == (1, 2)), None),
    }
    metrics.update(estimation_metrics(trace, dt_s))
    if "battery_store_j" in energy_j:
        metrics.update(energy_metrics(trace, energy_j, dt_s, metrics["distance_m"], motor_max_speed_rpm))
    return metrics


# ---- energy and limits (issue 11) ------------------------------------------------------------------
LOSS_SOURCES = {
    "motor": "motor_loss_j",
    "inverter": "inverter_loss_j",
    "driveline": "driveline_loss_j",
    "battery": "battery_loss_j",
    "friction_brake": "brake_j",
    "aero": "aero_j",
    "rolling": "rolling_j",
}
"""Loss terms of ``energy_breakdown_kwh`` (name → energy term)."""


def energy_metrics(
    trace: dict[str, np.ndarray],
    energy_j: dict[str, float],
    dt_s: float,
    distance_m: float | None,
    motor_max_speed_rpm: float,
) -> dict[str, Any]:
    """Energy at the battery, losses by source and the time at limits.

    Keys: ``battery_energy_kwh`` (net energy taken from the cells, V_oc·I), ``battery_terminal_kwh``
    (at the pack terminals), ``kwh_per_100km`` and ``kwh_per_tkm`` (battery energy per distance and per
    tonne-kilometre, mean mass), ``regen_recovered_kwh`` (energy put back into the cells),
    ``regen_share`` (recovered over discharged), ``energy_breakdown_kwh`` (losses by source, plus
    ``grade`` = potential energy gained and ``kinetic`` = kinetic energy gained by truck, wheels and
    rotor, so that its items add up to ``battery_energy_kwh``), ``soc_end``, ``overspeed_s`` (time the
    motor turned faster than its maximum speed), ``thermal_derate_s``, ``battery_limit_s``,
    ``overspeed_hold_s``.
    """
    j_per_kwh = 3.6e6
    store = energy_j["battery_store_j"]
    km = (distance_m or 0.0) / 1000.0
    mean_t = float(np.mean(trace["mass_kg"])) / 1000.0
    breakdown = {name: _r(energy_j[key] / j_per_kwh, 5) for name, key in LOSS_SOURCES.items()}
    breakdown["grade"] = _r(energy_j["potential_j"] / j_per_kwh, 5)
    breakdown["kinetic"] = _r((energy_j["kinetic_j"] + energy_j["rotor_j"] + energy_j["engage_j"]) / j_per_kwh, 5)
    flags = trace["limit_flags"].astype(np.int64)
    discharged = energy_j["battery_discharge_j"]
    return {
        "battery_energy_kwh": _r(store / j_per_kwh, 5),
        "battery_terminal_kwh": _r(energy_j["battery_terminal_j"] / j_per_kwh, 5),
        "kwh_per_100km": _r(store / j_per_kwh / km * 100.0, 3) if km > 0.01 else None,
        "kwh_per_tkm": _r(store / j_per_kwh / (km * mean_t), 4) if km > 0.01 else None,
        "regen_recovered_kwh": _r(-energy_j["battery_charge_j"] / j_per_kwh, 5),
        "regen_share": _r(-energy_j["battery_charge_j"] / discharged, 4) if discharged > 0 else None,
        "energy_breakdown_kwh": breakdown,
        "soc_end": _r(float(trace["soc"][-1]), 5),
        "overspeed_s": _r(float(np.sum(trace["motor_speed_rpm"] > motor_max_speed_rpm)) * dt_s, 3),
        "thermal_derate_s": _r(float(np.sum(flags & 1 > 0)) * dt_s, 3),
        "battery_limit_s": _r(float(np.sum(flags & 6 > 0)) * dt_s, 3),
        "overspeed_hold_s": _r(float(np.sum(flags & 8 > 0)) * dt_s, 3),
    }
