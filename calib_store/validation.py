"""Plausibility checks of a calibration dataset.

:func:`validate_dataset` runs every check and returns *all* problems at once; each problem names the
parameter (or fuzzy element), the cell (``[i]`` for arrays/curves/axes, ``[iy, ix]`` for maps and
2-D arrays, ``None`` for the whole parameter) and the axis (``"x"``, ``"y"`` or ``None`` for values).

Checks
------
- identifiers valid in DCM and CDF (``[A-Za-z_][A-Za-z0-9_.]*``; dots as in ASAM names, array elements
  ``name[3]`` as in CDF ``CDF20.ARRAY.ELEMENT[0]``);
- text kinds: ``text``/``enum`` hold a string without control characters (tab allowed), an enum's text
  is one of its verbal table (when it has one), ``boolean`` holds true or false;
- shared axes (``axis``) strictly increasing; linked curves and maps refer to an existing axis whose
  length fits (:func:`calib_store.axes.check_links`);
- shapes: scalar is a number; array a list (or a list of equal rows); curve ``len(values) == len(x)``;
  map ``values[len(y)][len(x)]``;
- finite numbers (no NaN or infinity) in values and axes;
- axes strictly increasing;
- values within the hard limits ``min``/``max`` (and ``min <= max``);
- shift schedule sanity: for every pedal point 2→1 below 1→2, 3→2 below 2→3 and 1→2 below 2→3
  (compared at the breakpoints of both curves, linear interpolation with end values held);
- fuzzy sets ordered ``a <= b <= c`` inside their universe, unique names, universe ``lo < hi``;
- rule table complete (one row per gradient set, one column per mass set) naming only offset sets;
- bounded fuzzy systems (:data:`MAX_FUZZY_INPUT_SETS` sets per input, :data:`MAX_FUZZY_OUTPUT_SETS` output
  sets, output resolution at least 1/:data:`MAX_FUZZY_OUTPUT_POINTS` of the offset universe), so that
  compiling the offset map stays within seconds (``bench/fuzzy_limits.py``);
- texts: names at most :data:`MAX_NAME_LENGTH` characters; descriptions, units, groups, labels, authors and
  messages within :data:`TEXT_LIMITS` and free of control characters (tab allowed; line feed too in the
  multi-line descriptions and version messages; never CR, NUL, escape sequences or line separators).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable

import numpy as np

from calib_store.axes import check_links
from calib_store.model import Dataset, FuzzySystem, FuzzyVariable, Parameter
from calib_store.problems import Problem

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]*(?:\[[0-9]+\][A-Za-z0-9_.]*)*$")
MAX_NAME_LENGTH = 128
#: Longest text of each kind, in characters.
TEXT_LIMITS = {
    "description": 2000,
    "message": 2000,
    "author": 200,
    "group": 128,
    "unit": 64,
    "unit_x": 64,
    "unit_y": 64,
    "x_label": 64,
    "y_label": 64,
    "display_name": 200,
    "comment": 2000,
    "category": 64,
}
#: Longest text value of a ``text`` or ``enum`` parameter, in characters.
TEXT_MAX_CHARS = 4096
_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029]")
_CONTROL_MULTILINE = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029]")
#: Texts that may span lines (line feed allowed; never CR or other control characters).
MULTILINE_TEXTS = frozenset({"description", "message", "comment"})
MAX_FUZZY_INPUT_SETS = 12
MAX_FUZZY_OUTPUT_SETS = 12
MAX_FUZZY_OUTPUT_POINTS = 1000

#: Shift schedule curves (over pedal opening %, values in km/h).
SHIFT_UP12 = "SHFT_Up12_kmh"
SHIFT_UP23 = "SHFT_Up23_kmh"
SHIFT_DN21 = "SHFT_Dn21_kmh"
SHIFT_DN32 = "SHFT_Dn32_kmh"
#: (lower line, upper line, explanation): the lower must be strictly below the upper at every pedal point.
SHIFT_ORDER = [
    (SHIFT_DN21, SHIFT_UP12, "the 2→1 downshift line must lie below the 1→2 upshift line"),
    (SHIFT_DN32, SHIFT_UP23, "the 3→2 downshift line must lie below the 2→3 upshift line"),
    (SHIFT_UP12, SHIFT_UP23, "the 1→2 upshift line must lie below the 2→3 upshift line"),
]


def _is_num(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _fmt(v: float) -> str:
    return repr(float(v))


def _value_cells(p: Parameter) -> Iterable[tuple[list[int] | None, float]]:
    """(cell, value) of every value of a structurally valid parameter."""
    values = p.values
    if p.kind == "scalar":
        yield None, values  # type: ignore[misc]  # a scalar's value is a number (check_shape)
    elif isinstance(values, list):
        for i, item in enumerate(values):
            if isinstance(item, list):
                for ix, v in enumerate(item):
                    yield [i, ix], v
            elif isinstance(item, float | int):
                yield [i], item


def check_shape(p: Parameter) -> list[Problem]:
    """Structure of ``values`` and axes for the parameter's kind (no value checks)."""
    out: list[Problem] = []
    name = p.name

    def bad(msg: str, cell: list[int] | None = None, axis: str | None = None) -> None:
        out.append(Problem(parameter=name, cell=cell, axis=axis, message=msg))

    v = p.values
    if p.kind in ("text", "enum", "boolean"):
        _check_text_kind(p, bad)
        return out
    if p.kind == "axis":
        if p.x is not None or p.y is not None:
            bad("a shared axis has no axes of its own (its values are the breakpoints)")
        if not isinstance(v, list) or not v or isinstance(v[0], list):
            bad("a shared axis's values must be a non-empty list of breakpoints")
        return out
    if p.kind == "scalar":
        if not _is_num(v):
            bad("a scalar's value must be a single number")
        if p.x is not None or p.y is not None:
            bad("a scalar has no axes", axis="x" if p.x is not None else "y")
        return out
    if p.kind == "array":
        if p.x is not None or p.y is not None:
            bad("an array has no axes (use a curve or a map)", axis="x" if p.x is not None else "y")
        if not isinstance(v, list) or not v:
            bad("an array's values must be a non-empty list")
            return out
        if not isinstance(v[0], list):  # pydantic: a list of numbers or a list of rows, never mixed
            return out
        if all(isinstance(e, list) for e in v):
            n = len(v[0])
            if n == 0:
                bad("a 2-D array's rows must not be empty", cell=[0, 0])
            for iy, row in enumerate(v):
                if len(row) != n:
                    bad(f"row {iy} has {len(row)} values, row 0 has {n}", cell=[iy, 0])
            return out
        bad("an array's values must be a list of numbers or a list of equal rows")
        return out
    if p.kind == "curve":
        if p.y is not None:
            bad("a curve has no y axis", axis="y")
        if p.x is None or len(p.x) == 0:
            bad("a curve needs an x axis with at least one breakpoint", axis="x")
            return out
        if not isinstance(v, list) or (v and isinstance(v[0], list)):
            bad("a curve's values must be a list of numbers")
            return out
        if len(v) != len(p.x):
            cell = [min(len(v), len(p.x))] if len(v) != 0 else None
            bad(
                f"a curve needs one value per x breakpoint: {len(v)} values for {len(p.x)} breakpoints",
                cell=cell,
            )
        return out
    # map
    if p.x is None or len(p.x) == 0:
        bad("a map needs an x axis with at least one breakpoint", axis="x")
    if p.y is None or len(p.y) == 0:
        bad("a map needs a y axis with at least one breakpoint", axis="y")
    if out:
        return out
    if not isinstance(v, list) or not all(isinstance(r, list) for r in v):
        bad("a map's values must be a list of rows (one per y breakpoint)")
        return out
    x, y = p.x or [], p.y or []  # both present and non-empty (checked above)
    if len(v) != len(y):
        bad(
            f"a map needs one row per y breakpoint: {len(v)} rows for {len(y)} breakpoints",
            cell=[min(len(v), len(y)), 0],
        )
    for iy, cells in enumerate(v):
        # (pydantic guarantees that a row holds numbers only)
        if isinstance(cells, list) and len(cells) != len(x):
            bad(
                f"row {iy} has {len(cells)} values for {len(x)} x breakpoints",
                cell=[iy, min(len(cells), len(x))],
            )
    return out


