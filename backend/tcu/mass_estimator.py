"""Vehicle mass by least squares with a variable forgetting factor (paper Eq. 2–3), estimated jointly
with the road load so that mass and gradient are not confused.

Eq. 1 per unit mass, on the delay-aligned samples::

    v⁺ = v + dt·(θ·(Ft − Fa) − w),    θ = 1/m,    w = g·(f·cos α + sin α)

The filter state is ``x = [v, θ, w, ẇ]``. Given the known force (``Ft`` from the network torque
through the engaged gear, zero while the gearbox is in neutral) this model is *linear* in ``x``, so
the optimal recursive least-squares estimator is a linear Kalman filter — which is the paper's RLS
(Eq. 2: gain ``K = P·φ/(λ + φᵀ·P·φ)``, covariance ``P = (I − K·φᵀ)·P/λ``) written for a parameter
vector that also carries the speed and the road load:

- ``θ`` is the mass parameter. Its covariance is divided by the **variable forgetting factor**
  ``λ_k`` (Eq. 3) each step: ``λ_k = λ_max − (λ_max − λ_min)·min(ε_k/ε_norm, 1)`` with the
  normalised innovation ``ε_k = ν²/S``: a prediction error far beyond the noise (the load or the
  road changed) forgets faster, a consistent one keeps all the information.
- ``w`` (road load per unit mass) follows an integrated random walk (``ẇ`` driven by
  ``GEST_LoadJerk``), so a hill ramp is tracked without lag and is not mistaken for a mass change:
  the mass is learnt only from *changes* of force — launch, pedal changes, and above all the torque
  interruption of every shift (force to zero in neutral while the road load stays).
- The speed noise of the output shaft is the measurement noise; the torque-signal noise, through
  the driveline, is process noise on ``v``.

Updates of ``θ`` are frozen while braking (the brake force is unknown to the TCU: the road load
absorbs it and is re-learnt afterwards) and at standstill or very low speed (holding forces). Once
the relative standard deviation ``√P_θθ/θ`` stays below ``MEST_ConvStd`` for
``MEST_ConvWindow_s`` the mass is **held** (converged); a standstill longer than
``MEST_Relearn_s`` (loading, unloading) re-opens it.

Load changes at stops. After a standstill of ``MEST_Relearn_s`` the mass is to be confirmed: at the
relaunch θ gets the prior of a load change (``MEST_LoadChangeStd_kg``), while the road under the truck
is held as the road load per unit of the truck's mass ``ℓ`` (``_load_change_prior``: ``w`` depends on
the mass through the rotating masses, so it gets its covariance with θ). The road load at the stop is
the braking's, its variance widened by what the brake gain's and the mass's uncertainty make of the
braking deceleration (``_stop_load``). ``bench/estimation_bound.py`` shows what a relaunch can then
teach.

Publication. Until it is published the output mass is the initial estimate. It is published, once,
when three things hold:

- the relative standard deviation is below ``MEST_OutputStd``;
- the mass error's share in the model gradient is below ``MEST_OutputGradeStd_sin``. That share
  is the relative std times the largest traction acceleration seen (θ·F_max), divided by g. The
  reason: a mass error δ tilts the gradient by δ·a_trac/g, so a light truck launching at 5–9 m/s²
  needs about 1 % on its mass, while a 22 t truck at 2.8 m/s² is fine at about 2 %;
- the model gradient given that mass is as certain as ``GEST_OutputStd_sin`` asks. Mass and
  gradient are published together.

Once the mass is published, the road load follows hills with ``GEST_LoadJerkPublished``. Before
that it uses the stiffer ``GEST_LoadJerk``: while the mass is unknown, a stiff road load leaves the
changes of force to the mass.

The model-based gradient is ``sin α`` from ``w`` (``backend.tcu.grade_estimator.sin_from_load``),
extrapolated over the torque delay with ``ẇ``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

# local state layout
X_V, X_TH, X_W, X_WD = 0, 1, 2, 3
P0 = 4  # 4×4 covariance, row-major, slots 4..19
(
    M_ACTIVE,
    M_HELD,
    M_BELOW_T,
    M_STILL_T,
    M_MASS,
    M_REL,
    M_LAM,
    M_NU,
    M_PUBLISHED,
    M_CONV_T,
    M_CLOCK,
    M_PAUSE_T,
    M_WAS_STILL,
    M_FMAX,
) = range(20, 34)
S_M = 34  # scratch: 4×4 product A·P (slots 34..49), then P[:, 0] and the gain (50..57)
S_P0 = 50
S_K = 54
M_R = 58  # adapted speed-noise variance (m/s)²
# re-confirmation after a stop (a load change is possible only at standstill)
M_RECONF, M_CONFIRM_T, M_EPS_F, M_VALID, M_FPREV = 59, 60, 61, 62, 63
M_MROT = 64  # the rotating mass the present parametrisation of θ and w is for (kg)
M_DIST = 65  # distance driven since the last standstill, m
M_FLP, M_EXCITE_T = 66, 67  # low-passed force (N); time left in which the mass may learn after excitation (s)
# braking with a brake signal: distance braked (m, < 0: not braking) and the variance the braking
# leaves in the road load through the uncertain brake gain and mass ((m/s²)²)
M_BRK_D, M_BRK_SYS = 68, 69
M_SV = 70  # innovation variance of the last update ((m/s)²; 0: no update this step)
M_LEARNT = 71  # 1 when the last update moved θ (not held, frozen nor gated)
MASS_STATE_SIZE = 72
# M_RECONF > 0: the mass is to be confirmed, after a stop (or a shift's or launch's refutation), or after
# the road test refuted it while driving
RECONF_STOP, RECONF_ROAD = 1.0, 2.0
VFF_DEADBAND = 2.0  # averaged normalised innovation up to which nothing is forgotten


@njit(cache=True, inline="always", error_model="numpy")
def _p(s, i, j):
    return s[P0 + 4 * i + j]


@njit(cache=True, error_model="numpy")
def accel_std(s, fnet_n):
    """Standard deviation of the acceleration ``θ·F − w`` the filter infers under the force ``fnet_n``,
    m/s²: the uncertainty of the road load given the mass."""
    var_a = fnet_n * fnet_n * _p(s, 1, 1) + _p(s, 2, 2) - 2.0 * fnet_n * _p(s, 1, 2)
    return np.sqrt(max(var_a, 0.0))


@njit(cache=True, error_model="numpy")
def mass_of(s):
    """The mass (kg) the filter state stands for: ``1/θ − m_rot``."""
    return 1.0 / max(s[X_TH], 1e-12) - s[M_MROT]


@njit(cache=True, error_model="numpy")
def load_of(s):
    """The road load per unit of the truck's mass, ``g·(f·cos α + sin α)`` (m/s²): ``w·(m + m_rot)/m``."""
    m = mass_of(s)
    return s[X_W] * (m + s[M_MROT]) / max(m, 1.0)


