"""Export injection (issue 12, item 3): hostile strings in every text field, for every export format.

Each format either carries the text exactly (JSON; CDFX except what XML 1.0 cannot hold), or escapes it
(DCM strings and comments on one line, quotes made single; C comments and string literals; CSV formula
cells prefixed with ``'``), and no hostile text can add, drop or change a block, a row or a declaration.
Every file is read back by an independent reader (dcmReader, lxml with the ASAM DTD, ``json``, ``csv``,
gcc) and by ShiftCal's own reader.  The hostile dataset is built in memory, as a version stored before
any text rule would hold it: the writers must be safe whatever the store accepts.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess
from datetime import UTC, datetime

import pytest
from lxml import etree
from store_fixtures import assert_valid_cdfx, small_dataset

from calib_store.formats import registry
from calib_store.formats.cdfx import xml_text
from calib_store.formats.common import ExportContext, HistoryItem, one_line, transliterate
from calib_store.formats.tabular import csv_text
from calib_store.model import Parameter, VerbalEntry
from calib_store.store import ValidationFailed, create_version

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
def hostile():
    """``(dataset, context)``: every text field of the dataset and of the version holds a hostile string."""
    ds = small_dataset()
    params = dict(ds.parameters)
    for k, s in enumerate(HOSTILE):
        params[f"HST_Curve{k}"] = Parameter(
            name=f"HST_Curve{k}",
            kind="curve",
            x=[0.0, 1.0],
            values=[k - 1.0, 2.0],
            **{f: s for f in FIELDS},
            variants={"VariantA": s},
        )
    params["HST_Text"] = Parameter(
        name="HST_Text", kind="text", values=HOSTILE[1] + '=cmd|" /C calc"!A0', description=HOSTILE[2]
    )
    params["HST_Enum"] = Parameter(
        name="HST_Enum",
        kind="enum",
        values='"quoted" -1',
        verbal=[VerbalEntry(value=0, text='"quoted" -1'), VerbalEntry(value=1, text=HOSTILE[2])],
    )
    ds = ds.model_copy(update={"parameters": params, "header": HOSTILE[2], "origin": {"dcm_modulkopf": HOSTILE[1]}})
    now = datetime(2026, 1, 2, tzinfo=UTC)
    history = [HistoryItem(number=1, author=HOSTILE[1], message=HOSTILE[2], created_at=now, changed=["HST_Curve1"])]
    ctx = ExportContext(
        calibration="hostile",
        version=1,
        author=HOSTILE[1],
        message=HOSTILE[2],
        created_at=now,
        description=HOSTILE[4],
        history=history,
    )
    return ds, ctx


def export(hostile, fmt: str) -> bytes:
    ds, ctx = hostile
    return registry.writer(fmt).write(ds, ctx)


def read_back(content: bytes, fmt: str):
    return registry.reader_for(f"x.{fmt}", content).read(content)


def _dcm_text(s: str) -> str:
    return transliterate(one_line(s).replace('"', "'"), "ascii")


def test_control_characters_in_text_values_are_refused(store):
    for bad in ("a\nb", "nul\x00", "esc\x1b", "\r"):
        with pytest.raises(ValidationFailed) as exc:
            create_version(
                store, "cal", base_version=1, author="a", changes={"HST_Text": {"kind": "text", "values": bad}}
            )
        assert exc.value.problems[0].parameter == "HST_Text"
        assert "control character" in exc.value.problems[0].message


def _assert_no_planted_block(parsed, ds, text=lambda s: s) -> None:
    """Same parameters, kinds, numbers and axes; text values as the format carries them (``text``)."""
    assert not any("EVIL" in n for n in parsed.parameters)
    assert set(parsed.parameters) == set(ds.parameters) and parsed.skipped == []
    for name, p in ds.parameters.items():
        q = parsed.parameters[name]
        want = text(p.values) if isinstance(p.values, str) else p.values
        assert (q.kind, q.values, q.x, q.y) == (p.kind, want, p.x, p.y), name


def test_dcm_cannot_be_injected(hostile, tmp_path):
    dcm_reader = pytest.importorskip("dcmReader.dcm_reader")
    ds, _ = hostile
    content = export(hostile, "dcm")
    text = content.decode("ascii")  # ASCII by default
    assert not any(line.startswith(("FESTWERT EVIL", "END\r")) for line in text.splitlines())
    path = tmp_path / "h.dcm"
    path.write_bytes(content)
    r = dcm_reader.DcmReader()
    r.read(str(path))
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
    # ShiftCal's reader finds the same parameters and numbers, every text as the file wrote it
    parsed = read_back(content, "dcm")
    _assert_no_planted_block(parsed, ds, _dcm_text)
    for k, s in enumerate(HOSTILE):
        q = parsed.parameters[f"HST_Curve{k}"]
        assert q.description == q.unit_x == _dcm_text(s)
        # each comment line stays one "*" comment line, nothing more
        assert len(q.comment.splitlines()) == len(s.splitlines()), s


def test_cdfx_cannot_be_injected(hostile):
    ds, _ = hostile
    content = export(hostile, "cdfx")
    doc = etree.fromstring(content, etree.XMLParser(load_dtd=False, no_network=True, resolve_entities=False))
    insts = {i.findtext("SHORT-NAME"): i for i in doc.iter("SW-INSTANCE")}
    assert set(ds.parameters) <= set(insts)
    for k, s in enumerate(HOSTILE):
        inst = insts[f"HST_Curve{k}"]
        assert inst.findtext("LONG-NAME") == xml_text(s)
        assert inst.findtext("DISPLAY-NAME") == xml_text(s)
        assert [v.text for v in inst.find(".//SW-VALUE-CONT/SW-VALUES-PHYS")] == [repr(k - 1.0), "2.0"]
    assert insts["HST_Text"].findtext(".//VT") == xml_text(ds.parameters["HST_Text"].values)
    entries = doc.findall(".//SW-CS-COLLECTION/SW-CS-HISTORY/CS-ENTRY")
    assert [(e.findtext("CSUS"), e.findtext("REMARK/P")) for e in entries] == [
        (xml_text(HOSTILE[1]), xml_text(HOSTILE[2]))
    ]
    # every text that XML 1.0 can hold comes back exactly
    parsed = read_back(content, "cdfx")
    _assert_no_planted_block(parsed, ds)
    for k, s in enumerate(HOSTILE):
        q = parsed.parameters[f"HST_Curve{k}"]
        assert q.description == xml_text(s).strip()  # CDF text is read without surrounding white space
        assert q.variants == {"VariantA": s}  # kept in the SDG as JSON: exact


def test_hostile_cdfx_is_valid_against_the_asam_dtd(hostile):
    assert_valid_cdfx(export(hostile, "cdfx"))  # skips when the third-party DTD (../shared) is absent


def test_json_carries_every_text_exactly(hostile):
    ds, _ = hostile
    doc = json.loads(export(hostile, "json"))
    assert (doc["version"]["author"], doc["version"]["message"]) == (HOSTILE[1], HOSTILE[2])
    assert doc["description"] == HOSTILE[4]
    assert read_back(export(hostile, "json"), "json").parameters == ds.parameters


def test_csv_neutralises_formulas(hostile):
    ds, _ = hostile
    content = export(hostile, "csv")
    rows = list(csv.reader(io.StringIO(content.decode("utf-8-sig"), newline="")))
    header, body = rows[0], rows[1:]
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
    assert text_row[col["value"]] == ds.parameters["HST_Text"].values  # starts with "cr": no formula
    enum_row = next(r for r in body if r[col["parameter"]] == "HST_Enum")
    assert enum_row[col["value"]] == '"quoted" -1'
    # numbers keep their sign: only text cells are neutralised
    first = next(r for r in body if r[col["parameter"]] == "HST_Curve0" and r[col["ix"]] == "0")
    assert first[col["value"]] == "-1.0"


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_c_header_cannot_be_injected(hostile, tmp_path):
    content = export(hostile, "h")
    (tmp_path / "cal.h").write_bytes(content)
    (tmp_path / "main.c").write_text(
        '#include <string.h>\n#include "cal.h"\n'
        "#ifdef EVIL_C\n#error injected\n#endif\n"
        "int main(void) { return (int)strlen(HST_Text) + HST_Enum + (int)HST_Curve7[0] + HST_Enum_TEXT[0]; }\n"
    )
    res = subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-Wall",
            "-Werror",
            "-Wcomment",
            "-Wtrigraphs",
            "-trigraphs",
            "-fsyntax-only",
            str(tmp_path / "main.c"),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    defines = [ln.split()[1] for ln in content.decode().splitlines() if ln.startswith("#define")]
    assert "EVIL_C" not in defines
