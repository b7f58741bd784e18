"""Pydantic request and response models of the scenario, simulation, comparison and sweep routes.

Every bound on work lives here, so that FastAPI answers 422 naming the field (and the cell index for
list elements) before anything is computed.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    StrictBool,
    Tag,
    field_validator,
    model_validator,
)

# the simulator's own bounds of a scenario (one source)
from backend.sim.hill_scaling import MAX_PEAK_GRADE_DEG
from backend.sim.road import MAX_ROAD_M
from backend.sim.scenarios import (
    MASS_RANGE_KG,
    MAX_DT_S,
    MAX_DURATION_S,
    MAX_GRADE_SIN,
    MAX_TARGET_SPEED_KMH,
    MIN_DT_S,
)

MAX_STEPS = 360_000
"""At most this many simulation steps per run (3,600 s at 10 ms): bounds memory and time per request."""
MIN_STEPS = 10
MIN_MASS_KG, MAX_MASS_KG = MASS_RANGE_KG
MAX_PROFILE_POINTS = 100_000
MAX_SWEEP_RUNS = 2000
MAX_COMPARE_RUNS = 8

Strategy = Literal["baseline", "adaptive"]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
TimeS = Annotated[float, Field(ge=0.0, le=MAX_DURATION_S, allow_inf_nan=False)]
GradeSin = Annotated[float, Field(ge=-MAX_GRADE_SIN, le=MAX_GRADE_SIN, allow_inf_nan=False)]
Percent = Annotated[float, Field(ge=0.0, le=100.0, allow_inf_nan=False)]
SpeedKmh = Annotated[float, Field(ge=0.0, le=MAX_TARGET_SPEED_KMH, allow_inf_nan=False)]
MassKg = Annotated[float, Field(ge=MIN_MASS_KG, le=MAX_MASS_KG, allow_inf_nan=False)]
ScenarioId = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$")]
CalibrationName = Annotated[str, Field(min_length=1, max_length=128)]
DistanceM = Annotated[float, Field(ge=-MAX_ROAD_M, le=MAX_ROAD_M, allow_inf_nan=False)]


def _not_bool(v: Any) -> Any:
    """JSON ``true``/``false`` is not a number: pydantic's lax mode would take it for 1 / 0 (a token for a
    day, version 1, seed 1) instead of refusing it."""
    if isinstance(v, bool):
        raise ValueError("expected a number, not true/false")
    return v


NotBool = BeforeValidator(_not_bool)  # for the numbers of request bodies: Annotated[int, NotBool]


def _check_axis(points: list[float], axis: str = "t_s", what: str = "time") -> list[float]:
    for i in range(1, len(points)):
        if not points[i] > points[i - 1]:
            raise ValueError(
                f"{what} axis must be strictly increasing: {axis}[{i}] = {points[i]} is not greater than "
                f"{axis}[{i - 1}] = {points[i - 1]}"
            )
    return points


class _Profile(BaseModel):
    model_config = ConfigDict(extra="forbid")

    t_s: list[TimeS] = Field(
        min_length=1,
        max_length=MAX_PROFILE_POINTS,
        description="breakpoints, s, strictly increasing (each greater than the one before)",
    )

    _values_field: ClassVar[str] = ""

    @field_validator("t_s")
    @classmethod
    def _monotonic(cls, v: list[float]) -> list[float]:
        return _check_axis(v)

    @model_validator(mode="after")
    def _same_length(self):
        values = getattr(self, self._values_field)
        if len(values) != len(self.t_s):
            raise ValueError(f"{self._values_field} has {len(values)} values but t_s has {len(self.t_s)} breakpoints")
        return self


class GradeProfile(_Profile):
    """Road gradient as sin α over time (linear between breakpoints, held outside)."""

    grade_sin: list[GradeSin] = Field(min_length=1, max_length=MAX_PROFILE_POINTS)
    _values_field: ClassVar[str] = "grade_sin"


class DistanceGradeProfile(BaseModel):
    """Road gradient as sin α over the distance travelled (a road: linear between breakpoints, held beyond
    the ends). ``x_m`` is measured from where the truck starts; points behind it (negative) are allowed."""

    model_config = ConfigDict(extra="forbid")

    x_m: list[DistanceM] = Field(
        min_length=1,
        max_length=MAX_PROFILE_POINTS,
        description="breakpoints, m from the start, strictly increasing (each greater than the one before)",
    )
    grade_sin: list[GradeSin] = Field(min_length=1, max_length=MAX_PROFILE_POINTS)

    @field_validator("x_m")
    @classmethod
    def _monotonic(cls, x_m: list[float]) -> list[float]:
        return _check_axis(x_m, "x_m", "distance")

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.grade_sin) != len(self.x_m):
            raise ValueError(f"grade_sin has {len(self.grade_sin)} values but x_m has {len(self.x_m)} breakpoints")
        return self


class PedalProfile(_Profile):
    """Accelerator pedal opening in % over time."""

    pedal_pct: list[Percent] = Field(min_length=1, max_length=MAX_PROFILE_POINTS)
    _values_field: ClassVar[str] = "pedal_pct"


class BrakeProfile(_Profile):
    """Brake pedal in % over time."""

    brake_pct: list[Percent] = Field(min_length=1, max_length=MAX_PROFILE_POINTS)
    _values_field: ClassVar[str] = "brake_pct"


class SpeedProfile(_Profile):
    """Target speed in km/h over time, for the speed-following driver."""

    speed_kmh: list[SpeedKmh] = Field(min_length=1, max_length=MAX_PROFILE_POINTS)
    _values_field: ClassVar[str] = "speed_kmh"


class LoadChange(BaseModel):
    """A load change: from ``t_s`` on the truck weighs ``mass_kg`` (the TCU is not told)."""

    model_config = ConfigDict(extra="forbid")
    t_s: Annotated[float, NotBool] = Field(ge=0.0, le=MAX_DURATION_S, allow_inf_nan=False, description="s")
    mass_kg: MassKg


class CustomScenario(BaseModel):
    """An inline scenario: gradient, and either pedal (and optionally brake) profiles or a target speed.

    The gradient is given over time (``grade``, the paper's convention) or over the distance travelled
    (``grade_over_distance``, a road: the plant reads it where the truck is) — one of the two; a flat
    ``grade`` beside ``grade_over_distance`` is accepted. With ``target_speed`` a speed-following driver
    works pedal and brake; ``pedal`` and ``brake`` must then be left out. Bounds: ``duration_s`` at most 3,600 s, ``dt_s`` 1–100 ms, at most
    360,000 steps, ``mass_kg`` 1,000–60,000 kg, ``|grade_sin|`` at most 0.35, pedal and brake
    0–100 %, target speed 0–150 km/h.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "title": "5 % ramp",
                    "duration_s": 60.0,
                    "dt_s": 0.01,
                    "mass_kg": 22000.0,
                    "grade": {"t_s": [0, 10, 20], "grade_sin": [0, 0.05, 0.05]},
                    "pedal": {"t_s": [0, 2], "pedal_pct": [0, 80]},
                },
                {
                    "title": "depot ramp: 0→6 % over 10 m from 15 m, at 20 km/h",
                    "duration_s": 60.0,
                    "mass_kg": 22000.0,
                    "grade_over_distance": {"x_m": [0, 15, 25], "grade_sin": [0, 0, 0.0599]},
                    "target_speed": {"t_s": [0, 2, 14], "speed_kmh": [0, 0, 20]},
                },
                {
                    "title": "hold 40 km/h up a 5 % ramp",
                    "duration_s": 90.0,
                    "mass_kg": 14400.0,
                    "grade": {"t_s": [0, 30, 40], "grade_sin": [0, 0, 0.05]},
                    "target_speed": {"t_s": [0, 2, 20], "speed_kmh": [0, 0, 40]},
                },
            ]
        },
    )

    title: str = Field("custom", max_length=200)
    description: str = Field("", max_length=2000)
    duration_s: Annotated[float, NotBool] = Field(gt=0.0, le=MAX_DURATION_S, allow_inf_nan=False, description="s")
    dt_s: Annotated[float, NotBool] = Field(0.01, ge=MIN_DT_S, le=MAX_DT_S, allow_inf_nan=False, description="step, s")
    mass_kg: MassKg
    grade: GradeProfile | None = Field(None, description="sin α over time; required unless grade_over_distance")
    grade_over_distance: DistanceGradeProfile | None = Field(
        None, description="sin α over the distance travelled (a road), instead of grade"
    )
    pedal: PedalProfile | None = Field(None, description="required unless target_speed is given")
    brake: BrakeProfile | None = None
    target_speed: SpeedProfile | None = Field(None, description="km/h over time: a speed-following driver")
    load_changes: list[LoadChange] = Field(
        default_factory=list,
        max_length=50,
        description="loading or unloading (normally during a stop): times strictly increasing, within duration_s",
    )

    @model_validator(mode="after")
    def _load_changes_in_order(self):
        last = -1.0
        for i, c in enumerate(self.load_changes):
            if c.t_s <= last or c.t_s > self.duration_s:
                raise ValueError(f"load_changes[{i}].t_s: times must increase strictly and lie within duration_s")
            last = c.t_s
        return self

    @model_validator(mode="after")
    def _one_road(self):
        if self.grade is None and self.grade_over_distance is None:
            raise ValueError("grade: required unless grade_over_distance is given")
        if self.grade is not None and self.grade_over_distance is not None and any(self.grade.grade_sin):
            raise ValueError(
                "grade_over_distance: the gradient is given both over time (grade) and over distance "
                "(grade_over_distance); give one of them"
            )
        return self

    @model_validator(mode="after")
    def _one_driver(self):
        if self.target_speed is None and self.pedal is None:
            raise ValueError("pedal: required unless target_speed is given")
        if self.target_speed is not None and (self.pedal is not None or self.brake is not None):
            raise ValueError(
                "target_speed: the speed-following driver works pedal and brake; leave pedal and brake out"
            )
        return self

    @model_validator(mode="after")
    def _bounded_steps(self):
        steps = math.ceil(self.duration_s / self.dt_s)
        if round(self.duration_s / self.dt_s) < MIN_STEPS:
            raise ValueError(
                f"duration_s / dt_s = {self.duration_s / self.dt_s:g} steps: a scenario needs at least "
                f"{MIN_STEPS} steps"
            )
        if steps > MAX_STEPS:
            raise ValueError(
                f"duration_s / dt_s = {steps} steps exceeds the limit of {MAX_STEPS}; "
                "use a larger dt_s or a shorter duration_s"
            )
        return self


