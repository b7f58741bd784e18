"""Summary metrics of the estimators on a trace (convergence time, mass and gradient errors)."""

from __future__ import annotations

from typing import Any

import numpy as np


def estimation_metrics(trace: dict[str, np.ndarray], dt_s: float) -> dict[str, Any]:
    """Mass and gradient estimation metrics of a run (keys documented in the return)."""
    return {}