@njit(cache=True, error_model="numpy")
def mass_rel_std(s):
    """Relative standard deviation of the mass: ``σ_θ/θ · (m + m_rot)/m``."""
    m = mass_of(s)
    return np.sqrt(max(_p(s, 1, 1), 0.0)) / s[X_TH] * (m + s[M_MROT]) / max(m, 1.0)


@njit(cache=True, error_model="numpy")
def reparametrise(s, rot_mass_kg):
    """Carry θ = 1/(m + m_rot) and w over to another rotating mass (a gear change, neutral).

    Eq. 1 with the rotating masses, ``(m + m_rot)·a = F − m·g·(f·cos α + sin α)``, is linear in
    ``θ = 1/(m + m_rot)`` and ``w = m·g·(…)/(m + m_rot)`` (``a = θ·F − w``) for a fixed ``m_rot``. When
    ``m_rot`` changes by Δ, with the mass and the road unchanged: ``θ' = θ/(1 + θ·Δ)``,
    ``w' = w/(1 + θ·Δ)`` (and ``ẇ`` likewise); the covariance goes through the Jacobian.
    """
    d = rot_mass_kg - s[M_MROT]
    if d == 0.0:
        return
    th = s[X_TH]
    q = 1.0 + th * d
    # Jacobian rows (v unchanged): θ' = [0, 1/q², 0, 0]; w' = [0, −wΔ/q², 1/q, 0]; ẇ' = [0, −ẇΔ/q², 0, 1/q]
    j11 = 1.0 / (q * q)
    j21 = -s[X_W] * d / (q * q)
    j31 = -s[X_WD] * d / (q * q)
    jd = 1.0 / q
    # M = J·P (rows), then P = M·Jᵀ, in the scratch area
    for c in range(4):
        s[S_M + c] = _p(s, 0, c)
        s[S_M + 4 + c] = j11 * _p(s, 1, c)
        s[S_M + 8 + c] = j21 * _p(s, 1, c) + jd * _p(s, 2, c)
        s[S_M + 12 + c] = j31 * _p(s, 1, c) + jd * _p(s, 3, c)
    for r in range(4):
        r0 = S_M + 4 * r
        s[P0 + 4 * r + 0] = s[r0]
        s[P0 + 4 * r + 1] = j11 * s[r0 + 1]
        s[P0 + 4 * r + 2] = j21 * s[r0 + 1] + jd * s[r0 + 2]
        s[P0 + 4 * r + 3] = j31 * s[r0 + 1] + jd * s[r0 + 3]
    s[X_TH] = th / q
    s[X_W] = s[X_W] / q
    s[X_WD] = s[X_WD] / q
    s[M_MROT] = rot_mass_kg


