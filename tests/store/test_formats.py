"""Export and import: DCM checked by the independent dcmReader, CDFX against the ASAM DTD, CSV, JSON,
C header compiled by gcc, the third-party samples, and lossless round trips."""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess

import numpy as np
import pytest
from lxml import etree
from store_fixtures import ASAM_DTD, assert_valid_cdfx, peak_offset_map, reference_file

from calib_store.errors import NoChange
from calib_store.formats.common import transliterate
from calib_store.formats.fuzzy_params import fuzzy_to_parameters
from calib_store.store import (
    ImportFailed,
    ValidationFailed,
    create_calibration,
    create_version,
    export_version,
    get_version,
    import_file,
    list_versions,
    release_version,
)

LONG_X = [float(k) for k in range(13)]


@pytest.fixture
def rich(store):
    """``cal`` v2: adds a 13-point curve (wrapped lines), odd floats and a unit with a quote-free degree sign."""
    create_version(
        store,
        "cal",
        base_version=1,
        author="bob",
        message="long curve\nsecond line",
        changes={
            "TST_LongCurve_degC": {
                "kind": "curve",
                "x": LONG_X,
                "values": [0.1 * k + 1e-7 for k in range(13)],
                "unit": "°C",
                "unit_x": "s",
                "group": "Test",
                "description": "wraps over lines",
                "min": -1.0,
                "max": 10.0,
                "x_label": "time",
            },
            "VEH_Mass0_kg": {"values": 6800.123456789012},
            "TST_Tiny": {"kind": "scalar", "values": 1.2345678901234567e-12, "group": "Test"},
        },
    )
    release_version(store, "cal", 2, author="carol")
    return store


def _all_params(ds):
    out = dict(ds.parameters)
    for p in fuzzy_to_parameters(ds.fuzzy):
        out[p.name] = p
    return out


def test_dcm_values_exact_with_independent_parser(rich, tmp_path):
    dcm_reader = pytest.importorskip("dcmReader.dcm_reader")
    content, media, filename = export_version(rich, "cal", 2, "dcm")
    assert filename == "cal_v2.dcm" and media.startswith("text/plain")
    path = tmp_path / filename
    path.write_bytes(content)
    r = dcm_reader.DcmReader()
    r.read(str(path))
    ds = get_version(rich, "cal", 2)[1]
    expected = _all_params(ds)
    got = {}
    for p in r.get_parameters():
        got[p.name] = ("scalar", p.value, None, None, p.unit, p.function, p.description)
    for p in r.get_block_parameters():
        vals = p.values[0] if p.y_dimension == 1 and not isinstance(expected[p.name].values[0], list) else p.values
        got[p.name] = ("array", vals, None, None, p.unit, p.function, p.description)
    for p in r.get_characteristic_lines():
        got[p.name] = (
            "curve",
            list(p.values.values()),
            list(p.values.keys()),
            None,
            p.unit_values,
            p.function,
            p.description,
        )
    for p in r.get_characteristic_maps():
        ys = list(p.values.keys())
        xs = list(p.values[ys[0]].keys())
        got[p.name] = (
            "map",
            [list(row.values()) for row in p.values.values()],
            xs,
            ys,
            p.unit_values,
            p.function,
            p.description,
        )
    assert set(got) == set(expected)
    for name, p in expected.items():
        kind, values, x, y, unit, function, desc = got[name]
        assert kind == p.kind, name
        assert values == p.values, name  # exact equality of every double
        assert x == p.x and y == p.y, name
        # the default DCM is ASCII: texts are transliterated (°C -> degC), see test_dcm_encodings.py
        assert (unit or "") == transliterate(p.unit, "ascii") and (function or "") == p.group, name
        assert (desc or "") == transliterate(p.description, "ascii"), name
        if p.kind in ("curve", "map"):
            unit_x = next(
                q for q in [*r.get_characteristic_lines(), *r.get_characteristic_maps()] if q.name == name
            ).unit_x
            assert (unit_x or "") == transliterate(p.unit_x, "ascii")
    assert {f.name for f in r.get_functions()} == {p.group for p in expected.values() if p.group}
    text = content.decode()
    assert "ST/X          0.0 1.0 2.0 3.0 4.0 5.0\n  ST/X          6.0" in text  # wrapped axis
    assert "* version: 2 (released)" in text


