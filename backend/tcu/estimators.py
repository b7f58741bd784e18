"""Online estimation of vehicle mass and road gradient from what the TCU sees (section 3).

Inputs each step (a TCU measurement record): measured vehicle speed (output shaft), motor torque
from the vehicle network (delayed, noisy), engaged gear, whether torque flows (not shifting), pedal
and brake.  Outputs: estimated mass, gradient by the paper's calibration tables, gradient by the
vehicle model, and the selected gradient.

INITIAL VERSION — to be refined (see issue 3).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.sim.vehicle import G_MPS2
from backend.tcu.params import axis, curve, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP_MASS = "MassEstimation"
GROUP_GRADE = "GradeEstimation"

# state layout
E_MASS, E_GRADE_TABLE, E_GRADE_MODEL, E_GRADE = 0, 1, 2, 3
E_SPEED_F, E_ACCEL, E_PREV_V, E_INIT = 4, 5, 6, 7
E_TH0, E_TH1, E_P00, E_P01, E_P11 = 8, 9, 10, 11, 12
E_ACTIVE_T = 13
EST_STATE_SIZE = 16


class EstimatorCalibration(NamedTuple):
    """Calibration of the mass and gradient estimators."""

    lambda_min: float
    lambda_max: float
    error_norm_n: float
    init_mass_kg: float
    init_cov: float
    min_torque_nm: float
    min_speed_kmh: float
    accel_filter_s: float
    grade_filter_s: float
    comp_mass_kg: np.ndarray
    comp_dacc_mps2: np.ndarray
    grade_dacc_mps2: np.ndarray
    grade_sin: np.ndarray
    grade_source: float


_SCALARS = [
    ("MEST_LambdaMin", "lambda_min", 0.98, "-", 0.5, 1.0, GROUP_MASS, "smallest forgetting factor"),
    ("MEST_LambdaMax", "lambda_max", 0.9995, "-", 0.5, 1.0, GROUP_MASS, "largest forgetting factor"),
    ("MEST_ErrorNorm_N", "error_norm_n", 3000.0, "N", 1.0, 1e6, GROUP_MASS,
     "prediction error at which the forgetting factor reaches its minimum"),
    ("MEST_InitMass_kg", "init_mass_kg", 14_400.0, "kg", 1000.0, 60000.0, GROUP_MASS, "initial mass estimate"),
    ("MEST_InitCov", "init_cov", 1e8, "kg^2", 1.0, 1e12, GROUP_MASS, "initial covariance of the mass"),
    ("MEST_MinTorque_Nm", "min_torque_nm", 50.0, "Nm", 0.0, 600.0, GROUP_MASS, "no update below this torque"),
    ("MEST_MinSpeed_kmh", "min_speed_kmh", 1.0, "km/h", 0.0, 50.0, GROUP_MASS, "no update below this speed"),
    ("GEST_AccelFilter_s", "accel_filter_s", 0.3, "s", 0.0, 5.0, GROUP_GRADE, "acceleration low-pass"),
    ("GEST_ModelFilter_s", "grade_filter_s", 0.3, "s", 0.0, 5.0, GROUP_GRADE, "model gradient low-pass"),
    ("GEST_Source", "grade_source", 1.0, "-", 0.0, 1.0, GROUP_GRADE,
     "gradient the TCU uses: 0 calibration tables, 1 vehicle model"),
]


def parameters() -> list[Parameter]:
    """Estimator parameters with their defaults."""
    out = [scalar(n, v, unit=u, group=grp, min=lo, max=hi, description=d)
           for n, _, v, u, lo, hi, grp, d in _SCALARS]
    out.append(curve("GEST_DaccComp_mps2", [6800.0, 14400.0, 22000.0], [0.0, 0.0, 0.0], unit="m/s^2",
                     unit_x="kg", x_label="mass", group=GROUP_GRADE, min=-10.0, max=10.0,
                     description="compensation of Δa = acc0 − acc over the estimated mass"))
    out.append(curve("GEST_GradeTable_sin", [-2.0, 0.0, 2.0], [-2.0 / G_MPS2, 0.0, 2.0 / G_MPS2], unit="sin",
                     unit_x="m/s^2", x_label="compensated Δa", group=GROUP_GRADE, min=-0.5, max=0.5,
                     description="gradient sin α over the compensated acceleration difference"))
    return out


def from_dataset(ds: Dataset) -> EstimatorCalibration:
    """Typed estimator calibration from a dataset."""
    return EstimatorCalibration(
        comp_mass_kg=axis(ds, "GEST_DaccComp_mps2"), comp_dacc_mps2=values(ds, "GEST_DaccComp_mps2"),
        grade_dacc_mps2=axis(ds, "GEST_GradeTable_sin"), grade_sin=values(ds, "GEST_GradeTable_sin"),
        **{f: value(ds, n) for n, f, *_ in _SCALARS})


@njit(cache=True)
def estimator_init(state, cal, veh):
    """Reset the estimator state."""
    state[:] = 0.0
    state[E_MASS] = cal.init_mass_kg
    state[E_TH0] = cal.init_mass_kg
    state[E_P00] = cal.init_cov
    state[E_P11] = cal.init_cov * 0.01


@njit(cache=True)
def estimator_step(state, cal, veh, speed_kmh, torque_nm, gear, torque_flows, brake_pct, dt_s):
    """One 10 ms update from the measurement record; results in ``state[E_MASS]`` etc."""
    v = speed_kmh / 3.6
    if state[E_INIT] == 0.0:
        state[E_PREV_V] = v
        state[E_SPEED_F] = v
        state[E_INIT] = 1.0
    raw_acc = (v - state[E_PREV_V]) / dt_s
    state[E_PREV_V] = v
    k = dt_s / (cal.accel_filter_s + dt_s)
    state[E_ACCEL] += k * (raw_acc - state[E_ACCEL])
    acc = state[E_ACCEL]
    ratio = veh.gear_ratios[gear - 1] * veh.final_drive
    if torque_nm >= 0:
        ft = torque_nm * ratio * veh.driveline_eff / veh.wheel_radius_m
    else:
        ft = torque_nm * ratio / (veh.driveline_eff * veh.wheel_radius_m)
    fa = 0.5 * veh.air_density_kgpm3 * veh.drag_coeff * veh.frontal_area_m2 * v * abs(v)
    ok = torque_flows and brake_pct <= 0.0 and torque_nm > cal.min_torque_nm and speed_kmh > cal.min_speed_kmh
    if ok:
        # joint RLS on theta = [m, m·sinα]: y = Ft − Fa = m·(g·f + acc) + (m·sinα)·g
        y = ft - fa
        p0 = G_MPS2 * veh.roll_coeff + acc
        p1 = G_MPS2
        e = y - (p0 * state[E_TH0] + p1 * state[E_TH1])
        lam = cal.lambda_max - (cal.lambda_max - cal.lambda_min) * min((e / cal.error_norm_n) ** 2, 1.0)
        P00, P01, P11 = state[E_P00], state[E_P01], state[E_P11]
        Pp0 = P00 * p0 + P01 * p1
        Pp1 = P01 * p0 + P11 * p1
        den = lam + p0 * Pp0 + p1 * Pp1
        k0 = Pp0 / den
        k1 = Pp1 / den
        state[E_TH0] += k0 * e
        state[E_TH1] += k1 * e
        state[E_P00] = (P00 - k0 * Pp0) / lam
        state[E_P01] = (P01 - k0 * Pp1) / lam
        state[E_P11] = (P11 - k1 * Pp1) / lam
        m = min(max(state[E_TH0], 1000.0), 60000.0)
        state[E_MASS] = m
        state[E_ACTIVE_T] += dt_s
    m = state[E_MASS]
    if torque_flows and brake_pct <= 0.0 and speed_kmh > cal.min_speed_kmh:
        g_model = (ft - fa - m * acc) / (m * G_MPS2) - veh.roll_coeff
        kg = dt_s / (cal.grade_filter_s + dt_s)
        state[E_GRADE_MODEL] += kg * (g_model - state[E_GRADE_MODEL])
        m0 = veh.mass_unloaded_kg
        acc0 = (ft - m0 * G_MPS2 * veh.roll_coeff - fa) / m0
        dacc = acc0 - acc - np.interp(m, cal.comp_mass_kg, cal.comp_dacc_mps2)
        state[E_GRADE_TABLE] += kg * (np.interp(dacc, cal.grade_dacc_mps2, cal.grade_sin) - state[E_GRADE_TABLE])
    state[E_GRADE] = state[E_GRADE_MODEL] if cal.grade_source >= 0.5 else state[E_GRADE_TABLE]
