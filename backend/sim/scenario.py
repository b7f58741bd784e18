"""The scenario: what a simulation run drives (road gradient over time or distance, pedal, brake or a target
speed, mass, duration, step), with its limits.  The built-in scenarios are ``backend.sim.scenarios``."""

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
