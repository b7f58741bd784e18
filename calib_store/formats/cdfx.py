"""CDFX (ASAM CDF 2.0 / 2.1, XML) writer and reader; the output is valid against ``cdf_v2.0.0.sl.dtd``.

Categories, both ways
---------------------
=========================  ================================================================
dataset                    CDF ``SW-INSTANCE``
=========================  ================================================================
scalar                     ``VALUE`` (``V``); ``category`` ``DEPENDENT_VALUE`` written back
enum                       ``VALUE`` with ``VT`` (the verbal text)
boolean                    ``BOOLEAN`` with ``VT`` ``true``/``false`` (``V`` 0/1 read too)
text                       ``ASCII`` with ``VT``
array                      ``VAL_BLK`` (2-D: one ``VG`` per row); ``category`` ``VALUE_ARRAY`` kept
curve                      ``CURVE`` (``category`` ``CURVE_AXIS`` kept: a curve used as an axis)
map                        ``MAP`` (one ``VG`` per y breakpoint)
axis                       ``COM_AXIS`` (the breakpoints in ``SW-VALUE-CONT``)
``x_ref``/``y_ref``        an axis ``COM_AXIS`` with ``SW-INSTANCE-REF``
``x_axis`` ``fix``         an axis ``FIX_AXIS``, else ``STD_AXIS``
=========================  ================================================================

``LONG-NAME`` is the description, ``DISPLAY-NAME`` the display name, ``SW-FEATURE-REF`` the function
group, ``UNIT-DISPLAY-NAME`` the units.  ``SW-CS-COLLECTIONS`` holds one ``FEATURE`` per function group
with its ``REVISION`` (``Dataset.functions``), and one ``COLLECTION`` for the calibration whose
``SW-CS-HISTORY`` has one ``CS-ENTRY`` per version of the exported chain.  Each instance's
``SW-CS-HISTORY`` holds the entries the imported file had for it, then the versions that changed it.
``SW-INSTANCE-TREE-ORIGIN`` and the file's category (``CDF20``/``CDF21``) are written back.
``SDGS/SDG GID="ShiftCal"`` holds what CDF has no element for (limits, axis labels, derived flag, verbal
tables) as one JSON ``SD`` per parameter, so a ShiftCal round trip is lossless.  Text that XML 1.0
cannot hold (NUL and other C0 controls but tab, CR, LF) is replaced by U+FFFD.

Reader
------
Every category above, plain or in ``SW-INSTANCE-PROPS-VARIANTS`` form, array-element names such as
``CDF20.ARRAY.ELEMENT[0]``, nested ``SW-INSTANCE`` of a ``STRUCTURE`` (read as parameters named
``parent.child`` or ``parent[i]`` for ``SW-ARRAY-INDEX`` elements).  ``RES_AXIS`` (rescale axes),
``CURVE_AXIS`` axes of a table (computed through another curve), ``CUBOID`` (3-D) and ``BLOB`` instances
are reported per instance as skipped with the reason.  External entities and DTDs are never loaded.
"""

from __future__ import annotations

import contextlib
import json
import re
from typing import Any

from lxml import etree

from calib_store.formats.common import ExportContext, ParsedFile, SkippedItem, fmt_float
from calib_store.formats.fuzzy_params import RESERVED_NAMES, fuzzy_to_parameters, parameters_to_fuzzy
from calib_store.model import AxisType, Dataset, FileHistoryEntry, FunctionInfo, Parameter, VerbalEntry

DOCTYPE = (
    '<!DOCTYPE MSRSW PUBLIC "-//ASAM//DTD CALIBRATION DATA FORMAT:V2.0.0:LAI:IAI:XML:CDF200.XSD//EN" '
    '"cdf_v2.0.0.sl.dtd">'
)
SDG_GID = "ShiftCal"
META_FIELDS = ("min", "max", "x_label", "y_label", "derived", "verbal", "comment", "variants", "x_axis", "y_axis")
BASIC = frozenset(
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
        "category",
        "history",
    }
)
ALL_FIELDS = frozenset(Parameter.model_fields) - {"name"}
_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")
_HIST_TAGS = (
    ("state", "STATE"),
    ("date", "DATE"),
    ("csus", "CSUS"),
    ("cspr", "CSPR"),
    ("cswp", "CSWP"),
    ("csto", "CSTO"),
    ("cstv", "CSTV"),
    ("cspi", "CSPI"),
    ("csdi", "CSDI"),
)


