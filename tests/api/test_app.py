"""Health, static files, JSON errors and the OpenAPI document."""

from __future__ import annotations

from pathlib import Path

from backend.main import plotly_js

REPO = Path(__file__).resolve().parents[2]

OPERATION_IDS = {
    "health",
    "list_scenarios",
    "get_scenario",
    "create_simulation",
    "list_simulations",
    "get_simulation",
    "get_trace",
    "compare_runs",
    "create_sweep",
    "get_sweep",
    "sweep_events",
}


def test_health_reports_database_and_simulator(client):
    r = client.get("/api/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok" and body["database"] == "ok"
    assert body["version"] and body["simulator"] in {"cold", "warming", "ready"}
    assert body["queued_simulations"] == 0


def test_first_start_seeds_paper_default(client):
    from sqlmodel import Session

    from calib_store import repository

    with Session(client.app.state.engine) as s:
        names = [c.name for c in repository.list_calibrations(s)]
    assert names == ["paper-default"]


def test_dashboard_and_static_files(client):
    index = REPO / "frontend" / "index.html"
    r = client.get("/")
    if index.is_file():
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        assert r.content == index.read_bytes()
        assert client.get("/static/index.html").content == index.read_bytes()
    else:
        assert r.status_code == 404 and "index.html" in r.json()["detail"]
    assert client.get("/static/no-such-file.js").status_code == 404


def test_plotly_is_served_from_the_python_package(client):
    r = client.get("/vendor/plotly.min.js")
    assert r.status_code == 200 and "javascript" in r.headers["content-type"]
    assert r.content == plotly_js().read_bytes()
    assert b"plotly.js" in r.content[:500]


def test_unknown_api_path_is_json_404(client):
    r = client.get("/api/no/such/thing")
    assert r.status_code == 404 and r.json() == {"detail": "Not Found"}


def test_openapi_has_stable_operation_ids_and_examples(client):
    spec = client.get("/openapi.json").json()
    ops = {op["operationId"]: (path, method, op) for path, item in spec["paths"].items() for method, op in item.items()}
    assert set(ops) >= OPERATION_IDS
    _, _, create = ops["create_simulation"]
    examples = create["requestBody"]["content"]["application/json"]["examples"]
    assert {"hill_baseline", "hill_adaptive", "custom"} <= set(examples)
    assert examples["hill_baseline"]["value"]["scenario"] == "hill-10deg"
    _, _, sweep = ops["create_sweep"]
    assert "hill_grid" in sweep["requestBody"]["content"]["application/json"]["examples"]
    assert "text/event-stream" in ops["sweep_events"][2]["responses"]["200"]["content"]


def test_docs_load_nothing_from_the_internet(client):
    import re

    for page in ("/docs", "/redoc"):
        html = client.get(page).text
        urls = re.findall(r"""(?:src|href)=['"]([^'"]+)['"]""", html) + re.findall(r"url: '([^']+)'", html)
        assert urls, html
        assert not [u for u in urls if u.startswith(("http:", "https:", "//"))], (page, urls)
        for u in urls:
            if u.startswith("/vendor/"):
                assert client.get(u).status_code == 200, u


def test_validation_errors_name_the_field(client):
    r = client.get("/api/simulations", params={"version": "two"})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail["message"].startswith("query.version:")
    assert detail["problems"][0]["field"] == "query.version"