def _scenario_kind(v: Any) -> str:
    return "id" if isinstance(v, str) else "custom"


ScenarioRef = Annotated[
    Annotated[ScenarioId, Tag("id")] | Annotated[CustomScenario, Tag("custom")],
    Discriminator(_scenario_kind),
]
"""A built-in scenario id, or an inline custom scenario (validation errors then name its fields)."""


def _bounded(lo: float, hi: float, what: str) -> Any:
    return Field(None, ge=lo, le=hi, allow_inf_nan=False, description=what)


class SensorsRequest(BaseModel):
    """Sensors of a run that differ from the defaults (``backend.truck.sensors.SensorParams``, documented in
    docs/SENSORS.md); every field is optional and bounded."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"accel_on": False}, {"accel_bias_mps2": 0.05, "accel_mount_deg": 1.0}]},
    )

    accel_on: StrictBool | None = Field(None, description="the TCU carries an accelerometer (inclination sensor)")
    accel_bias_mps2: Annotated[float | None, NotBool] = _bounded(-0.5, 0.5, "accelerometer bias at the start, m/s²")
    accel_drift_mps2_per_sqrt_s: Annotated[float | None, NotBool] = _bounded(0.0, 0.01, "bias random walk, m/s²/√s")
    accel_mount_deg: Annotated[float | None, NotBool] = _bounded(-5.0, 5.0, "mounting pitch, degrees")
    accel_noise_mps2: Annotated[float | None, NotBool] = _bounded(0.0, 1.0, "noise σ at standstill, m/s²")
    accel_vibration_mps2_per_mps: Annotated[float | None, NotBool] = _bounded(
        0.0, 0.1, "vibration noise σ per m/s of speed, m/s²"
    )
    shaft_speed_noise_rpm: Annotated[float | None, NotBool] = _bounded(0.0, 100.0, "shaft speed noise floor σ, rpm")
    shaft_speed_noise_rel: Annotated[float | None, NotBool] = _bounded(0.0, 0.05, "shaft speed noise, share of it")
    shaft_speed_window_s: Annotated[float | None, NotBool] = _bounded(0.0, 0.1, "shaft speed measuring window, s")
    shaft_speed_delay_s: Annotated[float | None, NotBool] = _bounded(0.0, 0.1, "age of the window's end, s")
    shaft_speed_min_rpm: Annotated[float | None, NotBool] = _bounded(0.0, 100.0, "lowest speed a tone wheel reads")
    speed_noise_kmh: Annotated[float | None, NotBool] = _bounded(0.0, 5.0, "vehicle speed noise σ, km/h")
    torque_noise_nm: Annotated[float | None, NotBool] = _bounded(0.0, 200.0, "torque signal noise σ, Nm")
    torque_delay_s: Annotated[float | None, NotBool] = _bounded(0.0, 1.0, "torque signal network delay, s")
    torque_gain_error: Annotated[float | None, NotBool] = _bounded(-0.2, 0.2, "torque signal gain error (share)")
    torque_gain_per_theta: Annotated[float | None, NotBool] = _bounded(
        -0.2, 0.2, "torque gain error per unit of winding temperature θ"
    )

    def params(self):
        """The default sensors with the fields given here replaced."""
        from backend.truck.sensors import DEFAULT_SENSORS

        return DEFAULT_SENSORS._replace(**{k: v for k, v in self.model_dump().items() if v is not None})


class SimulationRequest(BaseModel):
    """Body of ``POST /api/simulations``."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "scenario": "hill-10deg",
                    "calibration": "paper-default",
                    "strategy": "baseline",
                    "mass_kg": 22000,
                    "seed": 0,
                    "noise": True,
                },
            ]
        },
    )

    scenario: ScenarioRef = Field(description="scenario id, or an inline custom scenario")
    calibration: CalibrationName = "paper-default"
    version: Annotated[int | None, NotBool] = Field(
        None, ge=1, le=2**31 - 1, description="calibration version; default head"
    )
    strategy: Strategy = "baseline"
    mass_kg: MassKg | None = Field(None, description="vehicle mass, kg; default the scenario's")
    seed: Annotated[int, NotBool] = Field(0, ge=0, le=2**32 - 1, description="seed of the sensor noise")
    noise: StrictBool = True
    sensors: SensorsRequest | None = Field(None, description="sensors that differ from the defaults")


