"""The estimators' calibration: the parameters they declare (units, limits, defaults, descriptions), the
typed :class:`EstimatorCalibration` they run on, and the one conversion from a dataset into it.

What each parameter does is said in its description here and, at length, where it acts
(``backend.tcu.mass_estimator``, ``grade_estimator``, ``launch_fit``, ``model_checks``, ``road_modes``,
``estimator_step``).  The two gradient tables' defaults come from ``backend.tcu.estimator_tables``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from backend.tcu.estimator_tables import (
    COMP_ACC0_AXIS_MPS2,
    COMP_MASS_AXIS_KG,
    GRADE_DACC_AXIS_MPS2,
    default_tables,
)
from backend.truck.params import axis, curve, scalar, table_map, value, values

# the TCU's assumed sensor characteristics are the sensors' specification (one source)
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import UNLOADED_MASS_KG
from calib_store.model import Dataset, Parameter

GROUP_MASS = "MassEstimation"
GROUP_GRADE = "GradeEstimation"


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
    auto-calibrated ones (``shiftcal autocal``, default sweep), pasted into ``_AUTOCAL_COMP`` and
    ``_AUTOCAL_GRADE`` of ``backend.tcu.estimator_tables``.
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