def _check_text_kind(p: Parameter, bad) -> None:
    v = p.values
    if p.x is not None or p.y is not None:
        bad(f"a {p.kind} value has no axes", axis="x" if p.x is not None else "y")
    if p.kind == "boolean":
        if not isinstance(v, bool):
            bad("a boolean's value must be true or false")
        return
    if not isinstance(v, str):
        bad(f"a {p.kind}'s value must be a text")
        return
    if len(v) > TEXT_MAX_CHARS:
        bad(f"text of {len(v)} characters is longer than {TEXT_MAX_CHARS}")
    m = _CONTROL.search(v)
    if m:
        bad(f"text holds the control character U+{ord(m.group()):04X} at position {m.start()} (only tab is allowed)")
    if p.kind == "enum" and p.verbal:
        texts = [e.text for e in p.verbal]
        codes = [e.value for e in p.verbal]
        if len(set(texts)) != len(texts) or len(set(codes)) != len(codes):
            bad("the verbal table of an enum needs unique values and unique texts")
        if v not in texts:
            bad(f"{v!r} is not in the verbal table ({', '.join(repr(t) for t in texts)})")


def check_texts(
    texts: dict[str, str | None], *, required: tuple[str, ...] = (), where: str | None = None
) -> list[Problem]:
    """Length and character problems of ``{field: text}`` (limits of :data:`TEXT_LIMITS`).

    ``where`` names the parameter the texts belong to (default: the field itself).
    """
    out: list[Problem] = []
    for field, value in texts.items():
        label = where or field
        if value is None:
            value = ""
        if not isinstance(value, str):
            out.append(Problem(parameter=label, message=f"{field} must be a text"))
            continue
        if field in required and not value.strip():
            out.append(Problem(parameter=label, message=f"{field} must not be empty"))
            continue
        limit = TEXT_LIMITS.get(field, 2000)
        if len(value) > limit:
            out.append(Problem(parameter=label, message=f"{field} has {len(value)} characters; at most {limit}"))
        multiline = field in MULTILINE_TEXTS
        bad = (_CONTROL_MULTILINE if multiline else _CONTROL).search(value)
        if bad:
            allowed = "tab and line feed are" if multiline else "only tab is"
            out.append(
                Problem(
                    parameter=label,
                    message=(
                        f"{field} contains the control character U+{ord(bad.group()):04X} at position {bad.start()} "
                        f"({allowed} allowed here)"
                    ),
                )
            )
    return out