@njit(cache=True, error_model="numpy")
def _init_cov_theta(s, cal):
    th = s[X_TH]
    sd = th * th * cal.init_std_kg  # dθ = θ²·dm
    for j in range(4):
        s[P0 + 4 * X_TH + j] = 0.0
        s[P0 + 4 * j + X_TH] = 0.0
    s[P0 + 4 * X_TH + X_TH] = sd * sd


@njit(cache=True, error_model="numpy")
def _reset_motion_states(s, cal, v_mps, pause_s=1e9):
    """(Re)start the speed and road-load states after standstill or braking; θ keeps what it knows.

    The road is a function of position: while the truck stands, its gradient does not change, so
    after a standstill the road load keeps its value and its uncertainty (the first launch starts
    from ``MEST_InitGradeStd_sin``); its rate restarts at 0 with an uncertainty that scales with
    the speed (``ẇ = v·dw/dx``). After a pause in motion of ``pause_s`` while rolling (braking
    without a brake signal) the road load keeps its value with an uncertainty grown at the initial
    gradient rate over the pause.
    """
    s[X_V] = v_mps
    s[X_WD] = 0.0
    r = (cal.speed_noise_kmh / 3.6) ** 2
    w_var = _p(s, 2, 2)
    if pause_s < 1e8:
        w_sd = 9.81 * min(cal.init_grade_std_sin, cal.init_grade_rate_sin * (pause_s + 0.5))
        w_var = max(w_var, w_sd * w_sd)
    for i in range(4):
        for j in range(4):
            if i == X_TH and j == X_TH:
                continue
            s[P0 + 4 * i + j] = 0.0
    s[P0 + 4 * X_V + X_V] = r
    s[P0 + 4 * X_W + X_W] = w_var
    wd_sd = 9.81 * cal.init_grade_rate_sin * _speed_share(cal, v_mps)
    s[P0 + 4 * X_WD + X_WD] = wd_sd * wd_sd


@njit(cache=True, inline="always", error_model="numpy")
def _speed_share(cal, v_mps, dist_m=0.0):
    """How much of the road-load rate's uncertainty a speed allows: ``min(1, v/v_ref)`` within the
    first ``GEST_LaunchDistance_m`` after a standstill, 1 beyond.

    The gradient is a function of position, so its rate in time is the speed times its slope
    over distance: a truck that has barely moved cannot have seen the road change, and a change
    of acceleration that follows the force there is the mass. Further on the road may change as it
    will (and a scenario's gradient over time may change under a slow truck).
    """
    if cal.load_speed_ref_kmh <= 0.0 or dist_m > cal.launch_distance_m:
        return 1.0
    return min(abs(v_mps) * 3.6 / cal.load_speed_ref_kmh, 1.0)


@njit(cache=True, error_model="numpy")
def load_share(s):
    """``w/ℓ = m/(m + m_rot) = 1 − m_rot·θ``: the filter's road-load state per unit of the road load per
    unit of the truck's mass (bounded away from 0)."""
    return max(1.0 - s[M_MROT] * s[X_TH], 1e-6)


@njit(cache=True, error_model="numpy")
def beyond_range(cal, m_kg, rel_std):
    """Whether a mass lies beyond the calibrated range (``MEST_MassMin_kg`` … ``MEST_MassMax_kg``) by more
    than its 2σ (``rel_std`` relative): a mass the truck cannot have."""
    return m_kg > cal.mass_max_kg + 2.0 * rel_std * m_kg or m_kg < cal.mass_min_kg - 2.0 * rel_std * m_kg


@njit(cache=True, error_model="numpy")
def _set_load(s, ell, var_ell):
    """Set the road load per unit of the truck's mass ``ℓ`` and its variance (no cross-covariance)."""
    q = load_share(s)
    s[X_W] = ell * q
    for j in range(4):
        s[P0 + 4 * X_W + j] = 0.0
        s[P0 + 4 * j + X_W] = 0.0
    s[P0 + 4 * X_W + X_W] = var_ell * q * q


@njit(cache=True, error_model="numpy")
def _load_var(s):
    """Variance of ``ℓ`` (m/s²)² from that of ``w``."""
    q = load_share(s)
    return _p(s, 2, 2) / (q * q)


@njit(cache=True, error_model="numpy")
def _stop_load(s):
    """At a stop after braking: the road load under the truck is the filter's at the end of the
    braking, with what the uncertain brake gain and mass make of the braking deceleration
    (``M_BRK_SYS``) added to its variance — over a braking these errors are systematic, not the white
    force noise the filter was given."""
    if s[M_BRK_D] < 0.0:
        return
    s[M_BRK_D] = -1.0
    _set_load(s, load_of(s), _load_var(s) + s[M_BRK_SYS])


