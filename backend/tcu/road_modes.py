"""The road's two modes: the mass filter (a road whose load changes slowly) and the road test's shadow (one
that may change fast, ``MEST_RoadCheckJerk``) as interacting multiple models (``MEST_FastRoadRate_ps``,
``MEST_FastRoadHold_s``).

Each step both filters start from the mixture of both posteriors their switching allows (:func:`imm_mix`,
only when the filter's mass learnt), both update on the same sample, and the fast mode's probability follows
from their speed innovations (:func:`imm_update`).  The step (``backend.tcu.estimator_step``) runs the
filters; this module only mixes them and weighs them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.tcu.estimator_state import MIX_P1, MIX_P2, MIX_X1, MIX_X2, RC_C1, RC_C2, RC_MU
from backend.tcu.mass_estimator import M_NU, M_RECONF, M_SV, mass_rel_std
from backend.tcu.mass_estimator import P0 as _P0

GRADE_LAG_TAU_S = 0.1  # low-pass of the slow mode's squared lag the gradient's band counts (s)
FAST_ROAD_MAX_REL_STD = 0.2  # the road's mode is told from the speed only while the mass is known this well


@njit(cache=True, error_model="numpy")
def imm_on(cal):
    """Whether the road's two modes run: they need the road test's shadow as the fast one."""
    return cal.fast_road_rate_ps > 0.0 and cal.road_check_llr > 0.0


@njit(cache=True, error_model="numpy")
def shadow_follows(ms, rs, standstill):
    """Standing, or a mass to be confirmed after a stop: the shadow follows the filter (a fast road would
    take a load change for a hill), and the road's modes do not run."""
    return ms[M_RECONF] > 0.0 or rs[M_RECONF] > 0.0 or standstill


@njit(cache=True, error_model="numpy")
def lag_excess_sq(d, sd_fast, sd_slow):
    """The two road modes' difference ``d`` squared beyond what it is on a road the slow mode follows: the
    fast mode's estimate is then the slow one's plus noise of variance ``σ_fast² − σ_slow²`` (nested
    estimators), so the excess estimates the slow mode's squared lag (negative: none; not clipped, for a
    low-pass)."""
    return d * d - max(sd_fast * sd_fast - sd_slow * sd_slow, 0.0)


@njit(cache=True, error_model="numpy")
def imm_probs(cal, dt_s):
    """Per-step switching probabilities (slow → fast, fast → slow) of the road's two modes."""
    return min(cal.fast_road_rate_ps * dt_s, 0.5), min(dt_s / cal.fast_road_hold_s, 0.5)


@njit(cache=True, error_model="numpy")
def imm_mix(state, ms, rs, cal, dt_s, mix):
    """Interacting multiple models: each mode's filter starts the step from the mixture of both
    posteriors its switching allows (state and covariance, the spread of the means included).

    Only with ``mix`` (the filter's mass learnt in the last step): the mass is one constant whatever the
    road's mode, and the modes' posteriors of it part only where data teaches it. Mixed at every step,
    the fast mode's wider posterior would leak into the mass again and again while nothing is learnt."""
    p12, p21 = imm_probs(cal, dt_s)
    mu2 = state[RC_MU]
    mu1 = 1.0 - mu2
    c1 = (1.0 - p12) * mu1 + p21 * mu2
    c2 = p12 * mu1 + (1.0 - p21) * mu2
    state[RC_C1] = c1
    state[RC_C2] = c2
    w21 = p21 * mu2 / c1 if c1 > 0.0 else 0.0  # weight of the fast mode in the slow mode's start
    w12 = p12 * mu1 / c2 if c2 > 0.0 else 0.0  # weight of the slow mode in the fast mode's start
    if not mix or (w21 < 1e-12 and w12 < 1e-12):
        return
    x1 = state[MIX_X1 : MIX_X1 + 4]
    x2 = state[MIX_X2 : MIX_X2 + 4]
    p1 = state[MIX_P1 : MIX_P1 + 16]
    p2 = state[MIX_P2 : MIX_P2 + 16]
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
def imm_update(state, ms, rs):
    """The fast mode's probability after both filters' updates, from their speed innovations."""
    c1 = state[RC_C1]
    c2 = state[RC_C2]
    if c1 <= 0.0 or c2 <= 0.0:
        return
    if not (ms[M_SV] > 0.0 and rs[M_SV] > 0.0) or mass_rel_std(ms) > FAST_ROAD_MAX_REL_STD:
        # a mass this uncertain misfits for its own sake (its θ held between changes of force): the
        # speed does not tell the road's mode then, which follows its switching alone
        state[RC_MU] = c2
        return
    dl = 0.5 * (ms[M_NU] - rs[M_NU] + np.log(ms[M_SV] / rs[M_SV]))  # ln Λ_fast − ln Λ_slow
    a = np.log(c2) + dl - np.log(c1)
    state[RC_MU] = 1.0 / (1.0 + np.exp(-min(max(a, -50.0), 50.0)))
