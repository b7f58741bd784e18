"""One problem found in a dataset, a file or an edit: the parameter, the cell, the axis and a readable message.

Its own module so that every checker (``validation``, ``axes``, the formats) can name it without importing
the others."""

from __future__ import annotations

from pydantic import BaseModel


class Problem(BaseModel):
    """One plausibility problem.

    Attributes
    ----------
    parameter : str
        Parameter name, or ``fuzzy.mass`` / ``fuzzy.grade`` / ``fuzzy.offset`` / ``fuzzy.rules``.
    cell : list of int or None
        ``[i]`` (array, curve, axis, fuzzy set index), ``[iy, ix]`` (map, 2-D array, rule table), or None.
    axis : {"x", "y"} or None
        Set when the problem is in an axis rather than in the values.
    message : str
        Readable explanation with the offending value.
    """

    parameter: str
    cell: list[int] | None = None
    axis: str | None = None
    message: str
