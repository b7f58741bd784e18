"""The TCU's nominal vehicle model: the parameters its estimators assume (calibration data).

The defaults are the paper's truck (``backend.truck.vehicle.PAPER_VEHICLE``, ``PAPER_MOTOR``): the
TCU is calibrated for the plant it drives. A model-mismatch study changes the plant, not these.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from backend.truck.motor import PAPER_MOTOR
from backend.truck.params import array, scalar, value, values
from backend.truck.vehicle import PAPER_VEHICLE, UNLOADED_MASS_KG
from calib_store.model import Dataset, Parameter

GROUP = "VehicleModel"


class VehicleModel(NamedTuple):
    """Nominal vehicle parameters known to the TCU (see ``backend.truck.vehicle.VehicleParams``)."""

    mass_unloaded_kg: float
    wheel_radius_m: float
    gear_ratios: np.ndarray
    final_drive: float
    driveline_eff: float
    roll_coeff: float
    drag_coeff: float
    frontal_area_m2: float
    air_density_kgpm3: float
    motor_max_speed_rpm: float
    rotor_inertia_kgm2: float
    wheel_inertia_kgm2: float


_v, _m = PAPER_VEHICLE, PAPER_MOTOR
_SCALARS = [
    ("VEH_MassUnloaded_kg", "mass_unloaded_kg", UNLOADED_MASS_KG, "kg", 1000.0, 60000.0, "unloaded mass m0"),
    ("VEH_WheelRadius_m", "wheel_radius_m", _v.wheel_radius_m, "m", 0.2, 1.0, "dynamic wheel radius rw"),
    ("VEH_FinalDrive", "final_drive", _v.final_drive, "-", 0.1, 20.0, "main reduction i0"),
    ("VEH_DrivelineEff", "driveline_eff", _v.driveline_eff, "-", 0.5, 1.0, "driveline efficiency ηT"),
    ("VEH_RollResCoeff", "roll_coeff", _v.roll_coeff, "-", 0.0, 0.05, "rolling resistance coefficient f"),
    ("VEH_DragCoeff", "drag_coeff", _v.drag_coeff, "-", 0.1, 2.0, "drag coefficient CD"),
    ("VEH_FrontalArea_m2", "frontal_area_m2", _v.frontal_area_m2, "m^2", 1.0, 20.0, "frontal area A"),
    ("VEH_AirDensity_kgpm3", "air_density_kgpm3", _v.air_density_kgpm3, "kg/m^3", 0.8, 1.5, "air density ρ"),
    (
        "VEH_MotorMaxSpeed_rpm",
        "motor_max_speed_rpm",
        _m.max_speed_rpm,
        "rpm",
        1000.0,
        30000.0,
        "motor maximum speed (upshift points are kept below each gear's limit)",
    ),
    (
        "VEH_RotorInertia_kgm2",
        "rotor_inertia_kgm2",
        _m.inertia_kgm2,
        "kg*m^2",
        0.0,
        10.0,
        "motor rotor inertia: δ·m = m + J_rotor·(ig·i0)²/rw² + J_wheels/rw² in gear",
    ),
    (
        "VEH_WheelInertia_kgm2",
        "wheel_inertia_kgm2",
        _v.wheel_inertia_kgm2,
        "kg*m^2",
        0.0,
        1000.0,
        "inertia of wheels, tyres, hubs, drums and axle shafts at the wheel speed (in gear and in neutral)",
    ),
]


def parameters() -> list[Parameter]:
    """The nominal vehicle parameters with their defaults (Table 1)."""
    out = [scalar(n, v, unit=u, group=GROUP, min=lo, max=hi, description=d) for n, _, v, u, lo, hi, d in _SCALARS]
    out.append(
        array(
            "VEH_GearRatio",
            _v.gear_ratios,
            unit="-",
            group=GROUP,
            x_label="gear",
            min=0.1,
            max=200.0,
            description="overall ratio of gears 1, 2, 3 (final drive included)",
        )
    )
    return out


def from_dataset(ds: Dataset) -> VehicleModel:
    """Typed nominal vehicle model from a dataset."""
    ratios = values(ds, "VEH_GearRatio")
    if ratios.shape != (3,):
        raise ValueError(f"parameter 'VEH_GearRatio' needs 3 values, has {ratios.size}")
    return VehicleModel(gear_ratios=ratios, **{f: value(ds, n) for n, f, *_ in _SCALARS})