def xml_text(s: str) -> str:
    """``s`` with the characters XML 1.0 cannot hold replaced by U+FFFD."""
    return _XML_BAD.sub("\ufffd", s)


def _el(parent, tag: str, text: str | None = None, **attrs):
    e = etree.SubElement(parent, tag, attrib={k: xml_text(v) for k, v in attrs.items()})
    if text is not None:
        e.text = xml_text(text)
    return e


def _values(parent, values) -> None:
    for v in values:
        _el(parent, "V", fmt_float(v))


def _entry(hist, *, state, date, csus, cspr="", csdi="", remark="", **more) -> None:
    e = _el(hist, "CS-ENTRY")
    _el(e, "STATE", state)
    _el(e, "DATE", date)
    _el(e, "CSUS", csus)
    for key, tag in _HIST_TAGS[3:]:
        val = {"cspr": cspr, "csdi": csdi, **more}.get(key, "")
        if val:
            _el(e, tag, val)
    if remark:
        _el(_el(e, "REMARK"), "P", remark)


def _history(parent, items, carried=()) -> None:
    if not items and not carried:
        return
    hist = _el(parent, "SW-CS-HISTORY")
    for h in carried:
        _entry(hist, **h.model_dump())
    for h in items:
        _entry(
            hist,
            state="completed" if h.released else "changed",
            date=h.created_at.isoformat() if h.created_at else "",
            csus=h.author,
            cspr="ShiftCal",
            csdi=f"v{h.number}",
            remark=h.message,
        )


_CATEGORY = {
    "scalar": "VALUE",
    "enum": "VALUE",
    "boolean": "BOOLEAN",
    "text": "ASCII",
    "array": "VAL_BLK",
    "curve": "CURVE",
    "map": "MAP",
    "axis": "COM_AXIS",
}


def _axis_cont(axes, pts, unit, axis_type, ref) -> None:
    ac = _el(axes, "SW-AXIS-CONT")
    if ref:
        _el(ac, "CATEGORY", "COM_AXIS")
        _el(ac, "UNIT-DISPLAY-NAME", unit)
        _el(ac, "SW-INSTANCE-REF", ref)
        _values(_el(ac, "SW-ARRAYSIZE"), [len(pts)])
        return
    _el(ac, "CATEGORY", "FIX_AXIS" if axis_type == "fix" else "STD_AXIS")
    _el(ac, "UNIT-DISPLAY-NAME", unit)
    _values(_el(ac, "SW-ARRAYSIZE"), [len(pts)])
    _values(_el(ac, "SW-VALUES-PHYS"), pts)


