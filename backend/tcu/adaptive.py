"""Adaptive strategy: estimated mass and gradient → levels → shift-point offset → final shift points.

The fuzzy system (``backend.tcu.fuzzy``) is compiled off-line into the offset map
``FZY_OffsetMap`` (mass axis × gradient axis, km/h); every TCU step interpolates that map
bilinearly — a TCU does not run a fuzzy engine every 10 ms.

What the TCU does with the map each step (:func:`offset_step`, :func:`apply_offset`):

1. look up the target offset at the estimated mass and gradient (inputs clamped to the axes);
2. move the applied offset towards it no faster than ``ADP_OffsetRise_kmhps`` upwards and
   ``ADP_OffsetFall_kmhps`` downwards, and hold it during a shift and for ``ADP_HoldAfterShift_s``
   after one; the target is 0 until the truck has driven ``ADP_EnableDelay_s`` above
   ``ADP_EnableSpeed_kmh`` and the mass estimate has left its initial value (or, in any case, after
   ``ADP_EnableTimeout_s`` of driving): at the launch the estimates still hold their initial
   values, and 14,400 kg would give an unloaded truck a 4 km/h offset that is still falling at
   its first upshift.  The offset changes while a gear is engaged, and a moving line can itself trigger a
   shift — an upshift line falling under the speed when the gradient estimate drops for a moment,
   a downshift line rising over it when the estimate jumps.  The rate limits make a short glitch of
   the estimates move the lines by a fraction of a km/h; the hold keeps the torque interruption of
   a shift (when the estimators see a deceleration that is not the road) out of the next decision;
3. add ``ADP_LineWeight[k] × offset`` to each economic line (1→2, 2→3, 2→1, 3→2), keep the upshift
   points below ``ADP_GearSpeedMargin`` of the gear's top speed and each downshift line at least
   ``ADP_MinHysteresis_kmh`` below its upshift line.  The downshift lines move less than the upshift
   lines by default (weights 1, 1, 0.25, 0.25): the hysteresis band widens with the offset instead of
   travelling with it.  A heavy truck on a hill still downshifts a little earlier than the economic
   line (up to 4 km/h at the largest offset) rather than crawling down to 5 km/h in 2nd, but a rising
   estimate can hardly pull the truck down a gear it holds: with weight 1 a driver who lifts the
   pedal on a hill gets a downshift and, once the pedal is back, an upshift within 20 s (hunting in
   14 of 72 runs of a pedal-dip family of hills, against 5 with 0.25 and 16 for the baseline).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.grade_estimator import sin_from_load
from backend.truck.lookup import bracket
from backend.truck.params import array, axis, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP = "AdaptiveShift"
OFFSET_MAP = "FZY_OffsetMap"

# state of the offset filter (see ``offset_step``)
S_OFFSET, S_SINCE_SHIFT, S_TARGET, S_DRIVEN, S_MASS0, S_MASS_MOVED, S_STARTED = 0, 1, 2, 3, 4, 5, 6
ADP_STATE_SIZE = 8


class AdaptiveCalibration(NamedTuple):
    """Calibration of the adaptive shift-point offset.

    Attributes
    ----------
    mass_axis_kg, grade_axis_sin : numpy.ndarray
        Axes of the compiled offset map.
    offset_map_kmh : numpy.ndarray
        Offset, shape ``(len(grade_axis_sin), len(mass_axis_kg))``, km/h.
    line_weights : numpy.ndarray
        Factor applied to the offset for the lines 1→2, 2→3, 2→1, 3→2.
    mass_bounds_kg, grade_bounds_sin : numpy.ndarray
        Level boundaries: light/medium/heavy and small/medium/large.
    gear_speed_margin : float
        Upshift points stay below this fraction of a gear's top speed.
    min_hysteresis_kmh : float
        A downshift line stays at least this far below its upshift line, km/h.
    rise_kmhps, fall_kmhps : float
        Largest rate of rise and of fall of the applied offset, km/h per s.
    hold_after_shift_s : float
        The offset is held during a shift and this long after it, s.
    enable_speed_kmh, enable_delay_s, enable_timeout_s : float
        The target offset is 0 until the truck has driven faster than ``enable_speed_kmh`` for
        ``enable_delay_s`` in all *and* the mass estimate has left its initial value (the estimator
        reports its initial value until it has data it trusts), or, whatever the estimate does,
        until it has driven ``enable_timeout_s``.
    """

    mass_axis_kg: np.ndarray
    grade_axis_sin: np.ndarray
    offset_map_kmh: np.ndarray
    line_weights: np.ndarray
    mass_bounds_kg: np.ndarray
    grade_bounds_sin: np.ndarray
    gear_speed_margin: float
    min_hysteresis_kmh: float
    rise_kmhps: float
    fall_kmhps: float
    hold_after_shift_s: float
    enable_speed_kmh: float
    enable_delay_s: float
    enable_timeout_s: float


def parameters() -> list[Parameter]:
    """Adaptive-strategy parameters other than the compiled map (that one comes from the fuzzy system)."""
    return [
        array(
            "ADP_LineWeight",
            [1.0, 1.0, 0.25, 0.25],
            unit="-",
            group=GROUP,
            x_label="line",
            min=0.0,
            max=2.0,
            description="offset factor for the lines 1→2, 2→3, 2→1, 3→2 (downshift lines "
            "below 1: the hysteresis band widens with the offset)",
        ),
        array(
            "LVL_MassBounds_kg",
            [11_866.0, 16_933.0],
            unit="kg",
            group=GROUP,
            x_label="bound",
            min=0.0,
            max=60_000.0,
            description="mass level bounds light|medium|heavy",
        ),
        array(
            "LVL_GradeBounds_sin",
            [0.067, 0.134],
            unit="sin",
            group=GROUP,
            x_label="bound",
            min=0.0,
            max=0.5,
            description="gradient level bounds small|medium|large",
        ),
        scalar(
            "ADP_GearSpeedMargin",
            0.95,
            unit="-",
            group=GROUP,
            min=0.5,
            max=1.0,
            description="upshift points stay below this fraction of the gear's top speed",
        ),
        scalar(
            "ADP_MinHysteresis_kmh",
            4.0,
            unit="km/h",
            group=GROUP,
            min=0.5,
            max=30.0,
            description="a downshift line stays at least this far below its upshift line",
        ),
        scalar(
            "ADP_OffsetRise_kmhps",
            8.0,
            unit="km/h/s",
            group=GROUP,
            min=0.01,
            max=1000.0,
            description="largest rate of rise of the applied shift-point offset",
        ),
        scalar(
            "ADP_OffsetFall_kmhps",
            2.0,
            unit="km/h/s",
            group=GROUP,
            min=0.01,
            max=1000.0,
            description="largest rate of fall of the applied shift-point offset",
        ),
        scalar(
            "ADP_HoldAfterShift_s",
            1.0,
            unit="s",
            group=GROUP,
            min=0.0,
            max=30.0,
            description="the offset is held during a shift and this long after it",
        ),
        scalar(
            "ADP_EnableSpeed_kmh",
            2.0,
            unit="km/h",
            group=GROUP,
            min=0.0,
            max=50.0,
            description="driving above this speed counts towards ADP_EnableDelay_s",
        ),
        scalar(
            "ADP_EnableDelay_s",
            1.0,
            unit="s",
            group=GROUP,
            min=0.0,
            max=60.0,
            description="target offset 0 until the truck has driven this long above ADP_EnableSpeed_kmh "
            "(the estimates converge about 1 s after the launch)",
        ),
        scalar(
            "ADP_EnableTimeout_s",
            4.0,
            unit="s",
            group=GROUP,
            min=0.0,
            max=600.0,
            description="the offset is enabled after this much driving above ADP_EnableSpeed_kmh even "
            "if the mass estimate still holds its initial value",
        ),
    ]


def from_dataset(ds: Dataset) -> AdaptiveCalibration:
    """Typed adaptive calibration from a dataset (reads the compiled ``FZY_OffsetMap``).

    Raises
    ------
    KeyError
        A parameter is missing (named in the message).
    ValueError
        The map's axes are not strictly increasing or its shape does not match them, or the level
        bounds are not two ascending values, or a line-weight array is not four values.
    """
    mass_axis = axis(ds, OFFSET_MAP, "x")
    grade_axis = axis(ds, OFFSET_MAP, "y")
    table = values(ds, OFFSET_MAP)
    if table.shape != (grade_axis.size, mass_axis.size):
        raise ValueError(
            f"{OFFSET_MAP}: values have shape {table.shape}, axes need ({grade_axis.size}, {mass_axis.size})"
        )
    for name, ax in (("x", mass_axis), ("y", grade_axis)):
        if ax.size < 1 or np.any(np.diff(ax) <= 0):
            raise ValueError(f"{OFFSET_MAP}: the {name} axis must be strictly increasing")
    weights = values(ds, "ADP_LineWeight")
    if weights.shape != (4,):
        raise ValueError(f"ADP_LineWeight: need 4 values (1→2, 2→3, 2→1, 3→2), got {weights.size}")
    bounds = {}
    for name in ("LVL_MassBounds_kg", "LVL_GradeBounds_sin"):
        b = values(ds, name)
        if b.shape != (2,) or b[0] > b[1]:
            raise ValueError(f"{name}: need two ascending bounds, got {b.tolist()}")
        bounds[name] = b
    return AdaptiveCalibration(
        mass_axis_kg=mass_axis,
        grade_axis_sin=grade_axis,
        offset_map_kmh=np.ascontiguousarray(table),
        line_weights=weights,
        mass_bounds_kg=bounds["LVL_MassBounds_kg"],
        grade_bounds_sin=bounds["LVL_GradeBounds_sin"],
        gear_speed_margin=value(ds, "ADP_GearSpeedMargin"),
        min_hysteresis_kmh=value(ds, "ADP_MinHysteresis_kmh"),
        rise_kmhps=value(ds, "ADP_OffsetRise_kmhps"),
        fall_kmhps=value(ds, "ADP_OffsetFall_kmhps"),
        hold_after_shift_s=value(ds, "ADP_HoldAfterShift_s"),
        enable_speed_kmh=value(ds, "ADP_EnableSpeed_kmh"),
        enable_delay_s=value(ds, "ADP_EnableDelay_s"),
        enable_timeout_s=value(ds, "ADP_EnableTimeout_s"),
    )


@njit(cache=True, error_model="numpy")
def interp2(x_axis, y_axis, table, x, y):
    """Bilinear interpolation of ``table[iy, ix]`` at ``(x, y)``, clamped to the axes."""
    nx = x_axis.size
    ny = y_axis.size
    x = min(max(x, x_axis[0]), x_axis[nx - 1])
    y = min(max(y, y_axis[0]), y_axis[ny - 1])
    ix = bracket(x_axis, x) if nx > 1 else 0
    iy = bracket(y_axis, y) if ny > 1 else 0
    if nx == 1 and ny == 1:
        return table[0, 0]
    tx = 0.0 if nx == 1 else (x - x_axis[ix]) / (x_axis[ix + 1] - x_axis[ix])
    ty = 0.0 if ny == 1 else (y - y_axis[iy]) / (y_axis[iy + 1] - y_axis[iy])
    ix1 = ix + 1 if nx > 1 else ix
    iy1 = iy + 1 if ny > 1 else iy
    top = table[iy, ix] * (1.0 - tx) + table[iy, ix1] * tx
    bot = table[iy1, ix] * (1.0 - tx) + table[iy1, ix1] * tx
    return top * (1.0 - ty) + bot * ty


@njit(cache=True, error_model="numpy")
def offset_kmh(a, mass_kg, grade_sin):
    """Target shift-point offset of the map at the estimated mass and gradient, km/h.

    A non-finite estimate counts as the map's lower corner of that input (no offset from it).
    """
    m = mass_kg if np.isfinite(mass_kg) else a.mass_axis_kg[0]
    g = grade_sin if np.isfinite(grade_sin) else a.grade_axis_sin[0]
    return interp2(a.mass_axis_kg, a.grade_axis_sin, a.offset_map_kmh, m, g)


@njit(cache=True, error_model="numpy")
def adaptive_init(state, a):
    """Reset the offset filter: offset 0, not held."""
    state[:] = 0.0
    state[S_SINCE_SHIFT] = a.hold_after_shift_s


OBSERVABLE_MASS_POINTS = 9


@njit(cache=True, error_model="numpy")
def observable_offset_kmh(a, fnet_n, accel_mps2, rot_mass_kg, roll_coeff):
    """Target offset while the mass is not yet known, from what is observable, km/h.

    With the force ``fnet_n`` (N) and the acceleration ``accel_mps2`` the filter infers, every
    mass ``m`` of the map's mass axis implies a road: ``(m + m_rot)·a = F − m·g·(f·cos α + sin α)``.
    The true (mass, gradient) pair is one of them. The target is the *smallest* map offset over
    those pairs (nine masses spread over the axis): the offset that every explanation of what the
    TCU sees asks for. It is never more than the truth would ask for (no economy is given away on a
    guess), and it is large when even the lightest explanation needs it — a truck that accelerates
    this little under this force is heavy or climbing, or both. Once the mass is known the map is
    read at the estimates themselves.
    """
    m_lo = a.mass_axis_kg[0]
    m_hi = a.mass_axis_kg[a.mass_axis_kg.size - 1]
    best = np.inf
    for j in range(OBSERVABLE_MASS_POINTS):
        m = m_lo + (m_hi - m_lo) * j / (OBSERVABLE_MASS_POINTS - 1)
        w = (fnet_n - rot_mass_kg * accel_mps2) / m - accel_mps2
        best = min(best, offset_kmh(a, m, sin_from_load(w, roll_coeff)))
    return best


@njit(cache=True, error_model="numpy")
def offset_step(
    state,
    a,
    mass_kg,
    grade_sin,
    speed_kmh,
    in_gear,
    dt_s,
    mass_valid=True,
    grade_valid=True,
    fnet_n=0.0,
    accel_mps2=0.0,
    rot_mass_kg=0.0,
    roll_coeff=0.0,
):
    """Applied shift-point offset this step, km/h (rate-limited, held around shifts).

    Parameters
    ----------
    state : numpy.ndarray
        Filter state (``ADP_STATE_SIZE``; ``adaptive_init`` first).
    a : AdaptiveCalibration
    mass_kg, grade_sin : float
        Estimated mass (kg) and gradient (sin α).
    speed_kmh : float
        Measured vehicle speed, km/h.
    in_gear : bool
        ``False`` while the AMT is shifting.
    dt_s : float
        Step, s.
    mass_valid, grade_valid : bool
        Whether the estimates are known. Mass and gradient known: the map at the estimates. Mass
        known, gradient not (braking without a brake signal, the filter settling): the last target
        holds. Mass not known: :func:`observable_offset_kmh` from ``fnet_n``, ``accel_mps2``,
        ``rot_mass_kg`` and ``roll_coeff`` (the estimator's net force and inferred acceleration).
    """
    state[S_STARTED] = 1.0
    if mass_valid:
        state[S_MASS_MOVED] = 1.0
    if speed_kmh > a.enable_speed_kmh:
        state[S_DRIVEN] += dt_s
    enabled = (state[S_DRIVEN] >= a.enable_delay_s and mass_valid) or (state[S_DRIVEN] >= a.enable_timeout_s)
    if not enabled:
        target = 0.0
    elif mass_valid and grade_valid:
        target = offset_kmh(a, mass_kg, grade_sin)
    elif mass_valid:
        target = state[S_TARGET]
    else:
        target = observable_offset_kmh(a, fnet_n, accel_mps2, rot_mass_kg, roll_coeff)
    state[S_TARGET] = target
    if not in_gear:
        state[S_SINCE_SHIFT] = 0.0
        return state[S_OFFSET]
    state[S_SINCE_SHIFT] += dt_s
    if state[S_SINCE_SHIFT] < a.hold_after_shift_s:
        return state[S_OFFSET]
    d = target - state[S_OFFSET]
    d = min(max(d, -a.fall_kmhps * dt_s), a.rise_kmhps * dt_s)
    state[S_OFFSET] += d
    return state[S_OFFSET]


@njit(cache=True, error_model="numpy")
def apply_offset(a, offset, up12, up23, dn21, dn32, top_kmh):
    """Final shift points ``(up12, up23, dn21, dn32)`` from the economic ones and the offset (km/h).

    ``top_kmh[g]`` is gear ``g + 1``'s top speed: upshift points stay below
    ``gear_speed_margin × top``; downshift lines stay ``min_hysteresis_kmh`` below their upshift line.
    """
    w = a.line_weights
    up12 = min(up12 + w[0] * offset, a.gear_speed_margin * top_kmh[0])
    up23 = min(up23 + w[1] * offset, a.gear_speed_margin * top_kmh[1])
    dn21 = min(dn21 + w[2] * offset, up12 - a.min_hysteresis_kmh)
    dn32 = min(dn32 + w[3] * offset, up23 - a.min_hysteresis_kmh)
    return up12, up23, dn21, dn32


@njit(cache=True, error_model="numpy")
def level(bounds, x):
    """Level index 0/1/2 of ``x`` against two ascending bounds (NaN for an unknown ``x``)."""
    if not np.isfinite(x):
        return np.nan
    if x < bounds[0]:
        return 0
    if x < bounds[1]:
        return 1
    return 2
