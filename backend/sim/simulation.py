"""``simulate()``: run a scenario with the TCU in the loop and return a ``SimulationResult``."""

from __future__ import annotations

from typing import Any, Literal, cast

import numpy as np

from backend.sim import kernel
from backend.sim.battery import PAPER_BATTERY, BatteryParams
from backend.sim.driver import DEFAULT_DRIVER, DriverParams
from backend.sim.estimation_metrics import METRIC_WINDOWS
from backend.sim.result import (
    SimulationResult,
    compute_metrics,
    detect_shifts,
    estimate_warnings,
    mass_range_warnings,
    road_warnings,
)
from backend.sim.scenarios import Scenario, get_scenario
from backend.tcu.calibration import TcuCalibration, default_calibration, from_dataset
from backend.truck.motor import PAPER_MOTOR, RPM_PER_RADPS, MotorParams, max_torque_nm
from backend.truck.sensors import DEFAULT_SENSORS, SensorParams, noise_samples
from backend.truck.vehicle import PAPER_VEHICLE, VehicleParams
from calib_store.model import Dataset

STRATEGIES = ("baseline", "adaptive")
Strategy = Literal["baseline", "adaptive"]


def as_strategy(name: str) -> Strategy:
    """``name`` as a strategy of :data:`STRATEGIES`; ``ValueError`` naming them otherwise."""
    if name not in STRATEGIES:
        raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {name!r}")
    return cast(Strategy, name)


def resolve_calibration(calibration: TcuCalibration | Dataset | None) -> TcuCalibration:
    """The typed calibration for ``calibration`` (``None``: ``paper-default``)."""
    if calibration is None:
        return default_calibration()
    if isinstance(calibration, TcuCalibration):
        return calibration
    if isinstance(calibration, Dataset):
        return from_dataset(calibration)
    raise TypeError(f"calibration must be a Dataset, a TcuCalibration or None, not {type(calibration).__name__}")


ENVELOPE_POINTS = 64


def motor_envelope(motor: MotorParams) -> dict[str, list[float]]:
    """The motor's torque envelope as points ``{speed_rpm, torque_nm}`` (the largest torque magnitude at each
    speed, motoring and generating alike), sampled from ``motor.max_torque_nm``: evenly over the speed range
    plus the corners (base speed, where the peak torque meets the power hyperbola, and the start of the
    taper to the maximum speed), so that straight lines between the points stay within 1 Nm of the envelope."""
    top = motor.max_speed_rpm
    corners = [motor.peak_power_w / motor.peak_torque_nm * RPM_PER_RADPS, top * (1.0 - motor.taper_fraction)]
    speeds = np.unique(np.concatenate([np.linspace(0.0, top, ENVELOPE_POINTS), [c for c in corners if 0 < c < top]]))
    torque = [max_torque_nm(motor, float(s) / RPM_PER_RADPS) for s in speeds]
    return {"speed_rpm": [round(float(s), 1) for s in speeds], "torque_nm": [round(float(t), 2) for t in torque]}


