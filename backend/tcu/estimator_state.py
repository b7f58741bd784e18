"""The estimators' state array: one float64 array per estimator, its slots named here.

Outputs first (the interface the controller reads), then the ring buffers of the aligned record, then
the sub-states of the filters and tests, each the size its own module declares, then their flags and the
scratch of the mixing.  The offsets are laid out by :class:`~backend.tcu.slots.Slots` at import: plain
``int`` constants, compile-time globals to numba.
"""

from __future__ import annotations

from backend.tcu.grade_estimator import TABLE_STATE_SIZE
from backend.tcu.launch_fit import LF_STATE_SIZE
from backend.tcu.mass_estimator import MASS_STATE_SIZE
from backend.tcu.slots import Slots

RING = 16  # ring-buffer length: torque delays up to (RING − 2)·dt

layout = Slots()
# ---- outputs (the interface) ----
E_MASS = layout.add("mass")  # kg
E_GRADE_TABLE = layout.add("grade_table")  # sin α, the paper's calibration tables
E_GRADE_MODEL = layout.add("grade_model")  # sin α, the joint filter's road load
E_GRADE = layout.add("grade")  # the one GEST_Source selects
E_MASS_CONVERGED = layout.add("mass_converged")
E_STEP = layout.add("step")
E_FORCE = layout.add("force")  # traction force of the aligned interval, N
E_ALIGNED_V = layout.add("aligned_speed")  # m/s
E_VALID = layout.add("valid")
E_MOVING = layout.add("moving")
E_GRADE_STD = layout.add("grade_std")
# validity of the outputs (1: known; 0: not yet known — the value outputs are then NaN), the net
# known force and the acceleration the filter infers (the observables the adaptive strategy uses
# while the mass is not known), and whether the gradient is estimated through braking
E_MASS_VALID = layout.add("mass_valid")
E_GRADE_VALID = layout.add("grade_valid")
E_FNET = layout.add("net_force")
E_ACC = layout.add("acceleration")
E_TABLE_FRESH = layout.add("table_fresh")
# ---- the record the torque is aligned with: speed, gear, phase, brake, pressure, torque ----
R_V = layout.add("ring_speed", RING)
R_GEAR = layout.add("ring_gear", RING)
R_PHASE = layout.add("ring_phase", RING)
R_BRAKE = layout.add("ring_brake", RING)
R_PRESS = layout.add("ring_pressure", RING)
R_TORQUE = layout.add("ring_torque", RING)
# ---- sub-states ----
MASS = layout.add("mass_filter", MASS_STATE_SIZE)
TAB = layout.add("table_method", TABLE_STATE_SIZE)
LF = layout.add("launch_fit", LF_STATE_SIZE)
# the shift test (MEST_ShiftCheckZ): a copy of the mass filter run through a shift, then its flags
CHK = layout.add("shift_check_copy", MASS_STATE_SIZE)
C_ON = layout.add("shift_check_on")
C_AFTER_S = layout.add("shift_check_after_s")
C_Z = layout.add("check_z")
C_REFUTED = layout.add("check_refuted")
# the road test (MEST_RoadCheckLlr): a shadow of the mass filter whose road may change fast, and the
# log-likelihood ratio of its innovations against the filter's; the road's two modes (slow: the filter,
# fast: the shadow), the fast one's probability and the predicted ones
RC = layout.add("road_check_shadow", MASS_STATE_SIZE)
RC_LLR = layout.add("road_check_llr")
RC_SINCE = layout.add("road_check_since")
RC_REFUTED = layout.add("road_refuted")
RC_MU = layout.add("fast_road_prob")
RC_C1 = layout.add("slow_road_predicted")
RC_C2 = layout.add("fast_road_predicted")
# scratch of the mixing: both states and covariances
MIX_X1 = layout.add("mix_slow_x", 4)
MIX_X2 = layout.add("mix_fast_x", 4)
MIX_P1 = layout.add("mix_slow_p", 16)
MIX_P2 = layout.add("mix_fast_p", 16)
# the gradient's 1σ of the slow road mode alone (before the two modes' spread; a diagnostic)
E_GRADE_STD_SLOW = layout.add("grade_std_slow")
# the slow mode's lag the band counts (sin α; a diagnostic), and the low-pass of its square's estimate
E_GRADE_LAG = layout.add("grade_lag")
E_GRADE_LAG2_LP = layout.add("grade_lag2_lp")
# the published mass's lag behind the fast road mode's (relative; in the published σ)
E_MASS_LAG = layout.add("mass_lag")
EST_STATE_SIZE = layout.size

MASS_END = MASS + MASS_STATE_SIZE
TAB_END = TAB + TABLE_STATE_SIZE
LF_END = LF + LF_STATE_SIZE
CHK_END = CHK + MASS_STATE_SIZE
RC_END = RC + MASS_STATE_SIZE
