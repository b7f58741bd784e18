"""Road gradient by the paper's method of calibration tables, and the load/gradient conversions.

The model-based gradient (``GEST_Source`` = 1) is the road load of the joint mass/road-load
estimator in :mod:`backend.tcu.mass_estimator`.

By calibration (``GEST_Source`` = 0, paper section 3.2, Eq. 4–9)
    ``acc0 = (Ft − m0·g·f − Fa)/m0`` is the acceleration the unloaded truck would have on a flat
    road, ``acc`` the measured acceleration (derivative of the output-shaft speed through a
    second-order low-pass of ``GEST_AccelFilter_s``; ``acc0`` passes the same filter so both carry
    the same lag), ``Δa = acc0 − acc``. From Eq. 1, ``Δa = (Ft − Fa)·(1/m0 − 1/m) + g·sin α
    + g·f·(cos α − 1)``: the part due to the extra mass is proportional to the net force, i.e. to
    ``acc0 + g·f`` — so the paper's compensation "over estimated mass" is a map over estimated mass
    × ``acc0`` here (``GEST_DaccComp_mps2``; on the paper's constant-force assumption its rows
    would be equal). The compensated ``Δa − comp`` maps to ``sin α`` through the curve
    ``GEST_GradeTable_sin``. Both tables are filled by ``backend.sim.autocal``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.truck.lookup import bracket

G = 9.81

# local state layout (table method)
(T_HV1, T_HV2, T_HA1, T_HA2, T_OUT, T_PRIMED, T_DACC, T_ACC0, T_ACC, T_VALID_T, T_DACC_C) = range(11)
TABLE_STATE_SIZE = 12


@njit(cache=True, error_model="numpy")
def sin_from_load(w_mps2, f):
    """``sin α`` with ``g·(f·cos α + sin α) = w`` (the root with |α| < 90°)."""
    u = w_mps2 / G
    d = 1.0 + f * f - u * u
    if d < 0.0:
        d = 0.0
    return (u - f * np.sqrt(d)) / (1.0 + f * f)


@njit(cache=True, error_model="numpy")
def _interp1(x, xs, ys):
    n = xs.size
    if x <= xs[0]:
        if n == 1:
            return ys[0]
        return ys[0] + (ys[1] - ys[0]) * (x - xs[0]) / (xs[1] - xs[0])
    if x >= xs[n - 1]:
        return ys[n - 1] + (ys[n - 1] - ys[n - 2]) * (x - xs[n - 1]) / (xs[n - 1] - xs[n - 2])
    i = bracket(xs, x)
    t = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + t * (ys[i + 1] - ys[i])


@njit(cache=True, error_model="numpy")
def _clamp_index(x, xs):
    """Cell index and weight for bilinear interpolation, clamped to the axis."""
    n = xs.size
    if x <= xs[0]:
        return 0, 0.0
    if x >= xs[n - 1]:
        return n - 2, 1.0
    i = bracket(xs, x)
    return i, (x - xs[i]) / (xs[i + 1] - xs[i])


@njit(cache=True, error_model="numpy")
def interp_map(x, y, xs, ys, z):
    """Bilinear interpolation of ``z[iy, ix]`` at (x, y); clamped in x (mass), linear
    extrapolation in y (the compensation is linear in ``acc0``)."""
    i, tx = _clamp_index(x, xs)
    ny = ys.size
    if y <= ys[0]:
        j = 0
    elif y >= ys[ny - 1]:
        j = ny - 2
    else:
        j = bracket(ys, y)
    ty = (y - ys[j]) / (ys[j + 1] - ys[j])
    z0 = z[j, i] + tx * (z[j, i + 1] - z[j, i])
    z1 = z[j + 1, i] + tx * (z[j + 1, i + 1] - z[j + 1, i])
    return z0 + ty * (z1 - z0)


@njit(cache=True, error_model="numpy")
def table_init(s):
    """Reset the table-method state."""
    s[:] = 0.0


@njit(cache=True, error_model="numpy")
def table_step(s, cal, veh, v_mps, fnet_n, mass_kg, hold, dt_s, rot_mass_kg=0.0):
    """One step of the paper's table method on an aligned sample; returns sin α.

    ``fnet_n`` = tractive force − aerodynamic drag (N) over the interval ending at speed sample
    ``v_mps``; ``hold`` freezes the output (braking, standstill) for ``GEST_Settle_s`` beyond.
    ``rot_mass_kg``: the rotating parts' equivalent mass in the engaged gear, which the unloaded
    truck's acceleration ``acc0`` accounts for (Eq. 4 with δ·m0); ``Δa`` is then taken per unit of
    the truck's mass, ``(acc0 − acc)·(m + m_rot)/m``, which makes the tables the same in every gear.
    """
    m0 = veh.mass_unloaded_kg
    acc0 = (fnet_n - m0 * G * veh.roll_coeff) / (m0 + rot_mass_kg)
    a = dt_s / (cal.accel_filter_s + dt_s)
    if s[T_PRIMED] == 0.0:
        s[T_HV1] = v_mps
        s[T_HV2] = v_mps
        s[T_HA1] = acc0
        s[T_HA2] = acc0
        s[T_PRIMED] = 1.0
    hv2_old = s[T_HV2]
    s[T_HV1] += a * (v_mps - s[T_HV1])
    s[T_HV2] += a * (s[T_HV1] - s[T_HV2])
    s[T_HA1] += a * (acc0 - s[T_HA1])
    s[T_HA2] += a * (s[T_HA1] - s[T_HA2])
    acc = (s[T_HV2] - hv2_old) / dt_s
    acc0_f = s[T_HA2]
    # per unit of the truck's mass: with the rotating masses, (acc0 − acc)·(m + m_rot)/m
    # = (acc0 + g·f)·(1 − m0/m) + g·(sin α + f·(cos α − 1)), the same in every gear
    dacc = (acc0_f - acc) * (mass_kg + rot_mass_kg) / max(mass_kg, 1.0)
    comp = interp_map(mass_kg, acc0_f, cal.comp_mass_kg, cal.comp_acc0_mps2, cal.comp_dacc_mps2)
    dacc_c = dacc - comp
    s[T_ACC0] = acc0_f
    s[T_ACC] = acc
    s[T_DACC] = dacc
    s[T_DACC_C] = dacc_c
    if hold:
        s[T_VALID_T] = 0.0
        return s[T_OUT]
    s[T_VALID_T] += dt_s
    if s[T_VALID_T] < cal.grade_settle_s:
        return s[T_OUT]
    sin_a = _interp1(dacc_c, cal.grade_dacc_mps2, cal.grade_sin)
    ko = dt_s / (cal.table_filter_s + dt_s)
    s[T_OUT] += ko * (sin_a - s[T_OUT])
    return s[T_OUT]