@njit(cache=True, error_model="numpy")
def _load_change_prior(s, cal, rot_mass_kg):
    """The mass prior at the launch after a stop long enough to load or unload.

    The mass may have changed by up to ``MEST_LoadChangeStd_kg`` (1σ, in the direction of
    unloading, bounded by ``MEST_MassMin_kg``), the road under the truck has not: the road load
    per unit of the truck's mass ``ℓ = g·(f·cos α + sin α)`` keeps its estimate and uncertainty
    (the same place). The filter's ``w = ℓ·m/(m + m_rot) = ℓ·(1 − m_rot·θ)`` depends on the mass, so
    its covariance with θ is ``−m_rot·ℓ·P_θθ``: a changed mass moves ``w`` by what the rotating
    parts make of the same road, and nothing is left to be taken for a hill.
    """
    reparametrise(s, rot_mass_kg)
    s[M_FMAX] = 0.0  # the largest force seen was the old load's (publication threshold, below)
    th = s[X_TH]
    m_rot = s[M_MROT]
    m = mass_of(s)
    q = max(1.0 - m_rot * th, 1e-6)  # m/(m + m_rot)
    ell = s[X_W] / q
    var_ell = _p(s, 2, 2) / (q * q)
    dm = min(cal.load_change_std_kg, max(m - cal.mass_min_kg, 0.0))
    sd_th = 1.0 / (m - dm + m_rot) - th
    var_th = max(sd_th * sd_th, _p(s, 1, 1))
    c = -m_rot * ell  # ∂w/∂θ at the same ℓ
    for j in range(4):
        s[P0 + 4 * X_TH + j] = 0.0
        s[P0 + 4 * j + X_TH] = 0.0
        s[P0 + 4 * X_W + j] = 0.0
        s[P0 + 4 * j + X_W] = 0.0
    s[P0 + 4 * X_TH + X_TH] = var_th
    s[P0 + 4 * X_TH + X_W] = c * var_th
    s[P0 + 4 * X_W + X_TH] = c * var_th
    s[P0 + 4 * X_W + X_W] = var_ell * q * q + c * c * var_th


@njit(cache=True, error_model="numpy")
def inject_launch_fit(s, cal, mass_kg, rel_std, sin_a, var_sin, cov_m_sin, roll_coeff):
    """Take the launch fit's mass and road load (``backend.tcu.launch_fit``) as the filter's estimate.

    ``θ = 1/(m + m_rot)`` and ``w = ℓ·m/(m + m_rot)`` with ``ℓ = g·(f·cos α + sin α)`` get the fit's values
    and, through the Jacobian, its covariance (no correlation with the speed and the road-load rate).
    The mass is published (a confirmation after a stop ends with it). Returns the published mass.
    """
    th = 1.0 / (mass_kg + s[M_MROT])
    m_rot = s[M_MROT]
    c = np.sqrt(max(1.0 - sin_a * sin_a, 0.0))
    ell = 9.81 * (roll_coeff * c + sin_a)
    dl_ds = 9.81 * (1.0 - roll_coeff * sin_a / max(c, 1e-6))
    var_m = (rel_std * mass_kg) ** 2
    var_l = dl_ds * dl_ds * var_sin
    cov_ml = dl_ds * cov_m_sin
    q = 1.0 - m_rot * th
    dw_dm = ell * m_rot * th * th
    p_tt = th**4 * var_m
    p_tw = -th * th * (dw_dm * var_m + q * cov_ml)
    p_ww = dw_dm * dw_dm * var_m + 2.0 * dw_dm * q * cov_ml + q * q * var_l
    s[X_TH] = th
    s[X_W] = ell * q
    for j in range(4):
        for i in (X_TH, X_W):
            s[P0 + 4 * i + j] = 0.0
            s[P0 + 4 * j + i] = 0.0
    s[P0 + 4 * X_TH + X_TH] = p_tt
    s[P0 + 4 * X_TH + X_W] = p_tw
    s[P0 + 4 * X_W + X_TH] = p_tw
    s[P0 + 4 * X_W + X_W] = p_ww
    s[M_RECONF] = 0.0
    s[M_PUBLISHED] = 1.0
    s[M_BELOW_T] = 0.0
    s[M_REL] = rel_std
    s[M_MASS] = min(max(mass_kg, cal.mass_min_kg), cal.mass_max_kg)
    s[M_VALID] = 1.0
    return s[M_MASS]


