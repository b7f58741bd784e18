"""CDFX (ASAM CDF 2.0, XML) writer and reader, valid against ``cdf_v2.0.0.sl.dtd``.

Writer
------
``MSRSW`` → ``SW-SYSTEMS/SW-SYSTEM`` → ``SW-INSTANCE-SPEC/SW-INSTANCE-TREE`` holding

- ``SW-CS-COLLECTIONS``: one ``FEATURE`` collection per function group, and one ``COLLECTION`` for the
  calibration whose ``SW-CS-HISTORY`` has one ``CS-ENTRY`` per version of the chain leading to the exported
  version (``STATE`` changed / completed for released, ``DATE``, ``CSUS`` author, ``CSDI`` version,
  ``REMARK`` message);
- one ``SW-INSTANCE`` per parameter: ``VALUE`` (scalar), ``VAL_BLK`` (array; 2-D as one ``VG`` per row),
  ``CURVE`` and ``MAP`` (one ``VG`` per y breakpoint) with ``STD_AXIS`` axes; units in
  ``UNIT-DISPLAY-NAME``, function group in ``SW-FEATURE-REF``, and the parameter's own ``SW-CS-HISTORY``
  (the versions that changed it);
- the fuzzy system as the ``FZY_*`` instances of :mod:`calib_store.formats.fuzzy_params`;
- ``SDGS/SDG GID="ShiftCal"``: what CDF has no element for (hard limits, axis labels, derived flag), one
  ``SD`` of JSON per parameter, so a ShiftCal CDFX round trip is lossless.

Reader
------
``VALUE``, ``VAL_BLK``/``VALUE_ARRAY``, ``CURVE``, ``MAP`` and ``COM_AXIS`` (stored as an array; curves and
maps referring to it get its breakpoints) are read, in the plain and in the ``SW-INSTANCE-PROPS-VARIANTS``
form.  Text and boolean values, ``CURVE_AXIS``/``RES_AXIS`` axes, dependent values, structures and unknown
categories are skipped with the reason.  External entities and DTDs are never loaded.
"""

from __future__ import annotations

import contextlib
import json

from lxml import etree

from calib_store.formats.common import ExportContext, ParsedFile, SkippedItem, fmt_float
from calib_store.formats.fuzzy_params import RESERVED_NAMES, fuzzy_to_parameters, parameters_to_fuzzy
from calib_store.model import Dataset, Parameter

DOCTYPE = (
    '<!DOCTYPE MSRSW PUBLIC "-//ASAM//DTD CALIBRATION DATA FORMAT:V2.0.0:LAI:IAI:XML:CDF200.XSD//EN" '
    '"cdf_v2.0.0.sl.dtd">'
)
SDG_GID = "ShiftCal"
META_FIELDS = ("min", "max", "x_label", "y_label", "derived")
BASIC = frozenset({"kind", "values", "x", "y", "unit", "unit_x", "unit_y", "description", "group"})
ALL_FIELDS = frozenset(Parameter.model_fields) - {"name"}


def _el(parent, tag: str, text: str | None = None, **attrs):
    e = etree.SubElement(parent, tag, **attrs)
    if text is not None:
        e.text = text
    return e


def _values(parent, values) -> None:
    for v in values:
        _el(parent, "V", fmt_float(v))


def _history(parent, items) -> None:
    if not items:
        return
    hist = _el(parent, "SW-CS-HISTORY")
    for h in items:
        e = _el(hist, "CS-ENTRY")
        _el(e, "STATE", "completed" if h.released else "changed")
        _el(e, "DATE", h.created_at.isoformat() if h.created_at else "")
        _el(e, "CSUS", h.author)
        _el(e, "CSPR", "ShiftCal")
        _el(e, "CSDI", f"v{h.number}")
        if h.message:
            _el(_el(e, "REMARK"), "P", h.message)


def _instance(tree, p: Parameter, history) -> None:
    inst = _el(tree, "SW-INSTANCE")
    _el(inst, "SHORT-NAME", p.name)
    if p.description:
        _el(inst, "LONG-NAME", p.description)
    v = p.values
    two_d = isinstance(v, list) and bool(v) and isinstance(v[0], list)
    cat = {"scalar": "VALUE", "array": "VAL_BLK", "curve": "CURVE", "map": "MAP"}[p.kind]
    _el(inst, "CATEGORY", cat)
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
    elif two_d:
        for row in v:  # type: ignore[union-attr]
            _values(_el(phys, "VG"), row)
    else:
        _values(phys, v)  # type: ignore[arg-type]
    if p.kind in ("curve", "map"):
        axes = _el(var, "SW-AXIS-CONTS")
        for axis, unit in (("x", p.unit_x), ("y", p.unit_y)):
            pts = getattr(p, axis)
            if pts is None:
                continue
            ac = _el(axes, "SW-AXIS-CONT")
            _el(ac, "CATEGORY", "STD_AXIS")
            _el(ac, "UNIT-DISPLAY-NAME", unit)
            _values(_el(ac, "SW-ARRAYSIZE"), [len(pts)])
            _values(_el(ac, "SW-VALUES-PHYS"), pts)
    _history(var, history)


