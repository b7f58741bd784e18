"""Format lookup: writers by format name, readers by name, file extension or content."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import PurePath

from calib_store.errors import ImportFailed
from calib_store.formats.common import ExportContext, ParsedFile
from calib_store.model import Dataset


@dataclass(frozen=True)
class Writer:
    name: str
    extension: str
    media_type: str
    write: Callable[[Dataset, ExportContext], bytes]


@dataclass(frozen=True)
class Reader:
    name: str
    parse: Callable[..., ParsedFile]

    def read(self, content: bytes, base: Dataset | None = None) -> ParsedFile:
        """Parse ``content``; :class:`ImportFailed` when the file cannot be read at all."""
        try:
            return self.parse(content, base=base)
        except ImportFailed:
            raise
        except (ValueError, UnicodeDecodeError) as exc:
            raise ImportFailed(f"cannot read the {self.name.upper()} file: {exc}") from None


def _writers() -> dict[str, Writer]:
    from calib_store.formats.cdfx import write_cdfx
    from calib_store.formats.dcm import write_dcm
    from calib_store.formats.jsonfmt import write_json
    from calib_store.formats.tabular import write_c_header, write_csv

    return {
        "dcm": Writer("dcm", "dcm", "text/plain; charset=utf-8", write_dcm),
        "cdfx": Writer("cdfx", "cdfx", "application/xml", write_cdfx),
        "csv": Writer("csv", "csv", "text/csv; charset=utf-8", write_csv),
        "json": Writer("json", "json", "application/json", write_json),
        "h": Writer("h", "h", "text/x-c; charset=utf-8", write_c_header),
    }


def _readers() -> dict[str, Reader]:
    from calib_store.formats.cdfx import read_cdfx
    from calib_store.formats.dcm import read_dcm
    from calib_store.formats.jsonfmt import read_json

    return {
        "dcm": Reader("dcm", read_dcm),
        "cdfx": Reader("cdfx", read_cdfx),
        "json": Reader("json", read_json),
    }


EXPORT_FORMATS = ("dcm", "cdfx", "csv", "json", "h")
IMPORT_FORMATS = ("dcm", "cdfx", "json")
_EXT = {".dcm": "dcm", ".cdfx": "cdfx", ".cdf": "cdfx", ".xml": "cdfx", ".json": "json"}


def writer(fmt: str) -> Writer:
    """The writer of ``fmt``; ``ValueError`` naming the supported formats otherwise."""
    w = _writers().get((fmt or "").lower())
    if w is None:
        raise ValueError(f"unknown export format {fmt!r}; use one of {', '.join(EXPORT_FORMATS)}")
    return w


def detect_format(filename: str, content: bytes) -> str | None:
    """``dcm``/``cdfx``/``json`` from the extension, else from the first bytes."""
    ext = PurePath(filename or "").suffix.lower()
    if ext in _EXT:
        return _EXT[ext]
    head = content[:2048].lstrip(b"\xef\xbb\xbf \t\r\n")
    if head.startswith(b"{"):
        return "json"
    if head.startswith(b"<"):
        return "cdfx"
    if b"KONSERVIERUNG_FORMAT" in content[:65536]:
        return "dcm"
    return None


def reader_for(filename: str, content: bytes, fmt: str | None = None) -> Reader:
    """The reader for a file; :class:`ImportFailed` for an unknown format."""
    fmt = (fmt or detect_format(filename, content) or "").lower()
    r = _readers().get(fmt)
    if r is None:
        raise ImportFailed(
            f"cannot tell the format of {filename!r}: import accepts "
            f"{', '.join(IMPORT_FORMATS)} (by extension .dcm, .cdfx, .json)"
        )
    return r
