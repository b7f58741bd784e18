"""JSON: lossless export of a version (dataset with fuzzy system, version metadata and history)."""

from __future__ import annotations

import json

from pydantic import ValidationError

from calib_store.formats.common import ExportContext, ParsedFile
from calib_store.model import Dataset, Parameter

FORMAT = "shiftcal-calibration"
FORMAT_VERSION = 1
ALL_FIELDS = frozenset(Parameter.model_fields) - {"name"}


def write_json(ds: Dataset, ctx: ExportContext) -> bytes:
    """``{format, format_version, calibration, version: {...}, history: [...], dataset}``, UTF-8."""
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "calibration": ctx.calibration,
        "description": ctx.description,
        "version": {
            "number": ctx.version,
            "author": ctx.author,
            "message": ctx.message,
            "created_at": ctx.created_at.isoformat() if ctx.created_at else None,
            "content_hash": ctx.content_hash,
            "released": ctx.released,
        },
        "history": [
            {
                "number": h.number,
                "author": h.author,
                "message": h.message,
                "created_at": h.created_at.isoformat() if h.created_at else None,
                "released": h.released,
                "changed": h.changed,
            }
            for h in ctx.history
        ],
        "dataset": ds.model_dump(mode="json"),
    }
    return json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False).encode("utf-8")


def read_json(content: bytes, base: Dataset | None = None) -> ParsedFile:
    """A ShiftCal JSON export, or a bare dataset ``{"parameters": ..., "fuzzy": ...}``."""
    try:
        doc = json.loads(content.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not valid JSON: {exc}") from None
    except RecursionError:
        raise ValueError("not valid JSON: nested too deeply") from None
    if not isinstance(doc, dict):
        raise ValueError("JSON calibration must be an object")
    if "dataset" in doc:
        if doc.get("format") not in (None, FORMAT):
            raise ValueError(f"unknown JSON format {doc.get('format')!r}")
        fv = doc.get("format_version", 1)
        if isinstance(fv, bool) or not isinstance(fv, int):
            raise ValueError(f"format_version must be an integer, got {json.dumps(fv)[:40]}")
        if fv > FORMAT_VERSION:
            raise ValueError(
                f"JSON format_version {doc['format_version']} is newer than this ShiftCal ({FORMAT_VERSION})"
            )
        data = doc["dataset"]
    else:
        data = doc
    try:
        ds = Dataset.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"not a calibration dataset: {exc}") from None
    return ParsedFile(
        parameters=dict(ds.parameters),
        fuzzy=ds.fuzzy,
        skipped=[],
        notes=[],
        carried=ALL_FIELDS,
        format="json",
    )
