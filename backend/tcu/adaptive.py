"""Adaptive strategy: estimated mass and gradient → levels → shift-point offset → final shift points.

The fuzzy system (``backend.tcu.fuzzy``) is compiled off-line into the offset map
``FZY_OffsetMap`` (mass axis × gradient axis, km/h); every TCU step interpolates that map
bilinearly — a TCU does not run a fuzzy engine every 10 ms.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.tcu.params import array, axis, scalar, value, values
from calib_store.model import Dataset, Parameter

GROUP = "AdaptiveShift"


class AdaptiveCalibration(NamedTuple):
    """Calibration of the adaptive shift-point offset.

    Attributes
    ----------
    mass_axis_kg, grade_axis_sin : numpy.ndarray
        Axes of the compiled offset map.
    offset_map_kmh : numpy.ndarray
        Offset, shape ``(len(grade_axis_sin), len(mass_axis_kg))``, km/h.
    line_weights : numpy.ndarray
        Factor applied to the offset for the lines 1→2, 2→3, 2→1, 3→2 (shifting the downshift
        lines with their upshift lines keeps the hysteresis band).
    mass_bounds_kg, grade_bounds_sin : numpy.ndarray
        Level boundaries: light/medium/heavy and small/medium/large.
    gear_speed_margin : float
        Upshift points stay below this fraction of a gear's top speed.
    """

    mass_axis_kg: np.ndarray
    grade_axis_sin: np.ndarray
    offset_map_kmh: np.ndarray
    line_weights: np.ndarray
    mass_bounds_kg: np.ndarray
    grade_bounds_sin: np.ndarray
    gear_speed_margin: float


def parameters() -> list[Parameter]:
    """Adaptive-strategy parameters other than the compiled map (that one comes from the fuzzy system)."""
    return [
        array("ADP_LineWeight", [1.0, 1.0, 1.0, 1.0], unit="-", group=GROUP, x_label="line", min=0.0,
              max=2.0, description="offset factor for the lines 1→2, 2→3, 2→1, 3→2"),
        array("LVL_MassBounds_kg", [11_866.0, 16_933.0], unit="kg", group=GROUP, x_label="bound",
              min=0.0, max=60_000.0, description="mass level bounds light|medium|heavy"),
        array("LVL_GradeBounds_sin", [0.067, 0.134], unit="sin", group=GROUP, x_label="bound", min=0.0,
              max=0.5, description="gradient level bounds small|medium|large"),
        scalar("ADP_GearSpeedMargin", 0.95, unit="-", group=GROUP, min=0.5, max=1.0,
               description="upshift points stay below this fraction of the gear's top speed"),
    ]


def from_dataset(ds: Dataset) -> AdaptiveCalibration:
    """Typed adaptive calibration from a dataset (reads the compiled ``FZY_OffsetMap``)."""
    return AdaptiveCalibration(
        mass_axis_kg=axis(ds, "FZY_OffsetMap", "x"),
        grade_axis_sin=axis(ds, "FZY_OffsetMap", "y"),
        offset_map_kmh=values(ds, "FZY_OffsetMap"),
        line_weights=values(ds, "ADP_LineWeight"),
        mass_bounds_kg=values(ds, "LVL_MassBounds_kg"),
        grade_bounds_sin=values(ds, "LVL_GradeBounds_sin"),
        gear_speed_margin=value(ds, "ADP_GearSpeedMargin"),
    )


@njit(cache=True)
def interp2(x_axis, y_axis, table, x, y):
    """Bilinear interpolation of ``table[iy, ix]`` at ``(x, y)``, clamped to the axes."""
    nx = x_axis.size
    ny = y_axis.size
    x = min(max(x, x_axis[0]), x_axis[nx - 1])
    y = min(max(y, y_axis[0]), y_axis[ny - 1])
    ix = min(max(np.searchsorted(x_axis, x, side="right") - 1, 0), nx - 2) if nx > 1 else 0
    iy = min(max(np.searchsorted(y_axis, y, side="right") - 1, 0), ny - 2) if ny > 1 else 0
    if nx == 1 and ny == 1:
        return table[0, 0]
    tx = 0.0 if nx == 1 else (x - x_axis[ix]) / (x_axis[ix + 1] - x_axis[ix])
    ty = 0.0 if ny == 1 else (y - y_axis[iy]) / (y_axis[iy + 1] - y_axis[iy])
    ix1 = ix + 1 if nx > 1 else ix
    iy1 = iy + 1 if ny > 1 else iy
    top = table[iy, ix] * (1.0 - tx) + table[iy, ix1] * tx
    bot = table[iy1, ix] * (1.0 - tx) + table[iy1, ix1] * tx
    return top * (1.0 - ty) + bot * ty


@njit(cache=True)
def offset_kmh(a, mass_kg, grade_sin):
    """Shift-point offset for the estimated mass and gradient, km/h."""
    return interp2(a.mass_axis_kg, a.grade_axis_sin, a.offset_map_kmh, mass_kg, grade_sin)


@njit(cache=True)
def level(bounds, x):
    """Level index 0/1/2 of ``x`` against two ascending bounds."""
    if x < bounds[0]:
        return 0
    if x < bounds[1]:
        return 1
    return 2