def test_dcm_round_trip_is_identical(rich):
    before_info, before = get_version(rich, "cal", 2)
    content, _, _ = export_version(rich, "cal", 2, "dcm", encoding="utf-8")  # ASCII would transliterate °C
    # identical content: the import is refused as a no-op (its dataset hashes to v2's), with the report
    with pytest.raises(NoChange) as refused:
        import_file(rich, "cal", "cal_v2.dcm", content, author="eve", message="round trip", base_version=2)
    report = refused.value.report
    assert get_version(rich, "cal")[0].content_hash == before_info.content_hash
    assert report.format == "dcm" and report.skipped == [] and report.added == []
    assert report.fuzzy_imported and set(report.imported) == set(before.parameters)


def test_dcm_import_onto_changed_base_keeps_limits(rich):
    """DCM carries values, axes, units, text and group; limits and labels stay those of the base."""
    content, _, _ = export_version(rich, "cal", 1, "dcm")
    info, report = import_file(rich, "cal", "old.dcm", content, author="eve")
    assert info.parent == 2
    ds = get_version(rich, "cal", info.number)[1]
    v1 = get_version(rich, "cal", 1)[1]
    assert ds.parameters["VEH_Mass0_kg"] == v1.parameters["VEH_Mass0_kg"]
    assert "TST_LongCurve_degC" in ds.parameters  # nothing is removed by an import
    assert ds.parameters["TST_LongCurve_degC"].min == -1.0


def _dtd():
    return etree.DTD(str(reference_file(ASAM_DTD)))


def _cdfx_with_history(rich) -> tuple[bytes, str, str]:
    create_version(
        rich, "cal", base_version=2, author="dave", message="tweak", changes={"VEH_Mass0_kg": {"values": 7000.0}}
    )
    return export_version(rich, "cal", 3, "cdfx")


def test_cdfx_with_history(rich):
    content, media, filename = _cdfx_with_history(rich)
    assert filename == "cal_v3.cdfx" and media == "application/xml"
    doc = etree.fromstring(content, etree.XMLParser(load_dtd=False, no_network=True))
    # version chain history on the tree, per-parameter history on the instance
    entries = doc.findall(".//SW-CS-COLLECTION/SW-CS-HISTORY/CS-ENTRY")
    assert [(e.findtext("CSDI"), e.findtext("CSUS"), e.findtext("STATE")) for e in entries] == [
        ("v1", "alice", "changed"),
        ("v2", "bob", "completed"),
        ("v3", "dave", "changed"),
    ]
    assert entries[1].findtext("REMARK/P") == "long curve\nsecond line"
    inst = next(i for i in doc.iter("SW-INSTANCE") if i.findtext("SHORT-NAME") == "VEH_Mass0_kg")
    assert [e.findtext("CSDI") for e in inst.iter("CS-ENTRY")] == ["v1", "v2", "v3"]
    assert inst.findtext("CATEGORY") == "VALUE"
    assert inst.findtext(".//SW-VALUES-PHYS/V") == "7000.0"
    m = next(i for i in doc.iter("SW-INSTANCE") if i.findtext("SHORT-NAME") == "EST_GradeComp_sin")
    assert m.findtext("CATEGORY") == "MAP"
    assert [len(vg) for vg in m.find(".//SW-VALUE-CONT/SW-VALUES-PHYS")] == [3, 3, 3, 3]
    assert [a.findtext("UNIT-DISPLAY-NAME") for a in m.iter("SW-AXIS-CONT")] == ["kg", "m/s^2"]


def test_cdfx_with_history_is_valid_against_the_asam_dtd(rich):
    assert_valid_cdfx(_cdfx_with_history(rich)[0])  # skips when the third-party DTD (../shared) is absent


def test_invalid_cdfx_is_detected_by_the_dtd(rich):
    """The DTD check is not vacuous: an element out of order makes it fail."""
    content, _, _ = export_version(rich, "cal", 2, "cdfx")
    doc = etree.fromstring(content)
    inst = doc.find(".//SW-INSTANCE")
    inst.insert(0, etree.Element("CATEGORY"))
    assert not _dtd().validate(doc)