class RunInfo(BaseModel):
    """A stored simulation run."""

    id: int
    created_at: datetime
    scenario: str | dict[str, Any]
    calibration: str
    version: int
    calibration_hash: str
    strategy: str
    mass_kg: float | None
    seed: int
    noise: bool
    trace_bytes: int
    summary: dict[str, Any]
    created_by: str = Field("", description="the signed-in user who requested the run")


class ScenarioInfo(BaseModel):
    id: str
    title: str
    description: str
    default_mass_kg: float
    duration_s: float
    dt_s: float


class GradeOut(BaseModel):
    t_s: list[float]
    grade_sin: list[float]


class PedalOut(BaseModel):
    t_s: list[float]
    pedal_pct: list[float]


class BrakeOut(BaseModel):
    t_s: list[float]
    brake_pct: list[float]


class SpeedOut(BaseModel):
    t_s: list[float]
    speed_kmh: list[float]


class DistanceGradeOut(BaseModel):
    x_m: list[float]
    grade_sin: list[float]


class ScenarioDetail(ScenarioInfo):
    grade: GradeOut | None = Field(description="sin α over time; null when the road is given over distance")
    grade_over_distance: DistanceGradeOut | None = Field(
        None, description="sin α over the distance travelled, m; null when the gradient is given over time"
    )
    pedal: PedalOut
    target_speed: SpeedOut | None = None
    brake: BrakeOut


