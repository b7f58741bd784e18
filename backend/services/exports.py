"""Trace exports: JSON (for the dashboard), CSV and MDF4 (through asammdf, for measurement tools)."""

from __future__ import annotations

import io
import re

import numpy as np

_UNIT_SUFFIXES = [
    ("_kmh", "km/h"),
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_rpm", "rpm"),
    ("_nm", "Nm"),
    ("_pct", "%"),
    ("_mm", "mm"),
    ("_ma", "mA"),
    ("_kg", "kg"),
    ("_kwh", "kWh"),
    ("_kw", "kW"),
    ("_s", "s"),
    ("_m", "m"),
    ("_deg", "deg"),
    ("_n", "N"),
]


def unit_of(column: str) -> str:
    """Physical unit from a column name's suffix (``speed_kmh`` → ``km/h``); ``""`` if none."""
    for suffix, unit in _UNIT_SUFFIXES:
        if column.endswith(suffix):
            return unit
    return ""


def _js_number_strings(a: np.ndarray) -> list[str]:
    """Shortest round-trip decimal strings of ``a`` in its own precision; NaN/inf → ``null``."""
    if np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
        return [str(int(v)) for v in a.tolist()]
    s = a.astype(str)
    if not np.all(np.isfinite(a)):
        s = np.where(np.isfinite(a), s, "null")
    return s.tolist()


def trace_json(run_id: int, trace: dict[str, np.ndarray]) -> str:
    """``{"run_id", "columns", "units", "n", "data": {col: [...]}}`` as JSON text.

    Numbers are written in the shortest form that round-trips in the stored precision (float32
    columns as ``0.3``, not ``0.30000001192092896``); non-finite values become ``null``.
    """
    import json

    cols = list(trace)
    parts = [
        '{"run_id":',
        str(int(run_id)),
        ',"columns":',
        json.dumps(cols),
        ',"units":',
        json.dumps({c: unit_of(c) for c in cols}),
        ',"n":',
        str(len(next(iter(trace.values()))) if trace else 0),
        ',"data":{',
    ]
    for i, c in enumerate(cols):
        if i:
            parts.append(",")
        parts.append(json.dumps(c))
        parts.append(":[")
        parts.append(",".join(_js_number_strings(trace[c])))
        parts.append("]")
    parts.append("}}")
    return "".join(parts)


def trace_csv(trace: dict[str, np.ndarray]) -> str:
    """CSV with a header row of column names (units are in the names); ``.``-decimal, ``,``-separated."""
    cols = list(trace)
    if not cols:
        return ""
    str_cols = [np.asarray(_js_number_strings(trace[c]), dtype=object) for c in cols]
    str_cols = [np.where(sc == "null", "", sc) for sc in str_cols]
    rows = np.column_stack(str_cols) if str_cols[0].size else np.zeros((0, len(cols)), dtype=object)
    out = io.StringIO()
    out.write(",".join(cols) + "\n")
    for row in rows:
        out.write(",".join(row) + "\n")
    return out.getvalue()


def trace_mf4(trace: dict[str, np.ndarray], *, comment: str = "") -> bytes:
    """MDF 4.10 file (bytes) with one channel per column over the ``t_s`` master channel.

    Parameters
    ----------
    trace : dict
        Columns; must include ``t_s`` (s), used as the time base.
    comment : str
        Stored in the file header comment.
    """
    from asammdf import MDF, Signal

    t = np.asarray(trace["t_s"], dtype=np.float64)
    mdf = MDF(version="4.10")
    signals = []
    for name, values in trace.items():
        if name == "t_s":
            continue
        samples = np.asarray(values)
        if samples.dtype == np.bool_:
            samples = samples.astype(np.uint8)
        signals.append(Signal(samples=samples, timestamps=t, name=name, unit=unit_of(name), comment=_readable(name)))
    if signals:
        mdf.append(signals, comment="ShiftCal simulation trace")
    if comment:
        mdf.header.comment = comment
    buf = io.BytesIO()
    mdf.save(buf, overwrite=True)
    mdf.close()
    return buf.getvalue()


def _readable(name: str) -> str:
    return re.sub(r"_", " ", name)
