"""The compare view asks for the comparison endpoint's default columns (frontend/js/views/compare.js
``DEFAULT_COLUMNS`` mirrors backend/api/comparisons.py ``DEFAULT_COLUMNS``): when a signal is added, the
view sends its own list, and a column missing from it (the estimates' 1σ, their validity flags) would
silently drop the ±2σ band and the "not yet known" spans."""

from __future__ import annotations

import json
import re
from pathlib import Path

from backend.api.comparisons import DEFAULT_COLUMNS

REPO = Path(__file__).resolve().parents[2]


def _frontend_default_columns() -> list[str]:
    src = (REPO / "frontend/js/views/compare.js").read_text(encoding="utf-8")
    m = re.search(r"export const DEFAULT_COLUMNS = (\[[^\]]*\]);", src)
    if m is None:
        raise AssertionError("frontend/js/views/compare.js has no `export const DEFAULT_COLUMNS = [...]`")
    return json.loads(re.sub(r"\s+", " ", m.group(1)).replace("'", '"'))


def test_frontend_default_columns_mirror_the_backend():
    assert _frontend_default_columns() == DEFAULT_COLUMNS


def test_the_estimates_come_with_their_uncertainty_and_validity():
    cols = _frontend_default_columns()
    for c in (
        "mass_est_kg",
        "mass_est_std_kg",
        "mass_est_valid",
        "grade_sin_est",
        "grade_sin_est_std",
        "grade_sin_est_valid",
    ):
        assert c in cols
