"""Driving scenarios: road gradient, pedal and brake profiles, mass, duration and step.

Built-in scenarios (by id):

``throttle-ramp`` (Fig. 2)
    Flat road, 22,000 kg. The truck stands until 16.5 s, the pedal then rises steadily 0 → 100 % until
    64 s, is released, and the driver brakes at 9 % from 66 s. The paper gives only the shift times
    (1→2 ≈ 30 s, 2→3 ≈ 52 s, downshifts ≈ 92 s and 100 s); this profile was chosen to reproduce
    them with the default schedule, the plant's rotating masses and the default coast regeneration
    (it gives 29.9 s, 52.6 s, 91.8 s, 100.9 s; before the rotating masses and regeneration were
    modelled the ramp ran from 18 s to 65 s and the driver braked at 13 %).
``estimator-hill`` (Fig. 5)
    sin α 0 until 5 s, rising to 0.1744 (10°) at 20 s, held 10 s, falling to 0.0872 (5°) at 40 s,
    then held; 14,400 kg (the paper also runs it at 6,800 kg). Pedal: a full-throttle launch,
    0 → 100 % in 1 s, held. The paper's mass estimate converges "at about 1 s", which only a brisk
    launch makes possible: mass is observable only from changes of force while moving, and a gentle
    pedal ramp (the hill runs') gives too little of them before the hill confounds them.
``estimator-flat`` (Fig. 8)
    The estimator hill's pedal profile on a flat road, 22,000 kg.
``hill-10deg`` (Fig. 14)
    sin α 0 until 5 s, rising to 0.1744 at 20 s, held 5 s, falling to 0 at 40 s; 22,000 kg.
``depot-ramp``
    A road given over distance (``grade_over_distance``): flat for 15 m, a ramp rising 0 → 6 % between
    15 m and 25 m, then a 6 % climb; 22,000 kg and a speed-following driver (0 → 20 km/h from 2 s).

The paper's scenarios give the gradient over time: the road is what the truck is on at that moment, and
their reproduced results depend on it. A road an engineer types in (a depot ramp, a sag curve, a route
profile) is a function of position: give it over distance, so that a truck that crawls, stands or rolls
back sees the road where it is.

The paper does not give the pedal of its hill runs. Chosen: a gentle launch, 0 → 20 % in 5 s, then
up to 80 % at 12 s, held (the driver of the paper "changes the pedal" but never floors it — the truck
still slows on the hill in 1st gear). It reproduces experiment 1's timing: 1→2 at about 11 s. With
80 % a 22 t truck climbs 10° in 1st gear at about 12 km/h, while 2nd gear gives only 27.3 kN at the
wheel against 38.5 kN of grade and rolling resistance: the baseline's early upshift makes it slow
down to the 2→1 line, as in experiment 1.
"""

from __future__ import annotations

from backend.sim.cycles import drive_cycle_scenarios
from backend.sim.driver import Profile, constant
from backend.sim.road import DistanceProfile
from backend.sim.scenario import (  # noqa: F401  (the scenario type and its limits, re-exported)
    MASS_RANGE_KG,
    MAX_DT_S,
    MAX_DURATION_S,
    MAX_GRADE_SIN,
    MAX_TARGET_SPEED_KMH,
    MIN_DT_S,
    SIN_6PCT,
    SIN_10DEG,
    Scenario,
)

_HILL_PEDAL = Profile((0.0, 5.0, 12.0), (0.0, 20.0, 80.0))
_ESTIMATOR_PEDAL = Profile((0.0, 1.0), (0.0, 100.0))

