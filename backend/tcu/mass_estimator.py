"""Vehicle mass by recursive least squares with a variable forgetting factor (paper Eq. 2–3).

Model (Eq. 1, moving, in gear, no brake): ``acc = (Ft − Fa)/m − w`` with the road load per unit
mass ``w = g·(f·cos α + sin α)``. Both sides pass the same second-order low-pass ``H`` (time
constant ``MEST_Filter_s``), so the acceleration is the exact derivative of the filtered speed and
no raw speed difference is used::

    y_k = d/dt H[v]         (m/s²)          output
    φ_k = [H[Ft − Fa]/M_REF, −1]             regressor
    θ   = [M_REF/m, H[w]]                    parameters

Compared with the paper's ``y = E·m`` the output and regressor are swapped (Vahidi et al. 2005):
the noisy measured acceleration sits in the output, where least squares averages it, instead of in
the regressor, where it would bias the mass low (errors in variables). The road load is the second
parameter with its own, fixed forgetting factor ``MEST_LambdaGrade`` — the mass is not confused
with the gradient, because only *changes* of force and acceleration inform it.

RLS with separate forgetting (Eq. 2, vector form)::

    P⁻ = Λ^-½ P Λ^-½,  Λ = diag(λ_m, λ_w)
    K  = P⁻φ / (1 + φᵀP⁻φ)
    θ  = θ + K·(y − φᵀθ)
    P  = P⁻ − K φᵀ P⁻

Variable forgetting factor of the mass (Eq. 3, law chosen here): with the a-priori error ``e``,
``λ_m = λ_max − (λ_max − λ_min)·min((e/e_norm)², 1)`` — a large error (a change) forgets faster.

The estimate is *held* once converged: when the relative standard deviation of the mass,
``√(κ·s²·P11)/θ1`` (``s²`` the running error variance, ``κ = 2·τ/dt`` for the correlation of the
filtered noise), has stayed below ``MEST_ConvStd`` and the update has been active at least
``MEST_MinActive_s``. Updates are frozen (the filters keep running) during shifts and torque
interruption, braking, standstill and low speed, low torque, and for ``MEST_Settle_s`` after
any of them. Until the relative standard deviation falls below ``MEST_OutputStd`` the output
keeps its previous value (the initial estimate at first), and so it does while the relative
std is more than 1.5 times the best reached so far (an estimate that drifted, confounded by a
gradient ramp, stays away from the TCU); updates also pause while the gradient estimate ramps
faster than ``MEST_MaxGradeRate_ps``. A standstill longer than ``MEST_Relearn_s`` (loading) re-opens the estimate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

M_REF_KG = 10_000.0

# local state layout
(M_HV1, M_HV2, M_HF1, M_HF2, M_TH1, M_TH2, M_P11, M_P12, M_P22, M_S2, M_VALID_T, M_ACTIVE_T, M_CONV,
 M_CONV_T, M_LAM, M_MASS, M_PRIMED, M_ACC, M_E, M_REL, M_STILL_T, M_CLOCK, M_BELOW_T, M_MINREL,
 M_HU1, M_HU2, M_VS) = range(27)
MASS_STATE_SIZE = 28


@njit(cache=True)
def mass_init(s, cal):
    """Reset the mass estimator state ``s`` (a slice of the estimator state)."""
    s[:] = 0.0
    m0 = cal.init_mass_kg
    s[M_TH1] = M_REF_KG / m0
    s[M_MASS] = m0
    _reset_cov(s, cal)
    s[M_LAM] = cal.lambda_max
    s[M_S2] = cal.noise_acc_mps2 ** 2
    s[M_REL] = 1e3
    s[M_MINREL] = 1e3


@njit(cache=True)
def _reset_cov(s, cal):
    m = M_REF_KG / s[M_TH1]
    sd_th1 = M_REF_KG * cal.init_std_kg / (m * m)
    var = cal.noise_acc_mps2 ** 2
    s[M_P11] = sd_th1 * sd_th1 / var
    s[M_P12] = 0.0
    s[M_P22] = (9.81 * cal.init_grade_std_sin) ** 2 / var


@njit(cache=True)
def mass_step(s, cal, v_mps, fnet_n, valid, standstill, reset, dt_s):
    """One update from the aligned speed sample and net force; returns the mass estimate, kg.

    Parameters
    ----------
    s : numpy.ndarray
        Mass estimator state.
    cal : EstimatorCalibration
    v_mps : float
        Speed sample, m/s, aligned with ``fnet_n`` (the speed at the end of the interval over
        which ``fnet_n`` acted).
    fnet_n : float
        Tractive force minus aerodynamic drag over that interval, N (0 traction in neutral).
    valid : bool
        The enable conditions hold for this sample (in gear, no brake, moving, torque).
    standstill : bool
        The vehicle stands (for the re-learn timer).
    reset : bool
        Standstill, creeping or braking: the regression filters restart when it ends.
    dt_s : float
        Step, s.
    """
    s[M_CLOCK] += dt_s
    # re-learn after a long standstill (the load may have changed)
    if standstill:
        s[M_STILL_T] += dt_s
        if s[M_STILL_T] >= cal.relearn_s and s[M_CONV] > 0.0:
            s[M_CONV] = 0.0
            s[M_ACTIVE_T] = 0.0
            s[M_BELOW_T] = 0.0
            s[M_REL] = 1e3
            s[M_MINREL] = 1e3
            _reset_cov(s, cal)
    else:
        s[M_STILL_T] = 0.0
    if reset:
        # standstill or braking (unknown holding / brake force): the filters restart from zero on
        # the increments once it ends, so none of it leaks into the regression; the road load's
        # filtered regressor is then the filter's own step response (exact from the first sample).
        # Shifts need no restart: the force is known through them (zero in neutral).
        s[M_HV1] = 0.0
        s[M_HV2] = 0.0
        s[M_HF1] = 0.0
        s[M_HF2] = 0.0
        s[M_HU1] = 0.0
        s[M_HU2] = 0.0
        s[M_VS] = v_mps
        s[M_VALID_T] = 0.0
        var = cal.noise_acc_mps2 ** 2
        s[M_P22] = (9.81 * cal.init_grade_std_sin) ** 2 / var  # the road load may change meanwhile
        s[M_P12] = 0.0
        return s[M_MASS]
    a = dt_s / (cal.filter_s + dt_s)
    hv2_old = s[M_HV2]
    s[M_HV1] += a * ((v_mps - s[M_VS]) - s[M_HV1])
    s[M_HV2] += a * (s[M_HV1] - s[M_HV2])
    s[M_HF1] += a * (fnet_n - s[M_HF1])
    s[M_HF2] += a * (s[M_HF1] - s[M_HF2])
    s[M_HU1] += a * (1.0 - s[M_HU1])
    s[M_HU2] += a * (s[M_HU1] - s[M_HU2])
    acc = (s[M_HV2] - hv2_old) / dt_s
    s[M_ACC] = acc
    if valid:
        s[M_VALID_T] += dt_s
    else:
        s[M_VALID_T] = 0.0
    if s[M_VALID_T] < cal.settle_s or s[M_CONV] > 0.0:
        return s[M_MASS]
    # ---- RLS with separate forgetting factors ----
    p1 = s[M_HF2] / M_REF_KG
    p2 = -s[M_HU2]
    var = cal.noise_acc_mps2 ** 2
    p22_max = (9.81 * cal.init_grade_std_sin) ** 2 / var
    e = acc - (p1 * s[M_TH1] + p2 * s[M_TH2])
    r = e / cal.error_norm_mps2
    lam_m = cal.lambda_max - (cal.lambda_max - cal.lambda_min) * min(r * r, 1.0)
    lam_w = cal.lambda_grade
    s[M_LAM] = lam_m
    P11 = s[M_P11] / lam_m
    P12 = s[M_P12] / np.sqrt(lam_m * lam_w)
    P22 = s[M_P22] / lam_w
    Pp1 = P11 * p1 + P12 * p2
    Pp2 = P12 * p1 + P22 * p2
    den = 1.0 + p1 * Pp1 + p2 * Pp2
    k1 = Pp1 / den
    k2 = Pp2 / den
    th1_new = s[M_TH1] + k1 * e
    if th1_new < 0.5 * M_REF_KG / cal.mass_max_kg or th1_new > 2.0 * M_REF_KG / cal.mass_min_kg:
        return s[M_MASS]  # an outlier that would leave the physical range: skip the sample
    s[M_TH1] = th1_new
    s[M_TH2] += k2 * e
    P11 -= k1 * Pp1
    P12 -= k1 * Pp2
    P22 -= k2 * Pp2
    # no wind-up beyond the initial uncertainty
    p11_max = (M_REF_KG * cal.init_std_kg / (cal.init_mass_kg * cal.init_mass_kg)) ** 2 / var
    c1 = np.sqrt(p11_max / P11) if p11_max < P11 else 1.0
    c2 = np.sqrt(p22_max / P22) if p22_max < P22 else 1.0
    s[M_P11] = P11 * c1 * c1
    s[M_P22] = P22 * c2 * c2
    s[M_P12] = P12 * c1 * c2
    s[M_E] = e
    ks2 = dt_s / (cal.conv_window_s + dt_s)
    s[M_S2] += ks2 * (e * e / den - s[M_S2])
    s[M_ACTIVE_T] += dt_s
    # the RLS itself is not clipped (that would break its consistency); its output is
    th1 = max(s[M_TH1], 1e-6)
    kappa = max(1.0, 2.0 * cal.filter_s / dt_s)
    rel = np.sqrt(max(kappa * s[M_S2] * s[M_P11], 0.0)) / th1
    s[M_REL] = rel
    s[M_MINREL] = min(s[M_MINREL], rel)
    if rel < cal.output_std and rel <= 1.5 * s[M_MINREL]:
        # output only what is about as certain as the best so far: an estimate that drifted
        # (confounded by a gradient ramp) and grew uncertain does not reach the TCU
        s[M_MASS] = min(max(M_REF_KG / th1, cal.mass_min_kg), cal.mass_max_kg)
    if rel < cal.conv_std and rel <= 1.5 * s[M_MINREL]:
        s[M_BELOW_T] += dt_s
    else:
        s[M_BELOW_T] = 0.0
    if s[M_ACTIVE_T] >= cal.min_active_s and s[M_BELOW_T] >= cal.conv_window_s and cal.hold_converged > 0.5:
        s[M_CONV] = 1.0
        s[M_CONV_T] = s[M_CLOCK]
    return s[M_MASS]
