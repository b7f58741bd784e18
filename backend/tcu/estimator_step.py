"""The estimators' 10 ms step: from the measurement record to the published mass and gradients.

Pipeline per step (:func:`estimator_step`), each stage a function of its own:

1. *Alignment* (:func:`_align`). The network torque arrives ``MEST_TorqueDelay_s`` late. The torque
   received now acted over the interval that ends at the speed sample ``D = delay/dt`` steps ago, under
   the gear and shift phase reported at the sample that began it. Ring buffers of speed, gear, phase and
   brake pair them; all estimators run on the aligned sample (20 ms behind), the model gradient is
   extrapolated back to the present with its rate.
2. *Force.* ``Ft = Tm·ig·ηT/rw`` (÷ηT when regenerating), 0 while the gearbox is in neutral (disengage,
   select, sync) — the motor torque there only synchronises the rotor; with a brake signal the brake force
   joins the known forces.
3. *Mass and road load*, jointly (:func:`_filters`): ``backend.tcu.mass_estimator`` (least squares with the
   paper's variable forgetting factor, Eq. 2–3, the road load a state beside the mass), beside the road
   test's shadow as the road's fast mode (``backend.tcu.road_modes``).
4. *The launch fit* (:func:`_launch_fit`, ``backend.tcu.launch_fit``): each launch from standstill fitted
   whole; it hands its mass to a filter that does not know one.
5. *The model's tests* (:func:`_tests`, ``backend.tcu.model_checks``): each launch, each shift and the road
   under each mass learnt test the filter's mass.
6. *Outputs*: the mass (:func:`_publish_mass`), the model gradient (:func:`_model_gradient`) and the
   paper's tables' gradient (:func:`_table_gradient`, ``backend.tcu.grade_estimator``).

Calls go one way: this module calls the filters, the tests and the road modes; they never call back.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.estimator_state import (
    C_REFUTED,
    C_Z,
    E_ACC,
    E_ALIGNED_V,
    E_FNET,
    E_FORCE,
    E_GRADE,
    E_GRADE_LAG,
    E_GRADE_LAG2_LP,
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
    E_STEP,
    E_TABLE_FRESH,
    E_VALID,
    LF,
    LF_END,
    MASS,
    MASS_END,
    R_BRAKE,
    R_GEAR,
    R_PHASE,
    R_PRESS,
    R_TORQUE,
    R_V,
    RC,
    RC_END,
    RC_MU,
    RC_REFUTED,
    RC_SINCE,
    RING,
    TAB,
    TAB_END,
)
from backend.tcu.grade_estimator import T_VALID_T, sin_from_load, table_init, table_step
from backend.tcu.launch_fit import (
    LF_COV_MS,
    LF_M,
    LF_S,
    LF_SD_REL,
    LF_VAR_S,
    LaunchSample,
    launch_fit_init,
    launch_fit_step,
)
from backend.tcu.mass_estimator import (
    M_HELD,
    M_LEARNT,
    M_MASS,
    M_RECONF,
    M_REL,
    M_VALID,
    X_TH,
    X_W,
    X_WD,
    MassSample,
    _load_var,
    accel_std,
    inject_launch_fit,
    load_of,
    load_share,
    mass_init,
    mass_of,
    mass_rel_std,
    mass_step,
)
from backend.tcu.measurement import PH_DISENGAGE, PH_SELECT, PH_SYNC
from backend.tcu.model_checks import launch_check, road_check, road_sync, shift_check
from backend.tcu.road_modes import (
    GRADE_LAG_TAU_S,
    imm_mix,
    imm_on,
    imm_probs,
    imm_update,
    lag_excess_sq,
    shadow_follows,
)


class Interval(NamedTuple):
    """The delay-aligned interval the estimators learn from this step (see :func:`_align`)."""

    v0: float  # measured speed at its start and end, m/s
    v1: float
    gear: int  # the gear and shift phase reported when it began
    phase: int
    neutral: bool  # the gearbox in neutral (disengage, select, sync)
    ft: float  # traction force at the wheels, N (0 in neutral)
    fa: float  # aerodynamic drag, N
    fb: float  # brake force from the pressure signal, N
    fnet: float  # net known force, N
    fnoise: float  # its 1σ, N
    f_torque_sd: float  # the traction force's 1σ from the torque signal's noise, N
    braking: bool
    brake_known: bool  # braking with a brake signal (the brake force is in fnet)
    m_rot: float  # equivalent mass of the rotating parts, kg
    v_kmh: float  # the lower of the two speeds, km/h
    moving: bool
    standstill: bool
    delay: float  # the torque delay in steps


@njit(cache=True, error_model="numpy")
def estimator_init(state, cal, veh):
    """Reset the estimator state."""
    state[:] = 0.0
    state[E_MASS] = cal.init_mass_kg
    mass_init(state[MASS:MASS_END], cal, veh.roll_coeff)
    mass_init(state[RC:RC_END], cal, veh.roll_coeff)
    state[RC_SINCE] = 1e9
    table_init(state[TAB:TAB_END])
    launch_fit_init(state[LF:LF_END])
    state[C_Z] = np.nan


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
    _record(state, k, meas)
    if k < d:
        _not_known_yet(state)
        return
    iv = _align(state, cal, veh, meas, k, d, g, delay)
    state[E_FORCE] = iv.ft
    state[E_ALIGNED_V] = iv.v1
    state[E_VALID] = 1.0 if (iv.moving and not iv.braking) else 0.0
    state[E_MOVING] = 1.0 if iv.moving else 0.0
    # ---- mass and road load, jointly (VFF least squares with the road load as a state) ----
    x = MassSample(
        iv.v0,
        iv.v1,
        iv.fnet,
        iv.fnoise,
        iv.ft - iv.fa,
        iv.m_rot,
        iv.moving,
        iv.standstill,
        iv.braking and not iv.brake_known,
        iv.braking,
    )
    m, w, imm = _filters(state, cal, x, dt_s)
    m, w = _launch_fit(state, cal, veh, iv, meas.pedal_pct, dt_s, m, w)
    m = _tests(state, cal, veh, iv, x, dt_s, m)
    mass_valid = _publish_mass(state, iv, m, imm)
    _model_gradient(state, cal, veh, iv, dt_s, w, imm, mass_valid)
    _table_gradient(state, cal, veh, iv, dt_s, m, mass_valid)


@njit(cache=True, inline="always", error_model="numpy")
def _record(state, k, meas):
    """This step's measurement into the ring buffers."""
    i_now = k % RING
    state[R_TORQUE + i_now] = meas.torque_nm
    state[R_V + i_now] = meas.speed_kmh / 3.6
    state[R_GEAR + i_now] = meas.gear
    state[R_PHASE + i_now] = meas.shift_phase
    state[R_BRAKE + i_now] = meas.brake_pct
    state[R_PRESS + i_now] = meas.brake_pressure_bar


