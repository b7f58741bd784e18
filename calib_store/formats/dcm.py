"""DCM 2.0 (``KONSERVIERUNG_FORMAT 2.0``, ETAS/ASAM data conservation format): writer and reader.

Writer
------
``FESTWERT`` (scalar), ``FESTWERTEBLOCK nx`` / ``nx @ ny`` (1-D / 2-D array, one ``WERT`` line per row),
``KENNLINIE`` (curve) and ``KENNFELD`` (map, ``ST/Y`` then the row's ``WERT`` for every y breakpoint); axis
and value lines of curves and maps wrap after 6 numbers.  Every block carries ``LANGNAME``, ``FUNKTION``
and ``EINHEIT_X/Y/W``; the ``FUNKTIONEN`` block lists the function groups.  Numbers are written with
Python's shortest round-trip representation, so a reader gets back exactly the stored doubles.  The
fuzzy system is written as the ``FZY_*`` blocks of :mod:`calib_store.formats.fuzzy_params`.  DCM has no
place for hard limits, axis labels, the derived flag or version history (they stay in the store).

Reader
------
Reads FESTWERT, FESTWERTEBLOCK, KENNLINIE, FESTKENNLINIE and GRUPPENKENNLINIE (curves), KENNFELD,
FESTKENNFELD and GRUPPENKENNFELD (maps) and STUETZSTELLENVERTEILUNG (a shared axis, stored as an array).
Text values (``TEXT``, ``TEXTSTRING``), unknown blocks and malformed blocks are skipped with the reason;
variants (``VAR``), ``DISPLAYNAME`` and references to shared axes (``*SSTX``) are reported as notes.
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterable

from calib_store.formats.common import ExportContext, ParsedFile, SkippedItem, fmt_float
from calib_store.formats.fuzzy_params import RESERVED_NAMES, fuzzy_to_parameters, parameters_to_fuzzy
from calib_store.model import Dataset, Parameter

CARRIED = frozenset({"kind", "values", "x", "y", "unit", "unit_x", "unit_y", "description", "group"})
WRAP = 6
_CURVES = ("KENNLINIE", "FESTKENNLINIE", "GRUPPENKENNLINIE")
_MAPS = ("KENNFELD", "FESTKENNFELD", "GRUPPENKENNFELD")
_BLOCKS = ("FESTWERT", "FESTWERTEBLOCK", *_CURVES, *_MAPS, "STUETZSTELLENVERTEILUNG")
_KNOWN_OTHER = ("TEXTSTRING", "FESTWERTEBLOCK_TEXT")


def _q(s: str) -> str:
    """A DCM string: double quotes have no escape in DCM, so they become single quotes; one line."""
    return '"' + s.replace('"', "'").replace("\r", " ").replace("\n", " ") + '"'


def _nums(values: Iterable[float]) -> str:
    return " ".join(fmt_float(v) for v in values)


def _wrapped(key: str, values: list[float]) -> list[str]:
    return [f"  {key:<13} {_nums(values[k : k + WRAP])}" for k in range(0, max(len(values), 1), WRAP)]


def _attrs(p: Parameter, axes: str = "") -> list[str]:
    out = []
    if p.description:
        out.append(f"  LANGNAME      {_q(p.description)}")
    if p.group:
        out.append(f"  FUNKTION      {p.group}")
    if "x" in axes and p.unit_x:
        out.append(f"  EINHEIT_X     {_q(p.unit_x)}")
    if "y" in axes and p.unit_y:
        out.append(f"  EINHEIT_Y     {_q(p.unit_y)}")
    if p.unit:
        out.append(f"  EINHEIT_W     {_q(p.unit)}")
    return out


def parameter_block(p: Parameter) -> str:
    """The DCM block of one parameter."""
    v = p.values
    if p.kind == "scalar":
        lines = [f"FESTWERT {p.name}", *_attrs(p), f"  WERT          {fmt_float(v)}"]  # type: ignore[arg-type]
    elif p.kind == "array":
        if v and isinstance(v[0], list):  # type: ignore[index]
            lines = [f"FESTWERTEBLOCK {p.name} {len(v[0])} @ {len(v)}", *_attrs(p)]  # type: ignore[index,arg-type]
            lines += [f"  WERT          {_nums(row)}" for row in v]  # type: ignore[union-attr]
        else:
            lines = [
                f"FESTWERTEBLOCK {p.name} {len(v)}",
                *_attrs(p),  # type: ignore[arg-type]
                f"  WERT          {_nums(v)}",
            ]  # type: ignore[arg-type]
    elif p.kind == "curve":
        lines = [
            f"KENNLINIE {p.name} {len(p.x)}",
            *_attrs(p, "x"),  # type: ignore[arg-type]
            *_wrapped("ST/X", p.x),
            *_wrapped("WERT", v),
        ]  # type: ignore[arg-type]
    else:
        lines = [
            f"KENNFELD {p.name} {len(p.x)} {len(p.y)}",
            *_attrs(p, "xy"),  # type: ignore[arg-type]
            *_wrapped("ST/X", p.x),
        ]  # type: ignore[arg-type]
        for yv, row in zip(p.y, v, strict=True):  # type: ignore[arg-type]
            lines.append(f"  ST/Y          {fmt_float(yv)}")
            lines += _wrapped("WERT", row)  # type: ignore[arg-type]
    return "\n".join([*lines, "END"])


def write_dcm(ds: Dataset, ctx: ExportContext) -> bytes:
    """The dataset as a DCM 2.0 file (UTF-8)."""
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    head = [
        "* ShiftCal calibration data (DCM 2.0)",
        f"* calibration: {ctx.calibration}",
        f"* version: {ctx.version}{' (released)' if ctx.released else ''}",
    ]
    if ctx.author:
        head.append(f"* author: {ctx.author}")
    if ctx.created_at:
        head.append(f"* created: {ctx.created_at.isoformat()}")
    for line in (ctx.message or "").splitlines():
        head.append(f"* message: {line}")
    if ctx.content_hash:
        head.append(f"* content hash (sha256): {ctx.content_hash}")
    groups = sorted({p.group for p in params if p.group})
    out = [*head, "", "KONSERVIERUNG_FORMAT 2.0", ""]
    if groups:
        out.append("FUNKTIONEN")
        out += [f'  FKT {g} "v{ctx.version}" {_q(g)}' for g in groups]
        out += ["END", ""]
    for p in params:
        out += [parameter_block(p), ""]
    return ("\n".join(out)).encode("utf-8")


# ---------------------------------------------------------------------------------------------- reader


class DcmSyntaxError(ValueError):
    """A DCM line that cannot be read; ``line`` is 1-based."""

    def __init__(self, line: int, message: str) -> None:
        super().__init__(f"line {line}: {message}")
        self.line = line


def _text(rest: str) -> str:
    rest = rest.strip()
    if rest.startswith('"'):
        end = rest.rfind('"')
        return rest[1:end] if end > 0 else rest[1:]
    return rest


def _floats(tokens: list[str]) -> list[float]:
    return [float(t) for t in tokens]


class _Block:
    def __init__(self, keyword: str, name: str, dims: list[int], line: int) -> None:
        self.keyword, self.name, self.dims, self.line = keyword, name, dims, line
        self.attrs: dict[str, str] = {}
        self.wert: list[float] = []
        self.wert_lines: list[list[float]] = []
        self.stx: list[float] = []
        self.rows: list[tuple[float, list[float]]] = []  # (ST/Y, values) for maps
        self.text: str | None = None
        self.variants: list[str] = []
        self.notes: list[str] = []
        self.errors: list[str] = []


def _parse_blocks(text: str) -> tuple[list[_Block], list[SkippedItem], dict[str, str]]:
    lines = text.splitlines()
    blocks: list[_Block] = []
    skipped: list[SkippedItem] = []
    functions: dict[str, str] = {}
    i = 0
    seen_format = False
    while i < len(lines):
        raw = lines[i]
        line = raw.strip()
        i += 1
        if not line or line[0] in "*!.":
            continue
        head, _, rest = line.partition(" ")
        if head == "KONSERVIERUNG_FORMAT":
            if rest.strip() not in ("2.0", "2"):
                raise DcmSyntaxError(i, f"unsupported DCM format {rest.strip()!r} (expected 2.0)")
            seen_format = True
            continue
        if not seen_format:
            raise DcmSyntaxError(i, "not a DCM file: KONSERVIERUNG_FORMAT 2.0 must come first")
        if head == "FUNKTIONEN":
            while i < len(lines) and lines[i].strip() != "END":
                fl = lines[i].strip()
                i += 1
                if fl.startswith("FKT "):
                    try:
                        parts = shlex.split(fl[4:])
                    except ValueError:
                        parts = fl[4:].split()
                    if parts:
                        functions[parts[0]] = " ".join(parts[1:])
            i += 1
            continue
        if head not in _BLOCKS:
            start = i
            while i < len(lines) and lines[i].strip() != "END":
                i += 1
            i += 1
            name = rest.split()[0] if rest.split() else head
            reason = (
                "text values are not supported by the dataset model"
                if head in _KNOWN_OTHER
                else f"unknown DCM block type {head}"
            )
            skipped.append(SkippedItem(name=name, reason=f"{reason} (line {start})"))
            continue
        # e.g. "FESTWERTEBLOCK name 4 @ 2" or "KENNFELD name 6 2"
        toks = rest.replace("@", " ").split()
        if not toks:
            raise DcmSyntaxError(i, f"{head} without a name")
        try:
            dims = [int(t) for t in toks[1:]]
        except ValueError:
            raise DcmSyntaxError(i, f"{head} {toks[0]}: bad dimensions {' '.join(toks[1:])!r}") from None
        blk = _Block(head, toks[0], dims, i)
        cur_row: list[float] | None = None
        while True:
            if i >= len(lines):
                raise DcmSyntaxError(blk.line, f"block {head} {blk.name} has no END")
            bl = lines[i].strip()
            i += 1
            if bl == "END":
                break
            if not bl:
                continue
            if bl[0] in "*!":
                m = re.match(r"^[*!]\s*(SST[XY])\s+(.*\S)", bl)
                if m:
                    blk.notes.append(
                        f"{m.group(1)}: axis shared with distribution {m.group(2)!r}, stored as "
                        "this parameter's own axis"
                    )
                continue
            key, _, val = bl.partition(" ")
            val = val.strip()
            try:
                if key in ("LANGNAME", "FUNKTION", "EINHEIT_X", "EINHEIT_Y", "EINHEIT_W", "DISPLAYNAME"):
                    blk.attrs[key] = _text(val)
                elif key == "WERT":
                    nums = _floats(val.split())
                    blk.wert += nums
                    blk.wert_lines.append(nums)
                    if cur_row is not None:
                        cur_row += nums
                elif key == "ST/X":
                    blk.stx += _floats(val.split())
                elif key == "ST/Y":
                    cur_row = []
                    blk.rows.append((float(val.split()[0]), cur_row))
                elif key == "TEXT":
                    blk.text = _text(val)
                elif key == "VAR":
                    blk.variants.append(val)
                else:
                    blk.notes.append(f"attribute {key} not supported, ignored")
            except (ValueError, IndexError):
                blk.errors.append(f"line {i}: cannot read {key} {val!r} as numbers")
        blocks.append(blk)
    if not seen_format:
        raise DcmSyntaxError(1, "not a DCM file: KONSERVIERUNG_FORMAT 2.0 missing")
    return blocks, skipped, functions


def _to_parameter(b: _Block) -> Parameter | str:
    """The parameter of a block, or the reason it cannot be imported."""
    if b.errors:
        return "; ".join(b.errors)
    common = {
        "name": b.name,
        "description": b.attrs.get("LANGNAME", ""),
        "group": b.attrs.get("FUNKTION", ""),
        "unit": b.attrs.get("EINHEIT_W", ""),
    }
    k = b.keyword
    if k == "FESTWERT":
        if b.text is not None and not b.wert:
            return "text value (TEXT) is not supported by the dataset model"
        if len(b.wert) != 1:
            return f"FESTWERT needs exactly one WERT value, found {len(b.wert)}"
        return Parameter(kind="scalar", values=b.wert[0], **common)
    if k == "FESTWERTEBLOCK":
        nx = b.dims[0] if b.dims else len(b.wert)
        ny = b.dims[1] if len(b.dims) > 1 else None
        if ny is None:
            if len(b.wert) != nx:
                return f"FESTWERTEBLOCK {nx}: found {len(b.wert)} values"
            return Parameter(kind="array", values=b.wert, **common)
        if len(b.wert) != nx * ny:
            return f"FESTWERTEBLOCK {nx} @ {ny}: found {len(b.wert)} values"
        return Parameter(kind="array", values=[b.wert[r * nx : (r + 1) * nx] for r in range(ny)], **common)
    if k in _CURVES:
        n = b.dims[0] if b.dims else len(b.stx)
        if len(b.stx) != n or len(b.wert) != n:
            return f"{k} {n}: found {len(b.stx)} breakpoints and {len(b.wert)} values"
        return Parameter(kind="curve", x=b.stx, values=b.wert, unit_x=b.attrs.get("EINHEIT_X", ""), **common)
    if k in _MAPS:
        if len(b.dims) < 2:
            return f"{k} needs two dimensions"
        nx, ny = b.dims[0], b.dims[1]
        if len(b.stx) != nx or len(b.rows) != ny or any(len(r) != nx for _, r in b.rows):
            return (
                f"{k} {nx} {ny}: found {len(b.stx)} x breakpoints, {len(b.rows)} rows of "
                f"{[len(r) for _, r in b.rows]} values"
            )
        return Parameter(
            kind="map",
            x=b.stx,
            y=[y for y, _ in b.rows],
            values=[r for _, r in b.rows],
            unit_x=b.attrs.get("EINHEIT_X", ""),
            unit_y=b.attrs.get("EINHEIT_Y", ""),
            **common,
        )
    # STUETZSTELLENVERTEILUNG: a shared axis; no such object in the model, stored as an array of breakpoints.
    n = b.dims[0] if b.dims else len(b.stx)
    if len(b.stx) != n:
        return f"STUETZSTELLENVERTEILUNG {n}: found {len(b.stx)} breakpoints"
    common["unit"] = b.attrs.get("EINHEIT_X", "")
    return Parameter(kind="array", values=b.stx, **common)


def read_dcm(content: bytes, base: Dataset | None = None) -> ParsedFile:
    """Parse a DCM 2.0 file (UTF-8, or Latin-1 as written by older tools)."""
    try:
        text = content.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = content.decode("latin-1")
    blocks, skipped, _functions = _parse_blocks(text)
    params: dict[str, Parameter] = {}
    notes: list[SkippedItem] = []
    for b in blocks:
        res = _to_parameter(b)
        if isinstance(res, str):
            skipped.append(SkippedItem(name=b.name, reason=f"{b.keyword} (line {b.line}): {res}"))
            continue
        if b.name in params:
            skipped.append(SkippedItem(name=b.name, reason=f"duplicate block (line {b.line}); first one kept"))
            continue
        params[b.name] = res
        for v in b.variants:
            notes.append(SkippedItem(name=b.name, reason=f"variant VAR {v} not supported; base value imported"))
        if b.text is not None and b.wert:
            notes.append(SkippedItem(name=b.name, reason="TEXT value ignored, numeric value imported"))
        if "DISPLAYNAME" in b.attrs:
            notes.append(SkippedItem(name=b.name, reason=f"DISPLAYNAME {b.attrs['DISPLAYNAME']!r} not stored"))
        if b.keyword in ("FESTKENNLINIE", "GRUPPENKENNLINIE", "FESTKENNFELD", "GRUPPENKENNFELD"):
            notes.append(
                SkippedItem(
                    name=b.name,
                    reason=f"{b.keyword} imported as a "
                    f"{'curve' if b.keyword in _CURVES else 'map'} with "
                    "its own axes (fixed/group axis type not kept)",
                )
            )
        if b.keyword == "STUETZSTELLENVERTEILUNG":
            notes.append(
                SkippedItem(
                    name=b.name,
                    reason="shared axis (STUETZSTELLENVERTEILUNG) imported as an array of its breakpoints",
                )
            )
        for n in b.notes:
            notes.append(SkippedItem(name=b.name, reason=n))
    fuzzy_params = {n: params.pop(n) for n in list(params) if n in RESERVED_NAMES}
    fuzzy, problems = parameters_to_fuzzy(fuzzy_params, base.fuzzy if base is not None else None)
    for msg in problems:
        for n in sorted(fuzzy_params):
            skipped.append(SkippedItem(name=n, reason=msg))
    return ParsedFile(parameters=params, fuzzy=fuzzy, skipped=skipped, notes=notes, carried=CARRIED, format="dcm")
