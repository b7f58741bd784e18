"""Mass and road load from the whole launch: a batch fit from standstill (issue 10).

A launch carries the mass from its first instant. While the truck stands, the rolling resistance and
the brake hold it (Coulomb forces); it starts to move when the drive force exceeds the road load,
``F(t₀) = m·g·(f·cos α + sin α) + F_brake``, and from there Eq. 1 with the rotating masses drives the
speed from exactly zero::

    (m + m_rot)·dv/dt = F − F_air(v) − m·g·(f·cos α + sin α)      (v > 0)

The filter in :mod:`backend.tcu.mass_estimator` starts only once the speed sensor reads a speed, with the
speed free and the road load free, and so cannot use that anchor: it learns the mass of a gentle launch
only at the first shift. This module keeps the launch's samples (aligned force, brake force, rotating
mass, measured speed) from the last standstill without pedal, and fits ``(m, sin α)`` to the measured
speed by simulating this very model from standstill (Gauss–Newton with Levenberg damping; the
sensitivities are integrated with the speed, so one pass gives the residuals and the Jacobian).

Its uncertainty is not only the speed noise's ``σ_v²·(JᵀJ)⁻¹``. Three errors that the fit does not
estimate are *considered* (Schmidt): the torque-signal noise, which integrates into the speed as a random
walk; the unknown part of the network delay (``MEST_TorqueDelayStd_s``), which moves a changing force in
time; the brake gain's uncertainty where the brake holds at the breakaway; and a gradient that drifts in
time over the window (``MEST_LaunchFitGradeRate_ps``), which a force ramp cannot be told from. The speed noise is the
larger of the calibrated one and the one the window shows (second differences).

The road load is held constant over the window, which is only true within a short distance: the window
ends at ``MEST_LaunchFitDistance_m``, at the first shift, at braking, or after ``MEST_LaunchFitWindow_s``.
The result is handed to the filter (``inject``) when its relative standard deviation is below
``MEST_LaunchFitStd``, the truck has moved ``MEST_LaunchFitMinMove_s`` in the fitted model, and the
residuals are what the noise explains (RMS within ``MEST_LaunchFitRms`` of the noise): a road that
changed within the window leaves residuals the constant-road model cannot explain. The prior of the
road load (the filter's, e.g. the road under a truck that stopped there) enters the fit.

All buffers live in the estimator's state array: the compiled loop allocates nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

G = 9.81
LF_NMAX = 1000  # samples in a window (10 s at 10 ms)
# header
(
    LF_N,
    LF_OPEN,
    LF_DONE,
    LF_DIST,
    LF_M,
    LF_S,
    LF_SD_REL,
    LF_RMS,
    LF_WARM,
    LF_CLOCK,
    LF_D2,
    LF_PRIOR_S,
    LF_PRIOR_VAR,
    LF_VAR_S,
    LF_COV_MS,
    LF_READY,
    LF_MOVE_S,
    LF_SIGV,
    LF_BRAKED,
    LF_AMAX,
    LF_STILL_N,
    LF_HN,
    LF_REFUSED,
    LF_STILL_SUM,
) = range(24)
LF_STILL_KEEP = 30  # standing samples behind which a window may restart (0.3 s at 10 ms)
_H = 25  # header: the slots above, then dt_s at _H - 1
_B_F, _B_FB, _B_MR, _B_FSD, _B_V, _B_OUT, _B_J0, _B_J1, _B_TMP, _B_FS = (_H + i * LF_NMAX for i in range(10))
LF_HMAX = 64  # refits remembered per window (for the consistency test)
_B_HM = _H + 10 * LF_NMAX
_B_HS = _B_HM + LF_HMAX
LF_STATE_SIZE = _B_HS + LF_HMAX
# the consistency test compares a refit only with earlier fits this many times less certain: the
# considered errors (torque-noise walk, delay) are not nested like the speed noise's, so between two
# nearly as certain fits √(σ_then² − σ_now²) understates their difference (a constant-road relaunch at
# 22 t, σ 2.35 % then 1.70 %, moved 3.6 of it)
LF_CONSIST_RATIO = 2.0
LF_SMOOTH_HALF = 20  # half-width of the centred mean of the force the standstill test uses (samples)


@njit(cache=True, error_model="numpy")
def launch_fit_init(s):
    """Reset the launch-fit state ``s`` (no window)."""
    s[:_H] = 0.0
    s[LF_DONE] = 1.0
    s[LF_OPEN] = -1.0  # no window yet: the first standstill sample opens one, pedal or not


@njit(cache=True, error_model="numpy")
def _simulate(s, veh, n, m, sin_a0, shift, brake_scale, out_off, sens, rate=0.0):
    """Speed of the model from standstill over the window's ``n`` samples into ``s[out_off:]``.

    ``shift`` moves the force one sample later (the delay's sensitivity), ``brake_scale`` scales the
    brake force, ``rate`` lets the gradient drift in time from ``sin_a0`` (sin α per second: the
    sensitivity to a road that changes under a crawling truck). With ``sens`` the sensitivities ∂v/∂m
    and ∂v/∂sin α go to the J buffers. Returns the number of samples at which the model moves.
    """
    sin_a = sin_a0
    c = np.sqrt(max(1.0 - sin_a * sin_a, 0.0))
    ka = 0.5 * veh.air_density_kgpm3 * veh.drag_coeff * veh.frontal_area_m2
    f_r = veh.roll_coeff
    v = 0.0
    dvm = 0.0
    dvs = 0.0
    moving = 0
    for k in range(n):
        s[out_off + k] = v
        if sens:
            s[_B_J0 + k] = dvm
            s[_B_J1 + k] = dvs
        if rate != 0.0:
            sin_a = sin_a0 + rate * k * dt_of(s)
            c = np.sqrt(max(1.0 - sin_a * sin_a, 0.0))
        kf = k - shift if k - shift >= 0 else 0
        f = s[_B_F + kf]
        fb = brake_scale * s[_B_FB + k]
        coul = m * G * f_r * c + fb
        act = f - ka * v * abs(v) - m * G * sin_a
        if v == 0.0:
            # whether a standing truck starts: the force's centred mean (the signal's noise would start
            # it early, at the first sample that happens to exceed the road load)
            act = s[_B_FS + kf] - m * G * sin_a
            if abs(act) <= coul:
                dvm = 0.0
                dvs = 0.0
                continue
            sg = 1.0 if act > 0.0 else -1.0
        else:
            sg = 1.0 if v > 0.0 else -1.0
        moving += 1
        net = act - sg * coul
        mi = m + s[_B_MR + k]
        nv = v + net / mi * dt_of(s)
        if sens:
            da = 2.0 * ka * abs(v)
            dnet_m = -da * dvm - G * sin_a - sg * G * f_r * c
            dnet_s = -da * dvs - m * G + sg * m * G * f_r * sin_a / max(c, 1e-6)
            dvm = dvm + dt_of(s) * (dnet_m * mi - net) / (mi * mi)
            dvs = dvs + dt_of(s) * dnet_s / mi
        if v != 0.0 and nv * v < 0.0:
            nv = 0.0
            dvm = 0.0
            dvs = 0.0
        v = nv
    return moving


@njit(cache=True, error_model="numpy")
def _smooth_force(s, n):
    """Centred mean of the force over ±LF_SMOOTH_HALF samples (shorter at the window's ends) into FS."""
    h = LF_SMOOTH_HALF
    acc = 0.0
    lo = 0
    hi = -1  # samples lo..hi are summed
    for k in range(n):
        while hi < min(k + h, n - 1):
            hi += 1
            acc += s[_B_F + hi]
        while lo < k - h:
            acc -= s[_B_F + lo]
            lo += 1
        s[_B_FS + k] = acc / (hi - lo + 1)


@njit(cache=True, inline="always", error_model="numpy")
def dt_of(s):
    return s[_H - 1]


@njit(cache=True, error_model="numpy")
def _cost(s, n, m, sin_a, sigv2, out_off):
    c = 0.0
    for k in range(n):
        r = s[_B_V + k] - s[out_off + k]
        c += r * r
    c /= sigv2
    d = sin_a - s[LF_PRIOR_S]
    return c + d * d / s[LF_PRIOR_VAR]


@njit(cache=True, error_model="numpy")
def _fit(s, cal, veh, n, m0, sin0, sigv2, iters):
    """Levenberg–Marquardt from ``(m0, sin0)``; returns ``(m, sin α, cost)`` and leaves the model's speed
    and sensitivities at the result in the OUT and J buffers.

    Each trial step is simulated with its sensitivities, so an accepted one needs no second pass.
    """
    m = m0
    sa = sin0
    _simulate(s, veh, n, m, sa, 0, 1.0, _B_OUT, True)
    cost = _cost(s, n, m, sa, sigv2, _B_OUT)
    lam = 1e-3
    j_stale = False  # the J buffers hold a rejected trial's sensitivities
    for _ in range(iters):
        h00 = 0.0
        h01 = 0.0
        h11 = 0.0
        g0 = 0.0
        g1 = 0.0
        for k in range(n):
            j0 = s[_B_J0 + k]
            j1 = s[_B_J1 + k]
            r = s[_B_V + k] - s[_B_OUT + k]
            h00 += j0 * j0
            h01 += j0 * j1
            h11 += j1 * j1
            g0 += j0 * r
            g1 += j1 * r
        h00 /= sigv2
        h01 /= sigv2
        h11 = h11 / sigv2 + 1.0 / s[LF_PRIOR_VAR]
        g0 /= sigv2
        g1 = g1 / sigv2 - (sa - s[LF_PRIOR_S]) / s[LF_PRIOR_VAR]
        accepted = False
        dm = 0.0
        ds = 0.0
        for _t in range(6):
            a00 = h00 * (1.0 + lam) + 1e-18
            a11 = h11 * (1.0 + lam) + 1e-18
            det = a00 * a11 - h01 * h01
            if det <= 0.0:
                lam *= 10.0
                continue
            dm = (a11 * g0 - h01 * g1) / det
            ds = (a00 * g1 - h01 * g0) / det
            mt = min(max(m + dm, 0.5 * cal.mass_min_kg), 2.0 * cal.mass_max_kg)
            st = min(max(sa + ds, -0.5), 0.5)
            _simulate(s, veh, n, mt, st, 0, 1.0, _B_TMP, True)
            ct = _cost(s, n, mt, st, sigv2, _B_TMP)
            if ct < cost:
                m = mt
                sa = st
                cost = ct
                lam = max(lam * 0.1, 1e-7)
                accepted = True
                j_stale = False
                for k in range(n):
                    s[_B_OUT + k] = s[_B_TMP + k]
                break
            j_stale = True
            lam *= 10.0
        if not accepted:
            break
        if abs(dm) < 1e-5 * m and abs(ds) < 1e-7:
            break
    if j_stale:
        _simulate(s, veh, n, m, sa, 0, 1.0, _B_OUT, True)
    return m, sa, cost


@njit(cache=True, error_model="numpy")
def _covariance(s, cal, veh, n, m, sa, sigv2):
    """(var m, var sin α, cov) of the fit at ``(m, sa)``, the considered errors included; the model's
    speed and sensitivities must be in the OUT and J buffers. Returns also the moving time (s)."""
    h00 = 0.0
    h01 = 0.0
    h11 = 1.0 / s[LF_PRIOR_VAR] * sigv2
    for k in range(n):
        j0 = s[_B_J0 + k]
        j1 = s[_B_J1 + k]
        h00 += j0 * j0
        h01 += j0 * j1
        h11 += j1 * j1
    det = h00 * h11 - h01 * h01
    if det <= 1e-30 * max(h00 * h11, 1e-300):
        return np.inf, np.inf, 0.0, 0.0
    # Hi = σ²·(JᵀJ + prior)⁻¹
    i00 = h11 / det * sigv2
    i01 = -h01 / det * sigv2
    i11 = h00 / det * sigv2
    c00 = i00
    c01 = i01
    c11 = i11
    # torque-signal noise: a random walk in the speed, q_k = (σ_F·dt/(m + m_rot))² per moving step;
    # the fit's response to it is Σ_k q_k·R_k·R_kᵀ with R_k = Hi·Σ_{i>k} J_i / σ²
    dt = dt_of(s)
    s0 = 0.0
    s1 = 0.0
    moving = 0
    for k in range(n - 1, -1, -1):
        if s[_B_OUT + k] != 0.0 or (k + 1 < n and s[_B_OUT + k + 1] != 0.0):
            moving += 1
            q = s[_B_FSD + k] * dt / (m + s[_B_MR + k])
            q *= q
            r0 = (i00 * s0 + i01 * s1) / sigv2
            r1 = (i01 * s0 + i11 * s1) / sigv2
            c00 += q * r0 * r0
            c01 += q * r0 * r1
            c11 += q * r1 * r1
        s0 += s[_B_J0 + k]
        s1 += s[_B_J1 + k]
    # unknown delay (one sample later) and brake gain: Schmidt consider terms
    for which in range(3):
        if which == 0:
            sd = cal.torque_delay_std_s
            if sd <= 0.0:
                continue
            _simulate(s, veh, n, m, sa, 1, 1.0, _B_TMP, False)
            scale = sd / dt
        elif which == 1:
            if s[LF_BRAKED] == 0.0 or cal.brake_gain_std <= 0.0:
                continue
            _simulate(s, veh, n, m, sa, 0, 1.0 + cal.brake_gain_std, _B_TMP, False)
            scale = 1.0
        else:
            # a road that drifts in time under the crawling truck (a scenario's grade over time)
            if cal.launch_fit_grade_rate <= 0.0:
                continue
            _simulate(s, veh, n, m, sa, 0, 1.0, _B_TMP, False, 1e-3)
            scale = cal.launch_fit_grade_rate / 1e-3
        b0 = 0.0
        b1 = 0.0
        for k in range(n):
            dv = s[_B_TMP + k] - s[_B_OUT + k]
            b0 += s[_B_J0 + k] * dv
            b1 += s[_B_J1 + k] * dv
        a0 = (i00 * b0 + i01 * b1) / sigv2 * scale
        a1 = (i01 * b0 + i11 * b1) / sigv2 * scale
        c00 += a0 * a0
        c01 += a0 * a1
        c11 += a1 * a1
    return c00, c11, c01, moving * dt


class LaunchSample(NamedTuple):
    """One aligned sample as the launch fit stores it.

    Attributes
    ----------
    v0_mps : float
        Measured speed, m/s.
    force_n : float
        Traction force at the wheels from the delay-aligned torque, N.
    brake_n : float
        Brake force from the pressure signal, N (0 without one).
    rot_mass_kg : float
        Equivalent mass of the rotating parts in the engaged gear, kg.
    force_std_n : float
        Standard deviation of the traction force (torque-signal noise), N.
    pedal_pct : float
        Accelerator pedal, %.
    standstill : bool
        The truck stands (not rolling back).
    brake_unknown : bool
        Braking without a pressure signal (ends the window unless the truck stands without pedal).
    in_gear : bool
        The gear is engaged (a shift ends the window).
    """

    v0_mps: float
    force_n: float
    brake_n: float
    rot_mass_kg: float
    force_std_n: float
    pedal_pct: float
    standstill: bool
    brake_unknown: bool
    in_gear: bool


@njit(cache=True, error_model="numpy")
def launch_fit_step(s, cal, veh, x, dt_s, prior):
    """Add one aligned sample ``x`` (a :class:`LaunchSample`); every ``MEST_LaunchFitEvery_s`` refit. Returns
    1.0 when a fit is ready to be handed to the mass filter (``s[LF_M]``, ``s[LF_S]``, variances in
    ``LF_SD_REL``, ``LF_VAR_S``, ``LF_COV_MS``), else 0.0.

    ``prior`` is ``(sin α, variance)`` of the road under the truck as the filter knows it. The window
    (re)starts at every standstill sample without pedal.
    """
    if cal.launch_fit_std <= 0.0:
        return 0.0
    s[_H - 1] = dt_s
    sigv_cal = np.sqrt((cal.speed_noise_kmh / 3.6) ** 2 + (cal.speed_res_kmh / 3.6) ** 2 / 12.0)
    _count_still(s, cal, x.v0_mps, sigv_cal)
    first = s[LF_OPEN] < 0.0 and x.standstill
    still, fresh = _stands_still(s, x, sigv_cal)
    if first or still:
        _open_window(s, 0 if (first or fresh) else min(int(s[LF_N]), LF_STILL_KEEP - 1), prior)
    elif s[LF_OPEN] < 0.0:
        s[LF_OPEN] = 0.0  # started rolling: no launch from standstill to fit
    if s[LF_OPEN] <= 0.0 or s[LF_DONE] > 0.0:
        return 0.0
    if _window_ends(s, cal, x, dt_s):
        s[LF_DONE] = 1.0
        return 0.0
    _append(s, x, dt_s)
    if s[LF_CLOCK] < cal.launch_fit_every_s - 1e-9 or x.standstill:
        return 0.0
    s[LF_CLOCK] = 0.0
    return _refit(s, cal, veh, sigv_cal)


@njit(cache=True, inline="always", error_model="numpy")
def _count_still(s, cal, v0_mps, sigv_cal):
    """Is the truck standing? Below ``MEST_MinSpeed_kmh`` it may still roll (back, on a hill, with the brake
    released): a sample counts as standing only within 2.5σ of the speed noise, and the window restarts
    only behind ``LF_STILL_KEEP`` such samples, kept as its start."""
    if abs(v0_mps) <= max(2.5 * sigv_cal, cal.speed_res_kmh / 3.6):
        s[LF_STILL_N] += 1.0
        s[LF_STILL_SUM] += v0_mps
    else:
        s[LF_STILL_N] = 0.0
        s[LF_STILL_SUM] = 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _stands_still(s, x, sigv_cal):
    """``(still, fresh)``: whether the window restarts here, and whether without the old one's samples."""
    still = x.standstill and x.pedal_pct <= 0.0 and s[LF_STILL_N] >= LF_STILL_KEEP
    fresh = False  # a new window without the old one's samples
    if still and s[LF_OPEN] > 0.0 and int(s[LF_N]) >= LF_STILL_KEEP - 1:
        # ... and without a trend: a truck that starts to roll from rest shows in the mean speed
        # before its samples leave the band
        n_old = int(s[LF_N])
        mean = x.v0_mps
        for i in range(n_old - LF_STILL_KEEP + 1, n_old):
            mean += s[_B_V + i]
        mean /= LF_STILL_KEEP
        if abs(mean) > 3.0 * sigv_cal / np.sqrt(LF_STILL_KEEP):
            still = False
            if s[LF_DONE] > 0.0:
                # the window ended while moving (its last samples are a launch's): the standing
                # samples since the stop, which it did not store, say whether the truck stands still
                n_st = s[LF_STILL_N]
                still = abs(s[LF_STILL_SUM] / n_st) <= 3.0 * sigv_cal / np.sqrt(n_st)
                fresh = still
    return still, fresh


@njit(cache=True, inline="always", error_model="numpy")
def _open_window(s, keep, prior):
    """A new window from the last ``keep`` samples, with the road's ``prior``."""
    n_old = int(s[LF_N])
    for b in (_B_F, _B_FB, _B_MR, _B_FSD, _B_V):
        for i in range(keep):
            s[b + i] = s[b + n_old - keep + i]
    s[LF_N] = keep
    s[LF_OPEN] = 1.0
    s[LF_DONE] = 0.0
    s[LF_DIST] = 0.0
    s[LF_WARM] = 0.0
    s[LF_CLOCK] = 0.0
    d2 = 0.0
    for i in range(2, keep):
        e = s[_B_V + i] - 2.0 * s[_B_V + i - 1] + s[_B_V + i - 2]
        d2 += e * e
    s[LF_D2] = d2
    s[LF_READY] = 0.0
    s[LF_BRAKED] = 0.0
    s[LF_AMAX] = 0.0
    s[LF_HN] = 0.0
    s[LF_REFUSED] = 0.0
    s[LF_PRIOR_S] = prior[0]
    s[LF_PRIOR_VAR] = max(prior[1], 1e-8)


@njit(cache=True, inline="always", error_model="numpy")
def _window_ends(s, cal, x, dt_s):
    """Whether the window ends before this sample: braking, a shift, full, or beyond its time or distance."""
    n = int(s[LF_N])
    moving_brake = (x.brake_n > 0.0 or x.brake_unknown) and not x.standstill
    return (
        x.brake_unknown
        or n >= LF_NMAX
        or n * dt_s >= cal.launch_fit_window_s
        or not x.in_gear
        or moving_brake
        or s[LF_DIST] > cal.launch_fit_distance_m
    )


@njit(cache=True, inline="always", error_model="numpy")
def _append(s, x, dt_s):
    """Store the sample in the window."""
    n = int(s[LF_N])
    s[_B_F + n] = x.force_n
    s[_B_FB + n] = x.brake_n
    s[_B_MR + n] = x.rot_mass_kg
    s[_B_FSD + n] = x.force_std_n
    s[_B_V + n] = x.v0_mps
    if x.brake_n > 0.0 and x.pedal_pct > 0.0:
        s[LF_BRAKED] = 1.0
    if n >= 2:
        d2 = x.v0_mps - 2.0 * s[_B_V + n - 1] + s[_B_V + n - 2]
        s[LF_D2] += d2 * d2
    n += 1
    s[LF_N] = n
    s[LF_DIST] += max(x.v0_mps, 0.0) * dt_s
    s[LF_CLOCK] += dt_s


@njit(cache=True, inline="always", error_model="numpy")
def _refit(s, cal, veh, sigv_cal):
    """Fit the window, its uncertainty and residuals; 1.0 when the fit is to be handed over, else 0.0."""
    n = int(s[LF_N])
    # speed noise: the calibrated one, or what the window's second differences show if larger
    sigv2 = sigv_cal * sigv_cal
    if n > 20:
        sigv2 = max(sigv2, s[LF_D2] / (6.0 * (n - 2)))
    s[LF_SIGV] = np.sqrt(sigv2)
    _smooth_force(s, n)
    m, sa = _search(s, cal, veh, n, sigv2)
    s[LF_M] = m
    s[LF_S] = sa
    rss = 0.0
    for k in range(n):
        r = s[_B_V + k] - s[_B_OUT + k]
        rss += r * r
    s[LF_RMS] = np.sqrt(rss / n / sigv2)
    var_m, var_s, cov, move_s = _covariance(s, cal, veh, n, m, sa, sigv2)
    s[LF_MOVE_S] = move_s
    s[LF_SD_REL] = np.sqrt(var_m) / m if np.isfinite(var_m) and var_m >= 0.0 else np.inf
    s[LF_VAR_S] = var_s
    s[LF_COV_MS] = cov
    # a mass error δ tilts the gradient by δ·a_traction/g. The filter publishes at 1σ of
    # MEST_OutputGradeStd_sin; the fit hands over at half of it: a hard launch (4–9 m/s²) teaches the
    # filter well by itself, and the fit's one hand-over, at the first refit below the threshold, must not
    # leave the published gradient beyond 2σ. (Gentle launches, the fit's purpose, are far from this
    # limit: 0.5 m/s² at 22 t on hill-10deg allows 4.9 %.)
    for k in range(n):
        s[LF_AMAX] = max(s[LF_AMAX], abs(s[_B_F + k]) / (m + s[_B_MR + k]))
    thr = cal.launch_fit_std
    if cal.output_grade_std > 0.0:
        thr = min(thr, 0.5 * cal.output_grade_std * G / max(s[LF_AMAX], 0.1))
    if not _consistent(s, cal, m):
        s[LF_REFUSED] = 1.0
        s[LF_DONE] = 1.0
        return 0.0
    ok = (
        s[LF_SD_REL] <= thr
        and move_s >= cal.launch_fit_min_move_s
        and s[LF_RMS] <= cal.launch_fit_rms
        and cal.mass_min_kg <= m <= cal.mass_max_kg
    )
    if ok:
        s[LF_READY] = 1.0
        s[LF_DONE] = 1.0  # one hand-over per launch
        return 1.0
    return 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _search(s, cal, veh, n, sigv2):
    """``(m, sin α)`` of the fit: from the last fit, or a new search over the mass range at the first fit and
    when the last one's minimum is lost (out of range, or residuals far beyond the noise; not merely because
    the residuals exceed the hand-over test). Leaves the model's speed and sensitivities in OUT and J."""
    best = np.inf
    m = cal.init_mass_kg
    sa = s[LF_PRIOR_S]
    if s[LF_WARM] > 0.0:
        m, sa, best = _fit(s, cal, veh, n, s[LF_M], s[LF_S], sigv2, 6)
    if s[LF_WARM] == 0.0 or not best <= 4.0 * n or not (cal.mass_min_kg <= m <= cal.mass_max_kg):
        m_w, s_w = m, sa
        for i in range(4):
            m0 = cal.mass_min_kg * (cal.mass_max_kg / cal.mass_min_kg) ** (i / 3.0)
            mi, si, ci = _fit(s, cal, veh, n, m0, s[LF_PRIOR_S], sigv2, 12)
            if ci < best:
                best = ci
                m_w = mi
                s_w = si
        m, sa = m_w, s_w
        s[LF_WARM] = 1.0
        _simulate(s, veh, n, m, sa, 0, 1.0, _B_OUT, True)  # the best start's speed and sensitivities
    return m, sa


@njit(cache=True, inline="always", error_model="numpy")
def _consistent(s, cal, m):
    """Whether the road held still: with a constant road each refit is the last one plus information, so it
    may move from an earlier, less certain fit only by what that fit did not know, √(σ_then² − σ_now²). A
    road that changed in the window pulls the fit on, beyond that (``MEST_LaunchFitConsistZ`` σ): no
    hand-over this launch. Remembers this refit for the next ones."""
    sd_now = s[LF_SD_REL] * m
    if np.isfinite(sd_now):
        for j in range(int(s[LF_HN])):
            mj = s[_B_HM + j]
            sj = s[_B_HS + j]
            if sj > LF_CONSIST_RATIO * sd_now and sj < 0.1 * mj:
                z = abs(m - mj) / np.sqrt(sj * sj - sd_now * sd_now)
                if z > cal.launch_fit_consist_z:
                    return False
        j = int(s[LF_HN])
        if j < LF_HMAX:
            s[_B_HM + j] = m
            s[_B_HS + j] = sd_now
            s[LF_HN] = j + 1
    return True
