"""Driver inputs: piecewise-linear pedal and brake profiles over time."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Profile:
    """A piecewise-linear signal: breakpoints ``t_s`` (strictly increasing) and ``values``.

    Held constant before the first and after the last breakpoint.
    """

    t_s: tuple[float, ...]
    values: tuple[float, ...]

    @classmethod
    def of(cls, t_s: Sequence[float], values: Sequence[float], *, name: str = "profile",
           lo: float | None = None, hi: float | None = None) -> Profile:
        """Validated profile; ``ValueError`` naming ``name`` and the offending point."""
        t = np.asarray(t_s, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f"{name}: needs at least one breakpoint")
        if t.shape != v.shape:
            raise ValueError(f"{name}: {t.size} time points but {v.size} values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError(f"{name}: values must be finite")
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            raise ValueError(f"{name}: time must increase strictly (point {int(bad[0]) + 1})")
        for limit, test, word in ((lo, v < (lo if lo is not None else 0), "below"),
                                  (hi, v > (hi if hi is not None else 0), "above")):
            if limit is not None and np.any(test):
                i = int(np.nonzero(test)[0][0])
                raise ValueError(f"{name}: value {v[i]:g} at point {i} is {word} {limit:g}")
        return cls(tuple(t.tolist()), tuple(v.tolist()))

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """The profile at the times ``t_s``."""
        return np.interp(t_s, np.asarray(self.t_s), np.asarray(self.values))


def constant(value: float) -> Profile:
    """A constant profile."""
    return Profile((0.0,), (float(value),))
