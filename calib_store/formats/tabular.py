"""CSV (long form, one row per cell) and C header writers."""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Iterator
from typing import cast

from calib_store.formats.common import ExportContext, fmt_float, one_line
from calib_store.formats.fuzzy_params import fuzzy_to_parameters
from calib_store.model import Dataset, Parameter

CSV_COLUMNS = [
    "parameter",
    "kind",
    "group",
    "unit",
    "x_unit",
    "y_unit",
    "x",
    "y",
    "ix",
    "iy",
    "value",
    "min",
    "max",
    "description",
]


def _opt(v: float | None) -> str:
    return "" if v is None else fmt_float(v)


#: a spreadsheet takes a cell starting with one of these as a formula (CSV injection)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "\n", "|", "%")


_PLAIN = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]$")


def csv_text(s: str) -> str:
    """A text cell that a spreadsheet shows as text: a leading ``= + - @`` (tab, CR...) gets a ``'``.

    A lone sign (the unit ``-``) and a plain number are no formula and stay as they are.
    """
    if s.startswith(_FORMULA_START) and not _PLAIN.match(s):
        return "'" + s
    return s


def _cells(p: Parameter) -> Iterator[tuple[int | None, int | None, float | None, float | None, object]]:
    """(ix, iy, x, y, value) of every cell; unused positions are None."""
    v = p.values
    if p.kind in ("scalar", "text", "enum", "boolean") or not isinstance(v, list):
        yield None, None, None, None, v
    elif p.kind in ("array", "axis"):
        for i, item in enumerate(v):
            if isinstance(item, list):  # a 2-D array: rows
                for ix, c in enumerate(item):
                    yield ix, i, None, None, c
            else:
                yield i, None, None, None, item
    elif p.kind == "curve":
        for ix, (x, c) in enumerate(zip(p.x or [], v, strict=True)):
            yield ix, None, x, None, c
    else:
        rows = cast(list[list[float]], v)  # a map's values are its rows (validated)
        for iy, (y, row) in enumerate(zip(p.y or [], rows, strict=True)):
            for ix, (x, c) in enumerate(zip(p.x or [], row, strict=True)):
                yield ix, iy, x, y, c


def write_csv(ds: Dataset, ctx: ExportContext) -> bytes:
    """Long-form CSV: header row, then one row per value cell (UTF-8 with BOM for spreadsheets).

    ``ix``/``iy`` are 0-based cell indices, ``x``/``y`` the breakpoints of the cell (curves and maps).
    Numbers are written exactly (shortest round-trip text) with ``.`` as decimal separator; text values
    as they are, booleans as ``true``/``false``.  Every text cell that a spreadsheet would take as a
    formula (starting with ``= + - @``, tab or CR) is prefixed with ``'`` (:func:`csv_text`).
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")
    w.writerow(CSV_COLUMNS)
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    for p in params:
        for ix, iy, x, y, v in _cells(p):
            w.writerow(
                [
                    csv_text(p.name),
                    p.kind,
                    csv_text(p.group),
                    csv_text(p.unit),
                    csv_text(p.unit_x) if x is not None else "",
                    csv_text(p.unit_y) if y is not None else "",
                    _opt(x),
                    _opt(y),
                    "" if ix is None else ix,
                    "" if iy is None else iy,
                    _cell_value(v),
                    _opt(p.min),
                    _opt(p.max),
                    csv_text(p.description),
                ]
            )
    return ("\ufeff" + buf.getvalue()).encode("utf-8")


def _cell_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return csv_text(v)
    return fmt_float(v)


def c_identifier(name: str) -> str:
    """``name`` made a C identifier (``.`` and other characters become ``_``)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return s if re.match(r"[A-Za-z_]", s) else "_" + s


def _cnum(v: float) -> str:
    return fmt_float(v) + "f"


def _carr(values) -> str:
    return "{" + ", ".join(_cnum(v) for v in values) + "}"


def _comment(s: str) -> str:
    """Text inside ``/* */``: one line, no ``*/`` (nor a ``/*`` that warns), no trigraph ``??/``."""
    out = one_line(s)
    while "*/" in out or "/*" in out or "??" in out:
        out = out.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return out