SCENARIOS: dict[str, Scenario] = {
    s.id: s
    for s in (
        Scenario(
            id="hill-10deg",
            title="10° hill (Fig. 14), 22 t",
            description="sin α 0 until 5 s, 0.1744 (10°) at 20 s, held 5 s, back to 0 at 40 s; pedal 80 %",
            duration_s=60.0,
            mass_kg=22_000.0,
            grade=Profile((0.0, 5.0, 20.0, 25.0, 40.0), (0.0, 0.0, SIN_10DEG, SIN_10DEG, 0.0)),
            pedal=_HILL_PEDAL,
        ),
        Scenario(
            id="throttle-ramp",
            title="Throttle ramp on a flat road (Fig. 2)",
            description="pedal 0→100 % from 16.5 s to 64 s, released, braking 9 % from 66 s; 22 t",
            duration_s=110.0,
            mass_kg=22_000.0,
            grade=constant(0.0),
            pedal=Profile((0.0, 16.5, 64.0, 65.0), (0.0, 0.0, 100.0, 0.0)),
            brake=Profile((0.0, 65.0, 66.0), (0.0, 0.0, 9.0)),
        ),
        Scenario(
            id="estimator-hill",
            title="Estimator hill (Fig. 5)",
            description="sin α 0 until 5 s, 10° at 20 s held 10 s, 5° from 40 s; full-pedal launch",
            duration_s=60.0,
            mass_kg=14_400.0,
            grade=Profile((0.0, 5.0, 20.0, 30.0, 40.0), (0.0, 0.0, SIN_10DEG, SIN_10DEG, 0.0872)),
            pedal=_ESTIMATOR_PEDAL,
        ),
        Scenario(
            id="estimator-flat",
            title="Estimator pedal on a flat road (Fig. 8), 22 t",
            description="the estimator hill's pedal profile on a flat road",
            duration_s=60.0,
            mass_kg=22_000.0,
            grade=constant(0.0),
            pedal=_ESTIMATOR_PEDAL,
        ),
        Scenario(
            id="stop-and-go",
            title="Stop and go (speed-following driver), 14.4 t",
            description="flat road; the driver follows 0→30 km/h, stop, 0→50 km/h, 25 km/h, stop",
            duration_s=130.0,
            mass_kg=14_400.0,
            grade=constant(0.0),
            pedal=constant(0.0),
            target_speed=Profile(
                (0.0, 2.0, 14.0, 30.0, 40.0, 46.0, 62.0, 85.0, 95.0, 110.0, 120.0),
                (0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 50.0, 50.0, 25.0, 25.0, 0.0),
            ),
        ),
        Scenario(
            id="hill-40kmh",
            title="6° hill at 40 km/h (speed-following driver), 14.4 t",
            description="the driver holds 40 km/h; sin α 0 until 30 s, 6° at 45 s held to 75 s, 0 at 90 s",
            duration_s=120.0,
            mass_kg=14_400.0,
            pedal=constant(0.0),
            grade=Profile((0.0, 30.0, 45.0, 75.0, 90.0), (0.0, 0.0, 0.1045, 0.1045, 0.0)),
            target_speed=Profile((0.0, 2.0, 22.0), (0.0, 0.0, 40.0)),
        ),
        Scenario(
            id="delivery-stop",
            title="Delivery stop: 22 t unloaded to 8 t (speed-following driver)",
            description="flat road; 0→30 km/h, stop at 25 s, 20 s stop in which the load drops from 22 t to "
            "8 t (the TCU is not told), then 0→40 km/h",
            duration_s=90.0,
            mass_kg=22_000.0,
            grade=constant(0.0),
            pedal=constant(0.0),
            target_speed=Profile(
                (0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 61.0, 90.0), (0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0)
            ),
            load_changes=((37.0, 8_000.0),),
        ),
        Scenario(
            id="pickup-stop",
            title="Pick-up stop: 8 t loaded to 22 t, then a 6° hill (speed-following driver)",
            description="0→30 km/h, stop at 25 s, 20 s stop in which the load rises from 8 t to 22 t, then "
            "0→30 km/h and a 6° hill from 70 s (a load change and a hill the estimator must tell apart)",
            duration_s=110.0,
            mass_kg=8_000.0,
            pedal=constant(0.0),
            grade=Profile((0.0, 70.0, 80.0, 110.0), (0.0, 0.0, 0.1045, 0.1045)),
            target_speed=Profile(
                (0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 59.0, 110.0), (0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 30.0, 30.0)
            ),
            load_changes=((37.0, 22_000.0),),
        ),
        Scenario(
            id="depot-ramp",
            title="Depot ramp, gradient over distance: 0→6 % over 10 m from 15 m, then a 6 % climb, 22 t",
            description="the road is given over distance, not time: flat for 15 m from the depot gate, a ramp "
            "rising 0→6 % between 15 m and 25 m, then a 6 % climb; the speed-following driver leaves the "
            "depot 0→20 km/h from 2 s and holds 20 km/h",
            duration_s=60.0,
            mass_kg=22_000.0,
            pedal=constant(0.0),
            grade=constant(0.0),
            grade_over_distance=DistanceProfile((0.0, 15.0, 25.0), (0.0, 0.0, SIN_6PCT)),
            target_speed=Profile((0.0, 2.0, 14.0), (0.0, 0.0, 20.0)),
        ),
    )
}


def list_scenarios() -> list[Scenario]:
    """The built-in scenarios, the 10° hill first."""
    return list(SCENARIOS.values())


def get_scenario(scenario_id: str) -> Scenario:
    """The built-in scenario ``scenario_id``; ``KeyError`` listing the known ids otherwise."""
    try:
        return SCENARIOS[scenario_id]
    except KeyError:
        raise KeyError(f"unknown scenario {scenario_id!r}; known: {', '.join(SCENARIOS)}") from None


# ---- issue 11: drive cycles and a descent, as built-in speed-following scenarios ----
def _energy_scenarios() -> list[Scenario]:
    descent = Scenario(
        id="downhill-40kmh",
        title="Descent at 40 km/h (speed-following driver), 22 t",
        description="the driver holds 40 km/h; sin α 0 until 30 s, −0.07 (−4°) from 40 s to 130 s, 0 from 140 s; "
        "regeneration and the friction brake hold the speed",
        duration_s=160.0,
        mass_kg=22_000.0,
        pedal=constant(0.0),
        grade=Profile((0.0, 30.0, 40.0, 130.0, 140.0), (0.0, 0.0, -0.07, -0.07, 0.0)),
        target_speed=Profile((0.0, 2.0, 22.0), (0.0, 0.0, 40.0)),
    )
    return [descent, *drive_cycle_scenarios()]


SCENARIOS.update({s.id: s for s in _energy_scenarios()})