def check_name(name: str, label: str) -> list[Problem]:
    """Identifier problems of ``name`` (characters, length)."""
    if len(name) > MAX_NAME_LENGTH:
        return [Problem(parameter=label, message=f"name has {len(name)} characters; at most {MAX_NAME_LENGTH}")]
    if not NAME_RE.match(name):
        return [
            Problem(
                parameter=label,
                message=(f"invalid name {name!r}: use letters, digits, '_' and '.', starting with a letter or '_'"),
            )
        ]
    return []


def check_parameter(p: Parameter) -> list[Problem]:
    """All single-parameter checks: name, texts, shape, finiteness, axes, limits."""
    out: list[Problem] = []
    if len(p.name) > MAX_NAME_LENGTH:
        out.append(
            Problem(
                parameter=p.name[:MAX_NAME_LENGTH] + "…",
                message=f"name has {len(p.name)} characters; at most {MAX_NAME_LENGTH}",
            )
        )
        return out
    out += check_texts(
        {
            f: getattr(p, f)
            for f in (
                "description",
                "group",
                "unit",
                "unit_x",
                "unit_y",
                "x_label",
                "y_label",
                "display_name",
                "comment",
                "category",
            )
        },
        where=p.name,
    )
    for e in p.verbal:
        out += check_texts({"verbal text": e.text}, where=p.name)
    if not NAME_RE.match(p.name):
        out.append(
            Problem(
                parameter=p.name,
                message=f"invalid name {p.name!r}: use letters, digits, '_' and '.', starting with a letter or '_'",
            )
        )
    shape = check_shape(p)
    out += shape
    for axis_name in ("x", "y"):
        axis = getattr(p, axis_name)
        if not axis:
            continue
        arr = np.asarray(axis, dtype=float)
        if arr.ndim == 1 and np.all(np.isfinite(arr)) and np.all(np.diff(arr) > 0):
            continue  # fast path: the common, valid case
        for i, a in enumerate(axis):
            if not math.isfinite(a):
                out.append(
                    Problem(
                        parameter=p.name,
                        cell=[i],
                        axis=axis_name,
                        message=f"axis {axis_name} breakpoint {i} is not finite ({_fmt(a)})",
                    )
                )
        for i in range(1, len(axis)):
            if math.isfinite(axis[i]) and math.isfinite(axis[i - 1]) and not axis[i] > axis[i - 1]:
                out.append(
                    Problem(
                        parameter=p.name,
                        cell=[i],
                        axis=axis_name,
                        message=f"axis {axis_name} must be strictly increasing: breakpoint {i} "
                        f"({_fmt(axis[i])}) is not above breakpoint {i - 1} "
                        f"({_fmt(axis[i - 1])})",
                    )
                )
    lo, hi = p.min, p.max
    if lo is not None and not math.isfinite(lo):
        out.append(Problem(parameter=p.name, message=f"hard limit min is not finite ({_fmt(lo)})"))
        lo = None
    if hi is not None and not math.isfinite(hi):
        out.append(Problem(parameter=p.name, message=f"hard limit max is not finite ({_fmt(hi)})"))
        hi = None
    if lo is not None and hi is not None and lo > hi:
        out.append(Problem(parameter=p.name, message=f"hard limits inverted: min {_fmt(lo)} > max {_fmt(hi)}"))
    if shape or p.kind in ("text", "enum", "boolean"):
        return out
    if p.kind == "axis" and isinstance(p.values, list):
        pts = [a for a in p.values if isinstance(a, float | int)]  # a shared axis is a list of numbers
        for i in range(1, len(pts)):
            a0, a1 = pts[i - 1], pts[i]
            if math.isfinite(a0) and math.isfinite(a1) and not a1 > a0:
                out.append(
                    Problem(
                        parameter=p.name,
                        cell=[i],
                        message=f"a shared axis must be strictly increasing: breakpoint {i} ({_fmt(a1)}) "
                        f"is not above breakpoint {i - 1} ({_fmt(a0)})",
                    )
                )
    if p.kind != "scalar":
        arr = np.asarray(p.values, dtype=float)
        if np.all(np.isfinite(arr)) and (lo is None or arr.min() >= lo) and (hi is None or arr.max() <= hi):
            return out  # fast path: every cell finite and within limits
    for cell, v in _value_cells(p):
        where = "value" if cell is None else f"cell {cell}"
        if not math.isfinite(v):
            out.append(Problem(parameter=p.name, cell=cell, message=f"{where} is not finite ({_fmt(v)})"))
            continue
        if lo is not None and v < lo:
            out.append(
                Problem(
                    parameter=p.name,
                    cell=cell,
                    message=f"{where} = {_fmt(v)} is below the hard limit min {_fmt(lo)}",
                )
            )
        if hi is not None and v > hi:
            out.append(
                Problem(
                    parameter=p.name,
                    cell=cell,
                    message=f"{where} = {_fmt(v)} is above the hard limit max {_fmt(hi)}",
                )
            )
    return out