def c_string(s: str) -> str:
    """A C string literal of ``s`` (escapes, non-ASCII as UTF-8 octal escapes, no trigraphs)."""
    out = []
    for byte in s.encode("utf-8"):
        ch = chr(byte)
        if ch in '\\"':
            out.append("\\" + ch)
        elif ch == "?":
            out.append("\\?")
        elif 0x20 <= byte < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def write_c_header(ds: Dataset, ctx: ExportContext) -> bytes:
    """A C header with ``static const float`` arrays and ``#define`` sizes, for the TCU software build.

    For a parameter ``P``: scalar ``P``; array ``P[P_N]`` (2-D ``P[P_NY][P_NX]``); curve ``P_X[P_NX]`` and
    ``P[P_NX]``; map ``P_X[P_NX]``, ``P_Y[P_NY]`` and ``P[P_NY][P_NX]`` (row per y breakpoint).  Values are
    single precision; names are made C identifiers (``.`` → ``_``).
    """
    guard = f"SHIFTCAL_{c_identifier(ctx.calibration).upper()}_V{ctx.version}_H"
    out = [
        "/* ShiftCal calibration data for the TCU build. Generated, do not edit.",
        f" * calibration: {_comment(ctx.calibration)}  version: {ctx.version}{' (released)' if ctx.released else ''}",
        f" * content hash (sha256): {ctx.content_hash}",
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f"#define SHIFTCAL_CALIBRATION {c_string(ctx.calibration)}",
        f"#define SHIFTCAL_VERSION {ctx.version}",
        "",
    ]
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    used: set[str] = set()
    for p in params:
        c = c_identifier(p.name)
        while c in used:
            c += "_"
        used.add(c)
        desc = _comment(p.description)
        unit = f" [{_comment(p.unit)}]" if p.unit else ""
        out.append(f"/* {_comment(p.name)}: {desc}{unit} */")
        v = p.values
        if p.kind == "boolean":
            out.append(f"static const unsigned char {c} = {1 if v is True else 0}u;")
        elif p.kind == "enum":
            code = next((e.value for e in p.verbal if e.text == v), None)
            out.append(f"/* {_comment(str(v))} */")
            if code is not None:
                out.append(f"static const int {c} = {int(code)};")
            out.append(f"static const char {c}_TEXT[] = {c_string(str(v))};")
        elif p.kind == "text":
            out.append(f"static const char {c}[] = {c_string(str(v))};")
        elif p.kind == "axis":
            pts = cast(list[float], v)  # a shared axis is a list of breakpoints (validated)
            out += [f"#define {c}_N {len(pts)}", f"static const float {c}[{c}_N] = {_carr(pts)}; /* shared axis */"]
        elif p.kind == "scalar":
            out.append(f"static const float {c} = {_cnum(cast(float, v))};")
        elif p.kind == "array" and isinstance(v, list) and v and isinstance(v[0], list):
            rows = v
            out += [
                f"#define {c}_NX {len(rows[0])}",
                f"#define {c}_NY {len(rows)}",
                f"static const float {c}[{c}_NY][{c}_NX] = {{" + ", ".join(_carr(r) for r in rows) + "};",
            ]
        elif p.kind == "array":
            vec = cast(list[float], v)
            out += [f"#define {c}_N {len(vec)}", f"static const float {c}[{c}_N] = {_carr(vec)};"]
        elif p.kind == "curve":
            ux = f" [{_comment(p.unit_x)}]" if p.unit_x else ""
            x = p.x or []
            out += [
                f"#define {c}_NX {len(x)}",
                f"static const float {c}_X[{c}_NX] = {_carr(x)}; /* x axis{ux} */",
                f"static const float {c}[{c}_NX] = {_carr(v)};",
            ]
        else:
            ux = f" [{_comment(p.unit_x)}]" if p.unit_x else ""
            uy = f" [{_comment(p.unit_y)}]" if p.unit_y else ""
            x, y, rows = p.x or [], p.y or [], cast(list[list[float]], v)  # a map (validated)
            out += [
                f"#define {c}_NX {len(x)}",
                f"#define {c}_NY {len(y)}",
                f"static const float {c}_X[{c}_NX] = {_carr(x)}; /* x axis{ux} */",
                f"static const float {c}_Y[{c}_NY] = {_carr(y)}; /* y axis{uy} */",
                f"static const float {c}[{c}_NY][{c}_NX] = {{" + ", ".join(_carr(r) for r in rows) + "};",
            ]
        out.append("")
    out += [f"#endif /* {guard} */", ""]
    return "\n".join(out).encode("utf-8")