def test_cdfx_round_trip_identical_even_without_base(rich):
    before = get_version(rich, "cal", 2)[1]
    content, _, _ = export_version(rich, "cal", 2, "cdfx")
    with pytest.raises(NoChange) as refused:  # identical content: a no-op, refused with the report
        import_file(rich, "cal", "x.cdfx", content, author="eve", base_version=2)
    report = refused.value.report
    assert report.skipped == [] and report.fuzzy_imported
    # into a calibration that has none of these parameters: everything (limits, labels, derived) comes back
    seed = before.model_copy(
        update={"parameters": {"X_Only": before.parameters["VEH_Mass0_kg"].model_copy(update={"name": "X_Only"})}}
    )
    create_calibration(rich, "other", author="eve", dataset=seed)
    info, report = import_file(rich, "other", "x.cdfx", content, author="eve")
    got = get_version(rich, "other", info.number)[1]
    assert {k: v for k, v in got.parameters.items() if k != "X_Only"} == before.parameters
    assert got.fuzzy == before.fuzzy
    assert sorted(report.added) == sorted(before.parameters)


def test_json_lossless(rich):
    info2, before = get_version(rich, "cal", 2)
    content, media, _ = export_version(rich, "cal", 2, "json")
    doc = json.loads(content)
    assert media == "application/json" and doc["version"]["content_hash"] == info2.content_hash
    assert [h["number"] for h in doc["history"]] == [1, 2] and doc["version"]["released"] is True
    assert doc["history"][1]["changed"] == ["TST_LongCurve_degC", "TST_Tiny", "VEH_Mass0_kg"]
    with pytest.raises(NoChange):  # the file's dataset hashes to v2's: nothing to write
        import_file(rich, "cal", "cal_v2.json", content, author="eve", base_version=2)


def test_csv_long_form_one_row_per_cell(rich):
    content, media, _ = export_version(rich, "cal", 2, "csv")
    assert media.startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(content.decode("utf-8-sig"))))
    ds = get_version(rich, "cal", 2)[1]
    expected = _all_params(ds)
    ncells = sum(int(np.size(p.values)) for p in expected.values())
    assert len(rows) == ncells
    for name, p in expected.items():
        mine = [r for r in rows if r["parameter"] == name]
        assert {r["kind"] for r in mine} == {p.kind} and {r["unit"] for r in mine} == {p.unit}
        if p.kind == "scalar":
            assert float(mine[0]["value"]) == p.values
        elif p.kind == "map":
            for r in mine:
                iy, ix = int(r["iy"]), int(r["ix"])
                assert float(r["value"]) == p.values[iy][ix]
                assert (float(r["x"]), float(r["y"])) == (p.x[ix], p.y[iy])
        elif p.kind == "curve":
            for r in mine:
                ix = int(r["ix"])
                assert (float(r["x"]), float(r["value"])) == (p.x[ix], p.values[ix])
        else:
            for r in mine:
                v = p.values[int(r["iy"])][int(r["ix"])] if r["iy"] else p.values[int(r["ix"])]
                assert float(r["value"]) == v


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_header_compiles_and_holds_the_values(rich, tmp_path):
    content, _, filename = export_version(rich, "cal", 2, "h")
    (tmp_path / filename).write_bytes(content)
    ds = get_version(rich, "cal", 2)[1]
    src = f"""
#include <stdio.h>
#include "{filename}"
#include "{filename}"  /* include guard */
int main(void) {{
  for (int i = 0; i < SHFT_Up12_kmh_NX; i++) printf("%.9g %.9g\\n", SHFT_Up12_kmh_X[i], SHFT_Up12_kmh[i]);
  for (int j = 0; j < EST_GradeComp_sin_NY; j++)
    for (int i = 0; i < EST_GradeComp_sin_NX; i++) printf("%.9g\\n", EST_GradeComp_sin[j][i]);
  printf("%.9g %d %d\\n", VEH_Mass0_kg, FZY_Rules_NY, FZY_Rules_NX);
  printf("%.9g\\n", FZY_OffsetMap[2][3]);
  return 0;
}}
"""
    (tmp_path / "main.c").write_text(src)
    subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Werror", "-o", str(tmp_path / "main"), str(tmp_path / "main.c")],
        check=True,
        cwd=tmp_path,
    )
    out = subprocess.run([str(tmp_path / "main")], check=True, capture_output=True, text=True).stdout.split()
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    nums = [f32(float(t)) for t in out]  # %.9g identifies a float32 uniquely
    up = ds.parameters["SHFT_Up12_kmh"]
    exp = [f32(v) for pair in zip(up.x, up.values, strict=True) for v in pair]
    exp += [f32(v) for row in ds.parameters["EST_GradeComp_sin"].values for v in row]
    exp += [f32(ds.parameters["VEH_Mass0_kg"].values), 3, 3, f32(ds.parameters["FZY_OffsetMap"].values[2][3])]
    assert nums == exp


