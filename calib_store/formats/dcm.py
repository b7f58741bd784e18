"""DCM 2.0 (``KONSERVIERUNG_FORMAT 2.0``, ETAS/ASAM data conservation format): writer and reader.

Block types, both ways
----------------------
=====================================  ===========================================================
dataset                                DCM
=====================================  ===========================================================
scalar                                 ``FESTWERT`` with ``WERT`` (a switch or choice as an integer)
boolean                                ``FESTWERT`` with ``WERT 1`` / ``WERT 0``
enum                                   ``FESTWERT`` with ``TEXT "verbal"``
text                                   ``TEXTSTRING`` with ``TEXT "..."``
array (1-D / 2-D)                      ``FESTWERTEBLOCK nx`` / ``nx @ ny`` (one ``WERT`` line per row)
curve, ``x_axis`` std / fix / com      ``KENNLINIE`` / ``FESTKENNLINIE`` / ``GRUPPENKENNLINIE``
map, ``x_axis``/``y_axis``             ``GRUPPENKENNFELD`` if an axis is com, else ``FESTKENNFELD`` if one
                                       is fix, else ``KENNFELD``
axis                                   ``STUETZSTELLENVERTEILUNG`` (``ST/X``, ``EINHEIT_X``)
``x_ref`` / ``y_ref``                  ``*SSTX name`` / ``*SSTY name``
=====================================  ===========================================================

Every block carries ``LANGNAME``, ``DISPLAYNAME``, ``FUNKTION``, ``EINHEIT_X/Y/W``, its comment lines and
``VAR`` variants when the parameter has them; the ``FUNKTIONEN`` block lists the function groups with
their versions and long names (``Dataset.functions``); an imported file's header comment, ``MODULKOPF``
lines and ``VARIANTENKODIERUNG`` block (kept in ``Dataset.origin``) are written back.  Numbers are written with Python's shortest round-trip representation, so a reader gets back
exactly the stored doubles.  The fuzzy system is written as the ``FZY_*`` blocks of
:mod:`calib_store.formats.fuzzy_params`.  DCM has no place for hard limits, axis labels, verbal tables,
the derived flag or version history (they stay in the store).

Text and encoding
-----------------
DCM strings have no escape: a double quote becomes a single quote, line breaks and control characters
become spaces, so no text (author, message, description, unit, group, comment) can start a line of its
own, and a comment line can never be read as a block or as ``END``.  The file is ASCII by default
(``→`` becomes ``->``, ``Δ`` ``D``, ``°`` ``deg``: tools of the INCA era read DCM as Windows-1252),
``latin-1`` keeps ``° µ ä ö ü ß`` and ``utf-8`` keeps everything; the header comment names the encoding.
The reader takes UTF-8 (with or without BOM) and falls back to Latin-1.

Reader
------
Reads every block type above; a table's ``*SSTX``/``*SSTY`` reference becomes a link (``x_ref``) when the
distribution is in the file with the same breakpoints, otherwise the comment line is kept and the report
says why.  Onto a base whose parameter is a boolean or an enum, ``WERT 0/1`` and a verbal ``TEXT`` keep
that kind.  Unknown and malformed blocks are skipped with the reason and line.
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterable
from typing import Any, cast

from calib_store.formats.common import (
    ExportContext,
    ParsedFile,
    SkippedItem,
    check_encoding,
    fmt_float,
    one_line,
    transliterate,
)
from calib_store.formats.fuzzy_params import RESERVED_NAMES, fuzzy_to_parameters, parameters_to_fuzzy
from calib_store.model import AxisType, Dataset, FunctionInfo, Parameter

CARRIED = frozenset(
    {
        "kind",
        "values",
        "x",
        "y",
        "unit",
        "unit_x",
        "unit_y",
        "description",
        "group",
        "x_axis",
        "y_axis",
        "x_ref",
        "y_ref",
        "display_name",
        "comment",
        "variants",
    }
)
WRAP = 6
_CURVE_TYPE: dict[AxisType, str] = {"std": "KENNLINIE", "fix": "FESTKENNLINIE", "com": "GRUPPENKENNLINIE"}
_CURVES: dict[str, AxisType] = {v: k for k, v in _CURVE_TYPE.items()}
_MAPS: dict[str, AxisType] = {"KENNFELD": "std", "FESTKENNFELD": "fix", "GRUPPENKENNFELD": "com"}
_BLOCKS = ("FESTWERT", "FESTWERTEBLOCK", "TEXTSTRING", *_CURVES, *_MAPS, "STUETZSTELLENVERTEILUNG")
_TOKEN = re.compile(r"^[A-Za-z0-9_.\[\]\-]+$")
_SST = re.compile(r"^[*!]\s*(SST[XY])\b\s*(.*?)\s*$")


def _q(s: str) -> str:
    """A DCM string: one line, double quotes (no escape in DCM) become single quotes."""
    return '"' + one_line(s).replace('"', "'") + '"'


def _tok(s: str) -> str:
    """A name-like attribute (``FUNKTION``, ``DISPLAYNAME``): bare when it is a token, else a DCM string."""
    return s if _TOKEN.match(s) else _q(s)


_SST_REF = re.compile(r"^SST[XY]\s+\S")
_SST_WORD = re.compile(r"SST([XY])(?=\s|$)")


def _comment_line(s: str) -> str:
    """A ``*`` comment line; ``SSTX``/``SSTY`` are defanged (readers take them anywhere as axis links)."""
    return "* " + _SST_WORD.sub(r"SST-\1", one_line(s))


def _block_comment(s: str) -> str:
    """A comment line of a block: a kept unresolved reference (``SSTX name``) is written back as such."""
    s = one_line(s)
    return f"*{s}" if _SST_REF.match(s) and _SST_WORD.search(s[4:]) is None else _comment_line(s)


def _nums(values: Iterable[float]) -> str:
    return " ".join(fmt_float(v) for v in values)


def _wrapped(key: str, values: list[float]) -> list[str]:
    return [f"  {key:<13} {_nums(values[k : k + WRAP])}" for k in range(0, max(len(values), 1), WRAP)]


def _is_whole_choice(p: Parameter) -> bool:
    """A switch or a choice held as a number: whole value with whole limits and no unit (``-``)."""
    v = p.values
    return (
        isinstance(v, float)
        and v.is_integer()
        and p.unit in ("", "-")
        and p.min is not None
        and p.max is not None
        and float(p.min).is_integer()
        and float(p.max).is_integer()
    )


def _variant_value(v: float | str) -> str:
    if isinstance(v, str):
        return v if _TOKEN.match(v) and not re.match(r"^[-+.\d]", v) else _q(v)
    return fmt_float(v)


def _attrs(p: Parameter, axes: str = "") -> list[str]:
    out = [_block_comment(c) for c in p.comment.splitlines()] if p.comment else []
    if p.description:
        out.append(f"  LANGNAME      {_q(p.description)}")
    if p.display_name:
        out.append(f"  DISPLAYNAME   {_tok(p.display_name)}")
    if p.group:
        out.append(f"  FUNKTION      {_tok(p.group)}")
    if "x" in axes and p.unit_x:
        out.append(f"  EINHEIT_X     {_q(p.unit_x)}")
    if "y" in axes and p.unit_y:
        out.append(f"  EINHEIT_Y     {_q(p.unit_y)}")
    if p.unit and p.kind != "axis":
        out.append(f"  EINHEIT_W     {_q(p.unit)}")
    if "x" in axes and p.x_ref:
        out.append(f"*SSTX {one_line(p.x_ref)}")
    if "y" in axes and p.y_ref:
        out.append(f"*SSTY {one_line(p.y_ref)}")
    return out


def _variants(p: Parameter) -> list[str]:
    """One ``VAR crit=value, ...`` line (DCM 2.0 grammar: one list of criterion values per block)."""
    if not p.variants:
        return []
    items = [
        f"{one_line(k).replace(' ', '_').replace(',', '_').replace('=', '_')}={_variant_value(v)}"
        for k, v in p.variants.items()
    ]
    return [f"  VAR           {', '.join(items)}"]


def parameter_block(p: Parameter) -> str:
    """The DCM block of one parameter."""
    v = p.values
    name = one_line(p.name).replace(" ", "_")
    if p.kind == "scalar":
        num = str(int(v)) if _is_whole_choice(p) else fmt_float(v)  # type: ignore[arg-type]
        lines = [f"FESTWERT {name}", *_attrs(p), f"  WERT          {num}"]
    elif p.kind == "boolean":
        lines = [f"FESTWERT {name}", *_attrs(p), f"  WERT          {1 if v is True else 0}"]
    elif p.kind == "enum":
        lines = [f"FESTWERT {name}", *_attrs(p), f"  TEXT          {_q(str(v))}"]
    elif p.kind == "text":
        lines = [f"TEXTSTRING {name}", *_attrs(p), f"  TEXT          {_q(str(v))}"]
    elif p.kind == "array":
        if v and isinstance(v[0], list):  # type: ignore[index]
            lines = [f"FESTWERTEBLOCK {name} {len(v[0])} @ {len(v)}", *_attrs(p)]  # type: ignore[index,arg-type]
            lines += [f"  WERT          {_nums(row)}" for row in cast(list[list[float]], v)]
        else:
            lines = [f"FESTWERTEBLOCK {name} {len(v)}", *_attrs(p), f"  WERT          {_nums(v)}"]  # type: ignore
    elif p.kind == "axis":  # a shared axis: its unit is that of its breakpoints (EINHEIT_X)
        lines = [f"STUETZSTELLENVERTEILUNG {name} {len(v)}", *_attrs(p)]  # type: ignore[arg-type]
        if p.unit:
            lines.append(f"  EINHEIT_X     {_q(p.unit)}")
        lines += _wrapped("ST/X", v)  # type: ignore[arg-type]
    elif p.kind == "curve":
        lines = [
            f"{_CURVE_TYPE[p.x_axis]} {name} {len(p.x)}",  # type: ignore[arg-type]
            *_attrs(p, "x"),
            *_wrapped("ST/X", p.x),  # type: ignore[arg-type]
            *_wrapped("WERT", v),  # type: ignore[arg-type]
        ]
    else:
        types = {p.x_axis, p.y_axis}
        keyword = "GRUPPENKENNFELD" if "com" in types else "FESTKENNFELD" if "fix" in types else "KENNFELD"
        lines = [f"{keyword} {name} {len(p.x)} {len(p.y)}", *_attrs(p, "xy"), *_wrapped("ST/X", p.x)]  # type: ignore
        for yv, row in zip(p.y, v, strict=True):  # type: ignore[arg-type]
            lines.append(f"  ST/Y          {fmt_float(yv)}")
            lines += _wrapped("WERT", row)  # type: ignore[arg-type]
    return "\n".join([*lines, *_variants(p), "END"])


def write_dcm(ds: Dataset, ctx: ExportContext) -> bytes:
    """The dataset as a DCM 2.0 file, in ``ctx.encoding`` (``ascii`` by default, see module doc)."""
    encoding = check_encoding(ctx.encoding)
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    head = [
        "* ShiftCal calibration data (DCM 2.0)",
        f'* encoding="{_DECLARED[encoding]}"',  # as INCA / DAMOS tools declare it
        _comment_line(f"calibration: {ctx.calibration}"),
        f"* version: {ctx.version}{' (released)' if ctx.released else ''}",
    ]
    if ctx.author:
        head.append(_comment_line(f"author: {ctx.author}"))
    if ctx.created_at:
        head.append(f"* created: {ctx.created_at.isoformat()}")
    for line in (ctx.message or "").splitlines():
        head.append(_comment_line(f"message: {line}"))
    if ctx.content_hash:
        head.append(f"* content hash (sha256): {ctx.content_hash}")
    head += [_comment_line(line) for line in ds.header.splitlines()]
    groups = sorted({p.group for p in params if p.group} | set(ds.functions))
    out = [*head, "", "KONSERVIERUNG_FORMAT 2.0", ""]
    modulkopf = [one_line(m) for m in ds.origin.get("dcm_modulkopf", "").splitlines() if m.strip()]
    if modulkopf:
        out += [f"MODULKOPF {m}" for m in modulkopf] + [""]
    if groups:
        out.append("FUNKTIONEN")
        for g in groups:
            fn = ds.functions.get(g) or FunctionInfo(version=f"v{ctx.version}", description=g)
            out.append(f"  FKT {_tok(g)} {_q(fn.version)} {_q(fn.description)}")
        out += ["END", ""]
    crits = [one_line(c) for c in ds.origin.get("dcm_variantenkodierung", "").splitlines() if c.strip()]
    if crits:
        out += ["VARIANTENKODIERUNG", *[f"  {c}" for c in crits if c != "END"], "END", ""]
    for p in params:
        out += [parameter_block(p), ""]
    text = transliterate("\n".join(out), encoding)
    return text.encode(encoding)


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


def _split(line: str) -> tuple[str, str]:
    """Keyword and the rest of a line; tools separate them with spaces or tabs."""
    parts = line.split(None, 1)
    return (parts[0], parts[1]) if len(parts) == 2 else (parts[0] if parts else "", "")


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
        self.variants: dict[str, float | str] = {}
        self.comments: list[str] = []
        self.sst: dict[str, str] = {}  # "x"/"y" -> referenced distribution
        self.sst_lines: dict[str, str] = {}
        self.notes: list[str] = []
        self.errors: list[str] = []


def _variants_of(val: str) -> list[tuple[str, float | str]] | None:
    """``VAR a=1.5, b=NAME, c="text"`` → ``[(a, 1.5), (b, "NAME"), (c, "text")]`` (None if unreadable)."""
    out: list[tuple[str, float | str]] = []
    for part in re.findall(r'(?:[^,"]|"[^"]*")+', val):
        crit, eq, rest = part.partition("=")
        if not eq or not crit.strip():
            return None
        rest = rest.strip()
        if rest.startswith('"'):
            out.append((crit.strip(), _text(rest)))
            continue
        try:
            out.append((crit.strip(), float(rest)))
        except ValueError:
            if not _TOKEN.match(rest):
                return None
            out.append((crit.strip(), rest))
    return out or None


def _parse_blocks(text: str):
    lines = text.splitlines()
    blocks: list[_Block] = []
    skipped: list[SkippedItem] = []
    functions: dict[str, FunctionInfo] = {}
    header: list[str] = []
    modulkopf: list[str] = []
    variantenkodierung: list[str] = []
    i = 0
    seen_format = False
    while i < len(lines):
        raw = lines[i]
        line = raw.strip()
        i += 1
        if not line:
            continue
        if line[0] in "*!.":
            if not seen_format and not line.startswith("* ShiftCal") and not _is_own_header(line):
                header.append(line[1:].strip())
            continue
        head, rest = _split(line)
        if head == "KONSERVIERUNG_FORMAT":
            if rest.strip() not in ("2.0", "2"):
                raise DcmSyntaxError(i, f"unsupported DCM format {rest.strip()!r} (expected 2.0)")
            seen_format = True
            continue
        if not seen_format:
            raise DcmSyntaxError(i, "not a DCM file: KONSERVIERUNG_FORMAT 2.0 must come first")
        if head == "MODULKOPF":
            mk_name, mk_rest = _split(rest.strip())
            modulkopf.append(f"{mk_name} {mk_rest}".strip())
            continue
        if head == "VARIANTENKODIERUNG":
            while i < len(lines) and lines[i].strip() != "END":
                if lines[i].strip():  # KRITERIUM name value...: names only, white space normalised
                    variantenkodierung.append(" ".join(lines[i].split()))
                i += 1
            i += 1
            continue
        if head == "FUNKTIONEN":
            while i < len(lines) and lines[i].strip() != "END":
                fl = lines[i].strip()
                i += 1
                fkt, frest = _split(fl)
                if fkt == "FKT":
                    try:
                        parts = shlex.split(frest, posix=True)
                    except ValueError:
                        parts = frest.split()
                    if parts:
                        functions[parts[0]] = FunctionInfo(
                            version=parts[1] if len(parts) > 1 else "",
                            description=" ".join(parts[2:]),
                        )
            i += 1
            continue
        if head not in _BLOCKS:
            start = i
            while i < len(lines) and lines[i].strip() != "END":
                i += 1
            i += 1
            name = rest.split()[0] if rest.split() else head
            reason = (
                "text blocks (FESTWERTEBLOCK_TEXT) are not supported by the dataset model"
                if head == "FESTWERTEBLOCK_TEXT"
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
            if bl[0] in "*!.":
                m = _SST.match(bl)
                if m and m.group(2):
                    axis = m.group(1)[-1].lower()
                    blk.sst[axis] = m.group(2)
                    blk.sst_lines[axis] = f"{m.group(1)} {m.group(2)}"
                elif bl[1:].strip() != "SST":
                    blk.comments.append(bl[1:].strip())
                continue
            key, val = _split(bl)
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
                    var = _variants_of(val)
                    if var is None:
                        blk.notes.append(f"variant VAR {val} not understood, not imported")
                    else:
                        blk.variants.update(var)
                elif key in ("ST_TX/X", "ST_TX/Y"):
                    blk.errors.append(f"line {i}: text breakpoints ({key}) are not supported by the dataset model")
                else:
                    blk.notes.append(f"attribute {key} not supported, ignored")
            except (ValueError, IndexError):
                blk.errors.append(f"line {i}: cannot read {key} {val!r} as numbers")
        blocks.append(blk)
    if not seen_format:
        raise DcmSyntaxError(1, "not a DCM file: KONSERVIERUNG_FORMAT 2.0 missing")
    origin = {}
    if modulkopf:
        origin["dcm_modulkopf"] = "\n".join(modulkopf)
    if variantenkodierung:
        origin["dcm_variantenkodierung"] = "\n".join(variantenkodierung)
    return blocks, skipped, functions, header, origin


_DECLARED = {"ascii": "US-ASCII", "latin-1": "ISO-8859-1", "utf-8": "UTF-8"}
_ENCODING_DECL = re.compile(rb"^[*!.][^\n]*?\bencoding\s*[=:]\s*\"?([A-Za-z0-9_.:-]+)", re.MULTILINE | re.IGNORECASE)
_OWN_HEADER = re.compile(
    r'^\*\s*(encoding="[^"]*"\s*$|(calibration|version|author|created|message|content hash \(sha256\)):)',
    re.IGNORECASE,
)


def _is_own_header(line: str) -> bool:
    """A header line ShiftCal writes itself (not carried over as the file's header)."""
    return bool(_OWN_HEADER.match(line))


def _to_parameter(b: _Block, base: Dataset | None) -> Parameter | str:
    """The parameter of a block, or the reason it cannot be imported."""
    if b.errors:
        return "; ".join(b.errors)
    # keyword arguments of every Parameter of the block (pydantic validates them)
    common: dict[str, Any] = {
        "name": b.name,
        "description": b.attrs.get("LANGNAME", ""),
        "group": b.attrs.get("FUNKTION", ""),
        "unit": b.attrs.get("EINHEIT_W", ""),
        "display_name": b.attrs.get("DISPLAYNAME", ""),
        "comment": "\n".join(b.comments),
        "variants": b.variants,
    }
    old = base.parameters.get(b.name) if base is not None else None
    k = b.keyword
    if k == "FESTWERT":
        if b.text is not None and not b.wert:
            if old is not None and old.kind == "text":
                return Parameter(kind="text", values=b.text, **common)
            return Parameter(kind="enum", values=b.text, **common)
        if len(b.wert) != 1:
            return f"FESTWERT needs exactly one WERT value, found {len(b.wert)}"
        v = b.wert[0]
        if old is not None and old.kind == "boolean" and v in (0.0, 1.0):
            return Parameter(kind="boolean", values=v == 1.0, **common)
        if old is not None and old.kind == "enum":
            for e in old.verbal:
                if float(e.value) == v:
                    return Parameter(kind="enum", values=e.text, **common)
        return Parameter(kind="scalar", values=v, **common)
    if k == "TEXTSTRING":
        if b.text is None:
            return "TEXTSTRING without TEXT"
        return Parameter(kind="text", values=b.text, **common)
    if k == "FESTWERTEBLOCK":
        if b.text is not None and not b.wert:
            return "a block of texts (TEXT lines) is not supported by the dataset model"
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
        return Parameter(
            kind="curve", x=b.stx, values=b.wert, unit_x=b.attrs.get("EINHEIT_X", ""), x_axis=_CURVES[k], **common
        )
    if k in _MAPS:
        if len(b.dims) < 2:
            return f"{k} needs two dimensions"
        nx, ny = b.dims[0], b.dims[1]
        if len(b.stx) != nx or len(b.rows) != ny or any(len(r) != nx for _, r in b.rows):
            return (
                f"{k} {nx} {ny}: found {len(b.stx)} x breakpoints, {len(b.rows)} rows of "
                f"{[len(r) for _, r in b.rows]} values"
            )
        t = _MAPS[k]
        return Parameter(
            kind="map",
            x=b.stx,
            y=[y for y, _ in b.rows],
            values=[r for _, r in b.rows],
            unit_x=b.attrs.get("EINHEIT_X", ""),
            unit_y=b.attrs.get("EINHEIT_Y", ""),
            x_axis=t,
            y_axis=t,
            **common,
        )
    # STUETZSTELLENVERTEILUNG: a shared axis
    n = b.dims[0] if b.dims else len(b.stx)
    if len(b.stx) != n:
        return f"STUETZSTELLENVERTEILUNG {n}: found {len(b.stx)} breakpoints"
    common["unit"] = b.attrs.get("EINHEIT_X", "") or b.attrs.get("EINHEIT_W", "")
    return Parameter(kind="axis", values=b.stx, **common)


_TEXT_FIELDS = ("description", "unit", "unit_x", "unit_y", "display_name", "group")


def _renderings(s: str) -> set[str]:
    """How the writer may have put ``s`` into a DCM file (one line, quotes, each encoding)."""
    flat = one_line(s).replace('"', "'")
    return {s, flat, transliterate(flat, "ascii"), transliterate(flat, "latin-1")}


def _keep_base_texts(p: Parameter, old: Parameter | None) -> Parameter:
    """Texts that are only the file's rendering of the base's texts (``degC`` for ``°C``) stay the base's.

    An ASCII export of ``1→2`` reads back as ``1->2``; taking that would change the stored text on every
    round trip, so the base's text is kept when the file's is exactly what the writer makes of it.
    """
    if old is None:
        return p
    upd: dict[str, object] = {}
    for f in _TEXT_FIELDS:
        new, was = getattr(p, f), getattr(old, f)
        if new != was and new in _renderings(was):
            upd[f] = was
    if p.comment != old.comment:
        lines_old = old.comment.splitlines()
        lines_new = p.comment.splitlines()
        if len(lines_old) == len(lines_new) and all(
            n in _renderings(o) for n, o in zip(lines_new, lines_old, strict=True)
        ):
            upd["comment"] = old.comment
    if (
        isinstance(p.values, str)
        and isinstance(old.values, str)
        and p.values != old.values
        and p.values in _renderings(old.values)
    ):
        upd["values"] = old.values
    return p.model_copy(update=upd) if upd else p


def _link(params: dict[str, Parameter], blocks: list[_Block], notes: list[SkippedItem]) -> None:
    """Turn ``*SSTX``/``*SSTY`` references into links where the distribution is in the file and fits."""
    for b in blocks:
        p = params.get(b.name)
        if p is None or not b.sst:
            continue
        upd: dict[str, str] = {}
        kept: list[str] = []
        for axis, ref in b.sst.items():
            target = params.get(ref)
            own = getattr(p, axis) if p.kind in ("curve", "map") else None
            if own is None or (p.kind == "curve" and axis == "y"):
                kept.append(b.sst_lines[axis])
                notes.append(SkippedItem(name=b.name, reason=f"SST{axis.upper()} on a {p.kind}: kept as a comment"))
            elif target is None or target.kind != "axis":
                kept.append(b.sst_lines[axis])
                notes.append(
                    SkippedItem(
                        name=b.name,
                        reason=f"SST{axis.upper()} refers to the distribution {ref!r}, which is not in the file: "
                        "breakpoints kept as the table's own axis, the reference kept as a comment",
                    )
                )
            elif target.values != own:
                kept.append(b.sst_lines[axis])
                notes.append(
                    SkippedItem(
                        name=b.name,
                        reason=f"SST{axis.upper()}: the breakpoints differ from those of the distribution {ref!r}; "
                        "the table's own breakpoints kept, the reference kept as a comment",
                    )
                )
            else:
                upd[f"{axis}_ref"] = ref
        if kept:
            upd["comment"] = "\n".join([*p.comment.splitlines(), *kept])
        if upd:
            params[b.name] = Parameter.model_validate({**p.model_dump(), **upd})


def read_dcm(content: bytes, base: Dataset | None = None) -> ParsedFile:
    """Parse a DCM 2.0 file (UTF-8, or Latin-1 / Windows-1252 as written by older tools)."""
    text = decode_dcm(content)
    blocks, skipped, functions, header, origin = _parse_blocks(text)
    params: dict[str, Parameter] = {}
    notes: list[SkippedItem] = []
    kept: list[_Block] = []
    for b in blocks:
        res = _to_parameter(b, base)
        if isinstance(res, str):
            skipped.append(SkippedItem(name=b.name, reason=f"{b.keyword} (line {b.line}): {res}"))
            continue
        if b.name in params:
            skipped.append(SkippedItem(name=b.name, reason=f"duplicate block (line {b.line}); first one kept"))
            continue
        if b.text is not None and b.wert:
            notes.append(SkippedItem(name=b.name, reason="TEXT value ignored, numeric value imported"))
        params[b.name] = _keep_base_texts(res, base.parameters.get(b.name) if base is not None else None)
        kept.append(b)
        for n in b.notes:
            notes.append(SkippedItem(name=b.name, reason=n))
    _link(params, kept, notes)
    fuzzy_params = {n: params.pop(n) for n in list(params) if n in RESERVED_NAMES}
    fuzzy, problems = parameters_to_fuzzy(fuzzy_params, base.fuzzy if base is not None else None)
    for msg in problems:
        for n in sorted(fuzzy_params):
            skipped.append(SkippedItem(name=n, reason=msg))
    # "FKT g "v7" "g"" is what the writer puts for a group without function info: not function info
    own_functions = {
        g: f for g, f in functions.items() if not (re.fullmatch(r"v\d+", f.version) and f.description in ("", g))
    }
    return ParsedFile(
        parameters=params,
        fuzzy=fuzzy,
        skipped=skipped,
        notes=notes,
        carried=CARRIED,
        format="dcm",
        functions=own_functions,
        header="\n".join(header),
        origin=origin,
    )


def decode_dcm(content: bytes) -> str:
    """The text of a DCM file: the encoding its header declares (``* encoding="ISO-8859-1"``), else UTF-8,
    else Windows-1252 (what INCA-era tools write), else Latin-1."""
    import codecs

    m = _ENCODING_DECL.search(content[:4096])
    if m:
        try:
            name = codecs.lookup(m.group(1).decode("ascii")).name
        except (LookupError, UnicodeDecodeError):
            name = ""
        if name in ("iso8859-1", "latin-1"):  # what such files hold is Windows-1252 more often than not
            name = "cp1252" if _cp1252_ok(content) else "latin-1"
        if name:
            try:
                return content.decode("utf-8-sig" if name == "utf-8" else name)
            except UnicodeDecodeError:
                pass
    try:
        return content.decode("utf-8-sig")
    except UnicodeDecodeError:
        return content.decode("cp1252") if _cp1252_ok(content) else content.decode("latin-1")


def _cp1252_ok(content: bytes) -> bool:
    try:
        content.decode("cp1252")
    except UnicodeDecodeError:
        return False
    return True
