"""Hostile input (issue 12): every hostile file and edit gets a 4xx with a message and leaves the store
unchanged; limits are the parameter's definition, changed only by their own operation; the OpenAPI schema
states what the server does."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.hostile_probe import fuzzy_system
from tests.api.conftest import detail_message

HOSTILE = Path(__file__).resolve().parent / "hostile"
CAL = "/api/calibrations/hostile"  # a copy of paper-default, which is read-only (SHIFTCAL_READ_ONLY_CALIBRATIONS)


@pytest.fixture(scope="module", autouse=True)
def _writable_copy(client):
    r = client.post("/api/calibrations", json={"name": "hostile", "from_calibration": "paper-default"})
    assert r.status_code in (201, 409), r.text


def _state(client) -> list[tuple[int, str]]:
    return [(v["number"], v["content_hash"]) for v in client.get(f"{CAL}/versions").json()]


def _head(client) -> int:
    return client.get(CAL).json()["head_version"]


def _edit(client, changes=None, **body):
    return client.post(
        f"{CAL}/versions", json={"base_version": _head(client), "author": "mallory", "changes": changes or {}, **body}
    )


@pytest.mark.parametrize("path", sorted(HOSTILE.iterdir()), ids=lambda p: p.name)
def test_hostile_file_is_refused_with_a_message_and_changes_nothing(client, path):
    before = _state(client)
    r = client.post(f"{CAL}/import", files={"file": (path.name, path.read_bytes())}, data={"author": "mallory"})
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:300])
    assert detail_message(r).strip()
    assert "Traceback" not in r.text and "SELECT" not in r.text
    assert _state(client) == before


def test_limits_are_refused_inside_a_value_edit(client):
    before = _state(client)
    r = _edit(client, {"AMT_SyncRate_rpmps": {"values": -1e9, "min": None}})
    assert r.status_code == 422
    problems = r.json()["detail"]["problems"]
    assert any(
        p["parameter"] == "AMT_SyncRate_rpmps" and "min" in p["message"] and "definition" in p["message"]
        for p in problems
    ), problems
    for field, value in (("unit", "mph"), ("kind", "array"), ("max", 1e12)):
        r = _edit(client, {"AMT_SyncRate_rpmps": {field: value}})
        assert r.status_code == 422 and field in r.text, (field, r.text[:300])
    assert _state(client) == before


def test_definition_is_its_own_operation(client):
    old = client.get(f"{CAL}/versions/{_head(client)}").json()["dataset"]["parameters"]["AMT_SyncRate_rpmps"]
    url = f"{CAL}/parameters/AMT_SyncRate_rpmps/definition"
    r = client.put(
        url, json={"base_version": _head(client), "author": "eng", "message": "spec rev. C", "max": old["max"] * 2}
    )
    assert r.status_code == 201, r.text
    n = r.json()["number"]
    new = client.get(f"{CAL}/versions/{n}").json()["dataset"]["parameters"]["AMT_SyncRate_rpmps"]
    assert new["max"] == old["max"] * 2 and new["values"] == old["values"] and new["min"] == old["min"]
    assert (
        r.json()["message"] == "spec rev. C" and r.json()["author"] == "ann"
    )  # the signed-in user, not the typed name
    # values outside the new limits are refused by the same operation; a reason is required
    r = client.put(url, json={"base_version": n, "author": "eng", "message": "x", "max": old["values"] / 2})
    assert r.status_code == 422 and "above the hard limit" in r.text
    r = client.put(url, json={"base_version": n, "author": "eng", "message": "", "max": 1.0})
    assert r.status_code == 422
    r = client.put(
        f"{CAL}/parameters/NoSuchParam/definition",
        json={"base_version": n, "author": "eng", "message": "x", "max": 1.0},
    )
    assert r.status_code == 404


def test_required_parameter_cannot_be_removed_and_empty_edits_are_refused(client):
    before = _state(client)
    r = _edit(client, {"SHFT_Up12_kmh": None})
    assert r.status_code == 422 and "needed by the TCU" in r.text
    r = _edit(client, {})
    assert r.status_code == 422 and "changes nothing" in detail_message(r)
    same = client.get(f"{CAL}/versions/{_head(client)}").json()["dataset"]["parameters"]["MEST_InitMass_kg"]["values"]
    r = _edit(client, {"MEST_InitMass_kg": {"values": same}})
    assert r.status_code == 422 and "changes nothing" in detail_message(r)
    assert _state(client) == before


@pytest.mark.parametrize(
    ("changes", "text"),
    [
        ({"X" * 100_000: {"kind": "scalar", "values": 1.0}}, "at most 128"),
        ({"SHFT_Up12_kmh": {"description": "nul\x00byte"}}, "description"),
        ({"SHFT_Up12_kmh": {"description": "esc\x1b[31m"}}, "description"),
        ({"SHFT_Up12_kmh": {"group": "a\nFESTWERT X"}}, "group"),
        ({"SHFT_Up12_kmh": {"description": "d" * 5000}}, "at most 2000"),
    ],
)
def test_names_and_texts_have_limits(client, changes, text):
    before = _state(client)
    r = _edit(client, changes)
    assert r.status_code == 422 and text in r.text, r.text[:400]
    assert _state(client) == before


def test_store_names_the_control_character(client):
    """The same rule in the store (for imports and other callers than the API): the character is named."""
    r = client.post(
        f"{CAL}/import",
        files={"file": ("nul.json", (HOSTILE / "nul_in_text.json").read_bytes())},
        data={"author": "mallory"},
    )
    assert r.status_code == 422 and "U+0000" in r.text, r.text[:300]


def test_author_and_message_are_single_and_multi_line_texts(client):
    r = _edit(client, {"MEST_InitMass_kg": {"values": 7777.0}}, message="line one\nline two")
    assert r.status_code == 201, r.text
    r = _edit(client, {"MEST_InitMass_kg": {"values": 7778.0}}, author="eve\r\nFESTWERT X")
    assert r.status_code == 422


def test_oversized_fuzzy_system_is_refused_before_compiling(client):
    before = _state(client)
    r = _edit(client, fuzzy=fuzzy_system(40))
    assert r.status_code == 422 and "sets" in r.text
    fz = fuzzy_system(5)
    fz["output_resolution"] = 1e-6
    r = _edit(client, fuzzy=fz)
    assert r.status_code == 422 and "output_resolution" in r.text
    assert _state(client) == before


def test_strict_booleans_and_options(client):
    for noise in (0, "yes"):
        r = client.post("/api/simulations", json={"scenario": "hill-10deg", "noise": noise})
        assert r.status_code == 422 and "noise" in r.text
    r = client.options("/api/calibrations")
    assert r.status_code == 204 and set(r.headers["allow"].split(", ")) == {"GET", "POST", "OPTIONS"}
    r = client.options("/api/calibrations/paper-default/versions")
    assert {"GET", "POST"} <= set(r.headers["allow"].split(", "))


def test_openapi_documents_the_error_bodies(client):
    spec = client.get("/openapi.json").json()
    op = spec["paths"]["/api/calibrations/{name}/versions"]["post"]
    for code in ("400", "404", "409", "413", "422"):
        assert op["responses"][code]["content"]["application/json"]["schema"] == {
            "$ref": "#/components/schemas/ErrorBody"
        }, code
    body = client.post(f"{CAL}/versions", json={"base_version": "x"}).json()
    assert set(body["detail"]) >= {"message", "problems"}
    prof = spec["components"]["schemas"]["GradeProfile"]["properties"]["t_s"]
    assert "strictly increasing" in prof["description"]
    assert spec["components"]["schemas"]["SweepRequest"]["properties"]["strategies"]["uniqueItems"] is True
