"""Export injection (issue 12, item 3): hostile strings in every text field, for every export format.

Each format either carries the text exactly (JSON; CDFX except what XML 1.0 cannot hold), or escapes it
(DCM strings and comments on one line, quotes made single; C comments and string literals; CSV formula
cells prefixed with ``'``), and no hostile text can add, drop or change a block, a row or a declaration.
Every file is read back by an independent reader: dcmReader, lxml (with the ASAM DTD), ``json``, ``csv``
and gcc.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess

import pytest
from lxml import etree
from store_fixtures import REFERENCE

from calib_store.formats.cdfx import xml_text
from calib_store.formats.common import one_line, transliterate
from calib_store.formats.tabular import csv_text
from calib_store.store import (
    ValidationFailed,
    create_calibration,
    create_version,
    export_version,
    get_version,
    import_file,
)

HOSTILE = [
    'plain"quote"and\'single',
    "cr\r\nFESTWERT EVIL_CRLF\n  WERT 666\nEND\n",
    "lf\nEND\nFESTWERT EVIL_LF\nWERT 1\nEND",
    "END",
    "nul\x00byte",
    "ctl\x01\x07\x08\x0b\x0c\x1b[31m\x7f\x85end",
    "unicode\u2028line\u2029sep",
    '=HYPERLINK("http://evil.example","click")',
    "+1+1",
    "-2+3",
    "@SUM(A1:A9)",
    "\tTAB=1",
    "*/ #define EVIL_C 1 /*",
    "??/ trigraph \\ backslash",
    "KONSERVIERUNG_FORMAT 2.0",
    "* SSTX distrib",
    "</VT><V>1</V>]]>&amp;<!--",
    "1→2 Δa σ ° µ",
]
FIELDS = ("description", "group", "unit", "unit_x", "x_label", "display_name", "comment")


@pytest.fixture
def hostile(session, dataset):
    """A calibration whose every text field holds a hostile string (one curve per string)."""
    create_calibration(session, "hostile", author="a", description=HOSTILE[1], dataset=dataset)
    changes = {}
    for k, s in enumerate(HOSTILE):
        changes[f"HST_Curve{k}"] = {
            "kind": "curve",
            "x": [0.0, 1.0],
            "values": [k - 1.0, 2.0],
            **{f: s for f in FIELDS},
            "variants": {"VariantA": one_line(s)},
        }
    changes["HST_Text"] = {"kind": "text", "values": '=cmd|" /C calc"!A0 END', "description": HOSTILE[2]}
    changes["HST_Enum"] = {
        "kind": "enum",
        "values": '"quoted" -1',
        "verbal": [{"value": 0, "text": '"quoted" -1'}, {"value": 1, "text": "@other"}],
    }
    info = create_version(session, "hostile", base_version=1, author=HOSTILE[1], message=HOSTILE[2], changes=changes)
    assert info.number == 2
    return session


def _dcm_text(s: str) -> str:
    return transliterate(one_line(s).replace('"', "'"), "ascii")


def test_control_characters_in_text_values_are_refused(hostile):
    for bad in ("a\nb", "nul\x00", "esc\x1b", "\r"):
        with pytest.raises(ValidationFailed) as exc:
            create_version(
                hostile, "hostile", base_version=2, author="a", changes={"HST_Text": {"values": bad}}
            )
        assert exc.value.problems[0].parameter == "HST_Text"
        assert "control character" in exc.value.problems[0].message


def test_dcm_cannot_be_injected(hostile, tmp_path):
    dcm_reader = pytest.importorskip("dcmReader.dcm_reader")
    content, _, _ = export_version(hostile, "hostile", 2, "dcm")
    content.decode("ascii")  # ASCII by default
    path = tmp_path / "h.dcm"
    path.write_bytes(content)
    r = dcm_reader.DcmReader()
    r.read(str(path))
    ds = get_version(hostile, "hostile", 2)[1]
    lines = {p.name: p for p in r.get_characteristic_lines()}
    params = {p.name: p for p in r.get_parameters()}
    assert not any("EVIL" in n for n in [*lines, *params])
    assert set(lines) == {n for n, p in ds.parameters.items() if p.kind == "curve"}
    for k, s in enumerate(HOSTILE):
        got = lines[f"HST_Curve{k}"]
        assert list(got.values.values()) == [k - 1.0, 2.0]
        assert got.description == _dcm_text(s).strip(' "')
        assert got.unit_x == _dcm_text(s).strip(' "')
        assert got.x_mapping is None, s  # no comment can plant a shared-axis reference
    assert params["HST_Enum"].text == "'quoted' -1"
    # and ShiftCal reads back the same parameters, every text as the file wrote it, no block added
    info, report = import_file(hostile, "hostile", "h.dcm", content, author="r", base_version=2)
    assert report.skipped == [] and report.added == []
    back = get_version(hostile, "hostile", info.number)[1]
    assert set(back.parameters) == set(ds.parameters)
    for name, p in ds.parameters.items():
        q = back.parameters[name]
        assert (q.kind, q.values, q.x) == (p.kind, p.values, p.x), name
        if name.startswith("HST_Curve"):
            s = p.description
            assert q.description in (s, _dcm_text(s)), name  # the base's text, or the escaped one


def test_cdfx_cannot_be_injected(hostile):
    content, _, _ = export_version(hostile, "hostile", 2, "cdfx")
    doc = etree.fromstring(content, etree.XMLParser(load_dtd=False, no_network=True, resolve_entities=False))
    dtd = etree.DTD(str(REFERENCE / "cdf_v2.0.0.sl.dtd"))
    assert dtd.validate(doc), dtd.error_log.filter_from_errors()
    insts = {i.findtext("SHORT-NAME"): i for i in doc.iter("SW-INSTANCE")}
    ds = get_version(hostile, "hostile", 2)[1]
    assert set(ds.parameters) <= set(insts)
    for k, s in enumerate(HOSTILE):
        inst = insts[f"HST_Curve{k}"]
        assert inst.findtext("LONG-NAME") == xml_text(s)
        assert inst.findtext("DISPLAY-NAME") == xml_text(s)
        assert [v.text for v in inst.find(".//SW-VALUE-CONT/SW-VALUES-PHYS")] == [repr(k - 1.0), "2.0"]
    assert insts["HST_Text"].findtext(".//VT") == '=cmd|" /C calc"!A0 END'
    entries = doc.findall(".//SW-CS-COLLECTION/SW-CS-HISTORY/CS-ENTRY")
    assert [e.findtext("CSUS") for e in entries] == [xml_text("a"), xml_text(HOSTILE[1])]
    # round trip: every text that XML can hold comes back exactly
    info, report = import_file(hostile, "hostile", "h.cdfx", content, author="r", base_version=2)
    back = get_version(hostile, "hostile", info.number)[1]
    assert report.skipped == [] and set(back.parameters) == set(ds.parameters)
    for k, s in enumerate(HOSTILE):
        q = back.parameters[f"HST_Curve{k}"]
        assert q.description == xml_text(s).strip()  # CDF text is read without surrounding white space


def test_json_carries_every_text_exactly(hostile):
    content, _, _ = export_version(hostile, "hostile", 2, "json")
    doc = json.loads(content)
    ds = get_version(hostile, "hostile", 2)[1]
    assert (doc["version"]["author"], doc["version"]["message"]) == (HOSTILE[1], HOSTILE[2])
    assert doc["description"] == HOSTILE[1]
    for k, s in enumerate(HOSTILE):
        assert doc["dataset"]["parameters"][f"HST_Curve{k}"]["description"] == s
    info, _ = import_file(hostile, "hostile", "h.json", content, author="r", base_version=2)
    assert get_version(hostile, "hostile", info.number)[1] == ds


def test_csv_neutralises_formulas(hostile):
    content, _, _ = export_version(hostile, "hostile", 2, "csv")
    rows = list(csv.reader(io.StringIO(content.decode("utf-8-sig"), newline="")))
    header, body = rows[0], rows[1:]
    ds = get_version(hostile, "hostile", 2)[1]
    cells = sum(len(p.values) if isinstance(p.values, list) else 1 for p in ds.parameters.values() if p.kind != "map")
    cells += sum(len(r) for p in ds.parameters.values() if p.kind == "map" for r in p.values)
    assert len(body) >= cells and all(len(r) == len(header) for r in body)
    col = {c: header.index(c) for c in header}
    text_cols = ("parameter", "group", "unit", "x_unit", "description")
    for r in body:
        for c in text_cols:
            cell = r[col[c]]
            assert csv_text(cell) == cell, (c, cell)  # nothing a spreadsheet would take as a formula
            assert not cell.startswith(("=", "+", "@", "\t", "\r")) and not cell.startswith("-") or cell == "-"
    by_desc = [r for r in body if r[col["parameter"]] == "HST_Curve7"]
    assert by_desc[0][col["description"]] == "'" + HOSTILE[7] == csv_text(HOSTILE[7])
    text_row = next(r for r in body if r[col["parameter"]] == "HST_Text")
    assert text_row[col["value"]] == "'" + '=cmd|" /C calc"!A0 END'
    # numbers keep their sign: only text cells are neutralised
    first = next(r for r in body if r[col["parameter"]] == "HST_Curve0" and r[col["ix"]] == "0")
    assert first[col["value"]] == "-1.0"


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_header_cannot_be_injected(hostile, tmp_path):
    content, _, _ = export_version(hostile, "hostile", 2, "h")
    (tmp_path / "cal.h").write_bytes(content)
    (tmp_path / "main.c").write_text(
        '#include <string.h>\n#include "cal.h"\n'
        "#ifdef EVIL_C\n#error injected\n#endif\n"
        "int main(void) { return (int)strlen(HST_Text) + HST_Enum + (int)HST_Curve7[0] + HST_Enum_TEXT[0]; }\n"
    )
    res = subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Werror", "-Wcomment", "-Wtrigraphs", "-trigraphs", "-fsyntax-only",
         str(tmp_path / "main.c")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    defines = [ln.split()[1] for ln in content.decode().splitlines() if ln.startswith("#define")]
    assert "EVIL_C" not in defines