def _fix_ints(root) -> None:
    # SW-ARRAYSIZE holds integers
    for size in root.iter("SW-ARRAYSIZE"):
        for v in size:
            v.text = str(int(float(v.text)))


def write_cdfx(ds: Dataset, ctx: ExportContext) -> bytes:
    """The dataset as a CDF 2.0 file (UTF-8, with DOCTYPE), including the version chain's history."""
    root = etree.Element("MSRSW")
    _el(root, "SHORT-NAME", ctx.calibration)
    _el(root, "CATEGORY", "CDF20")
    system = _el(_el(root, "SW-SYSTEMS"), "SW-SYSTEM")
    _el(system, "SHORT-NAME", "ShiftCal")
    _el(system, "LONG-NAME", "ShiftCal shift-strategy calibration")
    tree = _el(_el(system, "SW-INSTANCE-SPEC"), "SW-INSTANCE-TREE")
    _el(tree, "SHORT-NAME", f"{ctx.calibration}_v{ctx.version}")
    if ctx.description:
        _el(tree, "LONG-NAME", ctx.description)
    _el(tree, "CATEGORY", "NO_VCD")
    params = list(ds.parameters.values())
    if ds.fuzzy is not None:
        params += fuzzy_to_parameters(ds.fuzzy)
    groups = sorted({p.group for p in params if p.group})
    cols = _el(tree, "SW-CS-COLLECTIONS")
    for g in groups:
        c = _el(cols, "SW-CS-COLLECTION")
        _el(c, "CATEGORY", "FEATURE")
        _el(c, "SW-FEATURE-REF", g)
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
        _el(sdg, "SD", json.dumps(meta, allow_nan=False), GID=f"param:{p.name}")
    if ds.fuzzy is not None:
        _el(sdg, "SD", json.dumps({"defuzzify": ds.fuzzy.defuzzify}), GID="fuzzy")
    _fix_ints(root)
    body = etree.tostring(root, pretty_print=True, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + DOCTYPE + "\n" + body).encode("utf-8")


# ---------------------------------------------------------------------------------------------- reader


def _txt(e, tag: str) -> str:
    c = e.find(tag)
    return (c.text or "").strip() if c is not None else ""


class _Skip(Exception):
    pass


def _phys(cont) -> tuple[list, bool, bool]:
    """(values, has_groups, has_text) of a SW-VALUES-PHYS-holding element."""
    phys = cont.find("SW-VALUES-PHYS") if cont is not None else None
    if phys is None:
        return [], False, False
    out: list = []
    groups = has_text = False
    for child in phys:
        if not isinstance(child.tag, str):
            continue
        if child.tag == "V":
            out.append(float(child.text))
        elif child.tag == "VT":
            has_text = True
        elif child.tag == "VG":
            groups = True
            row = []
            for v in child:
                if v.tag == "V":
                    row.append(float(v.text))
                elif v.tag in ("VT", "VG"):
                    has_text = has_text or v.tag == "VT"
                    if v.tag == "VG":
                        raise _Skip("nested value groups (3-D or structured values) are not supported")
            out.append(row)
    return out, groups, has_text


