"""The road as a function of position: a gradient profile over the distance travelled.

A scenario gives its gradient either over time (``Scenario.grade``, a :class:`backend.sim.driver.Profile`: the
paper's convention, where the road is whatever the truck is on at that moment) or over distance
(``Scenario.grade_over_distance``, a :class:`DistanceProfile`: a road, where the gradient depends only on where
the truck is). With a road over distance the loop reads the gradient at the plant's true position each step
(:func:`grade_at_position`): a truck that stands sees the same gradient, one that rolls back sees the road
behind it again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from backend.sim.driver import check_bounds

MAX_ROAD_M = 200_000.0
"""Largest ``|x_m|`` of a road breakpoint, m (more than an hour at the simulator's 150 km/h limit)."""


@dataclass(frozen=True)
class DistanceProfile:
    """A piecewise-linear signal over position: breakpoints ``x_m`` (strictly increasing, m) and ``values``.

    Held constant before the first and beyond the last breakpoint. Position 0 is where the truck starts;
    breakpoints may lie behind it (negative ``x_m``), for a truck that rolls back.
    """

    x_m: tuple[float, ...]
    values: tuple[float, ...]

    @classmethod
    def of(
        cls,
        x_m: Sequence[float],
        values: Sequence[float],
        *,
        name: str = "profile",
        lo: float | None = None,
        hi: float | None = None,
    ) -> DistanceProfile:
        """Validated profile; ``ValueError`` naming ``name`` and the offending point.

        Parameters
        ----------
        x_m : sequence of float
            Breakpoints, m from the start, strictly increasing, ``|x_m|`` at most ``MAX_ROAD_M``.
        values : sequence of float
            One value per breakpoint.
        name : str
            Field name used in the error messages.
        lo, hi : float, optional
            Bounds of the values.
        """
        x = np.asarray(x_m, dtype=float)
        v = np.asarray(values, dtype=float)
        if x.ndim != 1 or x.size == 0:
            raise ValueError(f"{name}: needs at least one breakpoint")
        if x.shape != v.shape:
            raise ValueError(f"{name}: {x.size} distance points but {v.size} values")
        for arr, what in ((x, "x_m"), (v, "value")):
            bad = np.nonzero(~np.isfinite(arr))[0]
            if bad.size:
                raise ValueError(f"{name}: {what} at point {int(bad[0])} is not a finite number")
        far = np.nonzero(np.abs(x) > MAX_ROAD_M)[0]
        if far.size:
            i = int(far[0])
            raise ValueError(f"{name}: x_m {x[i]:g} at point {i} is beyond ±{MAX_ROAD_M:g} m")
        bad = np.nonzero(np.diff(x) <= 0)[0]
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"{name}: distance must increase strictly (point {i}: x_m {x[i]:g} m after {x[i - 1]:g} m)"
            )
        check_bounds(name, v, lo, hi)
        return cls(tuple(x.tolist()), tuple(v.tolist()))

    def sample(self, x_m: np.ndarray) -> np.ndarray:
        """The profile at the positions ``x_m`` (m)."""
        return np.interp(x_m, np.asarray(self.x_m), np.asarray(self.values))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Breakpoints and values as contiguous float64 arrays (the loop's inputs)."""
        return np.ascontiguousarray(self.x_m, dtype=np.float64), np.ascontiguousarray(self.values, dtype=np.float64)


@njit(cache=True, error_model="numpy")
def grade_at_position(x_axis_m, values, x_m, i):
    """The profile ``(x_axis_m, values)`` at position ``x_m`` (linear, held outside), and the segment index.

    ``i`` is the segment found at the previous call: the truck moves little per step, so the search walks
    from it (a step or none) instead of bisecting. Returns ``(value, i)`` with ``x_axis_m[i] <= x_m <
    x_axis_m[i + 1]`` inside the profile. Allocates nothing (the loop is compiled without numba's runtime).
    """
    n = x_axis_m.size
    if n == 1 or x_m <= x_axis_m[0]:
        return values[0], 0
    if x_m >= x_axis_m[n - 1]:
        return values[n - 1], n - 2
    while i < n - 2 and x_m >= x_axis_m[i + 1]:
        i += 1
    while i > 0 and x_m < x_axis_m[i]:
        i -= 1
    x0 = x_axis_m[i]
    x1 = x_axis_m[i + 1]
    slope = (values[i + 1] - values[i]) / (x1 - x0)  # numpy.interp's form
    return slope * (x_m - x0) + values[i], i