def _instance(tree, p: Parameter, history) -> None:
    inst = _el(tree, "SW-INSTANCE")
    _el(inst, "SHORT-NAME", p.name)
    if p.description:
        _el(inst, "LONG-NAME", p.description)
    if p.display_name:
        _el(inst, "DISPLAY-NAME", p.display_name)
    v = p.values
    two_d = isinstance(v, list) and bool(v) and isinstance(v[0], list)
    _el(inst, "CATEGORY", p.category or _CATEGORY[p.kind])
    if p.group:
        _el(inst, "SW-FEATURE-REF", p.group)
    var = _el(_el(inst, "SW-INSTANCE-PROPS-VARIANTS"), "SW-INSTANCE-PROPS-VARIANT")
    cont = _el(var, "SW-VALUE-CONT")
    _el(cont, "UNIT-DISPLAY-NAME", p.unit)
    if p.kind == "array":
        size = _el(cont, "SW-ARRAYSIZE")
        _values(size, [len(v[0]), len(v)] if two_d else [len(v)])  # type: ignore[index,arg-type]
    phys = _el(cont, "SW-VALUES-PHYS")
    if p.kind == "scalar":
        _el(phys, "V", fmt_float(v))  # type: ignore[arg-type]
    elif p.kind == "boolean":
        _el(phys, "VT", "true" if v is True else "false")
    elif p.kind in ("text", "enum"):
        _el(phys, "VT", str(v))
    elif two_d:
        for row in v:  # type: ignore[union-attr]
            _values(_el(phys, "VG"), row)
    else:
        _values(phys, v)
    if p.kind in ("curve", "map"):
        axes = _el(var, "SW-AXIS-CONTS")
        _axis_cont(axes, p.x or [], p.unit_x, p.x_axis, p.x_ref)
        if p.kind == "map":
            _axis_cont(axes, p.y or [], p.unit_y, p.y_axis, p.y_ref)
    _history(var, history, p.history)


def _fix_ints(root) -> None:
    # SW-ARRAYSIZE holds integers
    for size in root.iter("SW-ARRAYSIZE"):
        for v in size:
            v.text = str(int(float(v.text)))


def write_cdfx(ds: Dataset, ctx: ExportContext) -> bytes:
    """The dataset as a CDF file (UTF-8, with DOCTYPE), including the version chain's history."""
    root = etree.Element("MSRSW")
    _el(root, "SHORT-NAME", ctx.calibration)
    _el(root, "CATEGORY", ds.origin.get("category") or "CDF20")
    system = _el(_el(root, "SW-SYSTEMS"), "SW-SYSTEM")
    _el(system, "SHORT-NAME", "ShiftCal")
    _el(system, "LONG-NAME", "ShiftCal shift-strategy calibration")
    tree = _el(_el(system, "SW-INSTANCE-SPEC"), "SW-INSTANCE-TREE")
    _el(tree, "SHORT-NAME", ds.origin.get("tree") or f"{ctx.calibration}_v{ctx.version}")
    if ctx.description:
        _el(tree, "LONG-NAME", ctx.description)
    _el(tree, "CATEGORY", ds.origin.get("tree_category") or "NO_VCD")
    if ds.origin.get("symbolic_file") or ds.origin.get("data_file"):
        org = _el(tree, "SW-INSTANCE-TREE-ORIGIN")
        if ds.origin.get("symbolic_file"):
            _el(org, "SYMBOLIC-FILE", ds.origin["symbolic_file"])
        if ds.origin.get("data_file"):
            _el(org, "DATA-FILE", ds.origin["data_file"])
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    groups = sorted({p.group for p in params if p.group} | set(ds.functions))
    cols = _el(tree, "SW-CS-COLLECTIONS")
    for g in groups:
        c = _el(cols, "SW-CS-COLLECTION")
        _el(c, "CATEGORY", "FEATURE")
        _el(c, "SW-FEATURE-REF", g)
        fn = ds.functions.get(g)
        if fn is not None and fn.version:
            _el(c, "REVISION", fn.version)
    c = _el(cols, "SW-CS-COLLECTION")
    _el(c, "CATEGORY", "COLLECTION")
    _el(c, "REVISION", str(ctx.version))
    _el(c, "SW-COLLECTION-REF", ctx.calibration)
    _history(c, ctx.history)
    by_param: dict[str, list] = {}
    for h in ctx.history:
        for name in h.changed:
            by_param.setdefault(name, []).append(h)
    for p in params:
        hist = by_param.get("@fuzzy", []) if p.name in RESERVED_NAMES else by_param.get(p.name, [])
        _instance(tree, p, hist)
    sdgs = _el(root, "SDGS")
    sdg = _el(sdgs, "SDG", GID=SDG_GID)
    _el(
        sdg,
        "SD",
        json.dumps(
            {
                "format": "shiftcal-cdfx",
                "format_version": 1,
                "calibration": ctx.calibration,
                "version": ctx.version,
                "content_hash": ctx.content_hash,
            }
        ),
        GID="export",
    )
    for p in ds.parameters.values():
        meta = {f: getattr(p, f) for f in META_FIELDS}
        meta["verbal"] = [e.model_dump() for e in p.verbal]
        _el(sdg, "SD", json.dumps(meta, allow_nan=False), GID=f"param:{p.name}")
    if ds.fuzzy is not None:
        _el(sdg, "SD", json.dumps({"defuzzify": ds.fuzzy.defuzzify}), GID="fuzzy")
    descriptions = {g: f.description for g, f in ds.functions.items() if f.description}
    if descriptions or ds.header:
        _el(sdg, "SD", json.dumps({"functions": descriptions, "header": ds.header}), GID="dataset")
    _fix_ints(root)
    body = etree.tostring(root, pretty_print=True, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + DOCTYPE + "\n" + body).encode("utf-8")


