"""Every DCM block type round-trips with its type, links, texts and numbers (issue 15, items 2, 5, 6).

The lossless round trip: import a file, export it as DCM, and the independent reader dcmReader finds the
same blocks of the same types (FESTWERT, FESTWERTEBLOCK, KENNLINIE, FESTKENNLINIE, GRUPPENKENNLINIE,
KENNFELD, FESTKENNFELD, GRUPPENKENNFELD, STUETZSTELLENVERTEILUNG), the same ``*SSTX``/``*SSTY`` links,
display names, variants, function versions, texts and numbers as in the original.  Files: our own
``fixtures/every_block.dcm`` (every block type and attribute), and the third-party ``Sample.dcm`` when
``../shared`` is there.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest
from store_fixtures import EVERY_BLOCK_DCM, reference_file

from calib_store.errors import NoChange
from calib_store.store import export_version, get_version, import_file

dcm_reader = pytest.importorskip("dcmReader.dcm_reader")

OWN = EVERY_BLOCK_DCM
LISTS = (
    "parameters",
    "block_parameters",
    "characteristic_lines",
    "fixed_characteristic_lines",
    "group_characteristic_lines",
    "characteristic_maps",
    "fixed_characteristic_maps",
    "group_characteristic_maps",
    "distributions",
)
ATTRS = (
    "value",
    "values",
    "text",
    "description",
    "display_name",
    "function",
    "unit",
    "unit_x",
    "unit_y",
    "unit_values",
    "x_mapping",
    "y_mapping",
    "variants",
)


def read(path: Path, encoding: str = "utf-8") -> dict:
    """What dcmReader finds: ``{(list, name): {attribute: value}}`` and the functions."""
    r = dcm_reader.DcmReader()
    r.read(str(path), file_encoding=encoding)
    out = {}
    for lst in LISTS:
        for p in getattr(r, f"get_{lst}")():
            out[(lst, p.name)] = {a: _norm(getattr(p, a)) for a in ATTRS if hasattr(p, a)}
    funcs = {f.name: (f.version, f.description) for f in r.get_functions()}
    return {"blocks": out, "functions": funcs}


def _norm(v):
    """Numbers as floats (dcmReader gives ints for "25"), texts without surrounding quotes."""
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, int | float):
        return float(v)
    if isinstance(v, dict):
        return {_norm(k): _norm(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_norm(x) for x in v]
    if isinstance(v, str):
        return v.strip().strip('"')
    return v


def _round_trip(store, path: Path, tmp_path: Path, encoding: str):
    info, report = import_file(store, "cal", path.name, path.read_bytes(), author="eve")
    content, media, _ = export_version(store, "cal", info.number, "dcm", encoding=encoding)
    out = tmp_path / f"out_{encoding}.dcm"
    out.write_bytes(content)
    return info, report, content, out


def _assert_same_blocks(original: dict, exported: dict) -> None:
    for key, attrs in original["blocks"].items():
        assert key in exported["blocks"], f"{key} lost"
        assert exported["blocks"][key] == attrs, key
    for name, (version, desc) in original["functions"].items():
        assert exported["functions"][name] == (version, desc), name


def test_own_fixture_imports_every_block_with_its_kind(store):
    info, report = import_file(store, "cal", OWN.name, OWN.read_bytes(), author="eve")
    assert report.skipped == []
    ds = get_version(store, "cal", info.number)[1]
    p = ds.parameters
    assert (p["T_Scalar"].kind, p["T_Scalar"].values, p["T_Scalar"].display_name) == ("scalar", 25.5, "T.Scalar")
    assert p["T_Scalar"].variants == {"Truck": "Heavy"} and p["T_Scalar"].comment == "comment of a scalar"
    assert (p["T_Choice"].kind, p["T_Choice"].values) == ("enum", "MODEL")
    assert (p["T_Text"].kind, p["T_Text"].values) == ("text", "Tester 1, build 7")
    assert (p["T_PedalAxis"].kind, p["T_PedalAxis"].values, p["T_PedalAxis"].unit) == (
        "axis",
        [0.0, 25.0, 50.0, 100.0],
        "%",
    )
    assert (p["T_FixCurve"].x_axis, p["T_FixCurve"].x_ref) == ("fix", None)
    assert (p["T_GroupCurve"].x_axis, p["T_GroupCurve"].x_ref) == ("com", "T_PedalAxis")
    gm = p["T_GroupMap"]
    assert (gm.x_ref, gm.y_ref, gm.x, gm.y) == (
        "T_PedalAxis",
        "T_MassAxis",
        [0.0, 25.0, 50.0, 100.0],
        [7000.0, 20000.0],
    )
    assert p["T_Block2D"].values == [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
    away = p["T_GroupCurveAway"]
    assert (away.x_axis, away.x_ref, away.x) == ("com", None, [1.0, 2.0])
    assert any(n.name == "T_GroupCurveAway" and "T_NotInThisFile" in n.reason for n in report.notes)
    assert ds.functions["ShiftFn"].version == "1.4.2" and ds.functions["AxisFn"].description == "Shared axes"
    assert "Öl 25 °C" in ds.header
    assert "ShiftCal test" in ds.origin["dcm_modulkopf"] and "KRITERIUM Truck" in ds.origin["dcm_variantenkodierung"]


@pytest.mark.parametrize("encoding", ["utf-8", "latin-1"])
def test_own_fixture_round_trip_through_dcmreader(store, tmp_path, encoding):
    info, _, content, out = _round_trip(store, OWN, tmp_path, encoding)
    original, exported = read(OWN), read(out, encoding)
    _assert_same_blocks(original, exported)
    text = content.decode(encoding)
    assert "TEXTSTRING T_Text" in text and 'TEXT          "Tester 1, build 7"' in text  # dcmReader skips these
    assert "MODULKOPF Projekt" in text and "KRITERIUM Truck Light Heavy" in text
    assert "Öl 25 °C" in text  # both encodings hold it
    # and back into the store: nothing changes, so the import is refused as a no-op (with its report)
    before = get_version(store, "cal", info.number)
    with pytest.raises(NoChange) as refused:
        import_file(store, "cal", out.name, content, author="eve", base_version=info.number)
    report = refused.value.report
    assert get_version(store, "cal")[0].content_hash == before[0].content_hash
    assert report.changed == [] and report.skipped == []


def test_ascii_default_transliterates_and_still_round_trips(store, tmp_path):
    info, _, content, out = _round_trip(store, OWN, tmp_path, "ascii")
    text = content.decode("ascii")  # raises if anything is not ASCII
    assert '* encoding="US-ASCII"' in text and "Ol 25 degC" in text
    original, exported = read(OWN), read(out)
    _assert_same_blocks(original, exported)  # the fixture's blocks are ASCII
    # the transliterated header does not replace the stored one: a round trip changes nothing
    before = get_version(store, "cal", info.number)[1]
    info2, _ = import_file(store, "cal", out.name, content, author="eve", base_version=info.number)
    after = get_version(store, "cal", info2.number)[1]
    assert {n: p for n, p in after.parameters.items()} == before.parameters


def test_ascii_output_of_unicode_texts(store, tmp_path):
    from calib_store.store import change_definition, create_version

    # the unit is the parameter's definition: changed by its own operation, before the texts
    change_definition(
        store, "cal", "VEH_Mass0_kg", base_version=1, author="Jürgen Groß", message="unit", fields={"unit": "°C"}
    )
    create_version(
        store,
        "cal",
        base_version=2,
        author="Jürgen Groß",
        message="1→2 später",
        changes={"VEH_Mass0_kg": {"description": "Δm σ → 1→2"}},
    )
    content, media, _ = export_version(store, "cal", 3, "dcm")
    assert media == "text/plain; charset=ascii"
    text = content.decode("ascii")
    assert "* author: Jurgen Gross" in text and "* message: 1->2 spater" in text
    assert 'LANGNAME      "Dm s -> 1->2"' in text and 'EINHEIT_W     "degC"' in text
    latin, media, _ = export_version(store, "cal", 3, "dcm", encoding="latin-1")
    assert media == "text/plain; charset=iso-8859-1"
    assert 'EINHEIT_W     "°C"' in latin.decode("latin-1") and "Jürgen Groß" in latin.decode("latin-1")
    assert "Dm s -> 1->2" in latin.decode("latin-1")  # outside Latin-1: transliterated
    # a re-import of either file keeps the stored Unicode texts
    for blob in (content, latin):
        with contextlib.suppress(NoChange):  # nothing but the kept texts: a no-op
            import_file(store, "cal", "x.dcm", blob, author="t")
        p = get_version(store, "cal")[1].parameters["VEH_Mass0_kg"]
        assert (p.description, p.unit) == ("Δm σ → 1→2", "°C")


def test_switches_and_choices_are_written_as_integers_and_text(store):
    from calib_store.store import create_version

    create_version(
        store,
        "cal",
        base_version=1,
        author="t",
        changes={
            "T_Source": {"kind": "scalar", "values": 1.0, "unit": "-", "min": 0.0, "max": 1.0},
            "T_Ratio": {"kind": "scalar", "values": 1.0, "unit": "-"},
            "T_On": {"kind": "boolean", "values": True},
            "T_Mode": {
                "kind": "enum",
                "values": "model",
                "verbal": [{"value": 0, "text": "tables"}, {"value": 1, "text": "model"}],
            },
        },
    )
    text = export_version(store, "cal", 2, "dcm")[0].decode()
    block = {b.split()[1]: b for b in text.split("\nEND") if b.strip().startswith(("FESTWERT ", "\nFESTWERT "))}
    assert "WERT          1\n" in block["T_Source"] + "\n"
    assert "WERT          1.0" in block["T_Ratio"]
    assert "WERT          1\n" in block["T_On"] + "\n"
    assert 'TEXT          "model"' in block["T_Mode"]
    with pytest.raises(NoChange) as refused:  # the file is the version: a no-op
        import_file(store, "cal", "x.dcm", text.encode(), author="t", base_version=2)
    report = refused.value.report
    p = get_version(store, "cal", 2)[1].parameters
    assert (p["T_On"].kind, p["T_On"].values, p["T_Mode"].kind, p["T_Mode"].values) == (
        "boolean",
        True,
        "enum",
        "model",
    )
    assert report.changed == []


def test_third_party_sample_round_trips(store, tmp_path):
    sample = reference_file("samples/Sample.dcm")
    info, report, content, out = _round_trip(store, sample, tmp_path, "utf-8")
    assert report.skipped == []
    original, exported = read(sample), read(out)
    _assert_same_blocks(original, exported)
    ds = get_version(store, "cal", info.number)[1]
    assert ds.parameters["valueParameter"].variants == {"VariantA": 27.5}
    assert ds.parameters["textParameter"].variants == {"VariantA": "ParameterB"}
    assert "This is a Sample DCM-File" in ds.header


def test_tabs_crlf_and_windows_1252_read_like_the_original(store):
    """Other tools separate with tabs, end lines with CR LF and write Windows-1252: the same dataset."""
    text = OWN.read_text(encoding="utf-8")
    other = "\r\n".join(
        "\t".join(line.split(None, 1)) if line.strip() and not line.lstrip().startswith(("*", "!")) else line
        for line in text.splitlines()
    ).encode("cp1252")
    a, _ = import_file(store, "cal", "a.dcm", OWN.read_bytes(), author="t")
    with pytest.raises(NoChange) as refused:  # the same dataset: nothing to write
        import_file(store, "cal", "b.dcm", other, author="t")
    assert refused.value.report.skipped == []
    assert get_version(store, "cal")[0].number == a.number


def test_every_kind_exports_in_every_format(store, tmp_path):
    """Text kinds, shared axes and linked tables in CSV, JSON and a C header that gcc compiles."""
    import csv
    import io
    import json
    import shutil
    import subprocess

    cdfx = Path(__file__).parent / "fixtures" / "every_category.cdfx"
    import_file(store, "cal", OWN.name, OWN.read_bytes(), author="t")
    info, _ = import_file(store, "cal", cdfx.name, cdfx.read_bytes(), author="t")
    ds = get_version(store, "cal", info.number)[1]
    rows = list(csv.DictReader(io.StringIO(export_version(store, "cal", info.number, "csv")[0].decode("utf-8-sig"))))
    by = {}
    for r in rows:
        by.setdefault(r["parameter"], []).append(r)
    assert [r["value"] for r in by["T_PedalAxis"]] == ["0.0", "25.0", "50.0", "100.0"]
    assert by["T_Choice"][0]["value"] == "MODEL" and by["T.Bool"][0]["value"] == "true"
    assert [r["x"] for r in by["T_GroupCurve"]] == ["0.0", "25.0", "50.0", "100.0"]
    doc = json.loads(export_version(store, "cal", info.number, "json")[0])
    with pytest.raises(NoChange):  # functions, header and origin included: the JSON is the version
        import_file(store, "cal", "x.json", json.dumps(doc).encode(), author="t")
    assert get_version(store, "cal")[1] == ds
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc for the C header")
    (tmp_path / "cal.h").write_bytes(export_version(store, "cal", info.number, "h")[0])
    (tmp_path / "m.c").write_text(
        '#include "cal.h"\nint main(void) { return (int)T_PedalAxis[1] '
        "+ (int)sizeof(T_Text) + T_Bool + (int)T_GroupMap[1][3]; }\n"
    )
    res = subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Werror", "-Wno-unused-const-variable", "-fsyntax-only", str(tmp_path / "m.c")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr


def test_declared_encoding_is_honoured(store):
    """A header ``* encoding="ISO-8859-1"`` is read as such even when the bytes happen to be valid UTF-8."""
    body = 'KONSERVIERUNG_FORMAT 2.0\n\nFESTWERT T_Temp\n  EINHEIT_W "\u00c2\u00b0C"\n  WERT 1\nEND\n'
    latin = ('* encoding="ISO-8859-1"\n' + body).encode("latin-1")  # the bytes of "Â°C" are UTF-8 for "°C"
    info, _ = import_file(store, "cal", "l.dcm", latin, author="t")
    assert get_version(store, "cal", info.number)[1].parameters["T_Temp"].unit == "\u00c2\u00b0C"
    # (another parameter: the unit of an existing one is its definition, kept by an import)
    undeclared = body.replace("T_Temp", "T_Temp2").encode("latin-1")
    info, _ = import_file(store, "cal", "u.dcm", undeclared, author="t")
    assert get_version(store, "cal", info.number)[1].parameters["T_Temp2"].unit == "°C"  # UTF-8 by default


CDM_STYLE = (
    '* encoding="UTF-8"\r\n* DAMOS format\r\n* Created by a calibration data manager\r\n*\r\n'
    "KONSERVIERUNG_FORMAT 2.0\r\n\r\n* no memory layouts specified\r\n\r\n"
    'GRUPPENKENNLINIE T_Lookup 4\r\n   LANGNAME "Lookup over a shared axis"\r\n   EINHEIT_X "percent"\r\n'
    '   EINHEIT_W "mA"\r\n*SSTX\tT_LookupAxis\r\n'
    "   ST/X   0.0000000000000000   12.5000000000000000\r\n   ST/X   25.0000000000000000   37.5000000000000000\r\n"
    "   WERT   320.0000000000000000   480.0000000000000000\r\n   WERT   640.0000000000000000   800.0000000000000000\r\n"
    "END\r\n\r\n"
    'STUETZSTELLENVERTEILUNG T_LookupAxis 4\r\n   EINHEIT_X "percent"\r\n'
    "   ST/X   0.0000000000000000   12.5000000000000000   25.0000000000000000   37.5000000000000000\r\nEND\r\n"
)


def test_a_distribution_after_its_tables_is_linked(store, tmp_path):
    """Calibration data managers write the distributions last and ``*SSTX<TAB>name``: still a link."""
    info, report = import_file(store, "cal", "cdm.dcm", CDM_STYLE.encode(), author="t")
    assert report.skipped == [] and report.notes == []
    p = get_version(store, "cal", info.number)[1].parameters["T_Lookup"]
    assert (p.x_ref, p.x_axis, p.x, p.values) == (
        "T_LookupAxis",
        "com",
        [0.0, 12.5, 25.0, 37.5],
        [320.0, 480.0, 640.0, 800.0],
    )
    out = tmp_path / "again.dcm"
    out.write_bytes(export_version(store, "cal", info.number, "dcm")[0])
    got = read(out)["blocks"][("group_characteristic_lines", "T_Lookup")]
    assert got["x_mapping"] == "T_LookupAxis" and got["unit_x"] == "percent"


def test_a_text_the_store_refuses_is_skipped_with_the_reason(store):
    """The store's text rules win over the file: a control character in a text is reported, not imported."""
    dcm = (
        b'KONSERVIERUNG_FORMAT 2.0\n\nTEXTSTRING T_Bad\n  TEXT "bell\x07 here"\nEND\n\n'
        b'TEXTSTRING T_Good\n  TEXT "fine\there"\nEND\n\n'
        b'FESTWERT T_BadName\n  LANGNAME "escape \x1b[31m red"\n  WERT 1\nEND\n'
    )
    info, report = import_file(store, "cal", "ctrl.dcm", dcm, author="t")
    skipped = {s.name: s.reason for s in report.skipped}
    assert set(skipped) == {"T_Bad", "T_BadName"}
    assert "U+0007" in skipped["T_Bad"] and "U+001B" in skipped["T_BadName"]
    p = get_version(store, "cal", info.number)[1].parameters
    assert "T_Bad" not in p and "T_BadName" not in p and p["T_Good"].values == "fine\there"