def read_cdfx(content: bytes, base: Dataset | None = None) -> ParsedFile:
    """Parse a CDF 2.0 file; what the dataset model cannot hold is reported in ``skipped``."""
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
    ours = False
    for sdg in root.iterfind("SDGS/SDG"):
        if sdg.get("GID") != SDG_GID:
            continue
        ours = True
        for sd in sdg.iterfind("SD"):
            gid = sd.get("GID", "")
            if gid.startswith("param:"):
                with contextlib.suppress(json.JSONDecodeError):
                    meta[gid[6:]] = json.loads(sd.text or "{}")
    skipped: list[SkippedItem] = []
    notes: list[SkippedItem] = []
    raw: list[tuple[str, object]] = []  # name → element
    for tree in root.iterfind("SW-SYSTEMS/SW-SYSTEM/SW-INSTANCE-SPEC/SW-INSTANCE-TREE"):
        for inst in tree.iterfind("SW-INSTANCE"):
            name = _txt(inst, "SHORT-NAME")
            if not name:
                skipped.append(
                    SkippedItem(name=_txt(inst, "SW-ARRAY-INDEX") or "?", reason="instance without SHORT-NAME")
                )
                continue
            raw.append((name, inst))
    by_name = dict(raw)
    if not ours:
        for tree in root.iterfind("SW-SYSTEMS/SW-SYSTEM/SW-INSTANCE-SPEC/SW-INSTANCE-TREE"):
            if tree.find("SW-CS-COLLECTIONS//SW-CS-HISTORY") is not None:
                notes.append(
                    SkippedItem(
                        name=_txt(tree, "SHORT-NAME") or "SW-INSTANCE-TREE",
                        reason="change history of the file (SW-CS-COLLECTIONS) not imported; "
                        "the store records the import as a new version",
                    )
                )

    def containers(inst):
        variants = inst.findall("SW-INSTANCE-PROPS-VARIANTS/SW-INSTANCE-PROPS-VARIANT")
        if variants:
            if len(variants) > 1 or variants[0].find("SW-VCD-CRITERION-VALUES") is not None:
                notes.append(
                    SkippedItem(
                        name=_txt(inst, "SHORT-NAME"),
                        reason=f"{len(variants)} variant(s): only the first one imported",
                    )
                )
            return variants[0]
        return inst

    def axis_points(ac, owner: str) -> tuple[list[float], str]:
        cat = _txt(ac, "CATEGORY") or ("COM_AXIS" if ac.find("SW-INSTANCE-REF") is not None else "STD_AXIS")
        unit = _txt(ac, "UNIT-DISPLAY-NAME")
        if cat in ("STD_AXIS", "FIX_AXIS"):
            pts, groups, text = _phys(ac)
            if groups or text:
                raise _Skip(f"{cat} axis with text or grouped breakpoints")
            return pts, unit
        if cat == "COM_AXIS":
            ref = _txt(ac, "SW-INSTANCE-REF")
            target = by_name.get(ref)
            if target is None:
                raise _Skip(f"shared axis {ref!r} is not in the file")
            tc = containers(target).find("SW-VALUE-CONT")
            pts, groups, text = _phys(tc)
            if groups or text:
                raise _Skip(f"shared axis {ref!r} has no plain breakpoints")
            notes.append(
                SkippedItem(
                    name=owner,
                    reason=f"shared axis {ref!r} (COM_AXIS) resolved into the parameter's own axis",
                )
            )
            return pts, unit or _txt(tc, "UNIT-DISPLAY-NAME")
        raise _Skip(f"{cat} axis (computed through another parameter) cannot be represented")

    params: dict[str, Parameter] = {}
    for name, inst in raw:
        cat = _txt(inst, "CATEGORY")
        try:
            if inst.find("SW-INSTANCE") is not None:
                raise _Skip("structured instance (nested SW-INSTANCE) is not supported")
            c = containers(inst)
            cont = c.find("SW-VALUE-CONT")
            values, groups, text = _phys(cont)
            unit = _txt(cont, "UNIT-DISPLAY-NAME") if cont is not None else ""
            common = {
                "name": name,
                "description": _txt(inst, "LONG-NAME"),
                "group": _txt(inst, "SW-FEATURE-REF"),
                "unit": unit,
            }
            axes = c.findall("SW-AXIS-CONTS/SW-AXIS-CONT")
            if cat in ("ASCII", "BOOLEAN", "TEXT") or (text and not values):
                raise _Skip(f"{cat or 'text'} value (text/boolean) is not supported by the dataset model")
            if cat == "VALUE":
                if len(values) != 1 or groups:
                    raise _Skip(f"VALUE with {len(values)} numbers")
                p = Parameter(kind="scalar", values=values[0], **common)
            elif cat in ("VAL_BLK", "VALUE_ARRAY"):
                if not values:
                    raise _Skip("empty value block")
                if groups and not all(isinstance(r, list) for r in values):
                    raise _Skip("value block mixing groups and single values")
                p = Parameter(kind="array", values=values, **common)
            elif cat == "COM_AXIS":
                if groups or not values:
                    raise _Skip("shared axis without plain breakpoints")
                p = Parameter(kind="array", values=values, **common)
                notes.append(
                    SkippedItem(name=name, reason="shared axis (COM_AXIS) imported as an array of its breakpoints")
                )
            elif cat in ("CURVE", "CURVE_AXIS"):
                if len(axes) != 1:
                    raise _Skip(f"{cat} with {len(axes)} axes")
                x, ux = axis_points(axes[0], name)
                if groups:
                    raise _Skip("curve values in groups")
                p = Parameter(kind="curve", x=x, values=values, unit_x=ux, **common)
                if cat == "CURVE_AXIS":
                    notes.append(
                        SkippedItem(name=name, reason="CURVE_AXIS (a curve used as an axis) imported as a plain curve")
                    )
            elif cat == "MAP":
                if len(axes) != 2:
                    raise _Skip(f"MAP with {len(axes)} axes")
                x, ux = axis_points(axes[0], name)
                y, uy = axis_points(axes[1], name)
                if not groups or not all(isinstance(r, list) for r in values):
                    raise _Skip("MAP values are not one group per y breakpoint")
                p = Parameter(kind="map", x=x, y=y, values=values, unit_x=ux, unit_y=uy, **common)
            elif cat == "RES_AXIS":
                raise _Skip("RES_AXIS (rescale axis) cannot be represented")
            elif cat in ("DEPENDENT_VALUE", "DEPEDNDENT_VALUE"):
                raise _Skip(f"{cat} (computed from other parameters by the ECU description) cannot be represented")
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
            p = Parameter.model_validate({**p.model_dump(), **upd})
        if name in params:
            skipped.append(SkippedItem(name=name, reason="duplicate instance; first one kept"))
            continue
        if inst.find(".//SW-CS-HISTORY") is not None and name not in meta:
            notes.append(SkippedItem(name=name, reason="change history (SW-CS-HISTORY) not imported"))
        params[name] = p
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
    )
