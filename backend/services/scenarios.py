"""Scenario lookup and construction for the API (built-in ids, inline custom scenarios).

Hill scaling for sweeps is ``backend.sim.hill_scaling.scaled_scenario`` (one definition for CLI and API).
"""

from __future__ import annotations

import numpy as np

from backend.services.errors import InvalidRequest, UnknownResource
from backend.services.schemas import CustomScenario
from backend.sim import scenarios


def get_builtin(scenario_id: str, *, field: str = "scenario"):
    """The built-in scenario ``scenario_id``; 404 naming the known ids when unknown."""
    try:
        return scenarios.get_scenario(scenario_id)
    except (KeyError, ValueError) as exc:
        known = ", ".join(s.id for s in scenarios.list_scenarios())
        raise UnknownResource(f"{field}: unknown scenario {scenario_id!r} (known: {known})") from exc


def build_custom(cs: CustomScenario):
    """A simulator ``Scenario`` from a validated inline scenario (422 if the simulator rejects it)."""
    kwargs: dict[str, list[float]] = {}  # the optional profiles of Scenario.custom
    if cs.brake is not None:
        kwargs |= {"brake_t_s": cs.brake.t_s, "brake_pct": cs.brake.brake_pct}
    if cs.pedal is not None:
        kwargs |= {"pedal_t_s": cs.pedal.t_s, "pedal_pct": cs.pedal.pedal_pct}
    if cs.target_speed is not None:
        kwargs |= {"target_t_s": cs.target_speed.t_s, "target_speed_kmh": cs.target_speed.speed_kmh}
    if cs.grade_over_distance is not None:  # a road over distance (a flat grade beside it is ignored)
        kwargs |= {"grade_x_m": cs.grade_over_distance.x_m, "grade_sin": cs.grade_over_distance.grade_sin}
    elif cs.grade is not None:
        kwargs |= {"grade_t_s": cs.grade.t_s, "grade_sin": cs.grade.grade_sin}
    try:
        return scenarios.Scenario.custom(
            id="custom",
            title=cs.title,
            description=cs.description,
            duration_s=cs.duration_s,
            dt_s=cs.dt_s,
            mass_kg=cs.mass_kg,
            load_changes=[(c.t_s, c.mass_kg) for c in cs.load_changes],
            **kwargs,
        )
    except (ValueError, TypeError) as exc:
        raise InvalidRequest(f"scenario: {exc}") from exc


def resolve(scenario: str | CustomScenario):
    """A simulator scenario from a request's ``scenario`` field."""
    if isinstance(scenario, CustomScenario):
        return build_custom(scenario)
    return get_builtin(scenario)


def info(sc) -> dict:
    """``ScenarioInfo`` of a simulator scenario."""
    return {
        "id": sc.id,
        "title": sc.title,
        "description": sc.description,
        "default_mass_kg": float(sc.mass_kg),
        "duration_s": float(sc.duration_s),
        "dt_s": float(sc.dt_s),
    }


def detail(sc) -> dict:
    """``ScenarioDetail``: info plus its gradient (over time in ``grade``, or over distance in
    ``grade_over_distance``; the other is ``None``), pedal and brake profiles."""

    def floats(a) -> list[float]:
        return [float(v) for v in np.asarray(a, dtype=float)]

    return info(sc) | {
        "grade": None
        if sc.grade_over_distance is not None
        else {"t_s": floats(sc.grade.t_s), "grade_sin": floats(sc.grade.values)},
        "grade_over_distance": None
        if sc.grade_over_distance is None
        else {"x_m": floats(sc.grade_over_distance.x_m), "grade_sin": floats(sc.grade_over_distance.values)},
        "pedal": {"t_s": floats(sc.pedal.t_s), "pedal_pct": floats(sc.pedal.values)},
        "brake": {"t_s": floats(sc.brake.t_s), "brake_pct": floats(sc.brake.values)},
        "target_speed": None
        if sc.target_speed is None
        else {"t_s": floats(sc.target_speed.t_s), "speed_kmh": floats(sc.target_speed.values)},
    }
