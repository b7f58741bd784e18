"""Read models returned by the store (pydantic; the API returns them as they are, see docs/API.md)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict


class CalibrationInfo(BaseModel):
    """A named calibration: its head, its released reference and the last change."""

    name: str
    description: str = ""
    head_version: int
    reference_version: int | None = None
    version_count: int
    last_author: str = ""
    last_message: str = ""
    updated_at: datetime
    parameter_count: int | None = None


class VersionInfo(BaseModel):
    """One immutable version of a calibration (frozen: the store shares these objects between callers)."""

    model_config = ConfigDict(frozen=True)

    calibration: str
    number: int
    parent: int | None = None
    author: str
    message: str = ""
    created_at: datetime
    content_hash: str
    released: bool = False
    released_at: datetime | None = None
    released_by: str | None = None


class HistoryEntry(BaseModel):
    """A version that added, changed or removed a parameter."""

    version: int
    author: str
    message: str
    created_at: datetime
    change: Literal["added", "changed", "removed"]