@njit(cache=True, error_model="numpy")
def to_confirm(s, reason=RECONF_STOP):
    """The mass is to be confirmed (not known until then): after a stop long enough to load, or when a
    shift, a launch or the road test refuted it. The variable forgetting factor then forgets θ as fast
    as the innovations show a change, and ``MEST_Confirm_s`` of consistent innovations with a certain
    mass publish it again. ``reason`` goes to ``M_RECONF``: ``RECONF_STOP`` (a load may have changed),
    or ``RECONF_ROAD`` (the road test, while driving: no load changed)."""
    s[M_HELD] = 0.0
    s[M_BELOW_T] = 0.0
    s[M_RECONF] = reason
    s[M_CONFIRM_T] = 0.0
    s[M_EPS_F] = 1.0
    s[M_VALID] = 0.0


@njit(cache=True, error_model="numpy")
def mass_init(s, cal, roll_coeff):
    """Reset the estimator state ``s`` (road load: a flat road with rolling coefficient ``roll_coeff``)."""
    s[:] = 0.0
    s[X_TH] = 1.0 / cal.init_mass_kg
    s[X_W] = 9.81 * roll_coeff
    _init_cov_theta(s, cal)
    w_sd = 9.81 * cal.init_grade_std_sin
    s[P0 + 4 * X_W + X_W] = w_sd * w_sd
    _reset_motion_states(s, cal, 0.0)
    s[M_WAS_STILL] = 1.0
    s[M_MASS] = cal.init_mass_kg
    s[M_REL] = cal.init_std_kg / cal.init_mass_kg
    s[M_LAM] = cal.lambda_max
    s[M_BRK_D] = -1.0


class MassSample(NamedTuple):
    """One delay-aligned interval ``[v0, v1]`` as the filter learns from it.

    Attributes
    ----------
    v0_mps, v1_mps : float
        Measured speed at the start and the end of the interval, m/s.
    fnet_n : float
        Net known force over the interval, N: traction (none in neutral) minus aerodynamic drag,
        and minus the measured brake force.
    fnoise_n : float
        Standard deviation of that force (torque-signal noise, brake-gain uncertainty), N.
    drive_n : float
        The driveline's part of ``fnet_n`` (traction minus drag, no brake), N: its changes are the
        excitation that teaches the mass (NaN: ``fnet_n``). A brake release is none: the brake's
        gain is uncertain.
    rot_mass_kg : float
        Equivalent mass of the rotating parts in the engaged gear: the filter runs on
        ``θ = 1/(m + m_rot)`` and ``w = m·g·(f·cos α + sin α)/(m + m_rot)``, in which Eq. 1 is linear
        (:func:`reparametrise` carries them over when ``m_rot`` changes).
    moving, standstill : bool
        Enable conditions of the interval.
    paused : bool
        Braking without a brake signal (the brake force is not known): the filter pauses. With a
        brake signal it is ``False`` and the brake force is in ``fnet_n``.
    freeze_mass : bool
        Keep θ (the road load is still estimated): braking with a brake signal whose gain is
        uncertain.
    """

    v0_mps: float
    v1_mps: float
    fnet_n: float
    fnoise_n: float
    drive_n: float
    rot_mass_kg: float
    moving: bool
    standstill: bool
    paused: bool
    freeze_mass: bool


@njit(cache=True, error_model="numpy")
def mass_step(s, cal, x, dt_s, jerk_min=0.0):
    """One update over the aligned interval ``x`` (a :class:`MassSample`).

    Parameters
    ----------
    s : numpy.ndarray
        Estimator state (see the layout constants).
    cal : EstimatorCalibration
    x : MassSample
    dt_s : float
        Step, s.
    jerk_min : float
        Least jerk of the road load (the road test's shadow lets its road change fast).

    Returns
    -------
    mass_kg, load_mps2 : float
        Last published mass estimate (see ``s[M_VALID]`` for whether it is known now) and the
        estimated road load per unit mass ``w``.
    """
    s[M_CLOCK] += dt_s
    _count_standstill(s, cal, x, dt_s)
    if x.paused or not x.moving:
        _pause(s, x, dt_s)
        return s[M_MASS], load_of(s)
    if s[M_ACTIVE] == 0.0:
        _start_moving(s, cal, x)
    _braking_variance(s, cal, x, dt_s)
    held = s[M_HELD] > 0.0
    reconf = s[M_RECONF] > 0.0
    gated = _gated(s, cal, x, dt_s, reconf)
    _forget(s, cal, reconf)
    _predict(s, cal, x, dt_s, reconf, jerk_min)
    _update(s, cal, x, dt_s, held or x.freeze_mass or gated)
    _converge_and_publish(s, cal, x, dt_s, held, reconf)
    return s[M_MASS], load_of(s)


