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

import numpy as np
from numba import njit

# local state layout
X_V, X_TH, X_W, X_WD = 0, 1, 2, 3
P0 = 4  # 4×4 covariance, row-major, slots 4..19
(M_ACTIVE, M_HELD, M_BELOW_T, M_STILL_T, M_MASS, M_REL, M_LAM, M_NU, M_PUBLISHED, M_CONV_T, M_CLOCK,
 M_PAUSE_T, M_WAS_STILL, M_FMAX) = range(20, 34)
S_M = 34  # scratch: 4×4 product A·P (slots 34..49), then P[:, 0] and the gain (50..57)
S_P0 = 50
S_K = 54
M_R = 58  # adapted speed-noise variance (m/s)²
MASS_STATE_SIZE = 59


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
def _init_cov_theta(s, cal):
    th = 1.0 / cal.init_mass_kg
    sd = th * cal.init_std_kg / cal.init_mass_kg  # d(1/m) = dm/m²
    for j in range(4):
        s[P0 + 4 * X_TH + j] = 0.0
        s[P0 + 4 * j + X_TH] = 0.0
    s[P0 + 4 * X_TH + X_TH] = sd * sd


@njit(cache=True, error_model="numpy")
def _reset_motion_states(s, cal, v_mps, pause_s=1e9):
    """(Re)start the speed and road-load states after standstill or braking; θ keeps what it knows.

    After a pause in motion of ``pause_s`` (braking while rolling) the road load keeps its value,
    with an uncertainty grown at the initial gradient rate over the pause; after a standstill it
    starts from the initial gradient uncertainty.
    """
    s[X_V] = v_mps
    s[X_WD] = 0.0
    r = (cal.speed_noise_kmh / 3.6) ** 2
    w_sd = 9.81 * min(cal.init_grade_std_sin, cal.init_grade_rate_sin * (pause_s + 0.5))
    for i in range(4):
        for j in range(4):
            if i == X_TH and j == X_TH:
                continue
            s[P0 + 4 * i + j] = 0.0
    s[P0 + 4 * X_V + X_V] = r
    s[P0 + 4 * X_W + X_W] = w_sd * w_sd
    s[P0 + 4 * X_WD + X_WD] = (9.81 * cal.init_grade_rate_sin) ** 2


@njit(cache=True, error_model="numpy")
def mass_init(s, cal, roll_coeff):
    """Reset the estimator state ``s`` (road load: a flat road with rolling coefficient ``roll_coeff``)."""
    s[:] = 0.0
    s[X_TH] = 1.0 / cal.init_mass_kg
    s[X_W] = 9.81 * roll_coeff
    _init_cov_theta(s, cal)
    _reset_motion_states(s, cal, 0.0)
    s[M_WAS_STILL] = 1.0
    s[M_MASS] = cal.init_mass_kg
    s[M_REL] = cal.init_std_kg / cal.init_mass_kg
    s[M_LAM] = cal.lambda_max


