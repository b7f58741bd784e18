"""CDFX 2.0/2.1: every instance category, array-element names, shared axes, history and origin (issue 15).

The lossless round trip: import a CDF file, export it as CDFX, and an independent reader (``cdf_read``
below, plain lxml, not ShiftCal's parser) finds the same instances with the same categories, axis
categories and references, texts, numbers, names, features and history entries; the export validates
against the ASAM DTD.  What the dataset cannot hold (RES_AXIS, CURVE_AXIS axes of a table, CUBOID, BLOB,
the STRUCTURE container) is reported per instance.  Files: our own ``fixtures/every_category.cdfx`` and
the third-party ``CDF20demo.cdfx`` when ``../shared`` is there.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from lxml import etree
from store_fixtures import EVERY_CATEGORY_CDFX, assert_valid_cdfx, reference_file

from calib_store.errors import NoChange
from calib_store.store import export_version, get_version, import_file

OWN = EVERY_CATEGORY_CDFX
NOT_HELD = {"RES_AXIS", "CUBOID", "BLOB"}


def _t(e, path: str) -> str:
    return (e.findtext(path) or "").strip()


def _num(s: str) -> float:
    return float(s)


def _values(cont, category: str):
    """Numbers (rows for VG) and texts of a SW-VALUES-PHYS; booleans normalised to lower case."""
    phys = cont.find("SW-VALUES-PHYS") if cont is not None else None
    if phys is None:
        return [], []
    nums, texts = [], []
    for c in phys:
        if c.tag == "V":
            nums.append(_num(c.text))
        elif c.tag == "VT":
            texts.append((c.text or "").lower() if category == "BOOLEAN" else c.text or "")
        elif c.tag == "VG":
            nums.append([_num(v.text) for v in c if v.tag == "V"])
    return nums, texts


def cdf_read(content: bytes) -> dict:
    """An independent CDF reader: ``{"instances": {name: {...}}, "root": ..., "origin": ..., "features": ...}``."""
    root = etree.fromstring(content, etree.XMLParser(load_dtd=False, no_network=True, resolve_entities=False))
    out: dict = {"root": _t(root, "CATEGORY"), "instances": {}, "features": {}, "origin": {}}
    for tree in root.iter("SW-INSTANCE-TREE"):
        out["origin"] = {
            "symbolic": _t(tree, "SW-INSTANCE-TREE-ORIGIN/SYMBOLIC-FILE"),
            "data": _t(tree, "SW-INSTANCE-TREE-ORIGIN/DATA-FILE"),
        }
        for col in tree.iterfind("SW-CS-COLLECTIONS/SW-CS-COLLECTION"):
            if _t(col, "CATEGORY") == "FEATURE":
                out["features"][_t(col, "SW-FEATURE-REF")] = _t(col, "REVISION")

        def walk(inst, prefix=""):
            name = _t(inst, "SHORT-NAME")
            name = f"{prefix}.{name}" if prefix and name else name or f"{prefix}[{_t(inst, 'SW-ARRAY-INDEX')}]"
            for ch in inst.findall("SW-INSTANCE"):
                walk(ch, name)
            if inst.find("SW-INSTANCE") is not None:
                return
            cat = _t(inst, "CATEGORY")
            var = inst.find("SW-INSTANCE-PROPS-VARIANTS/SW-INSTANCE-PROPS-VARIANT")
            c = var if var is not None else inst
            nums, texts = _values(c.find("SW-VALUE-CONT"), cat)
            axes = []
            for ac in c.iterfind("SW-AXIS-CONTS/SW-AXIS-CONT"):
                acat = _t(ac, "CATEGORY") or ("COM_AXIS" if ac.find("SW-INSTANCE-REF") is not None else "STD_AXIS")
                pts = _values(ac, acat)[0] if acat in ("STD_AXIS", "FIX_AXIS") else None
                axes.append((acat, _t(ac, "SW-INSTANCE-REF") or None, pts))
            hist = [
                (_t(e, "STATE"), _t(e, "CSUS"), _t(e, "CSDI"), _t(e, "REMARK/P"))
                for e in c.iterfind("SW-CS-HISTORY/CS-ENTRY")
                if _t(e, "CSPR") != "ShiftCal"
            ]
            out["instances"][name] = {
                "category": cat,
                "long": _t(inst, "LONG-NAME"),
                "display": _t(inst, "DISPLAY-NAME"),
                "feature": _t(inst, "SW-FEATURE-REF"),
                "unit": _t(c, "SW-VALUE-CONT/UNIT-DISPLAY-NAME"),
                "values": nums,
                "texts": texts,
                "axes": axes,
                "history": hist,
            }

        for inst in tree.iterfind("SW-INSTANCE"):
            walk(inst)
    return out


def _round_trip(store, path: Path):
    content = path.read_bytes()
    info, report = import_file(store, "cal", path.name, content, author="eve")
    exported, _, _ = export_version(store, "cal", info.number, "cdfx")
    return info, report, cdf_read(content), cdf_read(exported), exported


def _assert_kept(original: dict, exported: dict, skipped: set[str]) -> None:
    for name, inst in original["instances"].items():
        if name in skipped:
            continue
        assert name in exported["instances"], name
        got = exported["instances"][name]
        for key in ("category", "long", "display", "feature", "values", "texts", "axes"):
            if key == "axes":  # a referenced axis needs no breakpoints of its own in the file
                assert [(c, r) for c, r, _ in got[key]] == [(c, r) for c, r, _ in inst[key]], name
                for (c, _, pts), (_, _, want) in zip(got[key], inst[key], strict=True):
                    if c != "COM_AXIS":
                        assert pts == want, name
            else:
                assert got[key] == inst[key], (name, key)
        if inst["unit"]:
            assert got["unit"] == inst["unit"], name
        assert got["history"][: len(inst["history"])] == inst["history"], name


def test_own_fixture_every_category(store):
    info, report, original, exported, content = _round_trip(store, OWN)
    skipped = {s.name: s.reason for s in report.skipped}
    assert set(skipped) == {"T.MapOnCurveAxis", "T.ResAxis", "T.Cuboid", "T.Blob"}
    assert "CURVE_AXIS" in skipped["T.MapOnCurveAxis"] and "RES_AXIS" in skipped["T.ResAxis"]
    assert any(n.name == "T.Struct" and "STRUCTURE" in n.reason for n in report.notes)
    _assert_kept(original, exported, set(skipped))
    assert exported["root"] == "CDF21"  # a CDF 2.1 file is written back as 2.1
    assert exported["origin"] == {"symbolic": "ecu_v7.a2l", "data": "ecu_v7.hex"}
    assert exported["features"]["Shift"] == "3.1.4" and exported["features"]["Axes"] == "1.0"
    ds = get_version(store, "cal", info.number)[1]
    p = ds.parameters
    assert p["T.ARRAY.ELEMENT[0]"].values == 5.0
    assert (p["T.Verbal"].kind, p["T.Bool"].kind, p["T.Ascii"].kind) == ("enum", "boolean", "text")
    assert p["T.Ascii"].values == "build 7 <rc>"
    assert (p["T.ComMap"].x_ref, p["T.ComMap"].y_ref, p["T.ComMap"].x) == (
        "T.PedalAxis",
        "T.MassAxis",
        [0.0, 50.0, 100.0],
    )
    assert p["T.FixCurve"].x_axis == "fix" and p["T.Dependent"].category == "DEPENDENT_VALUE"
    assert p["T.Value"].history[0].csus == "m.mustermann" and p["T.Value"].unit == "°C"
    assert (p["T.Struct.Gain"].values, p["T.Struct[1]"].values) == (0.5, 7.0)
    # and a second round trip changes nothing
    with pytest.raises(NoChange) as refused:  # refused as a no-op, with the report
        import_file(store, "cal", "again.cdfx", content, author="eve", base_version=info.number)
    assert get_version(store, "cal")[1] == ds and refused.value.report.changed == []


def test_own_fixture_export_is_valid_against_the_asam_dtd(store):
    content = _round_trip(store, OWN)[-1]
    assert_valid_cdfx(content)  # skips when the third-party DTD (../shared) is absent


def test_third_party_sample_round_trips(store):
    info, report, original, exported, content = _round_trip(store, reference_file("samples/CDF20demo.cdfx"))
    skipped = {s.name for s in report.skipped}
    assert skipped == {"CDF20.map.KF_xCURu16u8_yCURu16u8_wU8", "CDF20.curve.KL_xRESs8_wS16", "CDF20.axis.X_RE_AXIS_xS8"}
    _assert_kept(original, exported, skipped)
    assert exported["features"]["CDF20_Array"] == "1.10" and exported["features"]["CDF20_Axis"] == "9.99"
    ascii_hist = exported["instances"]["CDF20.ASCII.N42_wU8"]["history"]
    assert ascii_hist[0] == ("changed", "thwenzel", "CalDemo_V2d_01", "Comment for function")
    assert_valid_cdfx(content)


def test_edit_of_a_shared_axis_reaches_every_table_and_the_export(store):
    from calib_store.store import create_version

    info, _ = import_file(store, "cal", OWN.name, OWN.read_bytes(), author="eve")
    v = create_version(
        store, "cal", base_version=info.number, author="t", changes={"T.PedalAxis": {"values": [0.0, 40.0, 100.0]}}
    )
    ds = get_version(store, "cal", v.number)[1]
    assert ds.parameters["T.ComCurve"].x == [0.0, 40.0, 100.0] == ds.parameters["T.ComMap"].x
    got = cdf_read(export_version(store, "cal", v.number, "cdfx")[0])["instances"]
    assert got["T.PedalAxis"]["values"] == [0.0, 40.0, 100.0]
    assert got["T.ComCurve"]["axes"] == [("COM_AXIS", "T.PedalAxis", None)]