# ---------------------------------------------------------------------------------------------- reader


def _txt(e, tag: str) -> str:
    c = e.find(tag)
    return (c.text or "").strip() if c is not None else ""


class _Skip(Exception):
    pass


def _category(cat: str, plain: str) -> dict[str, Any]:
    """The ``category`` keyword of a Parameter read from a CDF instance of category ``cat``: none when it is
    the ``plain`` category its kind implies."""
    return {} if cat == plain else {"category": cat}


def _phys(cont) -> tuple[list, bool, list[str]]:
    """(numbers, has_groups, texts) of a SW-VALUES-PHYS-holding element."""
    phys = cont.find("SW-VALUES-PHYS") if cont is not None else None
    if phys is None:
        return [], False, []
    out: list = []
    texts: list[str] = []
    groups = False
    for child in phys:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "V":
            out.append(float(child.text))
        elif child.tag == "VT":
            texts.append(child.text or "")
        elif child.tag == "VG":
            groups = True
            row = []
            for v in child:
                if v.tag == "V":
                    row.append(float(v.text))
                elif v.tag == "VT":
                    texts.append(v.text or "")
                elif v.tag == "VG":
                    raise _Skip("nested value groups (3-D or structured values) are not supported")
            out.append(row)
    return out, groups, texts


def _file_history(el) -> list[FileHistoryEntry]:
    out = []
    for e in el.iterfind("SW-CS-HISTORY/CS-ENTRY"):
        if (e.findtext("CSPR") or "").strip() == "ShiftCal":
            continue  # a version of the store, written by the exporter: the store has it
        out.append(
            FileHistoryEntry(
                **{k: (e.findtext(t) or "").strip() for k, t in _HIST_TAGS},
                remark="\n".join((p.text or "").strip() for p in e.iterfind("REMARK/P")),
            )
        )
    return out


