"""Shared types of the format readers and writers."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from datetime import datetime

from pydantic import BaseModel, Field

from calib_store.model import FunctionInfo, FuzzySystem, Parameter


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
    changed : list of str
        The subset of ``imported`` that differs from the base version.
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
    changed: list[str] = Field(default_factory=list)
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
    #: text encoding of formats that offer a choice (DCM: ``ascii`` default, ``latin-1``, ``utf-8``)
    encoding: str = ""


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
    functions: dict[str, FunctionInfo] = field(default_factory=dict)
    header: str = ""
    origin: dict[str, str] = field(default_factory=dict)


def fmt_float(v: float) -> str:
    """Shortest text that reads back as exactly the same double (``repr``: ``0.1``, ``25.0``, ``1e-05``)."""
    return repr(float(v))


#: every character :meth:`str.splitlines` breaks on, and the other C0/C1 control characters (tab excepted)
LINE_BREAKS_AND_CONTROLS = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")
#: transliterations that read better than the library's (arrows keep their direction)
_TRANSLIT = {"\u2192": "->", "\u2190": "<-", "\u2194": "<->", "\u21d2": "=>", "\u2026": "..."}
TEXT_ENCODINGS = ("ascii", "latin-1", "utf-8")


def one_line(s: str, tab: str = " ") -> str:
    """``s`` on one line: line breaks (CR, LF, VT, FF, NEL, U+2028/9...) and control characters become spaces."""
    return LINE_BREAKS_AND_CONTROLS.sub(" ", s).replace("\t", tab)


def transliterate(text: str, encoding: str) -> str:
    """``text`` with every character the ``encoding`` cannot hold replaced by an ASCII transliteration.

    ``ascii``: ``1→2 Δa σ °C`` becomes ``1->2 Da s degC`` (anyascii, arrows as ``->``); ``latin-1`` keeps
    ``°``, ``µ``, ``ä`` and transliterates the rest; ``utf-8`` keeps everything.
    """
    from anyascii import anyascii

    if encoding == "utf-8":
        return text
    limit = 0x80 if encoding == "ascii" else 0x100
    if all(ord(c) < limit for c in text):
        return text
    return "".join(c if ord(c) < limit else _TRANSLIT.get(c) or anyascii(c) or "?" for c in text)


def check_encoding(encoding: str | None, default: str = "ascii") -> str:
    """The normalised name of a text encoding of :data:`TEXT_ENCODINGS`; ``ValueError`` otherwise."""
    enc = (encoding or default).lower().replace("_", "-")
    enc = {"latin1": "latin-1", "iso-8859-1": "latin-1", "us-ascii": "ascii", "utf8": "utf-8"}.get(enc, enc)
    if enc not in TEXT_ENCODINGS:
        raise ValueError(f"unknown text encoding {encoding!r}; use one of {', '.join(TEXT_ENCODINGS)}")
    return enc