def _clean_curve(p: Parameter | None) -> bool:
    return p is not None and p.kind == "curve" and not check_parameter(p)


def check_shift_schedule(ds: Dataset) -> list[Problem]:
    """Ordering of the shift lines at every pedal breakpoint of each pair (see module doc)."""
    out: list[Problem] = []
    for lower_name, upper_name, rule in SHIFT_ORDER:
        lower, upper = ds.parameters.get(lower_name), ds.parameters.get(upper_name)
        if not (_clean_curve(lower) and _clean_curve(upper)):
            continue
        assert lower is not None and upper is not None
        lx, lv = np.asarray(lower.x, float), np.asarray(lower.values, float)
        ux, uv = np.asarray(upper.x, float), np.asarray(upper.values, float)
        # Breakpoints of the lower line: report the lower line's cell.
        for i, (px, low) in enumerate(zip(lx, lv, strict=True)):
            up = float(np.interp(px, ux, uv))
            if not low < up:
                out.append(
                    Problem(
                        parameter=lower_name,
                        cell=[i],
                        message=(
                            f"{rule}: at pedal {_fmt(px)} {lower.unit_x or ''} {lower_name} = {_fmt(low)} is not below "
                            f"{upper_name} = {_fmt(up)}"
                        ).replace("  ", " "),
                    )
                )
        # Breakpoints of the upper line that are not breakpoints of the lower one.
        lower_points = set(lx.tolist())
        for j, (px, up) in enumerate(zip(ux, uv, strict=True)):
            if float(px) in lower_points:
                continue
            low = float(np.interp(px, lx, lv))
            if not low < up:
                out.append(
                    Problem(
                        parameter=upper_name,
                        cell=[j],
                        message=(
                            f"{rule}: at pedal {_fmt(px)} {upper.unit_x or ''} {upper_name} = {_fmt(up)} is not above "
                            f"{lower_name} = {_fmt(low)}"
                        ).replace("  ", " "),
                    )
                )
    return out


