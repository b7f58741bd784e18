"""The calibrations router over HTTP: statuses, JSON bodies, and failed requests leave the store unchanged.

The app is built here from the router alone on an in-memory database (StaticPool), seeded with a small
dataset; the fuzzy compiler of the TCU is the derive hook, as in production.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from lxml import etree

from backend.api import calibrations
from backend.settings import Settings
from calib_store.store import create_calibration, init_db, make_engine

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "store"))
from store_fixtures import EVERY_BLOCK_DCM, assert_valid_cdfx, reference_file, small_dataset  # noqa: E402

from tests.api.conftest import signed_in  # noqa: E402


def _app(max_upload_bytes: int = 5_000_000):
    from sqlmodel import Session

    from backend.tcu.fuzzy import with_compiled_offset_map

    engine = make_engine("sqlite://")
    init_db(engine)
    with Session(engine) as s:
        create_calibration(
            s, "paper-default", author="ShiftCal", message="seed", dataset=with_compiled_offset_map(small_dataset())
        )
    from backend.app.errors import install_error_handlers

    app = FastAPI()
    install_error_handlers(app)  # domain errors → statuses happen in the app, in one table
    app.include_router(calibrations.router, prefix="/api")
    app.state.engine = engine
    # paper-default here is this test's own seed, edited on purpose (the read-only policy is tested in test_auth_*)
    app.state.settings = Settings(max_upload_bytes=max_upload_bytes, read_only_calibrations=[])
    return app, engine


@pytest.fixture
def client():
    app, engine = _app()
    with TestClient(app) as c:
        yield signed_in(c)
    engine.dispose()


def _snapshot(client):
    """Everything the store holds, as seen through the API."""
    out = {}
    for cal in client.get("/api/calibrations").json():
        out[cal["name"]] = (cal, client.get(f"/api/calibrations/{cal['name']}/versions").json())
    return out


def _edit(client, base=1, **changes):
    return client.post(
        "/api/calibrations/paper-default/versions",
        json={"base_version": base, "author": "ann", "message": "edit", "changes": changes},
    )


def test_list_and_get(client):
    cals = client.get("/api/calibrations").json()
    assert [c["name"] for c in cals] == ["paper-default"]
    assert set(cals[0]) >= {
        "name",
        "description",
        "head_version",
        "reference_version",
        "version_count",
        "last_author",
        "last_message",
        "updated_at",
    }
    one = client.get("/api/calibrations/paper-default").json()
    assert one["parameter_count"] == len(small_dataset().parameters)
    v = client.get("/api/calibrations/paper-default/versions/1").json()
    assert set(v) >= {
        "calibration",
        "number",
        "parent",
        "author",
        "message",
        "created_at",
        "content_hash",
        "released",
        "dataset",
    }
    assert v["dataset"]["parameters"]["SHFT_Up12_kmh"]["values"] == [12.0, 15.0, 19.0, 24.0, 28.0, 31.0]
    assert v["dataset"]["fuzzy"]["rules"][2][2] == "VB"
    r = client.get("/api/calibrations/nope")
    assert r.status_code == 404 and "nope" in r.json()["detail"]
    assert client.get("/api/calibrations/paper-default/versions/9").status_code == 404


def test_create_calibration(client):
    r = client.post("/api/calibrations", json={"name": "heavy", "author": "ann", "description": "22 t"})
    assert r.status_code == 201, r.text
    assert r.json()["head_version"] == 1 and r.json()["last_message"] == "copied from paper-default v1"
    before = _snapshot(client)
    r = client.post("/api/calibrations", json={"name": "heavy", "author": "ann"})
    assert r.status_code == 409 and "already exists" in r.json()["detail"]
    r = client.post("/api/calibrations", json={"name": "x", "author": "ann", "from_calibration": "nope"})
    assert r.status_code == 404
    r = client.post("/api/calibrations", json={"name": "bad name!", "author": "ann"})
    assert r.status_code == 422
    assert _snapshot(client) == before


def test_create_version_diff_history(client):
    r = _edit(client, SHFT_Up12_kmh={"values": [12.0, 15.0, 19.0, 24.0, 28.0, 29.5]})
    assert r.status_code == 201, r.text
    assert r.json()["number"] == 2 and r.json()["parent"] == 1
    d = client.get("/api/calibrations/paper-default/diff", params={"from": 1, "to": 2}).json()
    assert d["from_version"] == 1 and d["to_version"] == 2
    assert d["changed"][0]["parameter"] == "SHFT_Up12_kmh"
    assert d["changed"][0]["cells"] == [{"cell": [5], "old": 31.0, "new": 29.5}]
    assert d["added"] == [] and d["removed"] == [] and d["fuzzy_changed"] is False
    h = client.get("/api/calibrations/paper-default/parameters/SHFT_Up12_kmh/history").json()
    assert [(e["version"], e["change"], e["author"]) for e in h] == [(1, "added", "ShiftCal"), (2, "changed", "ann")]
    assert client.get("/api/calibrations/paper-default/parameters/NOPE/history").status_code == 404


def test_stale_base_is_409_with_diff_and_nothing_written(client):
    assert _edit(client, VEH_Mass0_kg={"values": 7000.0}).status_code == 201
    before = _snapshot(client)
    r = _edit(client, base=1, AMT_ShiftTime_s={"values": [0.3, 0.3, 0.3]})
    assert r.status_code == 409
    detail = r.json()["detail"]
    assert detail["head_version"] == 2 and "not the head" in detail["message"]
    assert detail["diff"]["changed"][0]["parameter"] == "VEH_Mass0_kg"
    assert detail["diff"]["changed"][0]["cells"] == [{"cell": [], "old": 6800.0, "new": 7000.0}]
    assert _snapshot(client) == before


def test_implausible_write_is_422_naming_cells_and_nothing_written(client):
    before = _snapshot(client)
    r = _edit(
        client,
        SHFT_Dn21_kmh={"values": [6.0, 8.0, 25.0, 15.0, 18.0, 21.0]},
        EST_GradeComp_sin={"x": [6800.0, 6000.0, 22000.0]},
    )
    assert r.status_code == 422
    detail = r.json()["detail"]
    got = {(p["parameter"], tuple(p["cell"] or ()), p["axis"]) for p in detail["problems"]}
    assert got == {("SHFT_Dn21_kmh", (2,), None), ("EST_GradeComp_sin", (1,), "x")}
    assert _snapshot(client) == before


def test_fuzzy_change_recompiles_offset_map(client):
    v1 = client.get("/api/calibrations/paper-default/versions/1").json()["dataset"]
    fz = v1["fuzzy"]
    fz["rules"][0][0] = "B"
    r = client.post(
        "/api/calibrations/paper-default/versions",
        json={"base_version": 1, "author": "ann", "message": "fz", "fuzzy": fz},
    )
    assert r.status_code == 201, r.text
    v2 = client.get("/api/calibrations/paper-default/versions/2").json()["dataset"]
    old, new = v1["parameters"]["FZY_OffsetMap"]["values"], v2["parameters"]["FZY_OffsetMap"]["values"]
    assert new[0][0] > old[0][0]  # empty truck on a flat road: the offset grew from VS to B
    before = _snapshot(client)
    r = _edit(client, base=2, FZY_OffsetMap={"values": old})
    assert r.status_code == 422 and r.json()["detail"]["problems"][0]["parameter"] == "FZY_OffsetMap"
    assert _snapshot(client) == before


def test_release_is_idempotent_and_frozen(client):
    r = client.post("/api/calibrations/paper-default/versions/1/release")
    assert r.status_code == 200 and r.json()["released"] is True
    r2 = client.post("/api/calibrations/paper-default/versions/1/release")
    assert r2.status_code == 200 and r2.json() == r.json()
    assert client.get("/api/calibrations/paper-default").json()["reference_version"] == 1
    assert client.post("/api/calibrations/paper-default/versions/5/release").status_code == 404


@pytest.mark.parametrize(
    ("fmt", "media", "ext"),
    [
        ("dcm", "text/plain", "dcm"),
        ("cdfx", "application/xml", "cdfx"),
        ("csv", "text/csv", "csv"),
        ("json", "application/json", "json"),
        ("h", "text/x-c", "h"),
    ],
)
def test_export_formats(client, fmt, media, ext):
    r = client.get("/api/calibrations/paper-default/versions/1/export", params={"format": fmt})
    assert r.status_code == 200
    assert r.headers["content-type"].startswith(media)
    assert r.headers["content-disposition"] == f'attachment; filename="paper-default_v1.{ext}"'
    if fmt == "cdfx":  # well-formed CDF; validated against the ASAM DTD in the test below
        root = etree.fromstring(r.content, etree.XMLParser(load_dtd=False, no_network=True))
        assert root.tag == "MSRSW"
        assert "VEH_Mass0_kg" in {i.findtext("SHORT-NAME") for i in root.iter("SW-INSTANCE")}
    if fmt == "json":
        assert json.loads(r.content)["dataset"]["parameters"]["VEH_Mass0_kg"]["values"] == 6800.0
    bad = client.get("/api/calibrations/paper-default/versions/1/export", params={"format": "xls"})
    assert bad.status_code == 422


def test_cdfx_export_is_valid_against_the_asam_dtd(client):
    r = client.get("/api/calibrations/paper-default/versions/1/export", params={"format": "cdfx"})
    assert r.status_code == 200
    assert_valid_cdfx(r.content)  # skips when the third-party DTD (../shared) is absent


#: (file, a map it holds, a text parameter it adds): the project's own fixture, written for the tests, and the
#: third-party sample (dcmReader's test file, in ../shared: skipped when absent)
SAMPLE_DCMS = {
    "own": (EVERY_BLOCK_DCM, "T_Map", "T_Text"),
    "third-party": ("samples/Sample.dcm", "characteristicMap", "textParameter"),
}


@pytest.mark.parametrize("which", SAMPLE_DCMS)
def test_import_sample_and_round_trip(client, which):
    path, a_map, a_text = SAMPLE_DCMS[which]
    path = path if isinstance(path, Path) else reference_file(path)
    r = client.post(
        "/api/calibrations/paper-default/import",
        files={"file": (path.name, path.read_bytes())},
        data={"author": "ann", "message": "sample"},
    )
    assert r.status_code == 201, r.text
    body = r.json()
    assert body["version"]["number"] == 2
    assert a_map in body["report"]["imported"]
    # (issue 15: text values are imported as text or enum, nothing of the file is skipped)
    assert body["report"]["skipped"] == [] and a_text in body["report"]["added"]
    exported = client.get("/api/calibrations/paper-default/versions/2/export", params={"format": "cdfx"}).content
    r = client.post(
        "/api/calibrations/paper-default/import",
        files={"file": ("v2.cdfx", exported)},
        data={"author": "ann", "base_version": "2"},
    )
    # the round trip changes nothing: refused as a no-op (issue 12), no third version written
    assert r.status_code == 422 and "changes nothing" in r.json()["detail"]["message"], r.text
    assert r.json()["detail"]["report"]["format"] == "cdfx"
    versions = client.get("/api/calibrations/paper-default/versions").json()
    assert len(versions) == 2


def test_import_errors_leave_store_unchanged(client):
    before = _snapshot(client)
    r = client.post(
        "/api/calibrations/paper-default/import", files={"file": ("x.dcm", b"nonsense")}, data={"author": "ann"}
    )
    assert r.status_code == 422 and "DCM" in r.json()["detail"]["message"]
    bad = b"KONSERVIERUNG_FORMAT 2.0\nFESTWERT VEH_Mass0_kg\n  WERT 99999\nEND\n"
    r = client.post("/api/calibrations/paper-default/import", files={"file": ("x.dcm", bad)}, data={"author": "ann"})
    assert r.status_code == 422
    assert r.json()["detail"]["problems"][0]["parameter"] == "VEH_Mass0_kg"
    r = client.post(
        "/api/calibrations/paper-default/import",
        files={"file": ("x.dcm", bad)},
        data={"author": "ann", "base_version": "7"},
    )
    assert r.status_code == 404
    assert _snapshot(client) == before


def test_upload_limit_is_413_and_nothing_written():
    app, engine = _app(max_upload_bytes=1024)
    content = EVERY_BLOCK_DCM.read_bytes()
    assert len(content) > 1024
    with TestClient(app) as c:
        signed_in(c)
        before = _snapshot(c)
        r = c.post(
            "/api/calibrations/paper-default/import",
            files={"file": (EVERY_BLOCK_DCM.name, content)},
            data={"author": "ann"},
        )
        assert r.status_code == 413 and "1024 bytes" in r.json()["detail"]
        assert _snapshot(c) == before
    engine.dispose()


def test_openapi_operation_ids(client):
    spec = client.get("/openapi.json").json()
    ids = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    assert ids == {
        "list_calibrations",
        "create_calibration",
        "get_calibration",
        "list_versions",
        "get_version",
        "create_version",
        "release_version",
        "diff_versions",
        "parameter_history",
        "export_version",
        "import_calibration",
        "preview_import",
        "change_parameter_definition",  # issue 12: definitions change only by their own operation
    }


def test_huge_version_numbers_are_rejected_not_500(client):
    assert client.get(f"/api/calibrations/paper-default/versions/{2**70}").status_code == 422
    r = client.get("/api/calibrations/paper-default/diff", params={"from": 2**40, "to": 1})
    assert r.status_code == 422
    assert client.get("/api/calibrations/paper-default/versions/2147483647").status_code == 404
