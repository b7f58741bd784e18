"""A client generated from the app's own ``/openapi.json`` by openapi-python-client can edit a calibration.

The schema is what clients build on: with two models named ``ParameterChange`` the generator kept one and
dropped the diff's (and ``Diff`` with it), and with ``changes`` described as ``patternProperties`` beside
``additionalProperties: false`` the generated ``CreateVersionChanges`` could hold no parameter, so an edit
made through the client sent ``changes: {}`` and was refused as "the edit changes nothing".  Here the client
is generated into a temporary folder (no network: the generator's ruff post-hooks are switched off in its
config file), handed a TestClient of a fresh app signed in with a real API token, and used for an edit
(201, the value changed), a stale edit (409 naming the head version) and an implausible one (422 naming the
parameter and the cell).
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest

from tests.api.conftest import app_client, token_for

pytestmark = pytest.mark.slow

PACKAGE = "shiftcal_generated_client"
CAL = "heavy"  # paper-default is read-only: a copy is edited
PARAM = "SHFT_Up12_kmh"
NEW_VALUES = [12.0, 15.0, 19.0, 24.0, 28.0, 29.5]


def _generate(spec: dict, folder) -> str:
    """Generate the client package ``PACKAGE`` into ``folder``; the generator's output (its warnings)."""
    (folder / "openapi.json").write_text(json.dumps(spec), encoding="utf-8")
    (folder / "config.json").write_text(json.dumps({"post_hooks": []}), encoding="utf-8")
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "openapi_python_client",
            "generate",
            "--path",
            str(folder / "openapi.json"),
            "--output-path",
            str(folder / PACKAGE),
            "--meta",
            "none",
            "--config",
            str(folder / "config.json"),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return run.stdout + run.stderr


@pytest.fixture
def generated(tmp_path):
    """The generated package, imported from ``tmp_path`` (and forgotten afterwards)."""
    sys.path.insert(0, str(tmp_path))
    try:
        yield tmp_path
    finally:
        sys.path.remove(str(tmp_path))
        for name in [m for m in sys.modules if m == PACKAGE or m.startswith(PACKAGE + ".")]:
            del sys.modules[name]


def test_a_generated_client_edits_a_parameter(generated):
    with app_client() as test_client:
        output = _generate(test_client.get("/openapi.json").json(), generated)
        gen = importlib.import_module(PACKAGE)
        create_calibration = importlib.import_module(f"{PACKAGE}.api.calibrations.create_calibration")
        create_version = importlib.import_module(f"{PACKAGE}.api.calibrations.create_version")
        get_version = importlib.import_module(f"{PACKAGE}.api.calibrations.get_version")
        models = importlib.import_module(f"{PACKAGE}.models")

        client = gen.AuthenticatedClient(base_url=str(test_client.base_url), token=token_for(test_client.app, "gc"))
        # the client's httpx client is the TestClient; it carries the token as the generated client would
        test_client.headers[client.auth_header_name] = f"{client.prefix} {client.token}"
        client.set_httpx_client(test_client)

        copy = models.CreateCalibration(name=CAL, from_calibration="paper-default", message="to edit")
        made = create_calibration.sync_detailed(client=client, body=copy)
        assert made.status_code == 201, made.content

        def edit(base: int, values: list[float]):
            changes = models.CreateVersionChanges.from_dict({PARAM: {"values": values}})
            body = models.CreateVersion(base_version=base, message="through the generated client", changes=changes)
            return create_version.sync_detailed(CAL, client=client, body=body)

        done = edit(1, NEW_VALUES)
        assert done.status_code == 201, done.content
        # the edit is a typed model of its own name, and what is sent is what was given
        changes = models.CreateVersionChanges()
        changes[PARAM] = models.ParameterEdit(values=NEW_VALUES)
        assert changes.to_dict() == {PARAM: {"values": NEW_VALUES}}
        assert isinstance(models.CreateVersionChanges.from_dict(changes.to_dict())[PARAM], models.ParameterEdit)
        assert isinstance(done.parsed, models.VersionInfo) and done.parsed.number == 2
        assert done.parsed.author == "gc"
        v2 = get_version.sync(CAL, 2, client=client)
        assert isinstance(v2, models.VersionDetail), v2
        assert v2.dataset.parameters[PARAM].values == NEW_VALUES
        v1 = get_version.sync(CAL, 1, client=client)
        assert v1.dataset.parameters[PARAM].values != NEW_VALUES

        stale = edit(1, [12.0, 15.0, 19.0, 24.0, 28.0, 30.0])
        assert stale.status_code == 409, stale.content
        assert isinstance(stale.parsed, models.ErrorBody) and isinstance(stale.parsed.detail, models.ErrorInfo)
        assert stale.parsed.detail["head_version"] == 2, stale.parsed.detail.to_dict()
        assert "not the head" in stale.parsed.detail.message

        bad = edit(2, [12.0, 15.0, 19.0, 24.0, 28.0, 1000.0])  # the last cell beyond the parameter's max
        assert bad.status_code == 422, bad.content
        assert isinstance(bad.parsed, models.ErrorBody) and isinstance(bad.parsed.detail, models.ErrorInfo)
        problems = [p.to_dict() for p in bad.parsed.detail.problems]
        assert {(p["parameter"], tuple(p["cell"])) for p in problems} == {(PARAM, (5,))}, problems
        assert get_version.sync(CAL, 3, client=client).to_dict()["detail"]  # nothing written

    # the generator understood the whole schema (no model dropped, no response left unparsed)
    assert "Warning" not in output and "Unable to" not in output, output
