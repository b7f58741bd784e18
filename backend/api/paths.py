"""Identifiers in URL paths, parsed one way for every route and every check that reads them.

A number in a path is written in decimal digits only: ``1``, never ``1.0``, ``01``, ``+1`` or ``1e0``.
Pydantic's lax mode takes ``"1.0"`` for 1, so a check that parsed the same segment its own way (``int()``)
once read a different number than the route and let a four-eyes self-release through; one canonical
spelling per resource leaves no such gap for the next check, cache key or audit line.
"""

from __future__ import annotations

import re
from typing import Annotated, Any

from fastapi import Path
from pydantic import BeforeValidator

from calib_store.rows import MAX_VERSION

_DIGITS = re.compile(r"[1-9][0-9]{0,18}")


def canonical_positive_int(value: Any) -> Any:
    """``value`` unchanged when it is decimal digits without sign, point or leading zero; else ValueError."""
    if isinstance(value, str) and not _DIGITS.fullmatch(value):
        raise ValueError("write the number in decimal digits only (no sign, decimal point, exponent or leading zero)")
    return value


CanonicalInt = BeforeValidator(canonical_positive_int)

MAX_ID = 2**63 - 1

VersionNumber = Annotated[int, CanonicalInt, Path(ge=1, le=MAX_VERSION, examples=[1], description="version number")]
RunId = Annotated[int, CanonicalInt, Path(ge=1, le=MAX_ID, description="run id", examples=[1])]
SweepId = Annotated[int, CanonicalInt, Path(ge=1, le=MAX_ID, description="sweep id", examples=[1])]
TokenId = Annotated[int, CanonicalInt, Path(ge=1, le=MAX_ID, description="API token id", examples=[1])]