@njit(cache=True, inline="always", error_model="numpy")
def _count_standstill(s, cal, x, dt_s):
    """The time stood; long enough to load or unload, the mass is to be confirmed at the next launch."""
    if x.standstill:
        if 3.6 * max(abs(x.v0_mps), abs(x.v1_mps)) < cal.min_speed_kmh:
            # (a truck rolling back is not stopped: nobody loads it, so its time does not count)
            s[M_STILL_T] += dt_s
        learnt = s[M_HELD] > 0.0 or s[M_PUBLISHED] > 0.0 or s[M_DIST] > 0.0
        if s[M_STILL_T] >= cal.relearn_s and s[M_RECONF] == 0.0 and learnt:
            # long enough to load or unload: the mass is to be confirmed at the next launch, by the
            # variable forgetting factor (innovations that a changed mass explains forget θ fast). This
            # holds as well for what the filter learnt without publishing it (a drive too short or too
            # smooth to publish): kept as it is, that mass would take the new load's launch for a hill
            to_confirm(s)
    else:
        s[M_STILL_T] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _pause(s, x, dt_s):
    """Not moving, or braking without a brake signal: no update (a stop braked to keeps its road load)."""
    if s[M_ACTIVE] > 0.0:
        s[M_PAUSE_T] = 0.0
        s[M_WAS_STILL] = 0.0
        if not x.moving and not x.paused:
            _stop_load(s)  # braked to a stop (with a brake signal)
    if x.paused:
        s[M_BRK_D] = -1.0  # a pause without a brake signal (its own rule: the gradient is not known)
    s[M_PAUSE_T] += dt_s
    if not x.moving:
        s[M_WAS_STILL] = 1.0
    s[M_ACTIVE] = 0.0
    s[M_SV] = 0.0
    s[M_LEARNT] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _start_moving(s, cal, x):
    """Moving again after a stop or a pause: the motion states restart (and a load-change prior after a stop
    long enough to load)."""
    relaunch = s[M_WAS_STILL] > 0.0
    if relaunch:
        s[M_DIST] = 0.0
    _reset_motion_states(s, cal, x.v0_mps, 1e9 if relaunch else s[M_PAUSE_T])
    if relaunch and s[M_RECONF] > 0.0:
        _load_change_prior(s, cal, x.rot_mass_kg)
    s[M_ACTIVE] = 1.0
    s[M_FPREV] = x.fnet_n
    s[M_FLP] = x.fnet_n if not np.isfinite(x.drive_n) else x.drive_n


@njit(cache=True, inline="always", error_model="numpy")
def _braking_variance(s, cal, x, dt_s):
    """Braking with a brake signal (``freeze_mass``): the variance the braking adds to the road load (for the
    stop this braking may end in); at the release while moving, the road load takes it."""
    if x.freeze_mass:
        if s[M_BRK_D] < 0.0:
            s[M_BRK_D] = 0.0
        s[M_BRK_D] += dt_s * abs(x.v1_mps)
        th = s[X_TH]
        f_brake = (x.fnet_n if not np.isfinite(x.drive_n) else x.drive_n) - x.fnet_n
        s[M_BRK_SYS] = (cal.brake_gain_std * th * f_brake) ** 2 + (mass_rel_std(s) * th * x.fnet_n) ** 2
    else:
        if s[M_BRK_D] >= 0.0 and x.moving:
            # the brake released while moving: the road load still carries the brake gain's error of
            # the braking (systematic over it), so its variance takes that error and re-learns
            q = load_share(s)
            s[P0 + 4 * X_W + X_W] += s[M_BRK_SYS] * q * q
        s[M_BRK_D] = -1.0