def simulate(
    scenario: str | Scenario,
    *,
    strategy: Strategy = "baseline",
    mass_kg: float | None = None,
    seed: int = 0,
    noise: bool = True,
    calibration: TcuCalibration | Dataset | None = None,
    vehicle: VehicleParams | None = None,
    motor: MotorParams | None = None,
    sensors: SensorParams | None = None,
    driver: DriverParams | None = None,
    battery: BatteryParams | None = None,
) -> SimulationResult:
    """Simulate ``scenario`` with the TCU in the loop.

    Parameters
    ----------
    scenario : str or Scenario
        A built-in scenario id (``"hill-10deg"``...) or a custom ``Scenario``.
    strategy : {"baseline", "adaptive"}
        ``baseline``: the economic schedule; ``adaptive``: plus the fuzzy offset from the estimated
        mass and gradient. The estimators run in both.
    mass_kg : float, optional
        Vehicle mass, kg (default: the scenario's).
    seed : int
        Seed of the sensor noise; the same seed gives the identical trace.
    noise : bool
        ``False``: ideal sensors (no noise, quantisation or accelerometer bias; the network's and the shaft
        speeds' delays and the tone wheels' lowest speed remain).
    calibration : Dataset or TcuCalibration, optional
        The TCU calibration (default: ``paper-default``).
    vehicle, motor, sensors : optional
        Plant and sensor parameters (defaults: Table 1, ``PAPER_MOTOR``, ``DEFAULT_SENSORS``);
        ``vehicle.mass_kg`` is replaced by ``mass_kg``.
    driver : DriverParams, optional
        The speed-following driver of scenarios with a ``target_speed`` (default
        ``DEFAULT_DRIVER``); ignored by pedal-profile scenarios.
    battery : BatteryParams, optional
        The traction battery (default ``PAPER_BATTERY``: 210 kWh, SOC 0.8 at the start).

    Returns
    -------
    SimulationResult
    """
    scn = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(scn, Scenario):
        raise TypeError("scenario must be a scenario id or a Scenario")
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {', '.join(STRATEGIES)}, got {strategy!r}")
    cal = resolve_calibration(calibration)
    mass = float(scn.mass_kg if mass_kg is None else mass_kg)
    if not (1000.0 <= mass <= 60000.0) or not np.isfinite(mass):
        raise ValueError(f"mass_kg must be within 1000..60000 kg, got {mass_kg}")
    veh = (vehicle or PAPER_VEHICLE)._replace(mass_kg=mass)
    veh = veh._replace(gear_ratios=np.asarray(veh.gear_ratios, dtype=np.float64))
    sens = sensors or DEFAULT_SENSORS
    if not (np.isfinite(sens.torque_delay_s) and 0.0 <= sens.torque_delay_s <= 1.0):
        raise ValueError(f"sensors.torque_delay_s must be within 0..1 s, got {sens.torque_delay_s}")
    if not noise:
        sens = sens.ideal()
    n = scn.n_steps
    dt = scn.dt_s
    t = np.arange(n) * dt
    out = np.empty((len(kernel.COLUMNS), n))
    energy = np.zeros(len(kernel.ENERGY_TERMS))
    drv = driver or DEFAULT_DRIVER
    if not (np.isfinite(drv.speed_lag_s) and 0.0 <= drv.speed_lag_s <= 10.0):
        raise ValueError(f"driver.speed_lag_s must be within 0..10 s, got {drv.speed_lag_s}")
    target_speed = scn.target_speed
    follow = target_speed is not None
    target = target_speed.sample(t + drv.preview_s) if target_speed is not None else np.zeros(1)
    mot = motor or PAPER_MOTOR
    road = scn.grade_over_distance
    road_x_m, road_sin = road.arrays() if road is not None else (None, None)
    kernel.run(
        veh,
        mot,
        battery or PAPER_BATTERY,
        sens,
        cal,
        strategy == "adaptive",
        dt,
        scn.grade.sample(t) if road is None else np.zeros(0),
        scn.mass_schedule_kg(t, mass),
        scn.pedal.sample(t),
        scn.brake.sample(t),
        noise_samples(seed, n),
        out,
        energy,
        follow,
        drv,
        target,
        road_x_m,
        road_sin,
    )
    trace = dict(zip(kernel.COLUMNS, out, strict=True))
    if target_speed is not None:
        trace["target_speed_kmh"] = target_speed.sample(t)
    energy_j = dict(zip(kernel.ENERGY_TERMS, energy.tolist(), strict=True))
    shifts = detect_shifts(trace)
    summary: dict[str, Any] = {
        "scenario": scn.id,
        "strategy": strategy,
        "mass_kg": mass,
        "duration_s": scn.duration_s,
        "dt_s": dt,
        "seed": seed,
        "noise": noise,
        "sensors": {k: (bool(v) if isinstance(v, bool | np.bool_) else float(v)) for k, v in sens._asdict().items()},
        "shifts": [s.as_dict() for s in shifts],
        "metrics": compute_metrics(trace, shifts, energy_j, dt, motor_max_speed_rpm=mot.max_speed_rpm),
        "metric_windows": METRIC_WINDOWS,
        "motor_envelope": motor_envelope(mot),
    }
    summary["warnings"] = (
        road_warnings(trace, road is not None)
        + estimate_warnings(trace)
        + mass_range_warnings(trace, cal.estimator.mass_min_kg, cal.estimator.mass_max_kg)
    )
    if road is not None:
        summary["grade_over_distance"] = {"x_m": list(road.x_m), "grade_sin": list(road.values)}
    if scn.load_changes:
        summary["load_changes"] = [{"t_s": t, "mass_kg": m} for t, m in scn.load_changes]
    if follow:
        err = trace["speed_kmh"] - trace["target_speed_kmh"]
        summary["metrics"]["speed_error_rms_kmh"] = round(float(np.sqrt(np.mean(err * err))), 4)
        summary["metrics"]["speed_error_max_kmh"] = round(float(np.max(np.abs(err))), 4)
    return SimulationResult(trace=trace, summary=summary, shifts=shifts, energy_j=energy_j)