def _check_variable(label: str, var: FuzzyVariable) -> list[Problem]:
    out: list[Problem] = []
    param = f"fuzzy.{label}"
    lo, hi = var.universe
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        out.append(
            Problem(
                parameter=param,
                message=f"universe [{_fmt(lo)}, {_fmt(hi)}] of {var.name!r} must be finite with lo < hi",
            )
        )
    if not var.sets:
        out.append(Problem(parameter=param, message=f"variable {var.name!r} needs at least one fuzzy set"))
    limit = MAX_FUZZY_OUTPUT_SETS if label == "offset" else MAX_FUZZY_INPUT_SETS
    if len(var.sets) > limit:
        out.append(
            Problem(
                parameter=param,
                message=(f"variable {var.name!r} has {len(var.sets)} sets; at most {limit} (bounds the compile time)"),
            )
        )
        return out
    out += check_name(var.name, param) if var.name else []
    out += check_texts({"unit": var.unit}, where=param)
    seen: set[str] = set()
    for i, s in enumerate(var.sets):
        if not s.name or not NAME_RE.match(s.name):
            out.append(Problem(parameter=param, cell=[i], message=f"set {i}: invalid set name {s.name!r}"))
        if s.name in seen:
            out.append(Problem(parameter=param, cell=[i], message=f"set {i}: duplicate set name {s.name!r}"))
        seen.add(s.name)
        abc = (s.a, s.b, s.c)
        if not all(math.isfinite(v) for v in abc):
            out.append(Problem(parameter=param, cell=[i], message=f"set {s.name!r}: a, b, c must be finite"))
            continue
        if not s.a <= s.b <= s.c:
            out.append(
                Problem(
                    parameter=param,
                    cell=[i],
                    message=(
                        f"set {s.name!r}: triangle not ordered, need a <= b <= c but a={_fmt(s.a)}, b={_fmt(s.b)}, "
                        f"c={_fmt(s.c)}"
                    ),
                )
            )
        if s.a < lo or s.c > hi:
            out.append(
                Problem(
                    parameter=param,
                    cell=[i],
                    message=(
                        f"set {s.name!r}: [{_fmt(s.a)}, {_fmt(s.c)}] leaves the universe [{_fmt(lo)}, {_fmt(hi)}]"
                    ),
                )
            )
    return out