@njit(cache=True, inline="always", error_model="numpy")
def _gated(s, cal, x, dt_s, reconf):
    """Whether θ must not learn this step: no excitation (a change of force faster than a road can mimic).

    Once the mass is published it learns only within ``MEST_ExciteHold_s`` of such a change (shift, tip-in):
    a hill (a slow change of the road load) then cannot pull the mass, however the pedal moves with it.
    Within the launch distance the road cannot have changed, so every change of force teaches the mass;
    beyond it only changes faster than a road (reconfirmation after a stop: always).
    """
    f_ex = x.fnet_n if not np.isfinite(x.drive_n) else x.drive_n
    b_lp = min(dt_s / max(cal.excite_filter_s, dt_s), 1.0)
    s[M_FLP] += b_lp * (f_ex - s[M_FLP])
    if s[X_TH] * abs(f_ex - s[M_FLP]) > cal.excite_accel_mps2 and not x.freeze_mass:
        s[M_EXCITE_T] = cal.excite_hold_s
    else:
        s[M_EXCITE_T] = max(s[M_EXCITE_T] - dt_s, 0.0)
    in_launch = s[M_DIST] <= cal.launch_distance_m and cal.load_speed_ref_kmh > 0.0
    return cal.excite_accel_mps2 > 0.0 and not reconf and not in_launch and s[M_EXCITE_T] <= 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _forget(s, cal, reconf):
    """Variable forgetting of θ (Eq. 3) while the mass is to be confirmed after a stop.

    The normalised innovation ε = ν²/S, averaged over ``MEST_VffFilter_s``, is about 1 when the model fits
    (below ``VFF_DEADBAND`` nearly always); beyond that λ falls towards ``MEST_LambdaMin``, reaching it at
    ε = ``MEST_ErrorNorm``.
    """
    lam = cal.lambda_max
    if reconf:
        excess = min(max((s[M_EPS_F] - VFF_DEADBAND) / max(cal.error_norm - VFF_DEADBAND, 1e-6), 0.0), 1.0)
        lam = cal.lambda_max - (cal.lambda_max - cal.lambda_min) * excess
        if lam < 1.0:
            # forgetting of θ alone (process noise on θ): what the filter knows of the road load
            # (the truck stood where it stopped) is kept, so a changed load is not taken for a hill
            s[P0 + 4 * X_TH + X_TH] /= lam
    s[M_LAM] = lam


@njit(cache=True, inline="always", error_model="numpy")
def _predict(s, cal, x, dt_s, reconf, jerk_min):
    """Predict: ``x⁺ = A·x``, ``A = I + dt·(u·e0e1ᵀ − e0e2ᵀ + e2e3ᵀ)``, ``P⁺ = A·P·Aᵀ + Q``."""
    reparametrise(s, x.rot_mass_kg)
    u = x.fnet_n
    a01 = dt_s * u
    a02 = dt_s
    s[X_V] += dt_s * (s[X_TH] * u - s[X_W])
    s[X_W] += dt_s * s[X_WD]
    for j in range(4):  # M = A·P (scratch, no allocation in the 10 ms loop)
        s[S_M + j] = _p(s, 0, j) + a01 * _p(s, 1, j) - a02 * _p(s, 2, j)
        s[S_M + 4 + j] = _p(s, 1, j)
        s[S_M + 8 + j] = _p(s, 2, j) + dt_s * _p(s, 3, j)
        s[S_M + 12 + j] = _p(s, 3, j)
    for i in range(4):  # P = M·Aᵀ + Q
        r0 = S_M + 4 * i
        s[P0 + 4 * i + 0] = s[r0] + a01 * s[r0 + 1] - a02 * s[r0 + 2]
        s[P0 + 4 * i + 1] = s[r0 + 1]
        s[P0 + 4 * i + 2] = s[r0 + 2] + dt_s * s[r0 + 3]
        s[P0 + 4 * i + 3] = s[r0 + 3]
    # force uncertainty: signal noise, and the unknown part of the network delay, which misplaces
    # a changing force in time by about MEST_TorqueDelayStd_s
    df = (u - s[M_FPREV]) / dt_s * cal.torque_delay_std_s
    s[M_FPREV] = u
    q_v = dt_s * s[X_TH] * np.sqrt(x.fnoise_n * x.fnoise_n + df * df)
    s[P0 + 0] += q_v * q_v + 1e-10
    published = s[M_PUBLISHED] > 0.0 and not reconf
    jerk = max(cal.load_jerk_published if published else cal.load_jerk, jerk_min)
    s[M_DIST] += dt_s * abs(x.v1_mps)
    share = 1.0 if published else _speed_share(cal, x.v1_mps, s[M_DIST])
    s[P0 + 15] += (9.81 * jerk) ** 2 * dt_s * share * share * share
    if cal.ramp_end_m > 0.0 and s[M_RECONF] == RECONF_ROAD:
        s[P0 + 15] += s[X_WD] * s[X_WD] * dt_s * abs(x.v1_mps) / cal.ramp_end_m


