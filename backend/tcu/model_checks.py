"""The tests of the filter's model: each shift, each launch and the road under each mass it learns test the
mass the filter holds, and refute it when the data say its model was wrong (``MEST_ShiftCheckZ``,
``MEST_RoadCheckLlr``).

A refuted mass is replaced by the test's (the shift test's copy, the launch fit, the road test's shadow)
and is to be confirmed again.  The step (``backend.tcu.estimator_step``) calls the tests after the filters'
update; the tests call the filters (``mass_estimator``), never the step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.tcu.estimator_state import (
    C_AFTER_S,
    C_ON,
    C_REFUTED,
    C_Z,
    CHK,
    CHK_END,
    RC,
    RC_END,
    RC_LLR,
    RC_REFUTED,
    RC_SINCE,
)
from backend.tcu.launch_fit import (
    LF_CLOCK,
    LF_COV_MS,
    LF_DONE,
    LF_M,
    LF_MOVE_S,
    LF_N,
    LF_OPEN,
    LF_REFUSED,
    LF_RMS,
    LF_S,
    LF_SD_REL,
    LF_VAR_S,
    LF_WARM,
)
from backend.tcu.mass_estimator import (
    M_DIST,
    M_EXCITE_T,
    M_FMAX,
    M_HELD,
    M_LEARNT,
    M_MASS,
    M_MROT,
    M_NU,
    M_PUBLISHED,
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
    inject_launch_fit,
    mass_of,
    mass_rel_std,
    mass_step,
    to_confirm,
)
from backend.tcu.mass_estimator import P0 as _P0

RC_SHIFT_SETTLE_S = 0.3  # after a shift, time before the road test may act on a pending shift test (s)


@njit(cache=True, inline="always", error_model="numpy")
def copy_state(dst, src):
    """A mass filter's state into another's slot (the shift test's copy, the road test's shadow)."""
    for i in range(MASS_STATE_SIZE):
        dst[i] = src[i]


@njit(cache=True, error_model="numpy")
def shift_check(state, cal, ms, x, dt_s, shifting):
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
    c = state[CHK:CHK_END]
    if state[C_ON] == 0.0:
        if shifting and x.moving and not x.freeze_mass and ms[M_RECONF] == 0.0:
            _start_copy(state, cal, ms, c)
        return False
    if ms[M_RECONF] == RECONF_STOP or x.standstill:
        # a stop: the load may have changed (the filter assumes it did not in a stop shorter than
        # MEST_Relearn_s; the test does not), so the next shift starts a new copy
        state[C_ON] = 0.0
        return False
    mass_step(c, cal, x, dt_s)
    if shifting:
        state[C_AFTER_S] = 0.0  # a test is due MEST_ShiftCheck_s after this shift
        return False
    if state[C_AFTER_S] < 0.0:
        return False
    state[C_AFTER_S] += dt_s
    if state[C_AFTER_S] < cal.shift_check_s:
        return False
    state[C_AFTER_S] = -1.0
    # the published mass, or (not yet published) the filter's own: taken from the shifts instead when
    # they disagree, it is not published before it is confirmed
    if ms[M_VALID] > 0.0:
        m_pub = ms[M_MASS]
        sd_pub = ms[M_REL] * m_pub
    else:
        m_pub = mass_of(ms)
        sd_pub = mass_rel_std(ms) * m_pub
    m_c = mass_of(c)
    if not refutes(state, cal, m_pub, sd_pub, m_c, mass_rel_std(c) * m_c):
        return False
    copy_state(ms, c)
    to_confirm(ms)
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _start_copy(state, cal, ms, c):
    """The shift test's copy of the filter, its mass uninformed and its road as uncertain as at the first
    launch; on from now until the next stop."""
    copy_state(c, ms)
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
    state[C_ON] = 1.0
    state[C_AFTER_S] = 0.0


@njit(cache=True, error_model="numpy")
def road_sync(state, ms):
    """The road test's shadow takes the filter's state (after a test replaced it)."""
    copy_state(state[RC:RC_END], ms)
    state[RC_LLR] = 0.0


@njit(cache=True, error_model="numpy")
def road_check(state, cal, ms, dt_s):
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
    rs = state[RC:RC_END]
    b = min(dt_s / cal.road_check_tau_s, 1.0)
    llr = state[RC_LLR] * (1.0 - b)
    if ms[M_SV] > 0.0 and rs[M_SV] > 0.0:
        llr += 0.5 * (ms[M_NU] - rs[M_NU] + np.log(ms[M_SV] / rs[M_SV]))
    state[RC_LLR] = llr
    if ms[M_LEARNT] > 0.0:
        state[RC_SINCE] = 0.0
    elif not (state[RC_SINCE] <= cal.road_check_s and llr > 0.5 * cal.road_check_llr):
        # (evidence that is building, above half the threshold, keeps the window open)
        state[RC_SINCE] += dt_s
    recent = state[RC_SINCE] <= cal.road_check_s
    # Only a published mass not to be confirmed: before it is published the filter's mass is uncertain
    # enough to misfit for its own sake, and while it is to be confirmed after a stop a fast road would
    # take a load change for a hill. Not within the launch distance of a standstill: the road cannot have
    # changed there, so a misfit is the mass's (a load change in the stop, which the launch test takes up).
    # Not in a shift's torque interruption and the force's return: a wrong mass misfits there as a fast
    # road would, and the shift's own test tells them apart (its copy's mass is uninformed).
    beyond = ms[M_DIST] > cal.launch_distance_m
    pending = state[C_ON] > 0.0 and state[C_AFTER_S] >= 0.0
    if pending and state[C_AFTER_S] < RC_SHIFT_SETTLE_S:
        # the torque interruption and the force's return: a wrong mass misfits there as a fast road
        # would, and the shift test tells them apart; the road test's evidence starts afresh after it
        llr = min(llr, 0.0)
        state[RC_LLR] = llr
    if not (recent and beyond and llr > cal.road_check_llr and ms[M_VALID] > 0.0 and ms[M_RECONF] == 0.0):
        return False
    if pending:
        # the road changed fast under the shift test's copy too: its test is void (a new copy at the
        # next shift)
        state[C_ON] = 0.0
    copy_state(ms, rs)
    to_confirm(ms, RECONF_ROAD)  # no stop: the shift test's copy goes on (it knows this mass's history)
    state[RC_LLR] = 0.0
    state[RC_SINCE] = 1e9
    state[RC_REFUTED] += 1.0
    return True


@njit(cache=True, error_model="numpy")
def refutes(state, cal, m_kg, sd_kg, m_test_kg, sd_test_kg):
    """Whether a test's mass refutes the filter's (both σ counted, beyond ``MEST_ShiftCheckZ``); the z
    goes to ``estimate_log``'s ``shift_check_z`` and a refutation is counted (``mass_refuted``)."""
    z = abs(m_kg - m_test_kg) / np.sqrt(sd_kg * sd_kg + sd_test_kg * sd_test_kg)
    state[C_Z] = z
    if z <= cal.shift_check_z:
        return False
    state[C_REFUTED] += 1.0
    return True


@njit(cache=True, error_model="numpy")
def launch_check(state, cal, veh, ms, lf, standstill):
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
    if not refutes(state, cal, m_pub, ms[M_REL] * m_pub, lf[LF_M], sd_rel * lf[LF_M]):
        return False
    inject_launch_fit(ms, cal, lf[LF_M], sd_rel, lf[LF_S], lf[LF_VAR_S], lf[LF_COV_MS], veh.roll_coeff)
    ms[M_FMAX] = 0.0  # the largest force seen was the old load's (publication threshold)
    to_confirm(ms)
    return True
