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

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from backend.sim.driver import Profile, constant
from backend.sim.road import DistanceProfile

MAX_DURATION_S = 3600.0
MIN_DT_S, MAX_DT_S = 0.001, 0.1
MAX_GRADE_SIN = 0.35
MASS_RANGE_KG = (1000.0, 60000.0)
MAX_TARGET_SPEED_KMH = 150.0
SIN_10DEG = 0.1744
SIN_6PCT = 0.0599
"""A 6 % road (rise / run 0.06): sin α = 0.06 / √(1 + 0.06²) = 0.05989."""


@dataclass(frozen=True)
class Scenario:
    """A driving scenario.

    Attributes
    ----------
    id, title, description : str
        Identification (custom scenarios may use any id).
    duration_s, dt_s : float
        Simulated time and step (at most 3,600 s; step 1–100 ms).
    mass_kg : float
        Default vehicle mass (``simulate(mass_kg=...)`` overrides it).
    grade : Profile
        Road gradient as sin α over time (positive uphill): the paper's convention, the gradient is what
        the truck is on at that moment wherever it is. Flat (``constant(0.0)``) when the scenario gives
        its road over distance.
    pedal, brake : Profile
        Accelerator and brake pedal, % over time.
    target_speed : Profile, optional
        Target speed in km/h over time. When set, a speed-following driver
        (``backend.sim.driver.DriverParams``) works the pedal and the brake, and ``pedal`` and
        ``brake`` are not used.
    load_changes : tuple of (t_s, mass_kg)
        Load changes: from ``t_s`` on the plant's mass is ``mass_kg`` (loading or unloading,
        normally during a stop). The TCU is not told; its estimator has to notice.
    grade_over_distance : DistanceProfile, optional
        Road gradient as sin α over the distance travelled (m from the start, positive uphill): a road.
        The plant reads it at the truck's true position each step (a standing truck sees the same
        gradient, one rolling back the road behind it). When set, ``grade`` must be flat: a scenario
        gives its gradient over time or over distance, not both.
    """

    id: str
    title: str
    duration_s: float
    mass_kg: float
    grade: Profile
    pedal: Profile
    brake: Profile = field(default_factory=lambda: constant(0.0))
    dt_s: float = 0.01
    description: str = ""
    target_speed: Profile | None = None
    load_changes: tuple[tuple[float, float], ...] = ()
    grade_over_distance: DistanceProfile | None = None

    def __post_init__(self) -> None:
        if not (0.0 < self.duration_s <= MAX_DURATION_S):
            raise ValueError(f"duration_s must be in (0, {MAX_DURATION_S:g}] s, got {self.duration_s:g}")
        if not (MIN_DT_S - 1e-12 <= self.dt_s <= MAX_DT_S + 1e-12):
            raise ValueError(f"dt_s must be between {MIN_DT_S:g} and {MAX_DT_S:g} s, got {self.dt_s:g}")
        if self.duration_s < 10 * self.dt_s:
            raise ValueError(f"duration_s must cover at least 10 steps of dt_s, got {self.duration_s:g} s")
        if not (MASS_RANGE_KG[0] <= self.mass_kg <= MASS_RANGE_KG[1]):
            raise ValueError(f"mass_kg must be in [{MASS_RANGE_KG[0]:g}, {MASS_RANGE_KG[1]:g}], got {self.mass_kg:g}")
        if np.any(np.abs(self.grade.values) > MAX_GRADE_SIN):
            raise ValueError(f"grade: |sin α| must be at most {MAX_GRADE_SIN}")
        road = self.grade_over_distance
        if road is not None:
            if not isinstance(road, DistanceProfile):
                raise TypeError("grade_over_distance must be a DistanceProfile (x_m, values)")
            big = np.nonzero(np.abs(np.asarray(road.values)) > MAX_GRADE_SIN)[0]
            if big.size:
                i = int(big[0])
                raise ValueError(
                    f"grade_over_distance: |sin α| must be at most {MAX_GRADE_SIN}, got {road.values[i]:g} at point {i}"
                )
            if np.any(np.asarray(self.grade.values) != 0.0):
                raise ValueError(
                    "grade_over_distance: the gradient is given over time (grade) and over distance "
                    "(grade_over_distance); give one of them (grade flat when the road is over distance)"
                )
        if self.target_speed is not None:
            v = np.asarray(self.target_speed.values)
            if np.any(v < 0) or np.any(v > MAX_TARGET_SPEED_KMH):
                raise ValueError(f"target_speed: values must be within 0..{MAX_TARGET_SPEED_KMH:g} km/h")
        last_t = -np.inf
        for i, change in enumerate(self.load_changes):
            if len(change) != 2:
                raise ValueError(f"load_changes[{i}]: needs (t_s, mass_kg)")
            t, m = float(change[0]), float(change[1])
            if not (np.isfinite(t) and 0.0 <= t <= self.duration_s) or t <= last_t:
                raise ValueError(f"load_changes[{i}]: t_s must be within 0..duration_s and increase, got {t:g}")
            if not (MASS_RANGE_KG[0] <= m <= MASS_RANGE_KG[1]):
                raise ValueError(
                    f"load_changes[{i}]: mass_kg must be in [{MASS_RANGE_KG[0]:g}, {MASS_RANGE_KG[1]:g}], got {m:g}"
                )
            last_t = t
        for name, prof in (("pedal", self.pedal), ("brake", self.brake)):
            v = np.asarray(prof.values)
            if np.any(v < 0) or np.any(v > 100):
                raise ValueError(f"{name}: values must be within 0..100 %")

    @property
    def grade_over(self) -> str:
        """``"distance"`` when the road is given over distance (``grade_over_distance``), else ``"time"``."""
        return "time" if self.grade_over_distance is None else "distance"

    @property
    def road_grade(self) -> Profile | DistanceProfile:
        """The gradient profile in effect: ``grade_over_distance`` if set, else ``grade`` (over time)."""
        return self.grade if self.grade_over_distance is None else self.grade_over_distance

    @property
    def n_steps(self) -> int:
        """Number of simulation steps."""
        return int(round(self.duration_s / self.dt_s))

    def mass_schedule_kg(self, t_s: np.ndarray, mass_kg: float | None = None) -> np.ndarray:
        """The plant's mass at the times ``t_s``, kg: ``mass_kg`` (default the scenario's) until the
        first load change, then each change's mass from its time on."""
        m = np.full(np.shape(t_s), float(self.mass_kg if mass_kg is None else mass_kg))
        for t, mc in self.load_changes:
            m[np.asarray(t_s) >= t - 1e-9] = float(mc)
        return m

    def with_load_changes(self, changes) -> Scenario:
        """The same scenario with these load changes (``[(t_s, mass_kg), ...]``)."""
        return dataclasses.replace(self, load_changes=tuple((float(t), float(m)) for t, m in changes))

    @classmethod
    def custom(
        cls,
        *,
        duration_s: float,
        mass_kg: float,
        grade_t_s=None,
        grade_sin=None,
        grade_x_m=None,
        pedal_t_s=(0.0,),
        pedal_pct=(0.0,),
        brake_t_s=(0.0,),
        brake_pct=(0.0,),
        target_t_s=None,
        target_speed_kmh=None,
        dt_s: float = 0.01,
        id: str = "custom",
        title: str = "Custom scenario",
        description: str = "",
        load_changes=(),
    ) -> Scenario:
        """A custom scenario from breakpoint lists; ``ValueError`` naming the bad field.

        The gradient ``grade_sin`` (sin α) is given over time with ``grade_t_s`` (s; the paper's
        convention) or over distance with ``grade_x_m`` (m from the start; a road) — one of the two.
        Give ``target_t_s`` and ``target_speed_kmh`` for a speed-following driver instead of the
        pedal and brake profiles; ``load_changes`` as ``[(t_s, mass_kg), ...]``.
        """
        if grade_sin is None:
            raise ValueError("grade: needs grade_sin with grade_t_s (over time) or grade_x_m (over distance)")
        if grade_t_s is not None and grade_x_m is not None:
            raise ValueError(
                "grade_over_distance: give the gradient over time (grade_t_s) or over distance (grade_x_m), not both"
            )
        if grade_t_s is None and grade_x_m is None:
            raise ValueError("grade: needs grade_t_s (over time) or grade_x_m (over distance) with grade_sin")
        if grade_x_m is not None:
            grade = constant(0.0)
            road = DistanceProfile.of(
                grade_x_m, grade_sin, name="grade_over_distance", lo=-MAX_GRADE_SIN, hi=MAX_GRADE_SIN
            )
        else:
            grade = Profile.of(grade_t_s, grade_sin, name="grade", lo=-MAX_GRADE_SIN, hi=MAX_GRADE_SIN)
            road = None
        target = None
        if target_t_s is not None or target_speed_kmh is not None:
            if target_t_s is None or target_speed_kmh is None:
                raise ValueError("target_speed: needs both target_t_s and target_speed_kmh")
            target = Profile.of(target_t_s, target_speed_kmh, name="target_speed", lo=0.0, hi=MAX_TARGET_SPEED_KMH)
        return cls(
            id=id,
            title=title,
            description=description,
            duration_s=float(duration_s),
            dt_s=float(dt_s),
            mass_kg=float(mass_kg),
            grade=grade,
            grade_over_distance=road,
            pedal=Profile.of(pedal_t_s, pedal_pct, name="pedal", lo=0.0, hi=100.0),
            brake=Profile.of(brake_t_s, brake_pct, name="brake", lo=0.0, hi=100.0),
            target_speed=target,
            load_changes=tuple((float(t), float(m)) for t, m in load_changes),
        )

    def with_grade_over_distance(self, x_m, grade_sin) -> Scenario:
        """The same scenario on a road given over distance: ``grade_sin`` (sin α) at ``x_m`` (m from the
        start), replacing its gradient (over time or over distance); ``ValueError`` naming the point."""
        road = DistanceProfile.of(x_m, grade_sin, name="grade_over_distance", lo=-MAX_GRADE_SIN, hi=MAX_GRADE_SIN)
        return dataclasses.replace(self, grade=constant(0.0), grade_over_distance=road)

    def with_grade_over_time(self, t_s, grade_sin) -> Scenario:
        """The same scenario with the gradient ``grade_sin`` (sin α) over time ``t_s`` (s), replacing its
        gradient (over time or over distance); ``ValueError`` naming the point."""
        grade = Profile.of(t_s, grade_sin, name="grade", lo=-MAX_GRADE_SIN, hi=MAX_GRADE_SIN)
        return dataclasses.replace(self, grade=grade, grade_over_distance=None)

    def with_peak_grade(self, peak_sin: float) -> Scenario:
        """The same scenario with its gradient profile (over time or over distance, whichever is in
        effect) scaled to a peak ``|sin α|`` of ``peak_sin``."""
        g = np.asarray(self.road_grade.values)
        peak = float(np.max(np.abs(g)))
        scale = 0.0 if peak == 0 else peak_sin / peak
        scaled = tuple((g * scale).tolist())
        if self.grade_over_distance is not None:
            return dataclasses.replace(self, grade_over_distance=DistanceProfile(self.grade_over_distance.x_m, scaled))
        return dataclasses.replace(self, grade=Profile(self.grade.t_s, scaled))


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
    from backend.sim.cycles import drive_cycle_scenarios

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
