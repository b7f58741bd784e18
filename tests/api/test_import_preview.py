"""Import with a report and a diff before saving; text, enum and boolean values; shared axes over HTTP."""

from __future__ import annotations

from pathlib import Path

FIXTURES = Path(__file__).resolve().parents[1] / "store" / "fixtures"
BROKEN_LINK = b"""KONSERVIERUNG_FORMAT 2.0

STUETZSTELLENVERTEILUNG X_Pedal 3
  EINHEIT_X "%"
  ST/X 0 50 100
END

GRUPPENKENNLINIE X_Short 2
*SSTX X_Pedal
  ST/X 0 50
  WERT 1 2
END
"""


def _head(client, name="paper-default") -> int:
    return client.get(f"/api/calibrations/{name}").json()["head_version"]


def _new_cal(client, name: str) -> int:
    r = client.post("/api/calibrations", json={"name": name, "author": "t", "from_calibration": "paper-default"})
    assert r.status_code == 201, r.text
    return r.json()["head_version"]


def test_preview_reports_and_diffs_without_writing_then_save(client):
    head = _new_cal(client, "imp-preview")
    content = (FIXTURES / "every_block.dcm").read_bytes()
    r = client.post(
        "/api/calibrations/imp-preview/import/preview",
        files={"file": ("every_block.dcm", content)},
        data={"base_version": str(head)},
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["base_version"] == head and body["problems"] == []
    report, diff = body["report"], body["diff"]
    assert "T_GroupMap" in report["added"] and "T_PedalAxis" in report["added"]
    assert report["skipped"] == [] and report["changed"] == []
    assert set(diff["added"]) == set(report["added"]) and diff["removed"] == []
    assert "functions" in diff["dataset_changed"]
    assert any(n["name"] == "T_GroupCurveAway" for n in report["notes"])
    assert _head(client, "imp-preview") == head  # nothing written
    saved = client.post(
        "/api/calibrations/imp-preview/import",
        files={"file": ("every_block.dcm", content)},
        data={"author": "t", "base_version": str(head)},
    )
    assert saved.status_code == 201, saved.text
    new = saved.json()["version"]["number"]
    real = client.get("/api/calibrations/imp-preview/diff", params={"from": head, "to": new}).json()
    assert real["added"] == diff["added"] and real["changed"] == diff["changed"]
    ds = client.get(f"/api/calibrations/imp-preview/versions/{new}").json()["dataset"]["parameters"]
    assert ds["T_GroupCurve"]["x_ref"] == "T_PedalAxis" and ds["T_Choice"]["kind"] == "enum"


def test_preview_names_a_table_whose_shared_axis_does_not_fit(client):
    head = _new_cal(client, "imp-broken")
    r = client.post("/api/calibrations/imp-broken/import/preview", files={"file": ("b.dcm", BROKEN_LINK)})
    assert r.status_code == 200
    # the file's breakpoints differ from the distribution: kept as own axis, reported
    assert any(n["name"] == "X_Short" and "differ" in n["reason"] for n in r.json()["report"]["notes"])
    # a link the user makes that does not fit is a plausibility problem naming the table and the axis
    r = client.post(
        "/api/calibrations/imp-broken/versions",
        json={
            "base_version": head,
            "author": "t",
            "changes": {
                "X_Pedal": {"kind": "axis", "values": [0.0, 50.0, 100.0]},
                "X_Short": {"kind": "curve", "x": [0.0, 50.0], "values": [1.0, 2.0], "x_ref": "X_Pedal"},
            },
        },
    )
    assert r.status_code == 422
    probs = r.json()["detail"]["problems"]
    assert any(p["parameter"] == "X_Short" and "X_Pedal" in p["message"] for p in probs), probs
    r = client.post(
        "/api/calibrations/imp-broken/versions",
        json={
            "base_version": head,
            "author": "t",
            "changes": {"X_Lone": {"kind": "curve", "x": [0.0, 1.0], "values": [1.0, 2.0], "x_ref": "X_Missing"}},
        },
    )
    assert r.status_code == 422
    assert any(
        p["parameter"] == "X_Lone" and "X_Missing" in p["message"] and "not in the dataset" in p["message"]
        for p in r.json()["detail"]["problems"]
    )
    assert _head(client, "imp-broken") == head


def test_preview_of_an_unreadable_file_is_422(client):
    r = client.post("/api/calibrations/paper-default/import/preview", files={"file": ("x.cdfx", b"<MSRSW><oops")})
    assert r.status_code == 422 and "XML" in r.json()["detail"]["message"]
    r = client.post("/api/calibrations/nope/import/preview", files={"file": ("x.dcm", BROKEN_LINK)})
    assert r.status_code == 404


def test_text_enum_boolean_values_and_export(client):
    head = _new_cal(client, "imp-text")
    r = client.post(
        "/api/calibrations/imp-text/versions",
        json={
            "base_version": head,
            "author": "t",
            "changes": {
                "TXT_Build": {"kind": "text", "values": "build 7"},
                "TXT_Mode": {
                    "kind": "enum",
                    "values": "model",
                    "verbal": [{"value": 0, "text": "tables"}, {"value": 1, "text": "model"}],
                },
                "TXT_On": {"kind": "boolean", "values": True},
            },
        },
    )
    assert r.status_code == 201, r.text
    v = r.json()["number"]
    ds = client.get(f"/api/calibrations/imp-text/versions/{v}").json()["dataset"]["parameters"]
    assert (ds["TXT_Build"]["values"], ds["TXT_Mode"]["values"], ds["TXT_On"]["values"]) == ("build 7", "model", True)
    bad = client.post(
        "/api/calibrations/imp-text/versions",
        json={"base_version": v, "author": "t", "changes": {"TXT_Mode": {"values": "magic"}}},
    )
    assert bad.status_code == 422
    assert bad.json()["detail"]["problems"][0]["parameter"] == "TXT_Mode"
    assert "verbal table" in bad.json()["detail"]["problems"][0]["message"]
    dcm = client.get(f"/api/calibrations/imp-text/versions/{v}/export", params={"format": "dcm"})
    assert dcm.headers["content-type"].startswith("text/plain; charset=ascii")
    assert 'TEXTSTRING TXT_Build\n  TEXT          "build 7"' in dcm.text
    latin = client.get(
        f"/api/calibrations/imp-text/versions/{v}/export", params={"format": "dcm", "encoding": "latin-1"}
    )
    assert latin.status_code == 200 and "iso-8859-1" in latin.headers["content-type"]
    assert (
        client.get(
            f"/api/calibrations/imp-text/versions/{v}/export", params={"format": "dcm", "encoding": "ebcdic"}
        ).status_code
        == 422
    )
    # the simulator runs on a calibration holding text values (they are not TCU parameters)
    run = client.post("/api/simulations", json={"scenario": "hill-10deg", "calibration": "imp-text", "version": v})
    assert run.status_code == 201, run.text