def check_fuzzy(fz: FuzzySystem) -> list[Problem]:
    """Fuzzy sets ordered inside their universe; rule table complete and naming existing sets."""
    out: list[Problem] = []
    for label in ("mass", "grade", "offset"):
        out += _check_variable(label, getattr(fz, label))
    n_rows, n_cols = len(fz.grade.sets), len(fz.mass.sets)
    names = {s.name for s in fz.offset.sets}
    if len(fz.rules) != n_rows:
        out.append(
            Problem(
                parameter="fuzzy.rules",
                cell=[min(len(fz.rules), n_rows), 0],
                message=(f"the rule table needs one row per gradient set ({n_rows}), it has {len(fz.rules)}"),
            )
        )
    for i, row in enumerate(fz.rules[: MAX_FUZZY_INPUT_SETS + 1]):
        if len(row) != n_cols:
            out.append(
                Problem(
                    parameter="fuzzy.rules",
                    cell=[i, min(len(row), n_cols)],
                    message=(f"rule row {i} needs one entry per mass set ({n_cols}), it has {len(row)}"),
                )
            )
        for j, name in enumerate(row[: MAX_FUZZY_INPUT_SETS + 1]):
            if name not in names:
                out.append(
                    Problem(
                        parameter="fuzzy.rules",
                        cell=[i, j],
                        message=(
                            f"rule [{i}][{j}] names {name!r}, which is not an offset set ({', '.join(sorted(names))})"
                        ),
                    )
                )
    width = fz.offset.universe[1] - fz.offset.universe[0]
    if not (math.isfinite(fz.output_resolution) and 0 < fz.output_resolution <= width):
        out.append(
            Problem(
                parameter="fuzzy.output_resolution",
                message=(
                    f"output resolution {_fmt(fz.output_resolution)} must be > 0 and at most the offset universe width"
                ),
            )
        )
    elif math.isfinite(width) and fz.output_resolution < width / MAX_FUZZY_OUTPUT_POINTS:
        out.append(
            Problem(
                parameter="fuzzy.output_resolution",
                message=(
                    f"output resolution {_fmt(fz.output_resolution)} samples the offset universe at more than "
                    f"{MAX_FUZZY_OUTPUT_POINTS} points; at least {_fmt(width / MAX_FUZZY_OUTPUT_POINTS)}"
                ),
            )
        )
    return out


def validate_dataset(ds: Dataset) -> list[Problem]:
    """Every plausibility problem of ``ds`` (empty list when the dataset is plausible)."""
    from calib_store.formats.fuzzy_params import RESERVED_NAMES

    out: list[Problem] = []
    for key, p in ds.parameters.items():
        if len(key) > MAX_NAME_LENGTH and (len(key) != len(p.name) or key != p.name):
            out.append(
                Problem(
                    parameter=key[:MAX_NAME_LENGTH] + "…",
                    message=f"name has {len(key)} characters; at most {MAX_NAME_LENGTH}",
                )
            )
            continue
        if key != p.name:
            out.append(Problem(parameter=key, message=f"stored under {key!r} but named {p.name!r}"))
        if p.name in RESERVED_NAMES:
            out.append(
                Problem(parameter=p.name, message=f"{p.name!r} is reserved for the fuzzy system in exported files")
            )
        out += check_parameter(p)
    out += check_links(ds)
    out += check_shift_schedule(ds)
    if ds.fuzzy is not None:
        out += check_fuzzy(ds.fuzzy)
    return out
