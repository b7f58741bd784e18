"""The 10° hill at 22 t, baseline against adaptive, run and compared through the API (paper Figs. 15–16)."""

from __future__ import annotations

from tests.api.conftest import HILL


def _run(client, strategy):
    r = client.post(
        "/api/simulations", json={"scenario": HILL, "strategy": strategy, "mass_kg": 22000, "seed": 0, "noise": True}
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_adaptive_holds_first_gear_on_the_hill_where_baseline_hunts(client):
    base = _run(client, "baseline")
    adap = _run(client, "adaptive")
    cmp = client.get("/api/comparisons", params={"runs": f"{base['id']},{adap['id']}"}).json()
    shifts_b = cmp["shifts"][str(base["id"])]
    shifts_a = cmp["shifts"][str(adap["id"])]

    # baseline: early 1→2 (paper ≈ 11 s), then a 2→1 on the hill at low speed (paper ≈ 26 s, ~5 km/h)
    up_b = [s for s in shifts_b if (s["from_gear"], s["to_gear"]) == (1, 2)]
    down_b = [s for s in shifts_b if (s["from_gear"], s["to_gear"]) == (2, 1)]
    assert up_b and up_b[0]["t_s"] < 20.0
    assert down_b and 20.0 <= down_b[0]["t_s"] <= 35.0 and down_b[0]["speed_kmh"] < 10.0

    # adaptive: stays in 1st through the hill, first upshift late (paper ≈ 38 s), no 2→1
    up_a = [s for s in shifts_a if (s["from_gear"], s["to_gear"]) == (1, 2)]
    assert up_a and up_a[0]["t_s"] > 30.0
    assert not [s for s in shifts_a if (s["from_gear"], s["to_gear"]) == (2, 1)]

    rows = {m["metric"]: m for m in cmp["metrics"]}
    hunting = rows["hunting_count"]
    assert hunting["values"][str(adap["id"])] < hunting["values"][str(base["id"])]
    assert hunting["diff"][str(adap["id"])] < 0
    # the truck never crawls on the hill with adaptive
    assert rows["min_speed_kmh"]["diff"][str(adap["id"])] > 0

    gear_a = cmp["traces"][str(adap["id"])]["gear"]
    t = cmp["t_s"]
    assert all(g == 1 for g, ts in zip(gear_a, t, strict=True) if 20.0 <= ts <= 30.0)
