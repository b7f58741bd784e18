"""Online estimation of vehicle mass and road gradient from what the TCU sees (paper section 3).

Inputs each step: a :class:`~backend.tcu.measurement.TcuMeasurement` — measured speed (output
shaft), motor torque from the network (delayed, noisy), engaged gear, shift phase, pedal, brake.
Never the plant's mass or gradient. Outputs in the state vector: ``E_MASS`` (kg),
``E_GRADE_TABLE`` (sin α, the paper's calibration tables), ``E_GRADE_MODEL`` (sin α, Kalman
filter on the vehicle model) and ``E_GRADE`` (the one ``GEST_Source`` selects). Both gradient
estimators always run.

Pipeline per 10 ms step
-----------------------
1. *Alignment.* The network torque arrives ``MEST_TorqueDelay_s`` late. The torque received now
   acted over the interval that ends at the speed sample ``D = delay/dt`` steps ago, under the
   gear and shift phase reported at the sample that began it. Ring buffers of speed, gear, phase and brake
   pair them; all estimators run on the aligned sample (20 ms behind), the model gradient is
   extrapolated back to the present with its rate.
2. *Force.* ``Ft = Tm·ig·ηT/rw`` (÷ηT when regenerating), 0 while the gearbox is in neutral
   (disengage, select, sync) — the motor torque there only synchronises the rotor.
3. *Mass and road load*, jointly: :mod:`backend.tcu.mass_estimator` (least squares with the
   paper's variable forgetting factor, Eq. 2–3, the road load a state beside the mass; held once
   converged). Its road load is the model-based gradient.
4. *Gradient by the paper's tables*: :mod:`backend.tcu.grade_estimator`.

Everything is ``numba.njit``: the simulator kernel calls :func:`estimator_step` each step, and
:func:`estimate_log` runs the very same function over a recorded :class:`MeasurementLog`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.grade_estimator import (
    T_ACC,
    T_ACC0,
    T_DACC,
    T_DACC_C,
    T_VALID_T,
    TABLE_STATE_SIZE,
    sin_from_load,
    table_init,
    table_step,
)
from backend.tcu.launch_fit import (
    LF_CLOCK,
    LF_COV_MS,
    LF_DONE,
    LF_M,
    LF_MOVE_S,
    LF_N,
    LF_OPEN,
    LF_READY,
    LF_REFUSED,
    LF_RMS,
    LF_S,
    LF_SD_REL,
    LF_STATE_SIZE,
    LF_VAR_S,
    LF_WARM,
    launch_fit_init,
    launch_fit_step,
)
from backend.tcu.mass_estimator import (
    M_DIST,
    M_EXCITE_T,
    M_FMAX,
    M_HELD,
    M_LAM,
    M_LEARNT,
    M_MASS,
    M_MROT,
    M_NU,
    M_PUBLISHED,
    M_R,
    M_RECONF,
    M_REL,
    M_SV,
    M_VALID,
    MASS_STATE_SIZE,
    RECONF_ROAD,
    RECONF_STOP,
    X_TH,
    X_W,
    X_WD,
    _load_var,
    accel_std,
    inject_launch_fit,
    load_of,
    load_share,
    mass_init,
    mass_of,
    mass_rel_std,
    mass_step,
    to_confirm,
)
from backend.tcu.mass_estimator import P0 as _P0
from backend.tcu.measurement import (
    PH_DISENGAGE,
    PH_SELECT,
    PH_SYNC,
    MeasurementLog,
    TcuMeasurement,
)
from backend.truck.params import axis, curve, scalar, table_map, value, values

# the TCU's assumed sensor characteristics are the sensors' specification (one source)
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE, UNLOADED_MASS_KG
from calib_store.model import Dataset, Parameter

GROUP_MASS = "MassEstimation"
GROUP_GRADE = "GradeEstimation"

# ---- state layout: outputs first (the interface), then the aligned record, then sub-states ----
E_MASS, E_GRADE_TABLE, E_GRADE_MODEL, E_GRADE = 0, 1, 2, 3
E_MASS_CONVERGED, E_STEP, E_FORCE, E_ALIGNED_V, E_VALID, E_MOVING, E_GRADE_STD = 4, 5, 6, 7, 8, 9, 10
# validity of the outputs (1: known; 0: not yet known — the value outputs are then NaN), the net
# known force and the acceleration the filter infers (the observables the adaptive strategy uses
# while the mass is not known), and whether the gradient is estimated through braking
E_MASS_VALID, E_GRADE_VALID, E_FNET, E_ACC, E_TABLE_FRESH = 11, 12, 13, 14, 15
RING = 16  # ring-buffer length: torque delays up to (RING − 2)·dt
_OFF_RING = 16
_R_V, _R_GEAR, _R_PHASE, _R_BRAKE, _R_PRESS, _R_TORQUE = (_OFF_RING + i * RING for i in range(6))
_OFF_MASS = _OFF_RING + 6 * RING
_OFF_TAB = _OFF_MASS + MASS_STATE_SIZE
_OFF_LF = _OFF_TAB + TABLE_STATE_SIZE
# the shift test (MEST_ShiftCheckZ): a copy of the mass filter run through a shift, then its flags
_OFF_CHK = _OFF_LF + LF_STATE_SIZE
_C_ON, _C_AFTER_S, _C_Z, _C_REFUTED = (_OFF_CHK + MASS_STATE_SIZE + i for i in range(4))
# the road test (MEST_RoadCheckLlr): a shadow of the mass filter whose road may change fast, and the
# log-likelihood ratio of its innovations against the filter's
_OFF_RC = _OFF_CHK + MASS_STATE_SIZE + 4
_RC_LLR, _RC_SINCE, _RC_REFUTED, _RC_MU, _RC_C1, _RC_C2 = (_OFF_RC + MASS_STATE_SIZE + i for i in range(6))
_RC_SCR = _OFF_RC + MASS_STATE_SIZE + 6  # scratch of the mixing: both states (4 + 4) and covariances (16 + 16)
# the gradient's 1σ of the slow road mode alone (before the two modes' spread; a diagnostic)
_E_GRADE_STD_SLOW = _RC_SCR + 40
# the slow mode's lag the band counts (sin α; a diagnostic), and the low-pass of its square's estimate
_E_GRADE_LAG, _E_GRADE_LAG2_LP = _RC_SCR + 41, _RC_SCR + 42
# the published mass's lag behind the fast road mode's (relative; in the published σ)
_E_MASS_LAG = _RC_SCR + 43
EST_STATE_SIZE = _RC_SCR + 44


class EstimatorCalibration(NamedTuple):
    """Calibration of the mass and gradient estimators (each field: see ``parameters()``)."""

    lambda_min: float
    lambda_max: float
    error_norm: float
    init_mass_kg: float
    init_std_kg: float
    init_grade_std_sin: float
    init_grade_rate_sin: float
    min_speed_kmh: float
    mass_min_kg: float
    mass_max_kg: float
    conv_std: float
    output_std: float
    output_grade_std: float
    conv_window_s: float
    hold_converged: float
    relearn_s: float
    torque_delay_s: float
    speed_noise_kmh: float
    speed_res_kmh: float
    torque_noise_nm: float
    load_jerk: float
    noise_adapt_s: float
    load_jerk_published: float
    grade_min_speed_kmh: float
    grade_output_std: float
    grade_settle_s: float
    accel_filter_s: float
    table_filter_s: float
    grade_source: float
    torque_delay_std_s: float
    vff_filter_s: float
    confirm_s: float
    load_speed_ref_kmh: float
    launch_distance_m: float
    excite_accel_mps2: float
    load_change_std_kg: float
    excite_filter_s: float
    excite_hold_s: float
    brake_gain_npbar: float
    brake_gain_std: float
    brake_min_bar: float
    launch_fit_std: float
    launch_fit_distance_m: float
    launch_fit_window_s: float
    launch_fit_every_s: float
    launch_fit_min_move_s: float
    launch_fit_rms: float
    launch_fit_consist_z: float
    launch_fit_grade_rate: float
    shift_check_z: float
    shift_check_s: float
    shift_check_prior_std: float
    road_check_jerk: float
    road_check_llr: float
    road_check_s: float
    road_check_tau_s: float
    force_gain_std: float
    fast_road_rate_ps: float
    fast_road_hold_s: float
    ramp_end_m: float
    comp_mass_kg: np.ndarray
    comp_acc0_mps2: np.ndarray
    comp_dacc_mps2: np.ndarray
    grade_dacc_mps2: np.ndarray
    grade_sin: np.ndarray


# (name, field, default, unit, min, max, group, description)
_SCALARS = [
    (
        "MEST_LambdaMin",
        "lambda_min",
        0.9,
        "-",
        0.5,
        1.0,
        GROUP_MASS,
        "smallest forgetting factor of the mass (Eq. 3), per 10 ms update, while the mass is to be "
        "confirmed after a stop (loading happens at standstill)",
    ),
    (
        "MEST_LambdaMax",
        "lambda_max",
        1.0,
        "-",
        0.5,
        1.0,
        GROUP_MASS,
        "largest forgetting factor of the mass (Eq. 3), per 10 ms update",
    ),
    (
        "MEST_ErrorNorm",
        "error_norm",
        6.0,
        "-",
        2.5,
        1e4,
        GROUP_MASS,
        "VFF law: averaged normalised innovation ν²/S (about 1 when the model fits; nothing is forgotten "
        "up to 2) at which the forgetting factor reaches its minimum",
    ),
    (
        "MEST_VffFilter_s",
        "vff_filter_s",
        0.2,
        "s",
        0.01,
        10.0,
        GROUP_MASS,
        "VFF law: time over which the normalised innovation is averaged",
    ),
    (
        "MEST_LoadChangeStd_kg",
        "load_change_std_kg",
        10000.0,
        "kg",
        0.0,
        60000.0,
        GROUP_MASS,
        "after a stop of MEST_Relearn_s the mass is taken as uncertain by this much (a load change, 1σ towards "
        "unloading, bounded by MEST_MassMin_kg) while the road load per unit mass under the truck is held; the "
        "variable forgetting factor adds to it when the innovations show a larger change",
    ),
    (
        "MEST_Confirm_s",
        "confirm_s",
        1.0,
        "s",
        0.0,
        60.0,
        GROUP_MASS,
        "after a stop of MEST_Relearn_s the mass is unknown until the truck has driven this long with "
        "innovations the noise explains and the (re-learnt) mass certain again",
    ),
    (
        "MEST_InitMass_kg",
        "init_mass_kg",
        UNLOADED_MASS_KG,
        "kg",
        1000.0,
        60000.0,
        GROUP_MASS,
        "initial mass estimate (unloaded: until the mass is learnt, extra load shows as road load)",
    ),
    (
        "MEST_InitStd_kg",
        "init_std_kg",
        8000.0,
        "kg",
        1.0,
        60000.0,
        GROUP_MASS,
        "initial standard deviation of the mass (sets the initial covariance P0)",
    ),
    (
        "MEST_InitGradeStd_sin",
        "init_grade_std_sin",
        0.1,
        "sin",
        1e-4,
        1.0,
        GROUP_MASS,
        "standard deviation of the gradient when the estimator (re)starts moving",
    ),
    (
        "MEST_InitGradeRate_sin",
        "init_grade_rate_sin",
        0.01,
        "sin/s",
        0.0,
        1.0,
        GROUP_MASS,
        "standard deviation of the gradient rate when the estimator (re)starts moving",
    ),
    ("MEST_MinSpeed_kmh", "min_speed_kmh", 0.3, "km/h", 0.0, 50.0, GROUP_MASS, "no update below this speed"),
    ("MEST_MassMin_kg", "mass_min_kg", 4000.0, "kg", 1000.0, 60000.0, GROUP_MASS, "lower bound of the estimate"),
    ("MEST_MassMax_kg", "mass_max_kg", 30000.0, "kg", 1000.0, 60000.0, GROUP_MASS, "upper bound of the estimate"),
    (
        "MEST_ConvStd",
        "conv_std",
        0.006,
        "-",
        1e-4,
        1.0,
        GROUP_MASS,
        "converged (and held) when the relative std of the mass stays below this",
    ),
    (
        "MEST_OutputStd",
        "output_std",
        0.025,
        "-",
        1e-4,
        10.0,
        GROUP_MASS,
        "the estimate is published once its relative std (1σ) is below this; before, the mass is not known "
        "(NaN), and the trace's mass_est_std_kg gives the published one's uncertainty (0.04 until "
        "December 2026: driver launches were then published up to 8.8 % off)",
    ),
    (
        "MEST_OutputGradeStd_sin",
        "output_grade_std",
        0.005,
        "sin",
        0.0,
        1.0,
        GROUP_MASS,
        "the estimate is output once its relative std times the largest traction acceleration seen, "
        "over g, is below this (its share in the model gradient); 0: off",
    ),
    (
        "MEST_ConvWindow_s",
        "conv_window_s",
        0.5,
        "s",
        0.0,
        10.0,
        GROUP_MASS,
        "time the relative std must stay below MEST_ConvStd",
    ),
    (
        "MEST_HoldConverged",
        "hold_converged",
        1.0,
        "-",
        0.0,
        1.0,
        GROUP_MASS,
        "1: hold the mass once converged; 0: keep updating",
    ),
    (
        "MEST_Relearn_s",
        "relearn_s",
        5.0,
        "s",
        0.5,
        1e6,
        GROUP_MASS,
        "a standstill this long (long enough to load or unload) makes the mass to be confirmed at the next launch",
    ),
    (
        "MEST_TorqueDelay_s",
        "torque_delay_s",
        DEFAULT_SENSORS.torque_delay_s,
        "s",
        0.0,
        0.14,
        GROUP_MASS,
        "network delay of the torque signal (aligns torque with speed; a delay between two steps interpolates the "
        "torque received between them)",
    ),
    (
        "MEST_ExciteAccel_mps2",
        "excite_accel_mps2",
        0.3,
        "m/s^2",
        0.0,
        10.0,
        GROUP_MASS,
        "once published, the mass learns only from force changes faster than a road can mimic: the force "
        "departing from its MEST_ExciteFilter_s low-pass by more than this acceleration; 0: always learns",
    ),
    ("MEST_ExciteFilter_s", "excite_filter_s", 0.5, "s", 0.01, 10.0, GROUP_MASS, "time constant of that low-pass"),
    (
        "MEST_ExciteHold_s",
        "excite_hold_s",
        0.5,
        "s",
        0.0,
        10.0,
        GROUP_MASS,
        "the mass goes on learning this long after such a force change (while the speed answers it)",
    ),
    (
        "MEST_TorqueDelayStd_s",
        "torque_delay_std_s",
        0.02,
        "s",
        0.0,
        0.1,
        GROUP_MASS,
        "uncertainty of that delay: a changing force is trusted less by its rate times this",
    ),
    (
        "MEST_BrakeGain_Npbar",
        "brake_gain_npbar",
        DEFAULT_SENSORS.brake_gain_npbar,
        "N/bar",
        0.0,
        1e6,
        GROUP_MASS,
        "nominal brake force at the wheels per bar of the brake-pressure signal (36,000 Nm at 10 bar); "
        "0: no brake signal (the estimate pauses while braking)",
    ),
    (
        "MEST_BrakeGainStd",
        "brake_gain_std",
        0.1,
        "-",
        0.0,
        1.0,
        GROUP_MASS,
        "relative uncertainty of that gain (lining friction): the mass is kept while braking, the road "
        "load goes on with this much force uncertainty",
    ),
    (
        "MEST_BrakeMinPressure_bar",
        "brake_min_bar",
        0.1,
        "bar",
        0.0,
        10.0,
        GROUP_MASS,
        "a brake pressure above this means braking (the signal's noise stays below it when the brake is off)",
    ),
    (
        "GEST_SpeedNoise_kmh",
        "speed_noise_kmh",
        DEFAULT_SENSORS.speed_noise_kmh,
        "km/h",
        1e-4,
        5.0,
        GROUP_GRADE,
        "estimator: speed sensor noise σ",
    ),
    (
        "GEST_SpeedRes_kmh",
        "speed_res_kmh",
        DEFAULT_SENSORS.speed_resolution_kmh,
        "km/h",
        0.0,
        5.0,
        GROUP_GRADE,
        "estimator: speed sensor resolution",
    ),
    (
        "GEST_TorqueNoise_Nm",
        "torque_noise_nm",
        DEFAULT_SENSORS.torque_noise_nm,
        "Nm",
        0.0,
        100.0,
        GROUP_GRADE,
        "estimator: torque signal noise σ",
    ),
    (
        "GEST_LoadJerk",
        "load_jerk",
        0.0015,
        "sin/s/sqrt(s)",
        0.0,
        10.0,
        GROUP_GRADE,
        "estimator: random walk of the gradient rate (lag vs noise of the model gradient)",
    ),
    (
        "GEST_NoiseAdapt_s",
        "noise_adapt_s",
        1.0,
        "s",
        0.0,
        1e4,
        GROUP_GRADE,
        "time over which the speed noise is learnt from the innovations (the calibrated noise is the floor); 0: off",
    ),
    (
        "MEST_LaunchFitStd",
        "launch_fit_std",
        0.015,
        "-",
        0.0,
        0.5,
        GROUP_MASS,
        "launch fit (mass and road load fitted to the speed from standstill, the breakaway included): its "
        "mass is handed to the filter once its relative standard deviation (speed noise, torque noise and "
        "the delay's and brake gain's uncertainty considered) is below this; 0: launch fit off",
    ),
    (
        "MEST_LaunchFitDistance_m",
        "launch_fit_distance_m",
        5.0,
        "m",
        0.0,
        100.0,
        GROUP_MASS,
        "the launch fit takes the road load as constant: its window ends after this distance from standstill",
    ),
    (
        "MEST_LaunchFitWindow_s",
        "launch_fit_window_s",
        8.0,
        "s",
        0.5,
        10.0,
        GROUP_MASS,
        "longest launch-fit window from the last standstill without pedal (it also ends at a shift or braking)",
    ),
    ("MEST_LaunchFitEvery_s", "launch_fit_every_s", 0.2, "s", 0.01, 5.0, GROUP_MASS, "launch fit: refit period"),
    (
        "MEST_LaunchFitMinMove_s",
        "launch_fit_min_move_s",
        1.0,
        "s",
        0.0,
        10.0,
        GROUP_MASS,
        "launch fit: the fitted model must have moved this long before its mass is handed over",
    ),
    (
        "MEST_LaunchFitRms",
        "launch_fit_rms",
        1.15,
        "-",
        1.0,
        10.0,
        GROUP_MASS,
        "launch fit: largest residual RMS, in units of the speed noise, for the fit to count (a road that "
        "changed within the window leaves residuals a constant road cannot explain)",
    ),
    (
        "MEST_LaunchFitGradeRate_ps",
        "launch_fit_grade_rate",
        0.0,
        "sin/s",
        0.0,
        1.0,
        GROUP_MASS,
        "launch fit: 1σ of a gradient drift in time over the window, counted in its uncertainty. A road changes "
        "with position, so 0 (default) takes it as constant over the few metres of a launch; a scenario's "
        "gradient over time can change under a crawling truck, and a force ramp cannot be told from that: "
        "0.001 already keeps a gentle launch's fit from being handed over (the filter then learns at the shift)",
    ),
    (
        "MEST_LaunchFitConsistZ",
        "launch_fit_consist_z",
        3.5,
        "-",
        1.0,
        1e6,
        GROUP_MASS,
        "launch fit: with a constant road each refit may move from an earlier, less certain one only by what "
        "that one did not know (√(σ_then² − σ_now²)); a launch whose fit moves by more than this many σ had "
        "its road change in the window and is not handed over",
    ),
    (
        "MEST_ShiftCheckZ",
        "shift_check_z",
        3.0,
        "-",
        0.0,
        1e6,
        GROUP_MASS,
        "a shift tests the published mass: the torque interruption teaches the mass whatever the road did before "
        "it, so a copy of the filter with the mass forgotten is run through each shift; when its mass and the "
        "published one differ by more than this many σ (both σ counted), the published mass is refuted, marked "
        "not known and re-learnt from the shift on; 0: off",
    ),
    (
        "MEST_ShiftCheck_s",
        "shift_check_s",
        1.0,
        "s",
        0.1,
        10.0,
        GROUP_MASS,
        "shift test: time after the gear is engaged again over which the copy goes on learning before the test",
    ),
    (
        "MEST_ShiftCheckPriorStd",
        "shift_check_prior_std",
        1.0,
        "-",
        0.01,
        10.0,
        GROUP_MASS,
        "shift test: the copy's mass starts uninformed, centred on MEST_MassMin_kg…MEST_MassMax_kg (in 1/m) with a "
        "1σ of this times half that range (what it knows of the mass comes from the shifts, not from before them)",
    ),
    (
        "GEST_LoadSpeedRef_kmh",
        "load_speed_ref_kmh",
        36.0,
        "km/h",
        0.0,
        200.0,
        GROUP_GRADE,
        "until the mass is known, the road-load rate's uncertainty scales with speed up to this one (the "
        "gradient is a function of position: a slow truck cannot see it change); 0: off",
    ),
    (
        "GEST_LaunchDistance_m",
        "launch_distance_m",
        2.0,
        "m",
        0.0,
        1000.0,
        GROUP_GRADE,
        "... within this distance after a standstill only; beyond it the road load may change in time",
    ),
    (
        "GEST_LoadJerkPublished",
        "load_jerk_published",
        0.006,
        "sin/s/sqrt(s)",
        0.0,
        10.0,
        GROUP_GRADE,
        "GEST_LoadJerk once the mass is published: the road load may then follow hills faster",
    ),
    (
        "MEST_RoadCheckJerk",
        "road_check_jerk",
        0.02,
        "sin/s/sqrt(s)",
        0.0,
        10.0,
        GROUP_MASS,
        "the road test's shadow filter: its road load's jerk (a ramp that starts within a metre, as at the "
        "foot of a depot ramp, 0.006 sin α/m at 15 km/h, is about 1σ)",
    ),
    (
        "MEST_FastRoadRate_ps",
        "fast_road_rate_ps",
        0.002,
        "1/s",
        0.0,
        10.0,
        GROUP_MASS,
        "the filter and the road test's shadow as two modes of one estimator (interacting multiple models): "
        "how often per second a slow road turns fast (0: off, the shadow only tests; 0.002 keeps the paper "
        "cases within 3 s, 0.01–0.05 where routes have depot ramps and crests)",
    ),
    (
        "MEST_FastRoadHold_s",
        "fast_road_hold_s",
        1.0,
        "s",
        0.01,
        100.0,
        GROUP_MASS,
        "interacting multiple models: the mean length in time of a fast road (the foot of a ramp, a crest)",
    ),
    (
        "GEST_RampEnd_m",
        "ramp_end_m",
        20.0,
        "m",
        0.0,
        10000.0,
        GROUP_GRADE,
        "after the road test found the road changing fast (a ramp's foot, a crest) and until the mass is "
        "confirmed again: the ramp it found ends within about this distance, so the road-load rate's "
        "uncertainty grows by its own estimate squared per this distance driven (10–40 m give the same "
        "results; 0: off)",
    ),
    (
        "MEST_RoadCheckLlr",
        "road_check_llr",
        6.0,
        "-",
        0.0,
        1000.0,
        GROUP_MASS,
        "the road test: log-likelihood ratio (shadow against filter) beyond which a mass learnt within "
        "MEST_RoadCheck_s is refuted, the road having changed faster than the filter allows; 0: off",
    ),
    (
        "MEST_RoadCheck_s",
        "road_check_s",
        2.0,
        "s",
        0.0,
        60.0,
        GROUP_MASS,
        "the road test: how long after the mass last learnt a road change refutes it",
    ),
    (
        "MEST_RoadCheckTau_s",
        "road_check_tau_s",
        2.0,
        "s",
        0.1,
        60.0,
        GROUP_MASS,
        "the road test: time constant over which the log-likelihood ratio forgets",
    ),
    (
        "MEST_ForceGainStd",
        "force_gain_std",
        0.0,
        "-",
        0.0,
        0.5,
        GROUP_MASS,
        "1σ relative accuracy of the traction force model (network torque signal × VEH_DrivelineEff). A gain "
        "error scales the mass learnt from changes of force (not the road load per unit mass the gradient "
        "needs), so it is added to the published mass σ; publication and the tests use the filter's own σ "
        "(they share the model). 0: the model is exact, as in the simulator unless the TCU's VEH_ values "
        "are edited; set it for recorded drives",
    ),
    (
        "GEST_MinSpeed_kmh",
        "grade_min_speed_kmh",
        0.5,
        "km/h",
        0.0,
        50.0,
        GROUP_GRADE,
        "below this speed the gradient is held (standstill holding force unknown)",
    ),
    (
        "GEST_OutputStd_sin",
        "grade_output_std",
        0.004,
        "sin",
        1e-4,
        1.0,
        GROUP_GRADE,
        "model gradient: published only while its standard deviation is below this (else held)",
    ),
    (
        "GEST_Settle_s",
        "grade_settle_s",
        0.3,
        "s",
        0.0,
        5.0,
        GROUP_GRADE,
        "table method: held this long after braking or standstill",
    ),
    (
        "GEST_AccelFilter_s",
        "accel_filter_s",
        0.15,
        "s",
        0.0,
        5.0,
        GROUP_GRADE,
        "table method: 2nd-order low-pass time constant on speed and acc0",
    ),
    (
        "GEST_TableFilter_s",
        "table_filter_s",
        0.0,
        "s",
        0.0,
        5.0,
        GROUP_GRADE,
        "table method: low-pass on the gradient output",
    ),
    (
        "GEST_Source",
        "grade_source",
        1.0,
        "-",
        0.0,
        1.0,
        GROUP_GRADE,
        "gradient the TCU uses: 0 calibration tables, 1 vehicle model (joint estimator)",
    ),
]

# ---- the gradient tables (auto-calibrated: see default_tables()) ----
COMP_MASS_AXIS_KG = (6800.0, 8000.0, 9500.0, 11000.0, 13000.0, 15000.0, 17500.0, 20000.0, 22000.0)
COMP_ACC0_AXIS_MPS2 = (-1.0, 0.0, 1.0, 2.0, 4.0, 6.0, 9.0)
GRADE_DACC_AXIS_MPS2 = (-3.0, -1.5, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 3.5)


def physical_tables(
    m0_kg: float = UNLOADED_MASS_KG, roll_coeff: float = PAPER_VEHICLE.roll_coeff
) -> tuple[np.ndarray, np.ndarray]:
    """The tables Eq. 1 implies (the starting point of the auto-calibration).

    Returns ``comp[iy, ix] = (acc0 + g·f)·(1 − m0/m)`` over (acc0, mass) and
    ``sin α(Δa_c)`` with ``Δa_c = g·(sin α + f·(cos α − 1))``.
    """
    g = 9.81
    m = np.asarray(COMP_MASS_AXIS_KG)
    a0 = np.asarray(COMP_ACC0_AXIS_MPS2)
    comp = (a0[:, None] + g * roll_coeff) * (1.0 - m0_kg / m[None, :])
    d = np.asarray(GRADE_DACC_AXIS_MPS2)
    s = np.linspace(-0.5, 0.5, 20001)
    dc = g * (s + roll_coeff * (np.sqrt(1 - s * s) - 1.0))
    return comp, np.interp(d, dc, s)


# Auto-calibrated defaults — generated with `shiftcal autocal --print-defaults` (backend.sim.autocal,
# default sweep: 7 masses × 7 gradients × 3 pedal levels, seed 0, ridge 200 towards Eq. 1,
# samples where the mass estimate was more than 3 % off left out) on the
# paper-default calibration and pasted here. Regenerate after changing the estimator.
_AUTOCAL_COMP = (
    (0.00000, -0.14397, -0.27278, -0.36646, -0.45774, -0.52468, -0.58684, -0.63345, -0.66312),
    (-0.00000, 0.00732, 0.01207, 0.01598, 0.01981, 0.02147, 0.02519, 0.02751, 0.02746),
    (-0.00275, 0.16039, 0.29765, 0.40044, 0.49950, 0.57152, 0.63560, 0.68871, 0.72026),
    (-0.00325, 0.31607, 0.59470, 0.78567, 0.97622, 1.12555, 1.24922, 1.34692, 1.41218),
    (-0.00047, 0.61063, 1.15661, 1.55126, 1.93557, 2.21368, 2.47570, 2.66252, 2.78986),
    (0.00000, 0.90603, 1.71669, 2.30695, 2.88046, 3.29942, 3.69262, 3.98546, 4.17134),
    (0.00000, 1.35603, 2.56933, 3.45172, 4.31149, 4.94199, 5.52745, 5.96655, 6.24597),
)
_AUTOCAL_GRADE = (-0.30561, -0.15286, -0.05087, -0.00004, 0.05087, 0.10201, 0.15282, 0.20388, 0.35704)


def default_tables() -> tuple[np.ndarray, np.ndarray]:
    """The default compensation map and gradient curve (auto-calibrated, or Eq. 1 if not yet)."""
    comp, grade = physical_tables()
    if _AUTOCAL_COMP is not None:
        comp = np.asarray(_AUTOCAL_COMP, dtype=float)
    if _AUTOCAL_GRADE is not None:
        grade = np.asarray(_AUTOCAL_GRADE, dtype=float)
    return comp, grade


def table_parameters(comp: np.ndarray, grade: np.ndarray) -> list[Parameter]:
    """The two gradient tables as calibration parameters."""
    return [
        table_map(
            "GEST_DaccComp_mps2",
            COMP_MASS_AXIS_KG,
            COMP_ACC0_AXIS_MPS2,
            comp,
            unit="m/s^2",
            unit_x="kg",
            unit_y="m/s^2",
            x_label="estimated mass",
            y_label="acc0",
            group=GROUP_GRADE,
            min=-10.0,
            max=10.0,
            description="compensation of Δa = acc0 − acc over estimated mass × unloaded flat-road "
            "acceleration acc0 (the extra-mass part of Δa)",
        ),
        curve(
            "GEST_GradeTable_sin",
            GRADE_DACC_AXIS_MPS2,
            grade,
            unit="sin",
            unit_x="m/s^2",
            x_label="compensated Δa",
            group=GROUP_GRADE,
            min=-0.5,
            max=0.5,
            description="gradient sin α over the compensated acceleration difference",
        ),
    ]


def parameters() -> list[Parameter]:
    """Estimator parameters with their defaults.

    The two gradient tables ``GEST_DaccComp_mps2`` and ``GEST_GradeTable_sin`` are the
    auto-calibrated ones (``shiftcal autocal``, default sweep), written into ``_AUTOCAL_COMP`` and
    ``_AUTOCAL_GRADE`` of this module.
    """
    out = [scalar(n, v, unit=u, group=grp, min=lo, max=hi, description=d) for n, _, v, u, lo, hi, grp, d in _SCALARS]
    out.extend(table_parameters(*default_tables()))
    return out


def from_dataset(ds: Dataset) -> EstimatorCalibration:
    """Typed estimator calibration from a dataset.

    Raises
    ------
    KeyError
        A parameter is missing.
    ValueError
        A table has the wrong shape or a non-increasing axis (the message names it).
    """
    comp = values(ds, "GEST_DaccComp_mps2")
    cm = axis(ds, "GEST_DaccComp_mps2")
    ca = axis(ds, "GEST_DaccComp_mps2", "y")
    gd = axis(ds, "GEST_GradeTable_sin")
    gs = values(ds, "GEST_GradeTable_sin")
    if comp.shape != (ca.size, cm.size):
        raise ValueError(f"parameter 'GEST_DaccComp_mps2' needs shape ({ca.size}, {cm.size}), has {comp.shape}")
    if gs.shape != gd.shape:
        raise ValueError("parameter 'GEST_GradeTable_sin': values and axis differ in length")
    for name, ax in (("GEST_DaccComp_mps2", cm), ("GEST_DaccComp_mps2", ca), ("GEST_GradeTable_sin", gd)):
        if ax.size < 2 or np.any(np.diff(ax) <= 0):
            raise ValueError(f"parameter {name!r}: axis must have ≥ 2 strictly increasing breakpoints")
    kw = {f: value(ds, n) for n, f, *_ in _SCALARS}
    if kw["lambda_min"] > kw["lambda_max"]:
        raise ValueError("parameter 'MEST_LambdaMin' must not exceed 'MEST_LambdaMax'")
    return EstimatorCalibration(
        comp_mass_kg=cm,
        comp_acc0_mps2=ca,
        comp_dacc_mps2=np.ascontiguousarray(comp),
        grade_dacc_mps2=gd,
        grade_sin=gs,
        **kw,
    )


@njit(cache=True, error_model="numpy")
def estimator_init(state, cal, veh):
    """Reset the estimator state."""
    state[:] = 0.0
    state[E_MASS] = cal.init_mass_kg
    mass_init(state[_OFF_MASS:_OFF_TAB], cal, veh.roll_coeff)
    mass_init(state[_OFF_RC : _OFF_RC + MASS_STATE_SIZE], cal, veh.roll_coeff)
    state[_RC_SINCE] = 1e9
    table_init(state[_OFF_TAB:_OFF_LF])
    launch_fit_init(state[_OFF_LF:_OFF_CHK])
    state[_C_Z] = np.nan


@njit(cache=True, error_model="numpy")
def _wheel_force(veh, torque_nm, gear):
    ratio = veh.gear_ratios[gear - 1] * veh.final_drive
    if torque_nm >= 0.0:
        return torque_nm * ratio * veh.driveline_eff / veh.wheel_radius_m
    return torque_nm * ratio / (veh.driveline_eff * veh.wheel_radius_m)


@njit(cache=True, error_model="numpy")
def rotating_mass_kg(veh, gear, neutral):
    """Equivalent mass of the rotating parts (kg) the TCU's model adds in ``gear``.

    ``J_rotor·(ig·i0)²/rw² + J_wheels/rw²`` in gear; only the wheels' part while the gearbox is in
    neutral (the rotor is decoupled).
    """
    rw2 = veh.wheel_radius_m * veh.wheel_radius_m
    if neutral:
        return veh.wheel_inertia_kgm2 / rw2
    ratio = veh.gear_ratios[gear - 1] * veh.final_drive
    return (veh.rotor_inertia_kgm2 * ratio * ratio + veh.wheel_inertia_kgm2) / rw2


@njit(cache=True, inline="always", error_model="numpy")
def _copy_state(dst, src):
    """A mass filter's state into another's slot (the shift test's copy, the road test's shadow)."""
    for i in range(MASS_STATE_SIZE):
        dst[i] = src[i]


@njit(cache=True, error_model="numpy")
def _shift_check(
    state, cal, ms, v0, v1, fnet, fnoise, moving, paused, standstill, dt_s, braking, m_rot, drive, shifting
):
    """Each shift tests the filter's mass (``MEST_ShiftCheckZ``). Returns True when it refuted it.

    The torque interruption of a shift (force to zero in neutral and back within a second, while the
    road cannot change) teaches the mass whatever the filter assumed about the road before. A wrong
    assumption there (a road whose gradient rose under a crawling truck, a sag curve at the launch, a
    scenario's gradient over time under a standing truck) leaves a mass the filter holds with a σ it
    does not deserve, published before the shift or mixed into what the shift taught.

    So at the first shift after every stop a copy of the filter is taken with its mass uninformed
    (centred on the calibrated range in 1/m, 1σ ``MEST_ShiftCheckPriorStd`` times half its width: a
    load may change in any stop, whatever the filter assumes), its road load and rate as uncertain as at the first
    launch (``MEST_InitGradeStd_sin``, ``MEST_InitGradeRate_sin``), none of them correlated, and the
    road load free to follow hills (the published rate). The copy runs on the same data from then on:
    what it knows of the mass is what the shifts (and other fast changes of force) since then taught.
    ``MEST_ShiftCheck_s`` after each shift its mass and the filter's (the published one, or the
    filter's own before publication) are compared with both σ. Beyond ``MEST_ShiftCheckZ`` the
    filter's mass is refuted: the filter takes the copy's state (the mass the shifts measured, with
    its σ), and the mass is to be confirmed again, not known until then, as after a load change.
    """
    c = state[_OFF_CHK : _OFF_CHK + MASS_STATE_SIZE]
    if state[_C_ON] == 0.0:
        if shifting and moving and not braking and ms[M_RECONF] == 0.0:
            _copy_state(c, ms)
            # the mass forgotten, and the road load as uncertain as at the first launch: the shift
            # measures both (in neutral the deceleration is the road load's), whatever came before
            # (uninformed: centred on the calibrated range, 1σ half its width, whatever the filter holds)
            th_lo = 1.0 / (cal.mass_max_kg + c[M_MROT])
            th_hi = 1.0 / (cal.mass_min_kg + c[M_MROT])
            c[X_TH] = 0.5 * (th_lo + th_hi)
            sd_th = 0.5 * (th_hi - th_lo) * cal.shift_check_prior_std
            sd_w = 9.81 * cal.init_grade_std_sin
            sd_wd = 9.81 * cal.init_grade_rate_sin
            for j in range(4):
                for i in (X_TH, X_W, X_WD):
                    c[_P0 + 4 * i + j] = 0.0
                    c[_P0 + 4 * j + i] = 0.0
            c[_P0 + 4 * X_TH + X_TH] = sd_th * sd_th
            c[_P0 + 4 * X_W + X_W] = max(ms[_P0 + 4 * X_W + X_W], sd_w * sd_w)
            c[_P0 + 4 * X_WD + X_WD] = max(ms[_P0 + 4 * X_WD + X_WD], sd_wd * sd_wd)
            c[M_HELD] = 0.0
            c[M_RECONF] = 0.0
            c[M_PUBLISHED] = 1.0
            c[M_EXCITE_T] = cal.excite_hold_s
            state[_C_ON] = 1.0
            state[_C_AFTER_S] = 0.0
        return False
    if ms[M_RECONF] == RECONF_STOP or standstill:
        # a stop: the load may have changed (the filter assumes it did not in a stop shorter than
        # MEST_Relearn_s; the test does not), so the next shift starts a new copy
        state[_C_ON] = 0.0
        return False
    mass_step(c, cal, v0, v1, fnet, fnoise, moving, paused, standstill, dt_s, braking, m_rot, drive)
    if shifting:
        state[_C_AFTER_S] = 0.0  # a test is due MEST_ShiftCheck_s after this shift
        return False
    if state[_C_AFTER_S] < 0.0:
        return False
    state[_C_AFTER_S] += dt_s
    if state[_C_AFTER_S] < cal.shift_check_s:
        return False
    state[_C_AFTER_S] = -1.0
    # the published mass, or (not yet published) the filter's own: taken from the shifts instead when
    # they disagree, it is not published before it is confirmed
    if ms[M_VALID] > 0.0:
        m_pub = ms[M_MASS]
        sd_pub = ms[M_REL] * m_pub
    else:
        m_pub = mass_of(ms)
        sd_pub = mass_rel_std(ms) * m_pub
    m_c = mass_of(c)
    if not _refutes(state, cal, m_pub, sd_pub, m_c, mass_rel_std(c) * m_c):
        return False
    _copy_state(ms, c)
    to_confirm(ms)
    return True


@njit(cache=True, error_model="numpy")
def _road_sync(state, ms):
    """The road test's shadow takes the filter's state (after a test replaced it)."""
    _copy_state(state[_OFF_RC : _OFF_RC + MASS_STATE_SIZE], ms)
    state[_RC_LLR] = 0.0


GRADE_LAG_TAU_S = 0.1  # low-pass of the slow mode's squared lag the gradient's band counts (s)
RC_SHIFT_SETTLE_S = 0.3  # after a shift, time before the road test may act on a pending shift test (s)
FAST_ROAD_MAX_REL_STD = 0.2  # the road's mode is told from the speed only while the mass is known this well


@njit(cache=True, error_model="numpy")
def _imm_on(cal):
    """Whether the road's two modes run: they need the road test's shadow as the fast one."""
    return cal.fast_road_rate_ps > 0.0 and cal.road_check_llr > 0.0


@njit(cache=True, error_model="numpy")
def _shadow_follows(ms, rs, standstill):
    """Standing, or a mass to be confirmed after a stop: the shadow follows the filter (a fast road would
    take a load change for a hill), and the road's modes do not run."""
    return ms[M_RECONF] > 0.0 or rs[M_RECONF] > 0.0 or standstill


@njit(cache=True, error_model="numpy")
def _lag_excess_sq(d, sd_fast, sd_slow):
    """The two road modes' difference ``d`` squared beyond what it is on a road the slow mode follows: the
    fast mode's estimate is then the slow one's plus noise of variance ``σ_fast² − σ_slow²`` (nested
    estimators), so the excess estimates the slow mode's squared lag (negative: none; not clipped, for a
    low-pass)."""
    return d * d - max(sd_fast * sd_fast - sd_slow * sd_slow, 0.0)


@njit(cache=True, error_model="numpy")
def _imm_probs(cal, dt_s):
    """Per-step switching probabilities (slow → fast, fast → slow) of the road's two modes."""
    return min(cal.fast_road_rate_ps * dt_s, 0.5), min(dt_s / cal.fast_road_hold_s, 0.5)


@njit(cache=True, error_model="numpy")
def _imm_mix(state, ms, rs, cal, dt_s, mix):
    """Interacting multiple models: each mode's filter starts the step from the mixture of both
    posteriors its switching allows (state and covariance, the spread of the means included).

    Only with ``mix`` (the filter's mass learnt in the last step): the mass is one constant whatever the
    road's mode, and the modes' posteriors of it part only where data teaches it. Mixed at every step,
    the fast mode's wider posterior would leak into the mass again and again while nothing is learnt."""
    p12, p21 = _imm_probs(cal, dt_s)
    mu2 = state[_RC_MU]
    mu1 = 1.0 - mu2
    c1 = (1.0 - p12) * mu1 + p21 * mu2
    c2 = p12 * mu1 + (1.0 - p21) * mu2
    state[_RC_C1] = c1
    state[_RC_C2] = c2
    w21 = p21 * mu2 / c1 if c1 > 0.0 else 0.0  # weight of the fast mode in the slow mode's start
    w12 = p12 * mu1 / c2 if c2 > 0.0 else 0.0  # weight of the slow mode in the fast mode's start
    if not mix or (w21 < 1e-12 and w12 < 1e-12):
        return
    x1 = state[_RC_SCR : _RC_SCR + 4]
    x2 = state[_RC_SCR + 4 : _RC_SCR + 8]
    p1 = state[_RC_SCR + 8 : _RC_SCR + 24]
    p2 = state[_RC_SCR + 24 : _RC_SCR + 40]
    for i in range(4):
        x1[i] = ms[i]
        x2[i] = rs[i]
    for i in range(16):
        p1[i] = ms[_P0 + i]
        p2[i] = rs[_P0 + i]
    _mix_into(ms, w21, x1, p1, x2, p2)
    _mix_into(rs, w12, x2, p2, x1, p1)


@njit(cache=True, error_model="numpy")
def _mix_into(tgt, wo, own_x, own_p, oth_x, oth_p):
    """``tgt``'s state and covariance := the mixture of its own (weight ``1 − wo``) and the other
    mode's (``wo``), the spread of the means included."""
    wk = 1.0 - wo
    for i in range(4):
        tgt[i] = wk * own_x[i] + wo * oth_x[i]
    for i in range(4):
        for j in range(4):
            d_own = (own_x[i] - tgt[i]) * (own_x[j] - tgt[j])
            d_oth = (oth_x[i] - tgt[i]) * (oth_x[j] - tgt[j])
            tgt[_P0 + 4 * i + j] = wk * (own_p[4 * i + j] + d_own) + wo * (oth_p[4 * i + j] + d_oth)


@njit(cache=True, error_model="numpy")
def _imm_update(state, ms, rs):
    """The fast mode's probability after both filters' updates, from their speed innovations."""
    c1 = state[_RC_C1]
    c2 = state[_RC_C2]
    if c1 <= 0.0 or c2 <= 0.0:
        return
    if not (ms[M_SV] > 0.0 and rs[M_SV] > 0.0) or mass_rel_std(ms) > FAST_ROAD_MAX_REL_STD:
        # a mass this uncertain misfits for its own sake (its θ held between changes of force): the
        # speed does not tell the road's mode then, which follows its switching alone
        state[_RC_MU] = c2
        return
    dl = 0.5 * (ms[M_NU] - rs[M_NU] + np.log(ms[M_SV] / rs[M_SV]))  # ln Λ_fast − ln Λ_slow
    a = np.log(c2) + dl - np.log(c1)
    state[_RC_MU] = 1.0 / (1.0 + np.exp(-min(max(a, -50.0), 50.0)))


@njit(cache=True, error_model="numpy")
def _road_check(state, cal, ms, dt_s):
    """The road under a mass being learnt is tested (``MEST_RoadCheckLlr``). Returns True when a road
    change refuted the mass.

    The filter learns the mass from changes of force a road cannot mimic, for a road whose load may
    change only slowly (``GEST_LoadJerk``, ``GEST_LoadJerkPublished``). A road that changes within a
    metre or two — the foot of a depot ramp, 6 % over 10 m, met during a shift or a tip-in — breaks
    that assumption where it matters, and the filter takes the road's rise for mass (15 % off on the
    built-in ``depot-ramp`` at 22 t, stated 1σ 2.5 %). So a shadow of the filter runs on the same data with
    a road that may change fast (``MEST_RoadCheckJerk``), and the log-likelihood ratio of the two
    filters' speed innovations is kept, forgetting over ``MEST_RoadCheckTau_s``: it grows when the
    speed follows a road the filter cannot, and falls (the shadow's wider predictions cost it) while
    the road is one the filter allows. Beyond ``MEST_RoadCheckLlr`` within ``MEST_RoadCheck_s`` of the
    mass last learning, what it learnt is refuted: the filter takes the shadow's state (the mass
    with what a fast road leaves of it known) and a published mass is to be confirmed again. A
    road change long after the mass learnt does not touch it (the mass does not learn from it); the
    window stays open while the ratio is above half its threshold. A refutation while a shift's test is
    pending (once the force has settled after the shift) voids that test: its copy learnt across the
    same road.
    """
    rs = state[_OFF_RC : _OFF_RC + MASS_STATE_SIZE]
    b = min(dt_s / cal.road_check_tau_s, 1.0)
    llr = state[_RC_LLR] * (1.0 - b)
    if ms[M_SV] > 0.0 and rs[M_SV] > 0.0:
        llr += 0.5 * (ms[M_NU] - rs[M_NU] + np.log(ms[M_SV] / rs[M_SV]))
    state[_RC_LLR] = llr
    if ms[M_LEARNT] > 0.0:
        state[_RC_SINCE] = 0.0
    elif not (state[_RC_SINCE] <= cal.road_check_s and llr > 0.5 * cal.road_check_llr):
        # (evidence that is building, above half the threshold, keeps the window open)
        state[_RC_SINCE] += dt_s
    recent = state[_RC_SINCE] <= cal.road_check_s
    # Only a published mass not to be confirmed: before it is published the filter's mass is uncertain
    # enough to misfit for its own sake, and while it is to be confirmed after a stop a fast road would
    # take a load change for a hill. Not within the launch distance of a standstill: the road cannot have
    # changed there, so a misfit is the mass's (a load change in the stop, which the launch test takes up).
    # Not in a shift's torque interruption and the force's return: a wrong mass misfits there as a fast
    # road would, and the shift's own test tells them apart (its copy's mass is uninformed).
    beyond = ms[M_DIST] > cal.launch_distance_m
    pending = state[_C_ON] > 0.0 and state[_C_AFTER_S] >= 0.0
    if pending and state[_C_AFTER_S] < RC_SHIFT_SETTLE_S:
        # the torque interruption and the force's return: a wrong mass misfits there as a fast road
        # would, and the shift test tells them apart; the road test's evidence starts afresh after it
        llr = min(llr, 0.0)
        state[_RC_LLR] = llr
    if not (recent and beyond and llr > cal.road_check_llr and ms[M_VALID] > 0.0 and ms[M_RECONF] == 0.0):
        return False
    if pending:
        # the road changed fast under the shift test's copy too: its test is void (a new copy at the
        # next shift)
        state[_C_ON] = 0.0
    _copy_state(ms, rs)
    to_confirm(ms, RECONF_ROAD)  # no stop: the shift test's copy goes on (it knows this mass's history)
    state[_RC_LLR] = 0.0
    state[_RC_SINCE] = 1e9
    state[_RC_REFUTED] += 1.0
    return True


@njit(cache=True, error_model="numpy")
def _refutes(state, cal, m_kg, sd_kg, m_test_kg, sd_test_kg):
    """Whether a test's mass refutes the filter's (both σ counted, beyond ``MEST_ShiftCheckZ``); the z
    goes to ``estimate_log``'s ``shift_check_z`` and a refutation is counted (``mass_refuted``)."""
    z = abs(m_kg - m_test_kg) / np.sqrt(sd_kg * sd_kg + sd_test_kg * sd_test_kg)
    state[_C_Z] = z
    if z <= cal.shift_check_z:
        return False
    state[_C_REFUTED] += 1.0
    return True


@njit(cache=True, error_model="numpy")
def _launch_check(state, cal, veh, ms, lf, standstill):
    """Each launch from standstill tests a published mass (``MEST_ShiftCheckZ``). Returns True when the
    launch refuted it.

    A load that changed in a stop shorter than ``MEST_Relearn_s`` leaves the old mass published, and a
    published mass holds until the next shift tests it. But every launch is fitted whole
    (``launch_fit``), whether or not its mass is needed: at each refit of a window that has moved
    ``MEST_LaunchFitMinMove_s`` with residuals the noise explains, the fit's mass and the published one are
    compared with both σ. Beyond ``MEST_ShiftCheckZ`` the filter takes the fit's mass and road load
    with their covariance, as at a hand-over, but not known until confirmed; the fit may still hand its
    mass over as soon as it is certain enough. The road is the fit's, not the filter's: between the
    relaunch and the refutation the filter, holding the old mass, took the new load's acceleration for
    a hill (a truck unloaded 22 → 8 t in a 2 s stop: −0.62 m/s² of road load, −6 %, within 1 s), and a
    mass re-opened on that road was learnt from it, then published 8 % off with a 1σ of 1.8 %.
    """
    if ms[M_VALID] == 0.0 or ms[M_RECONF] > 0.0 or standstill:
        return False
    # only on a refit of a window still open (its last fit stays in the state after the window ends)
    if not (lf[LF_OPEN] > 0.0 and lf[LF_DONE] == 0.0 and lf[LF_WARM] > 0.0 and lf[LF_N] > 0.0 and lf[LF_CLOCK] == 0.0):
        return False
    if lf[LF_REFUSED] > 0.0 or lf[LF_MOVE_S] < cal.launch_fit_min_move_s or not lf[LF_RMS] <= cal.launch_fit_rms:
        return False
    sd_rel = lf[LF_SD_REL]
    if not (np.isfinite(sd_rel) and sd_rel < 0.5):
        return False
    m_pub = ms[M_MASS]
    if not _refutes(state, cal, m_pub, ms[M_REL] * m_pub, lf[LF_M], sd_rel * lf[LF_M]):
        return False
    inject_launch_fit(ms, cal, lf[LF_M], sd_rel, lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
    ms[M_FMAX] = 0.0  # the largest force seen was the old load's (publication threshold)
    to_confirm(ms)
    return True


@njit(cache=True, error_model="numpy")
def estimator_step(state, cal, veh, meas, dt_s):
    """One 10 ms update from the measurement record ``meas`` (a ``TcuMeasurement``).

    Results: ``state[E_MASS]`` (kg), ``state[E_GRADE_TABLE]``, ``state[E_GRADE_MODEL]``,
    ``state[E_GRADE]`` (sin α; NaN while not known), ``state[E_MASS_VALID]`` and
    ``state[E_GRADE_VALID]`` (1 when known), ``state[E_GRADE_STD]`` (sin α) and
    ``state[E_MASS_CONVERGED]`` (0/1).
    """
    k = int(state[E_STEP])
    state[E_STEP] = k + 1
    # the torque received now was applied ``delay`` steps ago (at least one: the TCU reads the network
    # before the motor answers within a step). On the step grid (``g = 0``) it drove the speed from
    # sample k−d to k−d+1; between two steps, the torque that drove that interval is the one received
    # ``g`` of a step ago, between the last two received (``d`` the delay rounded up)
    delay = min(max(cal.torque_delay_s / dt_s, 1.0), RING - 2.0)
    d = int(np.ceil(delay - 1e-9))
    g = d - delay
    if g < 1e-9:
        g = 0.0
    i_now = k % RING
    state[_R_TORQUE + i_now] = meas.torque_nm
    state[_R_V + i_now] = meas.speed_kmh / 3.6
    state[_R_GEAR + i_now] = meas.gear
    state[_R_PHASE + i_now] = meas.shift_phase
    state[_R_BRAKE + i_now] = meas.brake_pct
    state[_R_PRESS + i_now] = meas.brake_pressure_bar
    if k < d:
        state[E_MASS_VALID] = 0.0
        state[E_GRADE_VALID] = 0.0
        state[E_GRADE_MODEL] = np.nan
        state[E_GRADE_TABLE] = np.nan
        state[E_GRADE] = np.nan
        return
    i0 = (k - d) % RING  # speed at the start of the interval the torque acted over
    i1 = (k - d + 1) % RING  # speed at its end
    v1 = state[_R_V + i1]
    v0 = state[_R_V + i0]
    gear = int(state[_R_GEAR + i0])  # the gear and phase reported when that interval began
    phase = int(state[_R_PHASE + i0])
    brake = max(state[_R_BRAKE + i0], state[_R_BRAKE + i1])
    # the brake system's pressure signal read at a sample tells the brake force over the interval
    # that ended there (NaN: no signal)
    press = state[_R_PRESS + i1]
    neutral = phase == PH_DISENGAGE or phase == PH_SELECT or phase == PH_SYNC
    torque_nm = meas.torque_nm
    if g > 0.0:
        torque_nm = (1.0 - g) * meas.torque_nm + g * state[_R_TORQUE + (k - 1) % RING]
    ft = 0.0 if neutral else _wheel_force(veh, torque_nm, gear)
    fa = 0.5 * veh.air_density_kgpm3 * veh.drag_coeff * veh.frontal_area_m2 * v0 * abs(v0)
    fnet = ft - fa
    f_torque_sd = 0.0 if neutral else abs(_wheel_force(veh, cal.torque_noise_nm, max(gear, 1)))
    fnoise = f_torque_sd
    # ---- braking: with a brake signal the brake force joins the known forces ----
    braking = brake > 0.0 or (np.isfinite(press) and press > cal.brake_min_bar)
    brake_known = braking and cal.brake_gain_npbar > 0.0 and np.isfinite(press)
    fb = 0.0
    if brake_known:
        fb = cal.brake_gain_npbar * max(press, 0.0)
        fnet -= fb if v0 >= 0.0 else -fb
        fnoise = np.sqrt(fnoise * fnoise + (cal.brake_gain_std * fb) ** 2)
    # ---- rotating masses: (m + m_rot)·a = F − m·w ----
    ms = state[_OFF_MASS:_OFF_TAB]
    m_rot = rotating_mass_kg(veh, max(gear, 1), neutral)
    state[E_FORCE] = ft
    state[E_ALIGNED_V] = v1
    v_kmh = 3.6 * min(v0, v1)
    moving = v_kmh > cal.min_speed_kmh
    standstill = 3.6 * max(v0, v1) < cal.min_speed_kmh
    state[E_VALID] = 1.0 if (moving and not braking) else 0.0
    state[E_MOVING] = 1.0 if moving else 0.0
    # ---- mass and road load, jointly (VFF least squares with the road load as a state) ----
    paused = braking and not brake_known
    rs = state[_OFF_RC : _OFF_RC + MASS_STATE_SIZE]
    imm = _imm_on(cal) and not _shadow_follows(ms, rs, standstill)
    if imm:
        _imm_mix(state, ms, rs, cal, dt_s, ms[M_LEARNT] > 0.0)
    m, w = mass_step(ms, cal, v0, v1, fnet, fnoise, moving, paused, standstill, dt_s, braking, m_rot, ft - fa)
    if cal.road_check_llr > 0.0:
        if _shadow_follows(ms, rs, standstill):
            # (and starts from the filter's confirmed mass: the step it is confirmed in, the shadow still
            # holds the state before)
            _road_sync(state, ms)
            if _imm_on(cal):
                p12, p21 = _imm_probs(cal, dt_s)
                state[_RC_MU] = p12 / (p12 + p21)
        else:
            mass_step(
                rs,
                cal,
                v0,
                v1,
                fnet,
                fnoise,
                moving,
                paused,
                standstill,
                dt_s,
                braking,
                m_rot,
                ft - fa,
                cal.road_check_jerk,
            )
            if imm:
                _imm_update(state, ms, rs)
    # ---- the launch from standstill, fitted whole (breakaway included): hands its mass to the filter ----
    lf = state[_OFF_LF:_OFF_CHK]
    standing = 3.6 * max(abs(v0), abs(v1)) < cal.min_speed_kmh  # (not rolling back)
    # the road under a standing truck, as the filter knows it: the prior of a window that (re)starts here
    prior = (sin_from_load(load_of(ms), veh.roll_coeff), _load_var(ms) / (9.81 * 9.81)) if standing else (0.0, 1.0)
    if launch_fit_step(
        lf,
        cal,
        veh,
        v0,
        ft,
        fb,
        m_rot,
        f_torque_sd,
        meas.pedal_pct,
        standing,
        braking and not brake_known,
        phase == 0,
        dt_s,
        prior,
    ) > 0.0 and (ms[M_VALID] == 0.0 or ms[M_RECONF] > 0.0):
        m = inject_launch_fit(ms, cal, lf[LF_M], lf[LF_SD_REL], lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
        if cal.road_check_llr > 0.0:
            inject_launch_fit(rs, cal, lf[LF_M], lf[LF_SD_REL], lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
        w = load_of(ms)  # the road load per unit mass, as mass_step returns it (X_W is ℓ·m/(m + m_rot))
    # ---- each launch tests a published mass: the launch fit's own mass against it ----
    if cal.shift_check_z > 0.0 and _launch_check(state, cal, veh, ms, lf, standstill):
        m = ms[M_MASS]
        _road_sync(state, ms)
    # ---- each shift tests the filter's mass ----
    if cal.shift_check_z > 0.0 and _shift_check(
        state, cal, ms, v0, v1, fnet, fnoise, moving, paused, standstill, dt_s, braking, m_rot, ft - fa, phase != 0
    ):
        m = ms[M_MASS]
        _road_sync(state, ms)
    # ---- and the road under each mass it learns ----
    if cal.road_check_llr > 0.0 and _road_check(state, cal, ms, dt_s):
        m = ms[M_MASS]
    mass_valid = ms[M_VALID] > 0.0
    # the published mass's lag behind the fast road mode's (the road test's shadow, learning beside it;
    # _lag_excess_sq): what a road the filter could not follow made it learn (a crest or a ramp's foot
    # met in the shift or tip-in that taught it), counted in the published σ until a test refutes it or
    # the shadow agrees
    state[_E_MASS_LAG] = 0.0
    if mass_valid and imm and not _shadow_follows(ms, rs, standstill):
        rel_p = ms[M_REL]
        rel_f = mass_rel_std(rs)
        d_rel = (mass_of(rs) - ms[M_MASS]) / max(ms[M_MASS], 1.0)
        state[_E_MASS_LAG] = np.sqrt(max(_lag_excess_sq(d_rel, rel_f, rel_p), 0.0))
    state[E_MASS] = m
    state[E_MASS_VALID] = 1.0 if mass_valid else 0.0
    state[E_MASS_CONVERGED] = ms[M_HELD]
    state[E_FNET] = fnet
    state[E_ACC] = ms[X_TH] * fnet - ms[X_W]
    # ---- gradient, model-based: the road load of the joint estimator, brought forward by the delay ----
    slow = v_kmh < cal.grade_min_speed_kmh
    if mass_valid and not paused and not slow:
        # given the published mass its uncertainty is that of the acceleration θ·F − w the filter
        # infers (large while the filter settles after starting to move, and while braking with
        # an uncertain brake gain)
        sd_sin = accel_std(ms, fnet) / 9.81
        if brake_known:
            # the brake gain's error is one over a braking, not the white force noise the filter was
            # given: the road load takes it whole (MEST_BrakeGainStd of the brake's deceleration)
            sd_brk = cal.brake_gain_std * ms[X_TH] * fb / 9.81
            sd_sin = np.sqrt(sd_sin * sd_sin + sd_brk * sd_brk)
        state[_E_GRADE_STD_SLOW] = sd_sin
        state[_E_GRADE_LAG] = 0.0
        if imm:
            # the road's two modes: the second moment of the gradient about the slow mode's, under both
            mu = state[_RC_MU]
            d_sin = (load_of(rs) - w) / 9.81
            sd_f = accel_std(rs, fnet) / 9.81
            # and under the slow mode its lag (_lag_excess_sq) where it cannot follow the road (a kink, the
            # corners of a ramp): its error's second moment is σ_slow² + lag² (through a low-pass of
            # GRADE_LAG_TAU_S: a lag lasts, the difference's noise does not, and the band, whose σ gates
            # publication, would flicker with it)
            k_lp = min(dt_s / GRADE_LAG_TAU_S, 1.0)
            lp = state[_E_GRADE_LAG2_LP] + k_lp * (_lag_excess_sq(d_sin, sd_f, sd_sin) - state[_E_GRADE_LAG2_LP])
            state[_E_GRADE_LAG2_LP] = lp
            bias2 = max(lp, 0.0)
            state[_E_GRADE_LAG] = np.sqrt(bias2)
            sd_sin = np.sqrt((1.0 - mu) * (sd_sin * sd_sin + bias2) + mu * (sd_f * sd_f + d_sin * d_sin))
        state[E_GRADE_STD] = sd_sin
        if sd_sin <= cal.grade_output_std:
            per_mass = 1.0 / load_share(ms)  # (m + m_rot)/m
            state[E_GRADE_MODEL] = sin_from_load(w + ms[X_WD] * per_mass * delay * dt_s, veh.roll_coeff)
            state[E_GRADE_VALID] = 1.0
        else:
            state[E_GRADE_VALID] = 0.0
    elif not mass_valid or paused:
        # not knowable: before the mass is known (w depends on 1/m), or while braking without a
        # brake signal; at a standstill the last value holds (the road under the truck is the same)
        state[E_GRADE_VALID] = 0.0
        state[E_GRADE_STD] = np.inf
        state[_E_GRADE_STD_SLOW] = np.inf
        state[_E_GRADE_LAG] = np.nan
        state[_E_GRADE_LAG2_LP] = 0.0
    if state[E_GRADE_VALID] == 0.0:
        state[E_GRADE_MODEL] = np.nan
    # ---- gradient, paper's tables (they need the mass too) ----
    # (held through a shift too: its rotating mass changes under the filters' lag)
    hold = braking or slow or neutral
    g_tab = table_step(state[_OFF_TAB:_OFF_LF], cal, veh, v1, ft - fa, m, hold, dt_s, m_rot)
    # shown once it has been computed with the published mass (not a value held from before)
    if not mass_valid or paused:
        state[E_TABLE_FRESH] = 0.0
    elif not hold and state[_OFF_TAB + T_VALID_T] >= cal.grade_settle_s:
        state[E_TABLE_FRESH] = 1.0
    state[E_GRADE_TABLE] = g_tab if state[E_TABLE_FRESH] > 0.0 else np.nan
    state[E_GRADE] = state[E_GRADE_MODEL] if cal.grade_source >= 0.5 else state[E_GRADE_TABLE]


@njit(cache=True, error_model="numpy")
def refutations(state):
    """How often a test refuted the mass so far: ``(shift or launch test, road test)``."""
    return state[_C_REFUTED], state[_RC_REFUTED]


@njit(cache=True, error_model="numpy")
def mass_published_rel_std(state, cal):
    """Relative 1σ of the published mass: the filter's (or the launch fit's as handed over) with the
    force model's accuracy ``MEST_ForceGainStd``, which no drive can teach, and its lag behind the fast
    road mode's mass (see ``estimator_step``), in quadrature."""
    rel = state[_OFF_MASS + M_REL]
    lag = state[_E_MASS_LAG]
    return np.sqrt(rel * rel + cal.force_gain_std * cal.force_gain_std + lag * lag)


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
    ms0 = _OFF_MASS
    tb0 = _OFF_TAB
    lf0 = _OFF_LF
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
        out[28, k] = state[_C_Z]
        state[_C_Z] = np.nan
        out[29, k] = state[_C_REFUTED]
        out[30, k] = state[_RC_LLR] if state[_RC_SINCE] <= cal.road_check_s else np.nan  # while recent
        out[31, k] = state[_RC_REFUTED]
        out[32, k] = mass_published_rel_std(state, cal)
        out[33, k] = mass_of(state[_OFF_RC : _OFF_RC + MASS_STATE_SIZE])
        out[34, k] = state[_OFF_RC + M_REL]
        out[35, k] = state[ms0 + M_NU]
        out[36, k] = state[ms0 + M_SV]
        out[37, k] = state[_RC_MU] if _imm_on(cal) else np.nan
        chk_on = state[_C_ON] > 0.0
        out[38, k] = mass_of(state[_OFF_CHK : _OFF_CHK + MASS_STATE_SIZE]) if chk_on else np.nan
        out[39, k] = state[_OFF_CHK + M_REL] if chk_on else np.nan
        out[40, k] = state[_E_GRADE_STD_SLOW]
        out[41, k] = state[_E_GRADE_LAG]
        out[42, k] = state[_E_MASS_LAG]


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
        from backend.tcu.calibration import default_calibration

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


__all__ = [
    "EST_STATE_SIZE",
    "E_MASS",
    "E_GRADE_TABLE",
    "E_GRADE_MODEL",
    "E_GRADE",
    "E_MASS_CONVERGED",
    "E_MASS_VALID",
    "E_GRADE_VALID",
    "E_GRADE_STD",
    "E_FNET",
    "E_ACC",
    "rotating_mass_kg",
    "EstimatorCalibration",
    "parameters",
    "from_dataset",
    "estimator_init",
    "estimator_step",
    "estimate_log",
    "mass_published_rel_std",
    "refutations",
    "LOG_SIGNALS",
]