@njit(cache=True, inline="always", error_model="numpy")
def _not_known_yet(state):
    """Before the first aligned interval: nothing is known."""
    state[E_MASS_VALID] = 0.0
    state[E_GRADE_VALID] = 0.0
    state[E_GRADE_MODEL] = np.nan
    state[E_GRADE_TABLE] = np.nan
    state[E_GRADE] = np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _align(state, cal, veh, meas, k, d, g, delay):
    """The interval the torque received now acted over, and the forces on it (an :class:`Interval`)."""
    i0 = (k - d) % RING  # speed at the start of the interval the torque acted over
    i1 = (k - d + 1) % RING  # speed at its end
    v1 = state[R_V + i1]
    v0 = state[R_V + i0]
    gear = int(state[R_GEAR + i0])  # the gear and phase reported when that interval began
    phase = int(state[R_PHASE + i0])
    brake = max(state[R_BRAKE + i0], state[R_BRAKE + i1])
    # the brake system's pressure signal read at a sample tells the brake force over the interval
    # that ended there (NaN: no signal)
    press = state[R_PRESS + i1]
    neutral = phase == PH_DISENGAGE or phase == PH_SELECT or phase == PH_SYNC
    torque_nm = meas.torque_nm
    if g > 0.0:
        torque_nm = (1.0 - g) * meas.torque_nm + g * state[R_TORQUE + (k - 1) % RING]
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
    m_rot = rotating_mass_kg(veh, max(gear, 1), neutral)
    v_kmh = 3.6 * min(v0, v1)
    moving = v_kmh > cal.min_speed_kmh
    standstill = 3.6 * max(v0, v1) < cal.min_speed_kmh
    return Interval(
        v0,
        v1,
        gear,
        phase,
        neutral,
        ft,
        fa,
        fb,
        fnet,
        fnoise,
        f_torque_sd,
        braking,
        brake_known,
        m_rot,
        v_kmh,
        moving,
        standstill,
        delay,
    )


