"""Shared types of the format readers and writers."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

from pydantic import BaseModel, Field

from calib_store.model import FuzzySystem, Parameter


class SkippedItem(BaseModel):
    """A block (or an attribute of a block) of an imported file that the dataset model cannot hold."""

    name: str
    reason: str


class ImportReport(BaseModel):
    """What an import did.

    Attributes
    ----------
    format : str
        ``dcm``, ``cdfx`` or ``json``.
    imported : list of str
        Parameters taken from the file (changed or unchanged onto the base).
    added : list of str
        The subset of ``imported`` the base version did not have.
    skipped : list of SkippedItem
        Blocks not imported, with the reason.
    notes : list of SkippedItem
        Imported blocks of which some attribute was not kept (display names, variants, comments...).
    fuzzy_imported : bool
        Whether the file carried the fuzzy system.
    """

    format: str = ""
    imported: list[str] = Field(default_factory=list)
    added: list[str] = Field(default_factory=list)
    skipped: list[SkippedItem] = Field(default_factory=list)
    notes: list[SkippedItem] = Field(default_factory=list)
    fuzzy_imported: bool = False


@dataclass
class HistoryItem:
    """One version of the chain leading to the exported version (oldest first)."""

    number: int
    author: str
    message: str
    created_at: datetime
    released: bool = False
    changed: list[str] = field(default_factory=list)


@dataclass
class ExportContext:
    """Identity of the exported version, for headers, file names and change history."""

    calibration: str
    version: int
    author: str = ""
    message: str = ""
    created_at: datetime | None = None
    content_hash: str = ""
    released: bool = False
    description: str = ""
    history: list[HistoryItem] = field(default_factory=list)


@dataclass
class ParsedFile:
    """Result of a reader: parameters (in file order), the fuzzy system if present, and what was lost.

    ``carried`` names the :class:`Parameter` fields the format carries; when imported onto a base version
    only these fields replace the base's, the rest (limits, labels...) is kept from the base.
    """

    parameters: dict[str, Parameter]
    fuzzy: FuzzySystem | None
    skipped: list[SkippedItem]
    notes: list[SkippedItem]
    carried: frozenset[str]
    format: str


def fmt_float(v: float) -> str:
    """Shortest text that reads back as exactly the same double (``repr``: ``0.1``, ``25.0``, ``1e-05``)."""
    return repr(float(v))
