"""The diff of a large map (issue 16, point 4): every cell changed, cells listed a page at a time with the
count of all changed cells and a summary of new − old; the next pages on request."""

from __future__ import annotations

import math

import pytest

MAP = "GEST_DaccComp_mps2"
NX, NY = 48, 30  # 1,440 cells: more than the 1,000 a diff lists by default


def _head(client, name: str) -> int:
    return client.get(f"/api/calibrations/{name}").json()["head_version"]


def _values(client, name: str, n: int) -> list[list[float]]:
    return client.get(f"/api/calibrations/{name}/versions/{n}").json()["dataset"]["parameters"][MAP]["values"]


@pytest.fixture(scope="module")
def big(client):
    """(name, v1, v2): v1 has a 48 × 30 map, v2 changes every cell of it by a known, cell-dependent amount."""
    name = "diff-big"
    r = client.post("/api/calibrations", json={"name": name, "from_calibration": "paper-default", "author": "t"})
    assert r.status_code == 201, r.text
    p = client.get(f"/api/calibrations/{name}/versions/1").json()["dataset"]["parameters"][MAP]
    x = [p["x"][0] + (p["x"][-1] - p["x"][0]) * i / (NX - 1) for i in range(NX)]
    y = [p["y"][0] + (p["y"][-1] - p["y"][0]) * j / (NY - 1) for j in range(NY)]
    vals = [[round(0.3 * math.sin(i / 5) * math.cos(j / 4), 6) for i in range(NX)] for j in range(NY)]
    body = {"base_version": 1, "author": "t", "message": "big", "changes": {MAP: {"x": x, "y": y, "values": vals}}}
    r = client.post(f"/api/calibrations/{name}/versions", json=body)
    assert r.status_code == 201, r.text
    v1 = r.json()["number"]
    # cell (j, i) moves by (i - j) / 1000: positive, negative and (on the diagonal) no change at all
    new = [[round(vals[j][i] + (i - j) / 1000, 6) for i in range(NX)] for j in range(NY)]
    r = client.post(
        f"/api/calibrations/{name}/versions",
        json={"base_version": v1, "author": "t", "message": "all but the diagonal", "changes": {MAP: {"values": new}}},
    )
    assert r.status_code == 201, r.text
    return name, v1, r.json()["number"]


def _expected(client, name, v1, v2):
    """Changed cells in reading order and new − old, from the two stored versions (read independently)."""
    a, b = _values(client, name, v1), _values(client, name, v2)
    cells = [(j, i, a[j][i], b[j][i]) for j in range(len(a)) for i in range(len(a[0])) if a[j][i] != b[j][i]]
    return cells, [n - o for _, _, o, n in cells]


def test_first_page_count_and_summary_of_every_changed_cell(client, big):
    name, v1, v2 = big
    cells, deltas = _expected(client, name, v1, v2)
    assert len(cells) == NX * NY - NY  # the diagonal i == j did not move
    d = client.get(f"/api/calibrations/{name}/diff", params={"from": v1, "to": v2}).json()
    (ch,) = [c for c in d["changed"] if c["parameter"] == MAP]
    assert ch["fields"] == ["values"]
    assert ch["cell_count"] == len(cells) and ch["cells_offset"] == 0
    assert len(ch["cells"]) == 1000
    assert [(c["cell"][0], c["cell"][1], c["old"], c["new"]) for c in ch["cells"]] == cells[:1000]
    s = ch["delta"]
    assert s["count"] == len(cells)
    assert s["max_abs"] == pytest.approx(max(abs(x) for x in deltas), abs=1e-9)
    assert s["mean"] == pytest.approx(sum(deltas) / len(deltas), abs=1e-9)
    assert s["min"] == pytest.approx(min(deltas), abs=1e-9) and s["max"] == pytest.approx(max(deltas), abs=1e-9)
    assert s["min"] < 0 < s["max"]


