"""Table lookups as the TCU does them: scalar, clamped, linear interpolation (compiled)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def bracket(xp, x):
    """Index ``i`` with ``xp[i] <= x < xp[i+1]``, clamped to ``0 .. xp.size - 2`` (scalar binary search)."""
    lo = 0
    hi = xp.size - 1
    if x <= xp[0]:
        return 0
    if x >= xp[hi]:
        return max(hi - 1, 0)
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always", error_model="numpy")
def interp1(x, xp, fp):
    """Linear interpolation of the curve ``(xp, fp)`` at the scalar ``x``, clamped at the ends.

    ``xp`` must increase strictly. Scalar and allocation-free (``numpy.interp`` on a scalar is ~10×
    slower inside numba).
    """
    n = xp.size
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo = bracket(xp, x)
    hi = lo + 1
    t = (x - xp[lo]) / (xp[hi] - xp[lo])
    return fp[lo] + t * (fp[hi] - fp[lo])
