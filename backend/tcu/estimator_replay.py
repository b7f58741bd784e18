"""The estimators over a recorded drive: :func:`estimate_log` runs the very step the simulator's kernel runs
(``backend.tcu.estimator_step.estimator_step``, compiled) over a :class:`MeasurementLog` and exports its
outputs and internal signals (``LOG_SIGNALS``), for the auto-calibration, the torque-delay identification and
diagnostics.

Without a calibration it runs on ``paper-default``'s (``backend.tcu.calibration``): this module imports the
calibration, which the estimators' own modules do not, so there is no cycle.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.tcu.calibration import default_calibration
from backend.tcu.estimator_state import (
    C_ON,
    C_REFUTED,
    C_Z,
    CHK,
    CHK_END,
    E_GRADE,
    E_GRADE_LAG,
    E_GRADE_MODEL,
    E_GRADE_STD,
    E_GRADE_STD_SLOW,
    E_GRADE_TABLE,
    E_GRADE_VALID,
    E_MASS,
    E_MASS_CONVERGED,
    E_MASS_LAG,
    E_MASS_VALID,
    E_MOVING,
    E_VALID,
    EST_STATE_SIZE,
    LF,
    MASS,
    RC,
    RC_END,
    RC_LLR,
    RC_MU,
    RC_REFUTED,
    RC_SINCE,
    TAB,
)
from backend.tcu.estimator_step import estimator_init, estimator_step, mass_published_rel_std
from backend.tcu.grade_estimator import T_ACC, T_ACC0, T_DACC, T_DACC_C
from backend.tcu.launch_fit import LF_DONE, LF_M, LF_MOVE_S, LF_N, LF_READY, LF_RMS, LF_S, LF_SD_REL, LF_WARM
from backend.tcu.mass_estimator import M_LAM, M_NU, M_R, M_REL, M_SV, MASS_STATE_SIZE, X_WD, load_of, mass_of
from backend.tcu.measurement import MeasurementLog, TcuMeasurement
from backend.tcu.road_modes import imm_on

# internal signals exported by estimate_log (for the auto-calibration and diagnostics)
LOG_SIGNALS = (
    "mass_est_kg",
    "grade_sin_est",
    "grade_sin_est_table",
    "grade_sin_est_model",
    "mass_converged",
    "acc0_mps2",
    "acc_mps2",
    "dacc_mps2",
    "dacc_comp_mps2",
    "valid",
    "moving",
    "mass_lambda",
    "mass_rel_std",
    "load_mps2",
    "mass_raw_kg",
    "grade_rate_ps",
    "grade_model_std_sin",
    "speed_noise_est_kmh",
    "mass_est_valid",
    "grade_sin_est_valid",
    "launch_fit_mass_kg",
    "launch_fit_rel_std",
    "launch_fit_sin",
    "launch_fit_ready",
    "launch_fit_rms",
    "launch_fit_samples",
    "launch_fit_done",
    "launch_fit_moving_s",
    "shift_check_z",
    "mass_refuted",
    "road_check_llr",
    "road_refuted",
    "mass_published_rel_std",
    "road_check_mass_kg",
    "road_check_rel_std",
    "speed_innovation_nis",
    "speed_innovation_var",
    "fast_road_prob",
    "shift_check_mass_kg",
    "shift_check_rel_std",
    "grade_model_std_slow_sin",
    "grade_model_lag_sin",
    "mass_lag_rel",
)


@njit(cache=True, error_model="numpy")
def _estimate_log(cal, veh, speed_kmh, torque_nm, gear, phase, pedal, brake, press, dt_s, out):
    state = np.zeros(EST_STATE_SIZE)
    estimator_init(state, cal, veh)
    ms0 = MASS
    tb0 = TAB
    lf0 = LF
    for k in range(speed_kmh.size):
        meas = TcuMeasurement(speed_kmh[k], torque_nm[k], gear[k], phase[k], pedal[k], brake[k], press[k])
        estimator_step(state, cal, veh, meas, dt_s)
        out[0, k] = state[E_MASS] if state[E_MASS_VALID] > 0.0 else np.nan
        out[1, k] = state[E_GRADE]
        out[2, k] = state[E_GRADE_TABLE]
        out[3, k] = state[E_GRADE_MODEL]
        out[4, k] = state[E_MASS_CONVERGED]
        out[5, k] = state[tb0 + T_ACC0]
        out[6, k] = state[tb0 + T_ACC]
        out[7, k] = state[tb0 + T_DACC]
        out[8, k] = state[tb0 + T_DACC_C]
        out[9, k] = state[E_VALID]
        out[10, k] = state[E_MOVING]
        out[11, k] = state[ms0 + M_LAM]
        out[12, k] = state[ms0 + M_REL]
        out[13, k] = load_of(state[ms0 : ms0 + MASS_STATE_SIZE])
        out[14, k] = mass_of(state[ms0 : ms0 + MASS_STATE_SIZE])
        out[15, k] = state[ms0 + X_WD] / 9.81
        out[16, k] = state[E_GRADE_STD]
        out[17, k] = 3.6 * np.sqrt(max(state[ms0 + M_R], 0.0))
        out[18, k] = state[E_MASS_VALID]
        out[19, k] = state[E_GRADE_VALID]
        fitted = state[lf0 + LF_WARM] > 0.0 and state[lf0 + LF_N] > 0.0
        out[20, k] = state[lf0 + LF_M] if fitted else np.nan
        out[21, k] = state[lf0 + LF_SD_REL] if fitted else np.nan
        out[22, k] = state[lf0 + LF_S] if fitted else np.nan
        out[23, k] = state[lf0 + LF_READY]
        out[24, k] = state[lf0 + LF_RMS] if fitted else np.nan
        out[25, k] = state[lf0 + LF_N]
        out[26, k] = state[lf0 + LF_DONE]
        out[27, k] = state[lf0 + LF_MOVE_S] if fitted else np.nan
        out[28, k] = state[C_Z]
        state[C_Z] = np.nan
        out[29, k] = state[C_REFUTED]
        out[30, k] = state[RC_LLR] if state[RC_SINCE] <= cal.road_check_s else np.nan  # while recent
        out[31, k] = state[RC_REFUTED]
        out[32, k] = mass_published_rel_std(state, cal)
        out[33, k] = mass_of(state[RC:RC_END])
        out[34, k] = state[RC + M_REL]
        out[35, k] = state[ms0 + M_NU]
        out[36, k] = state[ms0 + M_SV]
        out[37, k] = state[RC_MU] if imm_on(cal) else np.nan
        chk_on = state[C_ON] > 0.0
        out[38, k] = mass_of(state[CHK:CHK_END]) if chk_on else np.nan
        out[39, k] = state[CHK + M_REL] if chk_on else np.nan
        out[40, k] = state[E_GRADE_STD_SLOW]
        out[41, k] = state[E_GRADE_LAG]
        out[42, k] = state[E_MASS_LAG]


def estimate_log(log: MeasurementLog, cal=None, veh=None, dt_s: float = 0.01) -> dict[str, np.ndarray]:
    """Run the estimators over a recorded :class:`MeasurementLog` (same compiled code as the kernel).

    Parameters
    ----------
    log : MeasurementLog
        The TCU inputs per step (e.g. ``measurement_log(...)`` or ``measurements_from_trace(trace)``).
    cal : EstimatorCalibration, optional
        Default: ``paper-default``'s.
    veh : VehicleModel, optional
        The TCU's nominal vehicle model (default: ``paper-default``'s).
    dt_s : float
        Sample time of the log, s.

    Returns
    -------
    dict
        One array per name in ``LOG_SIGNALS`` (estimates and internal signals: acc0, acc, Δa,
        compensated Δa in m/s², the enable flags, the RLS forgetting factor, the launch fit's mass (kg),
        relative σ, sin α, residual RMS (in speed-noise units) and moving time — NaN outside a fitted
        launch window —, its window's samples, whether the window has ended and whether it has handed
        its mass over ...).
    """
    if cal is None or veh is None:
        dc = default_calibration()
        cal = cal if cal is not None else dc.estimator
        veh = veh if veh is not None else dc.vehicle
    if not (0.0 < dt_s <= 0.1):
        raise ValueError(f"dt_s must be in (0, 0.1] s, got {dt_s}")
    out = np.empty((len(LOG_SIGNALS), len(log)))
    _estimate_log(
        cal,
        veh,
        log.speed_kmh,
        log.torque_nm,
        log.gear,
        log.shift_phase,
        log.pedal_pct,
        log.brake_pct,
        log.brake_pressure_bar,
        float(dt_s),
        out,
    )
    return dict(zip(LOG_SIGNALS, out, strict=True))


__all__ = ["LOG_SIGNALS", "estimate_log"]