@njit(cache=True, error_model="numpy")
def mass_step(s, cal, v0_mps, v1_mps, fnet_n, fnoise_n, moving, braking, standstill, dt_s):
    """One update over the aligned interval ``[v0, v1]`` driven by the net force ``fnet_n``.

    Parameters
    ----------
    s : numpy.ndarray
        Estimator state (see the layout constants).
    cal : EstimatorCalibration
    v0_mps, v1_mps : float
        Measured speed at the start and the end of the interval, m/s.
    fnet_n : float
        Tractive force minus aerodynamic drag over the interval, N (no traction in neutral).
    fnoise_n : float
        Standard deviation of the tractive force from the torque-signal noise, N.
    moving, braking, standstill : bool
        Enable conditions of the interval.
    dt_s : float
        Step, s.

    Returns
    -------
    mass_kg, load_mps2 : float
        Published mass estimate and the estimated road load per unit mass ``w``.
    """
    s[M_CLOCK] += dt_s
    if standstill:
        s[M_STILL_T] += dt_s
        if s[M_STILL_T] >= cal.relearn_s and s[M_HELD] > 0.0:
            s[M_HELD] = 0.0
            s[M_BELOW_T] = 0.0
            s[M_FMAX] = 0.0
            _init_cov_theta(s, cal)
    else:
        s[M_STILL_T] = 0.0
    if braking or not moving:
        if s[M_ACTIVE] > 0.0:
            s[M_PAUSE_T] = 0.0
            s[M_WAS_STILL] = 0.0
        s[M_PAUSE_T] += dt_s
        if not moving:
            s[M_WAS_STILL] = 1.0
        s[M_ACTIVE] = 0.0
        return s[M_MASS], s[X_W]
    if s[M_ACTIVE] == 0.0:
        _reset_motion_states(s, cal, v0_mps, 1e9 if s[M_WAS_STILL] > 0.0 else s[M_PAUSE_T])
        s[M_ACTIVE] = 1.0
    held = s[M_HELD] > 0.0
    # ---- variable forgetting of θ (Eq. 3), from the last normalised innovation ----
    lam = cal.lambda_max
    if not held:
        lam = cal.lambda_max - (cal.lambda_max - cal.lambda_min) * min(s[M_NU] / cal.error_norm, 1.0)
        if lam < 1.0:
            f = 1.0 / np.sqrt(lam)
            for j in range(4):
                s[P0 + 4 * X_TH + j] *= f
                s[P0 + 4 * j + X_TH] *= f
    s[M_LAM] = lam
    # ---- predict: x⁺ = A·x, A = I + dt·(u·e0e1ᵀ − e0e2ᵀ + e2e3ᵀ) ----
    u = fnet_n
    a01 = dt_s * u
    s[X_V] += dt_s * (s[X_TH] * u - s[X_W])
    s[X_W] += dt_s * s[X_WD]
    for j in range(4):  # M = A·P (scratch, no allocation in the 10 ms loop)
        s[S_M + j] = _p(s, 0, j) + a01 * _p(s, 1, j) - dt_s * _p(s, 2, j)
        s[S_M + 4 + j] = _p(s, 1, j)
        s[S_M + 8 + j] = _p(s, 2, j) + dt_s * _p(s, 3, j)
        s[S_M + 12 + j] = _p(s, 3, j)
    for i in range(4):  # P = M·Aᵀ + Q
        r0 = S_M + 4 * i
        s[P0 + 4 * i + 0] = s[r0] + a01 * s[r0 + 1] - dt_s * s[r0 + 2]
        s[P0 + 4 * i + 1] = s[r0 + 1]
        s[P0 + 4 * i + 2] = s[r0 + 2] + dt_s * s[r0 + 3]
        s[P0 + 4 * i + 3] = s[r0 + 3]
    q_v = dt_s * s[X_TH] * fnoise_n
    s[P0 + 0] += q_v * q_v + 1e-10
    jerk = cal.load_jerk_published if s[M_PUBLISHED] > 0.0 else cal.load_jerk
    s[P0 + 15] += (9.81 * jerk) ** 2 * dt_s
    # ---- update with the speed at the end of the interval ----
    r_nom = (cal.speed_noise_kmh / 3.6) ** 2 + (cal.speed_res_kmh / 3.6) ** 2 / 12.0
    r = r_nom
    if cal.noise_adapt_s > 0.0:
        if s[M_R] <= 0.0:
            s[M_R] = r_nom
        r = s[M_R]
    for i in range(4):
        s[S_P0 + i] = _p(s, i, 0)
    sv = s[S_P0] + r
    nu = v1_mps - s[X_V]
    if cal.noise_adapt_s > 0.0:
        # innovation-based noise estimate: E[ν²] = P_vv + r, averaged over GEST_NoiseAdapt_s; never
        # below the sensor specification (the calibrated noise is the floor)
        beta = min(dt_s / cal.noise_adapt_s, 1.0)
        s[M_R] = min(max(r + beta * (nu * nu - s[S_P0] - r), r_nom), 100.0 * r_nom)
    s[M_NU] = nu * nu / sv
    for i in range(4):
        s[S_K + i] = s[S_P0 + i] / sv
    if held:
        s[S_K + X_TH] = 0.0
    th_new = s[X_TH] + s[S_K + X_TH] * nu
    if th_new < 1.0 / cal.mass_max_kg * 0.5 or th_new > 2.0 / cal.mass_min_kg:
        s[S_K + X_TH] = 0.0  # an outlier that would leave the physical range: θ keeps its value
    for i in range(4):
        s[i] += s[S_K + i] * nu
    for i in range(4):  # Joseph form (valid for the clipped gain too)
        ki = s[S_K + i]
        pi = s[S_P0 + i]
        for j in range(4):
            s[P0 + 4 * i + j] += -ki * s[S_P0 + j] - pi * s[S_K + j] + ki * s[S_K + j] * sv
    # ---- convergence, hold and output ----
    th = s[X_TH]
    rel = np.sqrt(max(_p(s, 1, 1), 0.0)) / th
    s[M_REL] = rel
    if not held:
        if rel < cal.conv_std:
            s[M_BELOW_T] += dt_s
            if s[M_BELOW_T] >= cal.conv_window_s and cal.hold_converged > 0.5:
                s[M_HELD] = 1.0
                s[M_CONV_T] = s[M_CLOCK]
        else:
            s[M_BELOW_T] = 0.0
        # publish once the mass error moves the model gradient by less than MEST_OutputGradeStd_sin
        # at the largest traction force seen (δθ/θ · θ·F_max / g), and below MEST_OutputStd
        s[M_FMAX] = max(abs(u), s[M_FMAX])
        thr = cal.output_std
        if cal.output_grade_std > 0.0:
            thr = min(thr, cal.output_grade_std * 9.81 / max(th * s[M_FMAX], 0.1))
        # ... and together with the first model gradient: the road load given the mass is as certain
        # as GEST_OutputStd_sin asks (std of the inferred acceleration θ·F − w)
        if rel < thr and accel_std(s, u) <= 9.81 * cal.grade_output_std:
            s[M_PUBLISHED] = 1.0
        if s[M_PUBLISHED] > 0.0:
            s[M_MASS] = min(max(1.0 / th, cal.mass_min_kg), cal.mass_max_kg)
    return s[M_MASS], s[X_W]