@njit(cache=True, inline="always", error_model="numpy")
def _filters(state, cal, x, dt_s):
    """The mass filter and the road test's shadow on the sample ``x``, as the road's two modes where they
    run. Returns ``(mass, road load per unit mass, whether the modes ran)``."""
    ms = state[MASS:MASS_END]
    rs = state[RC:RC_END]
    imm = imm_on(cal) and not shadow_follows(ms, rs, x.standstill)
    if imm:
        imm_mix(state, ms, rs, cal, dt_s, ms[M_LEARNT] > 0.0)
    m, w = mass_step(ms, cal, x, dt_s)
    if cal.road_check_llr > 0.0:
        if shadow_follows(ms, rs, x.standstill):
            # (and starts from the filter's confirmed mass: the step it is confirmed in, the shadow still
            # holds the state before)
            road_sync(state, ms)
            if imm_on(cal):
                p12, p21 = imm_probs(cal, dt_s)
                state[RC_MU] = p12 / (p12 + p21)
        else:
            mass_step(rs, cal, x, dt_s, cal.road_check_jerk)
            if imm:
                imm_update(state, ms, rs)
    return m, w, imm


@njit(cache=True, inline="always", error_model="numpy")
def _launch_fit(state, cal, veh, iv, pedal_pct, dt_s, m, w):
    """The launch from standstill, fitted whole (breakaway included): hands its mass to a filter that does not
    know one (and to the shadow). Returns the mass and road load, the hand-over's where it was one."""
    ms = state[MASS:MASS_END]
    rs = state[RC:RC_END]
    lf = state[LF:LF_END]
    standing = 3.6 * max(abs(iv.v0), abs(iv.v1)) < cal.min_speed_kmh  # (not rolling back)
    # the road under a standing truck, as the filter knows it: the prior of a window that (re)starts here
    prior = (sin_from_load(load_of(ms), veh.roll_coeff), _load_var(ms) / (9.81 * 9.81)) if standing else (0.0, 1.0)
    x = LaunchSample(
        iv.v0,
        iv.ft,
        iv.fb,
        iv.m_rot,
        iv.f_torque_sd,
        pedal_pct,
        standing,
        iv.braking and not iv.brake_known,
        iv.phase == 0,
    )
    if launch_fit_step(lf, cal, veh, x, dt_s, prior) > 0.0 and (ms[M_VALID] == 0.0 or ms[M_RECONF] > 0.0):
        m = inject_launch_fit(ms, cal, lf[LF_M], lf[LF_SD_REL], lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
        if cal.road_check_llr > 0.0:
            inject_launch_fit(rs, cal, lf[LF_M], lf[LF_SD_REL], lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
        w = load_of(ms)  # the road load per unit mass, as mass_step returns it (X_W is ℓ·m/(m + m_rot))
    return m, w


@njit(cache=True, inline="always", error_model="numpy")
def _tests(state, cal, veh, iv, x, dt_s, m):
    """Each launch and each shift tests the filter's mass, and the road under each mass it learns is tested
    (``backend.tcu.model_checks``). Returns the mass, the test's where one refuted the filter's."""
    ms = state[MASS:MASS_END]
    # ---- each launch tests a published mass: the launch fit's own mass against it ----
    if cal.shift_check_z > 0.0 and launch_check(state, cal, veh, ms, state[LF:LF_END], iv.standstill):
        m = ms[M_MASS]
        road_sync(state, ms)
    # ---- each shift tests the filter's mass ----
    if cal.shift_check_z > 0.0 and shift_check(state, cal, ms, x, dt_s, iv.phase != 0):
        m = ms[M_MASS]
        road_sync(state, ms)
    # ---- and the road under each mass it learns ----
    if cal.road_check_llr > 0.0 and road_check(state, cal, ms, dt_s):
        m = ms[M_MASS]
    return m


@njit(cache=True, inline="always", error_model="numpy")
def _publish_mass(state, iv, m, imm):
    """The mass outputs, and the published mass's lag behind the fast road mode's. Returns whether the mass
    is known."""
    ms = state[MASS:MASS_END]
    rs = state[RC:RC_END]
    mass_valid = ms[M_VALID] > 0.0
    # the published mass's lag behind the fast road mode's (the road test's shadow, learning beside it;
    # lag_excess_sq): what a road the filter could not follow made it learn (a crest or a ramp's foot
    # met in the shift or tip-in that taught it), counted in the published σ until a test refutes it or
    # the shadow agrees
    state[E_MASS_LAG] = 0.0
    if mass_valid and imm and not shadow_follows(ms, rs, iv.standstill):
        rel_p = ms[M_REL]
        rel_f = mass_rel_std(rs)
        d_rel = (mass_of(rs) - ms[M_MASS]) / max(ms[M_MASS], 1.0)
        state[E_MASS_LAG] = np.sqrt(max(lag_excess_sq(d_rel, rel_f, rel_p), 0.0))
    state[E_MASS] = m
    state[E_MASS_VALID] = 1.0 if mass_valid else 0.0
    state[E_MASS_CONVERGED] = ms[M_HELD]
    state[E_FNET] = iv.fnet
    state[E_ACC] = ms[X_TH] * iv.fnet - ms[X_W]
    return mass_valid


@njit(cache=True, inline="always", error_model="numpy")
def _model_gradient(state, cal, veh, iv, dt_s, w, imm, mass_valid):
    """Gradient, model-based: the road load of the joint estimator, brought forward by the delay, with its
    band (the two road modes' spread and the slow mode's lag counted)."""
    ms = state[MASS:MASS_END]
    rs = state[RC:RC_END]
    paused = iv.braking and not iv.brake_known
    slow = iv.v_kmh < cal.grade_min_speed_kmh
    if mass_valid and not paused and not slow:
        # given the published mass its uncertainty is that of the acceleration θ·F − w the filter
        # infers (large while the filter settles after starting to move, and while braking with
        # an uncertain brake gain)
        sd_sin = accel_std(ms, iv.fnet) / 9.81
        if iv.brake_known:
            # the brake gain's error is one over a braking, not the white force noise the filter was
            # given: the road load takes it whole (MEST_BrakeGainStd of the brake's deceleration)
            sd_brk = cal.brake_gain_std * ms[X_TH] * iv.fb / 9.81
            sd_sin = np.sqrt(sd_sin * sd_sin + sd_brk * sd_brk)
        state[E_GRADE_STD_SLOW] = sd_sin
        state[E_GRADE_LAG] = 0.0
        if imm:
            # the road's two modes: the second moment of the gradient about the slow mode's, under both
            mu = state[RC_MU]
            d_sin = (load_of(rs) - w) / 9.81
            sd_f = accel_std(rs, iv.fnet) / 9.81
            # and under the slow mode its lag (lag_excess_sq) where it cannot follow the road (a kink, the
            # corners of a ramp): its error's second moment is σ_slow² + lag² (through a low-pass of
            # GRADE_LAG_TAU_S: a lag lasts, the difference's noise does not, and the band, whose σ gates
            # publication, would flicker with it)
            k_lp = min(dt_s / GRADE_LAG_TAU_S, 1.0)
            lp = state[E_GRADE_LAG2_LP] + k_lp * (lag_excess_sq(d_sin, sd_f, sd_sin) - state[E_GRADE_LAG2_LP])
            state[E_GRADE_LAG2_LP] = lp
            bias2 = max(lp, 0.0)
            state[E_GRADE_LAG] = np.sqrt(bias2)
            sd_sin = np.sqrt((1.0 - mu) * (sd_sin * sd_sin + bias2) + mu * (sd_f * sd_f + d_sin * d_sin))
        state[E_GRADE_STD] = sd_sin
        if sd_sin <= cal.grade_output_std:
            per_mass = 1.0 / load_share(ms)  # (m + m_rot)/m
            state[E_GRADE_MODEL] = sin_from_load(w + ms[X_WD] * per_mass * iv.delay * dt_s, veh.roll_coeff)
            state[E_GRADE_VALID] = 1.0
        else:
            state[E_GRADE_VALID] = 0.0
    elif not mass_valid or paused:
        # not knowable: before the mass is known (w depends on 1/m), or while braking without a
        # brake signal; at a standstill the last value holds (the road under the truck is the same)
        state[E_GRADE_VALID] = 0.0
        state[E_GRADE_STD] = np.inf
        state[E_GRADE_STD_SLOW] = np.inf
        state[E_GRADE_LAG] = np.nan
        state[E_GRADE_LAG2_LP] = 0.0
    if state[E_GRADE_VALID] == 0.0:
        state[E_GRADE_MODEL] = np.nan


@njit(cache=True, inline="always", error_model="numpy")
def _table_gradient(state, cal, veh, iv, dt_s, m, mass_valid):
    """Gradient by the paper's tables (they need the mass too), and the one ``GEST_Source`` selects."""
    paused = iv.braking and not iv.brake_known
    slow = iv.v_kmh < cal.grade_min_speed_kmh
    # (held through a shift too: its rotating mass changes under the filters' lag)
    hold = iv.braking or slow or iv.neutral
    g_tab = table_step(state[TAB:TAB_END], cal, veh, iv.v1, iv.ft - iv.fa, m, hold, dt_s, iv.m_rot)
    # shown once it has been computed with the published mass (not a value held from before)
    if not mass_valid or paused:
        state[E_TABLE_FRESH] = 0.0
    elif not hold and state[TAB + T_VALID_T] >= cal.grade_settle_s:
        state[E_TABLE_FRESH] = 1.0
    state[E_GRADE_TABLE] = g_tab if state[E_TABLE_FRESH] > 0.0 else np.nan
    state[E_GRADE] = state[E_GRADE_MODEL] if cal.grade_source >= 0.5 else state[E_GRADE_TABLE]


@njit(cache=True, error_model="numpy")
def refutations(state):
    """How often a test refuted the mass so far: ``(shift or launch test, road test)``."""
    return state[C_REFUTED], state[RC_REFUTED]


@njit(cache=True, error_model="numpy")
def mass_published_rel_std(state, cal):
    """Relative 1σ of the published mass: the filter's (or the launch fit's as handed over) with the
    force model's accuracy ``MEST_ForceGainStd``, which no drive can teach, and its lag behind the fast
    road mode's mass (see ``estimator_step``), in quadrature."""
    rel = state[MASS + M_REL]
    lag = state[E_MASS_LAG]
    return np.sqrt(rel * rel + cal.force_gain_std * cal.force_gain_std + lag * lag)