class MetricRow(BaseModel):
    metric: str
    values: dict[str, Any]
    diff: dict[str, float | None]


class Comparison(BaseModel):
    runs: list[RunInfo]
    t_s: list[float]
    traces: dict[str, dict[str, list[float | None]]]
    metrics: list[MetricRow]
    shifts: dict[str, list[dict[str, Any]]]


class SweepRequest(BaseModel):
    """Body of ``POST /api/sweeps``: the grid is masses × peak grades × strategies (at most 2,000 runs)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "scenario": "hill-10deg",
                    "calibration": "paper-default",
                    "masses_kg": [6800, 14400, 22000],
                    "peak_grades_deg": [4, 7, 10],
                    "strategies": ["baseline", "adaptive"],
                    "seed": 0,
                    "noise": True,
                },
            ]
        },
    )

    scenario: ScenarioId = "hill-10deg"
    calibration: CalibrationName = "paper-default"
    version: Annotated[int | None, NotBool] = Field(None, ge=1, le=2**31 - 1)
    masses_kg: list[MassKg] = Field(min_length=1, max_length=MAX_SWEEP_RUNS)
    peak_grades_deg: list[Annotated[float, Field(ge=0.0, le=MAX_PEAK_GRADE_DEG, allow_inf_nan=False)]] = Field(
        min_length=1,
        max_length=MAX_SWEEP_RUNS,
        description=f"peak of the hill, degrees (0–{MAX_PEAK_GRADE_DEG:g}); the scenario's gradient profile is "
        "scaled to it (backend.sim.hill_scaling)",
    )
    strategies: list[Strategy] = Field(
        default=["baseline", "adaptive"], min_length=1, max_length=2, json_schema_extra={"uniqueItems": True}
    )
    seed: Annotated[int, NotBool] = Field(0, ge=0, le=2**32 - 1)
    noise: StrictBool = True

    @field_validator("strategies")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"strategies must not repeat: {v}")
        return v

    @model_validator(mode="after")
    def _bounded(self):
        total = len(self.masses_kg) * len(self.peak_grades_deg) * len(self.strategies)
        if total > MAX_SWEEP_RUNS:
            raise ValueError(
                f"masses_kg × peak_grades_deg × strategies = {len(self.masses_kg)} × "
                f"{len(self.peak_grades_deg)} × {len(self.strategies)} = {total} runs exceeds the limit "
                f"of {MAX_SWEEP_RUNS}"
            )
        return self

    @property
    def total(self) -> int:
        return len(self.masses_kg) * len(self.peak_grades_deg) * len(self.strategies)


class SweepCreated(BaseModel):
    id: int
    total: int


class SweepCell(BaseModel):
    strategy: str
    mass_kg: float
    peak_grade_deg: float
    metrics: dict[str, Any]


class SweepSummary(BaseModel):
    """One sweep in the list of past sweeps (``GET /api/sweeps``): what ran, on which version, and its state."""

    id: int
    status: Literal["queued", "running", "done", "failed"]
    done: int
    total: int
    scenario: str
    calibration: str
    version: int | None
    masses_kg: list[float]
    peak_grades_deg: list[float]
    strategies: list[str]
    seed: int = 0
    noise: bool = True
    error: str | None = None
    created_at: datetime | None = None
    updated_at: datetime | None = None


class SweepStatus(SweepSummary):
    """A sweep with, once done, its cells: the run's summary metrics plus ``min_hill_speed_kmh``,
    ``time_to_climb_s`` and ``hill_distance_m`` (``backend.sim.sweep.run_cells``)."""

    cells: list[SweepCell] | None = None
    created_by: str = Field("", description="the signed-in user who started the sweep")


class Health(BaseModel):
    status: Literal["ok", "degraded"]
    version: str
    database: str
    simulator: str
    queued_simulations: int