def p_text(ds):
    p = ds.parameters["textParameter"]
    return p.kind, p.values


def test_sample_dcm_imports_every_fitting_block(store):
    content = reference_file("samples/Sample.dcm").read_bytes()
    info, report = import_file(store, "cal", "Sample.dcm", content, author="eve", message="sample")
    ds = get_version(store, "cal", info.number)[1]
    assert set(report.added) == {
        "valueParameter",
        "blockParameter1D",
        "blockParameter2D",
        "characteristicLine",
        "fixedCharacteristicLine",
        "groupCharacteristicLine",
        "characteristicMap",
        "fixedCharacteristicMap",
        "groupCharacteristicMap",
        "distrib",
        "textParameter",
    }
    # (issue 15: text values, variants and the shared axis are now kept; see test_dcm_blocks.py)
    assert report.skipped == []
    assert p_text(ds) == ("enum", "ParameterA")
    assert ds.parameters["valueParameter"].variants == {"VariantA": 27.5}
    p = ds.parameters
    assert (p["valueParameter"].values, p["valueParameter"].unit, p["valueParameter"].group) == (
        25.0,
        "°C",
        "ParameterFunction",
    )
    assert p["blockParameter2D"].values == [[0.75, -0.25, 0.5, 1.5], [10.75, -10.25, 10.5, 11.5]]
    assert p["characteristicLine"].x == [float(k) for k in range(8)]
    assert p["characteristicLine"].values == [0.0, 80.0, 120.0, 180.0, 220.0, 260.0, 300.0, 340.0]
    assert p["fixedCharacteristicMap"].values == [[0.0, 0.4, 0.8, 1.0, 1.4, 1.8], [1.0, 2.0, 3.0, 2.0, 3.0, 4.0]]
    assert p["groupCharacteristicMap"].y == [1.0, 2.0, 3.0]
    assert p["groupCharacteristicMap"].values[2] == [3.0, 6.0, 9.0, 7.0, 8.0, 9.0]
    assert (p["characteristicMap"].unit_x, p["characteristicMap"].unit_y, p["characteristicMap"].unit) == (
        "°C",
        "m/s",
        "bar",
    )
    assert p["distrib"].kind == "axis" and p["distrib"].values == [1.0, 2.0, 3.0] and p["distrib"].unit == "mm"
    # the base parameters are still there
    assert get_version(store, "cal", 1)[1].parameters.items() <= ds.parameters.items()


def test_sample_cdfx_imports_every_fitting_instance(store):
    content = reference_file("samples/CDF20demo.cdfx").read_bytes()
    info, report = import_file(store, "cal", "CDF20demo.cdfx", content, author="eve")
    ds = get_version(store, "cal", info.number)[1]
    p = ds.parameters
    assert p["CDF20.scalar.FW_wU16"].values == 0.4150517288735618
    assert p["CDF20.MATRIX_DIM.N341_wS8"].values[3] == [1.0010071108127079, 1.0986663411358988, 1.1963255714590899]
    assert p["CDF20.curve.FKL_xFIX_wU8"].x == [-49.0, -48.0, -47.0, -46.0, -45.0, -44.0]
    assert p["CDF20.curve.FKL_xFIX_wU8"].unit_x == "°C"  # Latin-1 file decoded
    # COM_AXIS resolved
    assert p["CDF20.curve.GKL_xCOM_wU16"].x == [2.0, 5.0, 6.0, 14.0, 16.0]
    assert p["CDF20.axis.X_AXIS_xU16"].values == [2.0, 5.0, 6.0, 14.0, 16.0]
    skipped = {s.name: s.reason for s in report.skipped}
    # (issue 15: BOOLEAN, ASCII and DEPENDENT_VALUE are now imported; see test_cdfx_categories.py)
    assert p["CDF20.BOOLEAN.FW_wU8"].values is True
    assert p["CDF20.ASCII.N42_wU8"].kind == "text"
    assert p["CDF20.Dependent.Ref_1.FW_wU16"].category == "DEPEDNDENT_VALUE"
    assert set(skipped) == {
        "CDF20.map.KF_xCURu16u8_yCURu16u8_wU8",
        "CDF20.curve.KL_xRESs8_wS16",
        "CDF20.axis.X_RE_AXIS_xS8",
    }
    assert "CURVE_AXIS" in skipped["CDF20.map.KF_xCURu16u8_yCURu16u8_wU8"]
    # every instance of the file is either imported or reported
    doc = etree.parse(str(reference_file("samples/CDF20demo.cdfx")))
    names = {i.findtext("SHORT-NAME") for i in doc.iter("SW-INSTANCE")}
    assert names == set(report.imported) | set(skipped)


