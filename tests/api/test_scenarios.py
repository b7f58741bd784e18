"""GET /api/scenarios and /api/scenarios/{id}."""

from __future__ import annotations

import numpy as np

from backend.sim import list_scenarios


def test_list_has_every_builtin_scenario(client):
    r = client.get("/api/scenarios")
    assert r.status_code == 200
    listed = {s["id"]: s for s in r.json()}
    assert set(listed) == {s.id for s in list_scenarios()}
    hill = listed["hill-10deg"]
    assert hill["default_mass_kg"] == 22000.0 and hill["duration_s"] == 60.0 and hill["dt_s"] == 0.01
    assert set(hill) == {"id", "title", "description", "default_mass_kg", "duration_s", "dt_s"}


def test_hill_profile_is_the_papers_10_degree_hill(client):
    r = client.get("/api/scenarios/hill-10deg")
    assert r.status_code == 200
    sc = r.json()
    t, g = np.asarray(sc["grade"]["t_s"]), np.asarray(sc["grade"]["grade_sin"])
    # sin α 0 until 5 s, 0.1744 (10°) from 20 s to 25 s, back to 0 at 40 s (DOMAIN.md)
    assert np.interp(4.0, t, g) == 0.0
    assert np.interp(22.0, t, g) == 0.1744 == g.max()
    assert np.interp(45.0, t, g) == 0.0
    assert len(sc["pedal"]["t_s"]) == len(sc["pedal"]["pedal_pct"]) >= 1
    assert len(sc["brake"]["t_s"]) == len(sc["brake"]["brake_pct"]) >= 1


def test_unknown_scenario_is_404_listing_the_known_ones(client):
    r = client.get("/api/scenarios/moon-landing")
    assert r.status_code == 404
    assert "moon-landing" in r.json()["detail"] and "hill-10deg" in r.json()["detail"]