def test_pages_of_one_parameter_join_to_the_full_list(client, big):
    name, v1, v2 = big
    cells, _ = _expected(client, name, v1, v2)
    url = f"/api/calibrations/{name}/diff"
    got = []
    offset = 0
    while True:
        r = client.get(url, params={"from": v1, "to": v2, "parameter": MAP, "cells_offset": offset, "cells_limit": 500})
        assert r.status_code == 200, r.text
        (ch,) = r.json()["changed"]  # only the parameter asked for
        assert ch["cells_offset"] == offset and ch["cell_count"] == len(cells)
        got += [(c["cell"][0], c["cell"][1], c["old"], c["new"]) for c in ch["cells"]]
        if not ch["cells"]:
            break
        offset += len(ch["cells"])
    assert got == cells
    # all at once, when asked for
    ch = client.get(url, params={"from": v1, "to": v2, "cells_limit": 100_000}).json()["changed"][0]
    assert len(ch["cells"]) == len(cells)
    # only the count and the summary
    ch = client.get(url, params={"from": v1, "to": v2, "cells_limit": 0}).json()["changed"][0]
    assert ch["cells"] == [] and ch["cell_count"] == len(cells) and ch["delta"]["count"] == len(cells)


def test_the_reverse_diff_has_the_opposite_summary(client, big):
    name, v1, v2 = big
    fwd = client.get(f"/api/calibrations/{name}/diff", params={"from": v1, "to": v2}).json()["changed"][0]
    rev = client.get(f"/api/calibrations/{name}/diff", params={"from": v2, "to": v1}).json()["changed"][0]
    assert rev["cell_count"] == fwd["cell_count"]
    assert rev["delta"]["mean"] == pytest.approx(-fwd["delta"]["mean"], abs=1e-12)
    assert rev["delta"]["max"] == pytest.approx(-fwd["delta"]["min"], abs=1e-12)
    assert [(c["cell"], c["old"], c["new"]) for c in rev["cells"][:5]] == [
        (c["cell"], c["new"], c["old"]) for c in fwd["cells"][:5]
    ]


def test_a_small_change_lists_every_cell_and_scalars_have_a_summary(client):
    name = "diff-small"
    client.post("/api/calibrations", json={"name": name, "from_calibration": "paper-default", "author": "t"})
    up = client.get(f"/api/calibrations/{name}/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]
    vals = list(up["values"])
    vals[2] += 0.5
    r = client.post(
        f"/api/calibrations/{name}/versions",
        json={
            "base_version": 1,
            "author": "t",
            "message": "m",
            "changes": {"SHFT_Up12_kmh": {"values": vals}, "VEH_MassUnloaded_kg": {"values": 7123.5}},
        },
    )
    assert r.status_code == 201, r.text
    d = client.get(f"/api/calibrations/{name}/diff", params={"from": 1, "to": 2}).json()
    by = {c["parameter"]: c for c in d["changed"]}
    assert by["SHFT_Up12_kmh"]["cells"] == [{"cell": [2], "old": up["values"][2], "new": vals[2]}]
    assert by["SHFT_Up12_kmh"]["cell_count"] == 1 and by["SHFT_Up12_kmh"]["delta"]["max_abs"] == pytest.approx(0.5)
    m = by["VEH_MassUnloaded_kg"]
    old_mass = client.get(f"/api/calibrations/{name}/versions/1").json()["dataset"]["parameters"]["VEH_MassUnloaded_kg"]
    assert m["cells"] == [{"cell": [], "old": old_mass["values"], "new": 7123.5}]
    assert m["delta"]["mean"] == pytest.approx(7123.5 - old_mass["values"])


@pytest.mark.parametrize(
    ("params", "status", "word"),
    [
        ({"cells_limit": -1}, 422, "cells_limit"),
        ({"cells_limit": 100_001}, 422, "cells_limit"),
        ({"cells_offset": -5}, 422, "cells_offset"),
        ({"parameter": "NO_SUCH_MAP"}, 404, "NO_SUCH_MAP"),
    ],
)
def test_bad_paging_is_a_clear_4xx(client, big, params, status, word):
    name, v1, v2 = big
    r = client.get(f"/api/calibrations/{name}/diff", params={"from": v1, "to": v2, **params})
    assert r.status_code == status, r.text
    assert word in r.text