def test_sample_files_reexport_valid(store):
    cdfx, dcm = (reference_file(f"samples/{n}").read_bytes() for n in ("CDF20demo.cdfx", "Sample.dcm"))
    import_file(store, "cal", "CDF20demo.cdfx", cdfx, author="e")
    info, _ = import_file(store, "cal", "Sample.dcm", dcm, author="e")
    content, _, _ = export_version(store, "cal", info.number, "cdfx")
    before = get_version(store, "cal", info.number)[1]
    with pytest.raises(NoChange):  # the re-import equals the head
        import_file(store, "cal", "again.cdfx", content, author="e")
    dcm, _, _ = export_version(store, "cal", info.number, "dcm", encoding="utf-8")
    with pytest.raises(NoChange):
        import_file(store, "cal", "again.dcm", dcm, author="e")
    assert get_version(store, "cal")[1] == before
    assert_valid_cdfx(content)


def test_fuzzy_system_travels_through_dcm(store, dataset):
    fz = dataset.fuzzy.model_copy(deep=True)
    fz.rules[2][2] = "B"
    fz.offset.sets[4].b = 9.0
    create_version(store, "cal", base_version=1, author="b", message="fz", fuzzy=fz, derive=peak_offset_map)
    content, _, _ = export_version(store, "cal", 2, "dcm")
    # import the v2 file onto v1-content: the fuzzy system (names, rules, sets) comes back
    create_calibration(store, "c2", author="b", from_calibration="cal", from_version=1)
    info, report = import_file(store, "c2", "f.dcm", content, author="b", derive=peak_offset_map)
    got = get_version(store, "c2", info.number)[1]
    assert report.fuzzy_imported and got.fuzzy == fz
    assert got.parameters["FZY_OffsetMap"] == get_version(store, "cal", 2)[1].parameters["FZY_OffsetMap"]
    assert any(n.name == "FZY_OffsetMap" and "recomputed" in n.reason for n in report.notes)


def test_import_errors_leave_store_unchanged(store):
    before = list_versions(store, "cal")
    with pytest.raises(ImportFailed, match="cannot tell the format"):
        import_file(store, "cal", "x.bin", b"\x00\x01garbage", author="e")
    with pytest.raises(ImportFailed, match="DCM"):
        import_file(store, "cal", "x.dcm", b"FESTWERT a\nWERT 1\nEND\n", author="e")
    with pytest.raises(ImportFailed, match="XML"):
        import_file(store, "cal", "x.cdfx", b"<MSRSW><SW-SYSTEMS>", author="e")
    with pytest.raises(ImportFailed, match="JSON"):
        import_file(store, "cal", "x.json", b"{not json", author="e")
    # parsable but implausible: 422-style problems naming the cell
    bad = (
        b"KONSERVIERUNG_FORMAT 2.0\nKENNLINIE SHFT_Dn21_kmh 6\n  ST/X 0 20 40 60 80 100\n  WERT 6 8 30 15 18 21\nEND\n"
    )
    with pytest.raises(ValidationFailed) as exc:
        import_file(store, "cal", "bad.dcm", bad, author="e")
    assert [(p.parameter, p.cell) for p in exc.value.problems] == [("SHFT_Dn21_kmh", [2])]
    assert list_versions(store, "cal") == before


def test_malformed_block_is_skipped_with_reason(store):
    content = (
        b"KONSERVIERUNG_FORMAT 2.0\nKENNLINIE K 3\n  ST/X 1 2 3\n  WERT 1 2\nEND\n"
        b"FESTWERT ok\n  WERT 1.5\nEND\nKENNFELD M 2 1\n  ST/X 1 2\n  ST/Y 0\n  WERT abc def\nEND\n"
        b"MYSTERY thing\n  WERT 1\nEND\n"
    )
    _, report = import_file(store, "cal", "m.dcm", content, author="e")
    assert report.imported == ["ok"]
    reasons = {s.name: s.reason for s in report.skipped}
    assert "3 breakpoints and 2 values" in reasons["K"] and "cannot read WERT" in reasons["M"]
    assert "unknown DCM block type MYSTERY" in reasons["thing"]