@njit(cache=True, inline="always", error_model="numpy")
def _update(s, cal, x, dt_s, keep_theta):
    """Update with the speed at the end of the interval (θ kept with ``keep_theta``, and where it would leave
    the physical range); the speed noise learnt from the innovations."""
    r_nom = (cal.speed_noise_kmh / 3.6) ** 2 + (cal.speed_res_kmh / 3.6) ** 2 / 12.0
    r = r_nom
    if cal.noise_adapt_s > 0.0:
        if s[M_R] <= 0.0:
            s[M_R] = r_nom
        r = s[M_R]
    for i in range(4):
        s[S_P0 + i] = _p(s, i, 0)
    sv = s[S_P0] + r
    s[M_SV] = sv
    nu = x.v1_mps - s[X_V]
    if cal.noise_adapt_s > 0.0:
        # innovation-based noise estimate: E[ν²] = P_vv + r, averaged over GEST_NoiseAdapt_s; never
        # below the sensor specification (the calibrated noise is the floor)
        beta = min(dt_s / cal.noise_adapt_s, 1.0)
        s[M_R] = min(max(r + beta * (nu * nu - s[S_P0] - r), r_nom), 100.0 * r_nom)
    s[M_NU] = nu * nu / sv
    b_eps = min(dt_s / max(cal.vff_filter_s, dt_s), 1.0)
    s[M_EPS_F] += b_eps * (s[M_NU] - s[M_EPS_F])
    for i in range(4):
        s[S_K + i] = s[S_P0 + i] / sv
    if keep_theta:
        s[S_K + X_TH] = 0.0
    th_new = s[X_TH] + s[S_K + X_TH] * nu
    if th_new < 0.5 / (cal.mass_max_kg + s[M_MROT]) or th_new > 2.0 / (cal.mass_min_kg + s[M_MROT]):
        # an outlier that would leave the physical range: θ keeps its value, and so does the road load
        # (else it would take the whole innovation that θ's correlation with it was to share)
        s[S_K + X_TH] = 0.0
        s[S_K + X_W] = 0.0
        s[S_K + X_WD] = 0.0
    s[M_LEARNT] = 1.0 if s[S_K + X_TH] != 0.0 else 0.0
    for i in range(4):
        s[i] += s[S_K + i] * nu
    for i in range(4):  # Joseph form (valid for the clipped gain too)
        ki = s[S_K + i]
        pi = s[S_P0 + i]
        for j in range(4):
            s[P0 + 4 * i + j] += -ki * s[S_P0 + j] - pi * s[S_K + j] + ki * s[S_K + j] * sv


@njit(cache=True, inline="always", error_model="numpy")
def _converge_and_publish(s, cal, x, dt_s, held, reconf):
    """Convergence, hold and output: the mass is held once converged, published once certain (see the
    module's "Publication"), confirmed after a stop, and not known beyond the calibrated range."""
    th = s[X_TH]
    rel = mass_rel_std(s)
    s[M_REL] = rel
    if not held and not x.freeze_mass:
        if rel < cal.conv_std and not reconf:
            s[M_BELOW_T] += dt_s
            if s[M_BELOW_T] >= cal.conv_window_s and cal.hold_converged > 0.5:
                s[M_HELD] = 1.0
                s[M_CONV_T] = s[M_CLOCK]
        else:
            s[M_BELOW_T] = 0.0
        u = x.fnet_n
        # publish once the mass error moves the model gradient by less than MEST_OutputGradeStd_sin
        # at the largest traction force seen (δθ/θ · θ·F_max / g), and below MEST_OutputStd
        s[M_FMAX] = max(abs(u), s[M_FMAX])
        thr = cal.output_std
        if cal.output_grade_std > 0.0:
            thr = min(thr, cal.output_grade_std * 9.81 / max(th * s[M_FMAX], 0.1))
        # ... and together with the first model gradient: the road load given the mass is as certain
        # as GEST_OutputStd_sin asks (std of the inferred acceleration θ·F − w)
        certain = rel < thr and accel_std(s, u) <= 9.81 * cal.grade_output_std
        # ... and not beyond the calibrated mass range by more than its 2σ: a filter that needs a
        # mass the truck cannot have has been misled (by a road it took for constant), whatever σ it
        # states; the clipped value would be published as known
        if beyond_range(cal, mass_of(s), rel):
            certain = False
        if reconf:
            # confirmed after a stop: driven MEST_Confirm_s on end with the innovations what the noise
            # explains (no forgetting) and the (possibly re-learnt) mass certain again
            if s[M_EPS_F] > VFF_DEADBAND or not certain:
                s[M_CONFIRM_T] = 0.0
            else:
                s[M_CONFIRM_T] += dt_s
            if s[M_CONFIRM_T] >= cal.confirm_s:
                s[M_RECONF] = 0.0
                s[M_PUBLISHED] = 1.0
        elif certain:
            s[M_PUBLISHED] = 1.0
        if s[M_PUBLISHED] > 0.0 and s[M_RECONF] == 0.0 and not x.freeze_mass:
            s[M_MASS] = min(max(mass_of(s), cal.mass_min_kg), cal.mass_max_kg)
            s[M_VALID] = 1.0
    # a mass beyond the calibrated range by more than its 2σ is not known, however certain the filter is
    # (held or not): the value published would be the range's bound (a truck heavier than
    # MEST_MassMax_kg shown at it, 6 % off at z 5)
    if s[M_VALID] > 0.0 and beyond_range(cal, mass_of(s), rel):
        s[M_VALID] = 0.0