def read_cdfx(content: bytes, base: Dataset | None = None) -> ParsedFile:
    """Parse a CDF 2.0/2.1 file; what the dataset model cannot hold is reported in ``skipped``."""
    parser = etree.XMLParser(
        load_dtd=False, no_network=True, resolve_entities=False, remove_comments=True, huge_tree=False
    )
    try:
        root = etree.fromstring(content, parser)
    except etree.XMLSyntaxError as exc:
        raise ValueError(f"not well-formed XML: {exc}") from None
    if root.tag != "MSRSW":
        raise ValueError(f"not a CDF file: root element is {root.tag!r}, expected MSRSW")
    meta: dict[str, dict] = {}
    extra: dict = {}
    own_tree = None
    ours = False
    for sdg in root.iterfind("SDGS/SDG"):
        if sdg.get("GID") != SDG_GID:
            continue
        ours = True
        for sd in sdg.iterfind("SD"):
            gid = sd.get("GID", "")
            with contextlib.suppress(json.JSONDecodeError, TypeError):
                if gid.startswith("param:"):
                    meta[gid[6:]] = json.loads(sd.text or "{}")
                elif gid == "dataset":
                    extra = json.loads(sd.text or "{}")
                elif gid == "export":
                    exp = json.loads(sd.text or "{}")
                    own_tree = f"{exp.get('calibration')}_v{exp.get('version')}"
    skipped: list[SkippedItem] = []
    notes: list[SkippedItem] = []
    origin: dict[str, str] = {}
    functions: dict[str, FunctionInfo] = {}
    cat_root = _txt(root, "CATEGORY")
    if cat_root and cat_root != "CDF20":
        origin["category"] = cat_root
    raw: list[tuple[str, etree._Element]] = []

    def collect(inst, prefix: str) -> None:
        name = _txt(inst, "SHORT-NAME")
        if not name:
            idx = _txt(inst, "SW-ARRAY-INDEX")
            name = f"{prefix}[{idx}]" if prefix and idx else ""
        elif prefix:
            name = f"{prefix}.{name}"
        if not name:
            skipped.append(SkippedItem(name=prefix or "?", reason="instance without SHORT-NAME"))
            return
        children = inst.findall("SW-INSTANCE")
        if children:
            notes.append(
                SkippedItem(
                    name=name,
                    reason=f"{_txt(inst, 'CATEGORY') or 'STRUCTURE'} with {len(children)} nested instance(s): "
                    f"each imported as {name}.<name> / {name}[i]; the structure itself is not kept",
                )
            )
            for ch in children:
                collect(ch, name)
            if inst.find("SW-VALUE-CONT") is None and inst.find("SW-INSTANCE-PROPS-VARIANTS") is None:
                return
        raw.append((name, inst))

    for tree in root.iterfind("SW-SYSTEMS/SW-SYSTEM/SW-INSTANCE-SPEC/SW-INSTANCE-TREE"):
        if _txt(tree, "SHORT-NAME") != own_tree:
            origin["tree"] = _txt(tree, "SHORT-NAME")
        if _txt(tree, "CATEGORY") not in ("", "NO_VCD"):
            origin["tree_category"] = _txt(tree, "CATEGORY")
        org = tree.find("SW-INSTANCE-TREE-ORIGIN")
        if org is not None:
            for key, tag in (("symbolic_file", "SYMBOLIC-FILE"), ("data_file", "DATA-FILE")):
                if _txt(org, tag):
                    origin[key] = _txt(org, tag)
        for col in tree.iterfind("SW-CS-COLLECTIONS/SW-CS-COLLECTION"):
            if _txt(col, "CATEGORY") == "FEATURE" and _txt(col, "SW-FEATURE-REF"):
                functions[_txt(col, "SW-FEATURE-REF")] = FunctionInfo(version=_txt(col, "REVISION"))
            if not ours and col.find("SW-CS-HISTORY") is not None:
                notes.append(
                    SkippedItem(
                        name=_txt(col, "SW-FEATURE-REF") or _txt(col, "SW-COLLECTION-REF") or "SW-CS-COLLECTIONS",
                        reason="change history of a function or collection not imported; "
                        "the store records the import as a new version",
                    )
                )
        for inst in tree.iterfind("SW-INSTANCE"):
            collect(inst, "")
    for g, d in (extra.get("functions") or {}).items():
        if isinstance(d, str):
            functions[g] = FunctionInfo(version=functions.get(g, FunctionInfo()).version, description=d)
    by_name = dict(raw)

    def containers(inst: etree._Element, name: str) -> etree._Element:
        variants = inst.findall("SW-INSTANCE-PROPS-VARIANTS/SW-INSTANCE-PROPS-VARIANT")
        if variants:
            if len(variants) > 1 or variants[0].find("SW-VCD-CRITERION-VALUES") is not None:
                notes.append(SkippedItem(name=name, reason=f"{len(variants)} variant(s): only the first one imported"))
            return variants[0]
        return inst

    def axis_points(ac, owner: str) -> tuple[list[float], str, AxisType, str | None]:
        """(breakpoints, unit, axis type, reference) of one SW-AXIS-CONT."""
        cat = _txt(ac, "CATEGORY") or ("COM_AXIS" if ac.find("SW-INSTANCE-REF") is not None else "STD_AXIS")
        unit = _txt(ac, "UNIT-DISPLAY-NAME")
        if cat in ("STD_AXIS", "FIX_AXIS"):
            pts, groups, texts = _phys(ac)
            if groups or texts:
                raise _Skip(f"{cat} axis with text or grouped breakpoints")
            return pts, unit, "fix" if cat == "FIX_AXIS" else "std", None
        if cat == "COM_AXIS":
            ref = _txt(ac, "SW-INSTANCE-REF")
            target = by_name.get(ref)
            if target is None:
                raise _Skip(f"shared axis {ref!r} (COM_AXIS) is not in the file")
            tc = containers(target, ref).find("SW-VALUE-CONT")
            pts, groups, texts = _phys(tc)
            if groups or texts or not pts:
                raise _Skip(f"shared axis {ref!r} has no plain breakpoints")
            return pts, unit or _txt(tc, "UNIT-DISPLAY-NAME"), "com", ref
        if cat == "CURVE_AXIS":
            raise _Skip(
                f"CURVE_AXIS axis (breakpoints computed through the curve {_txt(ac, 'SW-INSTANCE-REF')!r}) "
                "cannot be represented"
            )
        if cat == "RES_AXIS":
            raise _Skip(f"RES_AXIS axis (rescaled through {_txt(ac, 'SW-INSTANCE-REF')!r}) cannot be represented")
        raise _Skip(f"unknown axis category {cat!r}")

    params: dict[str, Parameter] = {}
    for name, inst in raw:
        cat = _txt(inst, "CATEGORY")
        try:
            c = containers(inst, name)
            cont = c.find("SW-VALUE-CONT")
            values, groups, texts = _phys(cont)
            unit = _txt(cont, "UNIT-DISPLAY-NAME") if cont is not None else ""
            # keyword arguments of every Parameter of the instance (pydantic validates them)
            common: dict[str, Any] = {
                "name": name,
                "description": _txt(inst, "LONG-NAME"),
                "display_name": _txt(inst, "DISPLAY-NAME"),
                "group": _txt(inst, "SW-FEATURE-REF"),
                "unit": unit,
                "history": _file_history(c) or _file_history(inst),
            }
            axes = c.findall("SW-AXIS-CONTS/SW-AXIS-CONT")
            if cat == "ASCII":
                if len(texts) != 1 or values:
                    raise _Skip(f"ASCII with {len(texts)} texts")
                p = Parameter(kind="text", values=texts[0], **common)
            elif cat == "BOOLEAN":
                if texts and len(texts) == 1 and texts[0].strip().lower() in ("true", "false", "1", "0"):
                    b = texts[0].strip().lower() in ("true", "1")
                elif len(values) == 1 and not groups and values[0] in (0.0, 1.0):
                    b = values[0] == 1.0
                else:
                    raise _Skip("BOOLEAN needs one value true/false (or 1/0)")
                p = Parameter(kind="boolean", values=b, **common)
            elif cat in ("VALUE", "DEPENDENT_VALUE", "DEPEDNDENT_VALUE"):
                extra_cat: dict[str, Any] = {} if cat == "VALUE" else {"category": cat}
                if texts and not values and len(texts) == 1:
                    p = Parameter(kind="enum", values=texts[0], **common, **extra_cat)
                elif len(values) == 1 and not groups and not texts:
                    p = Parameter(kind="scalar", values=values[0], **common, **extra_cat)
                else:
                    raise _Skip(f"{cat} with {len(values)} numbers and {len(texts)} texts")
            elif cat in ("VAL_BLK", "VALUE_ARRAY"):
                if texts:
                    raise _Skip(f"{cat} of texts is not supported by the dataset model")
                if not values:
                    raise _Skip("empty value block")
                if groups and not all(isinstance(r, list) for r in values):
                    raise _Skip("value block mixing groups and single values")
                if groups and any(isinstance(x, list) for r in values for x in r):
                    raise _Skip("value block of more than 2 dimensions")
                p = Parameter(kind="array", values=values, **common, **_category(cat, "VAL_BLK"))
            elif cat == "COM_AXIS":
                if groups or texts or not values:
                    raise _Skip("shared axis without plain breakpoints")
                p = Parameter(kind="axis", values=values, **common)
            elif cat in ("CURVE", "CURVE_AXIS"):
                if len(axes) != 1:
                    raise _Skip(f"{cat} with {len(axes)} axes")
                x, ux, xt, xref = axis_points(axes[0], name)
                if groups or texts:
                    raise _Skip("curve values in groups or texts")
                p = Parameter(
                    kind="curve",
                    x=x,
                    values=values,
                    unit_x=ux,
                    x_axis=xt,
                    x_ref=xref,
                    **common,
                    **_category(cat, "CURVE"),
                )
            elif cat == "MAP":
                if len(axes) != 2:
                    raise _Skip(f"MAP with {len(axes)} axes")
                x, ux, xt, xref = axis_points(axes[0], name)
                y, uy, yt, yref = axis_points(axes[1], name)
                if not groups or not all(isinstance(r, list) for r in values) or texts:
                    raise _Skip("MAP values are not one group per y breakpoint")
                p = Parameter(
                    kind="map",
                    x=x,
                    y=y,
                    values=values,
                    unit_x=ux,
                    unit_y=uy,
                    x_axis=xt,
                    y_axis=yt,
                    x_ref=xref,
                    y_ref=yref,
                    **common,
                )
            elif cat == "RES_AXIS":
                raise _Skip("RES_AXIS (rescale axis: pairs of input value and index) cannot be represented")
            elif cat == "CUBOID":
                raise _Skip("CUBOID (3-D table) is not supported by the dataset model")
            elif cat == "BLOB":
                raise _Skip("BLOB (binary data) is not supported by the dataset model")
            elif cat == "STRUCTURE":
                raise _Skip("STRUCTURE with values of its own is not supported (its members are imported)")
            else:
                raise _Skip(f"unknown category {cat!r}")
        except _Skip as exc:
            skipped.append(SkippedItem(name=name, reason=str(exc)))
            continue
        except (ValueError, TypeError) as exc:
            skipped.append(SkippedItem(name=name, reason=f"unreadable values: {exc}"))
            continue
        if name in meta:
            upd = {k: v for k, v in meta[name].items() if k in META_FIELDS}
            if "verbal" in upd:
                upd["verbal"] = [VerbalEntry.model_validate(e) for e in upd["verbal"] or []]
            p = Parameter.model_validate({**p.model_dump(), **upd})
        if name in params:
            skipped.append(SkippedItem(name=name, reason="duplicate instance; first one kept"))
            continue
        if c.find("SW-CS-FLAGS") is not None:
            notes.append(SkippedItem(name=name, reason="SW-CS-FLAGS not imported"))
        if inst.find("SW-MODEL-LINK") is not None or c.find("SW-MODEL-LINK") is not None:
            notes.append(SkippedItem(name=name, reason="SW-MODEL-LINK not imported"))
        params[name] = p
    header = h if isinstance(h := extra.get("header"), str) else ""
    fuzzy_params = {n: params.pop(n) for n in list(params) if n in RESERVED_NAMES}
    fuzzy, problems = parameters_to_fuzzy(fuzzy_params, base.fuzzy if base is not None else None)
    for msg in problems:
        for n in sorted(fuzzy_params):
            skipped.append(SkippedItem(name=n, reason=msg))
    return ParsedFile(
        parameters=params,
        fuzzy=fuzzy,
        skipped=skipped,
        notes=notes,
        carried=ALL_FIELDS if ours else BASIC,
        format="cdfx",
        functions={g: f for g, f in functions.items() if f.version or f.description},
        header=header,
        origin=origin,
    )
