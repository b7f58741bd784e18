"""Speed of the workbench's large tables in the browser (issue 16, point 4), against a real uvicorn server.

Starts ``uvicorn backend.main:app`` on a temporary SQLite database, makes a calibration whose gradient-
compensation map is 256 × 256, and measures in Debian's Chromium (Playwright, headless, 1366 × 768):

``open``
    navigation to the editor on the map → the view is ready with the grid in the DOM, as the page measures
    it (``window.__shiftcal.readyAt``; the heat map follows after a paint) (goal ≤ 1,000 ms);
``cursor``
    one arrow-key step of the cursor, mean over steps that scroll the map (goal ≤ 50 ms);
``3-D``
    the 3-D view of the map (goal ≤ 1,000 ms): the Canvas 2D surface (``frontend/js/components/surface3d.js``)
    shown for the map, decimation and the paint that follows included; also printed: one turn of the view
    (a drag step), navigation → 3-D view drawn, and once per run plotly's WebGL surface of the same decimated
    mesh in the same page, which the view used before (software WebGL: seconds);
``diff``
    the diff view of two versions of the 256 × 256 map (all cells changed), navigation → the grid painted
    with its first changed cell, as the page measures it (``window.__shiftcal.diff.shownAt``; the Δ heat
    map follows) (goal ≤ 1,000 ms); the wall time polled from outside is printed too.
``compare``
    the compare view of three 60 s runs of ``hill-10deg`` (22, 14.4 and 8 t, adaptive, 6,000 samples each), as
    the page measures it (``window.__shiftcal.compare.total_ms``: navigation → every panel drawn, the estimates'
    ±2σ bands and "not yet known" spans included) (goal ≤ 1,000 ms); its reference is the same view with
    the mass and gradient panels removed, so the ratio is what those two panels cost.

Every figure is printed in ms and as a ratio to a reference measured in the same run, so that a loaded
machine shows as a slow reference rather than as a slow map: open and cursor against the same on a
6-point curve (``SHFT_Up12_kmh``) of the same calibration, 3-D against the surface of paper-default's
9 × 7 map, diff against the calibrations view with an empty diff, compare against the same runs without the
mass and gradient panels. The diff's time is also split into
waiting for the server's diff and drawing it.

Sign-in is on as in production: the server's first start creates ``admin``; the data is made with an API
token of ``admin`` (``shiftcal user token``) and the browser signs in with the password. Chromium gets the
browser tests' flags (``--disable-gpu``: WebGL falls back to SwiftShader; ``--use-angle=swiftshader``,
``--enable-unsafe-swiftshader`` and ``--use-gl=egl`` give the same renderer here).

Usage::

    python bench/ui_speed.py [--repeat 3] [--size 256] [--no-plotly-3d] [--compare-only] [--against-frontend DIR]
                             [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): a 16 × 16 map, one repeat, without plotly's
WebGL comparison; the goals are printed but not judged. Without Chromium or Playwright it prints
``skipped: ...`` and exits 0.

``--against-frontend DIR`` measures the compare view of a second frontend (e.g. ``git archive`` of an
earlier commit, its ``frontend/`` folder) served by a second server on the same database, each repeat
alternating between the two, so that a change is measured before/after under the same load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench import live_server  # noqa: E402

CHROMIUM = os.environ.get("SHIFTCAL_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ADMIN_PASSWORD = "ui-bench-admin-pw"
MAP = "GEST_DaccComp_mps2"
CURVE = "SHFT_Up12_kmh"
GOALS_MS = {"open": 1000.0, "cursor": 50.0, "3-D": 1000.0, "diff": 1000.0, "compare": 1000.0}
COMPARE_MASSES_KG = (22000.0, 14400.0, 8000.0)
COMPARE_PANELS_KEY = "shiftcal.comparePanels"  # the compare view's panel choice in local storage


def start_server(tmp: Path, frontend: Path | None = None) -> tuple[subprocess.Popen, str, dict]:
    env = {"SHIFTCAL_DATABASE_URL": f"sqlite:///{tmp / 'bench.sqlite3'}", "SHIFTCAL_ADMIN_PASSWORD": ADMIN_PASSWORD}
    if frontend is not None:
        env["SHIFTCAL_FRONTEND_DIR"] = str(frontend.resolve())
    return live_server.start_server(env)


def wait_simulator(base: str, timeout_s: float = 300.0) -> str:
    """Waits until the server's simulator has finished warming up (its compile would slow every request)."""
    deadline = time.monotonic() + timeout_s
    state = "?"
    while time.monotonic() < deadline:
        state = httpx.get(f"{base}/api/health", timeout=10).json().get("simulator", "?")
        if state != "warming":
            return state
        time.sleep(1.0)
    return state


def api_token(env: dict) -> str:
    """A personal API token of ``admin`` on the server's database (``shiftcal user token``)."""
    out = subprocess.run(
        [sys.executable, "-m", "backend.cli", "user", "token", "admin", "--label", "ui bench", "--days", "1"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return out.stdout.strip()


def make_big(base: str, size: int, token: str) -> tuple[str, int, int]:
    """A copy of paper-default with a size × size map; returns (name, version, version with every cell changed)."""
    c = httpx.Client(base_url=base, timeout=120, headers={"Authorization": f"Bearer {token}"})
    name = "bench-big"
    c.post(
        "/api/calibrations",
        json={"name": name, "from_calibration": "paper-default", "author": "bench", "message": "copy"},
    )
    v = c.get(f"/api/calibrations/{name}").json()["head_version"]
    p = c.get(f"/api/calibrations/{name}/versions/{v}").json()["dataset"]["parameters"][MAP]
    x = np.linspace(p["x"][0], p["x"][-1], size).round(3).tolist()
    y = np.linspace(p["y"][0], p["y"][-1], size).round(5).tolist()
    gx, gy = np.meshgrid(x, y)
    vals = 0.5 * np.sin(gx / 3000.0) * np.cos(gy * 0.5)
    body = {
        "base_version": v,
        "author": "bench",
        "message": "big",
        "changes": {MAP: {"x": x, "y": y, "values": vals.round(6).tolist()}},
    }
    v1 = c.post(f"/api/calibrations/{name}/versions", json=body).json()["number"]
    body = {
        "base_version": v1,
        "author": "bench",
        "message": "every cell",
        "changes": {MAP: {"values": (vals + 0.01).round(6).tolist()}},
    }
    v2 = c.post(f"/api/calibrations/{name}/versions", json=body).json()["number"]
    return name, v1, v2


def make_runs(base: str, token: str) -> list[int]:
    """Three runs of ``hill-10deg`` (adaptive, noise on) at the masses of ``COMPARE_MASSES_KG``."""
    c = httpx.Client(base_url=base, timeout=600, headers={"Authorization": f"Bearer {token}"})
    ids = []
    for m in COMPARE_MASSES_KG:
        body = {
            "scenario": "hill-10deg",
            "calibration": "paper-default",
            "strategy": "adaptive",
            "mass_kg": m,
            "seed": 0,
        }
        r = c.post("/api/simulations", json=body)
        if r.status_code != 201:
            raise SystemExit(f"could not run {body}: {r.status_code} {r.text}")
        ids.append(r.json()["id"])
    return ids


def timed_compare(page, base: str, ids: list[int], removed: list[str]) -> float:
    """The compare view's own total (navigation → drawn) of ``ids`` with the panels ``removed``, ms (its draw
    time, figure built → drawn, goes to ``draws``)."""
    page.goto("about:blank")
    page.goto(f"{base}/#/run")
    page.wait_for_function("document.getElementById('app').dataset.ready === '1'", timeout=60_000)
    page.evaluate(
        "([k, removed]) => localStorage.setItem(k, JSON.stringify({removed, added: []}))", [COMPARE_PANELS_KEY, removed]
    )
    page.evaluate("window.__shiftcal.compare = null")
    page.evaluate(f"location.hash = '#/compare?runs={','.join(map(str, ids))}'")
    page.wait_for_function("window.__shiftcal.compare !== null", timeout=60_000, polling=10)
    f = page.evaluate("window.__shiftcal.compare")
    page.evaluate("(k) => localStorage.removeItem(k)", COMPARE_PANELS_KEY)
    draws.setdefault(page, []).append(float(f["draw_ms"]))
    fetches.setdefault(page, []).append(float(f["fetch_ms"]))
    return float(f["total_ms"])


fetches: dict = {}
"""The compare view's fetch time (navigation → traces and plotly loaded, ms), by page."""
draws: dict = {}
"""The compare view's draw time (figure built → drawn, ms) of every measurement, by page."""


OPEN_JS = """() => { const a = document.getElementById('app'); const g = document.querySelector('[data-testid="table-grid"] td.val');
    return a && a.dataset.ready === '1' && a.dataset.route === location.hash && !!g; }"""


def timed_goto(page, url: str, ready_js: str, timeout_ms: int = 60_000, page_clock: bool = False) -> float:
    """ms from starting a navigation (a fresh document) to `ready_js` being true.

    With ``page_clock`` the page's own figure: ``window.__shiftcal.readyAt`` (ms from its navigation start to
    the view being ready, grid in the DOM), which leaves out the polling and the plot that follows.
    """
    page.goto("about:blank")
    t0 = time.perf_counter()
    page.goto(url)
    page.wait_for_function(ready_js, timeout=timeout_ms, polling=10)
    wall = (time.perf_counter() - t0) * 1000.0
    return float(page.evaluate("window.__shiftcal.readyAt")) if page_clock else wall


CURSOR_JS = """(n) => { const g = document.querySelector('[data-testid="table-grid"]');
    const first = g.querySelector('td.val'); first.dispatchEvent(new MouseEvent('mousedown', {bubbles: true}));
    const keys = ['ArrowDown', 'ArrowRight'];
    const t0 = performance.now();
    for (let i = 0; i < n; i += 1) g.dispatchEvent(new KeyboardEvent('keydown', {key: keys[i % 2], bubbles: true}));
    const cur = g.querySelector('td.cursor');  // the step is done when the cursor cell is in the DOM
    return [(performance.now() - t0) / n, cur ? cur.dataset.cell : null]; }"""

SURFACE_JS = """async () => { const d = document.querySelector('[data-testid="param-plot-3d"]');
    const heat = document.querySelector('[data-testid="param-plot"]');
    // the 3-D view is drawn before the heat map; measured once plotly has drawn that too (no overlap)
    for (let i = 0; i < 800 && !(d.surface && d.dataset.ready === '1' && heat && heat.data); i += 1) await new Promise((r) => setTimeout(r, 25));
    const sv = d.surface; const p = sv.p;
    const paint = () => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    await paint();
    const t0 = performance.now();
    sv.setMap(p);  // decimate the full map, project, sort and fill the mesh
    await paint();
    const t1 = performance.now();
    sv.view.az += 0.2; sv.draw();  // one step of a drag
    await paint();
    return [t1 - t0, performance.now() - t1, d.dataset.mesh, d.dataset.source, window.__shiftcal.surface.ms]; }"""

# plotly's WebGL surface of the same decimated mesh in the same page (what the 3-D view drew before)
PLOTLY_3D_JS = """async () => { const d = document.querySelector('[data-testid="param-plot-3d"]'); const sv = d.surface;
    const z = sv.mesh.iy.map((j) => sv.mesh.ix.map((i) => sv.p.values[j][i]));
    const m = await import('/static/js/components/plots.js'); const P = await m.ensurePlotly();
    const host = document.createElement('div'); host.style.cssText = 'width:600px;height:270px;position:fixed;left:0;top:0';
    document.body.append(host);
    const t0 = performance.now();
    await P.react(host, [{ type: 'surface', z, showscale: false }], { margin: { l: 0, r: 0, t: 0, b: 0 } });
    while (!host.querySelector('.gl-container canvas')) await new Promise((r) => requestAnimationFrame(r));
    await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
    const ms = performance.now() - t0; P.purge(host); host.remove(); return [ms, m.webglInfo().renderer]; }"""

SURFACE_READY_JS = """() => { const d = document.querySelector('[data-testid="param-plot-3d"]');
    return !!d && d.dataset.ready === '1' && !!d.surface && location.hash.includes(d.surface.p.name || '~'); }"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--no-plotly-3d", action="store_true", help="skip the plotly WebGL comparison (seconds)")
    ap.add_argument("--compare-only", action="store_true", help="measure only the compare view (no big map)")
    ap.add_argument("--against-frontend", type=Path, help="a second frontend folder: its compare view, alternating")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: 16 x 16, one repeat, no plotly 3-D")
    args = ap.parse_args(argv)
    if args.smoke:
        args.size, args.repeat, args.no_plotly_3d = 16, 1, True
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("skipped: Playwright is not installed (pip install playwright); ui_speed drives Chromium with it")
        return 0
    if not Path(CHROMIUM).is_file():
        print(f"skipped: no Chromium at {CHROMIUM} (apt-get install chromium, or set SHIFTCAL_CHROMIUM)")
        return 0

    with tempfile.TemporaryDirectory(prefix="shiftcal-ui-bench-") as tmp:
        proc, base, env = start_server(Path(tmp))
        other = None
        try:
            token = api_token(env)
            name, v1, v2 = ("", 0, 0) if args.compare_only else make_big(base, args.size, token)
            wait_simulator(base)
            runs = make_runs(base, token)
            if args.against_frontend is not None:
                other = start_server(Path(tmp), frontend=args.against_frontend)
            results: dict[str, list[tuple[float, float]]] = {k: [] for k in GOALS_MS}
            diff_split: list[dict] = []
            turns: list[tuple[float, float]] = []
            nav_3d: list[float] = []
            diff_wall: list[float] = []
            against: list[tuple[float, float]] = []
            load = [os.getloadavg()[0]]
            with sync_playwright() as p:
                b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                # bypass_csp: wait_for_function evaluates its predicate with eval(), which the app's policy forbids
                ctx = b.new_context(viewport={"width": 1366, "height": 768}, bypass_csp=True)
                r = ctx.request.post(f"{base}/api/auth/login", data={"name": "admin", "password": ADMIN_PASSWORD})
                if not r.ok:
                    raise SystemExit(f"sign-in failed: {r.status} {r.text()}")
                page = ctx.new_page()
                page.goto(f"{base}/#/calibrations")  # warm the module and plotly caches once
                page.wait_for_function("document.getElementById('app').dataset.ready === '1'", timeout=60_000)
                plotly_ms, renderer, cell, mesh, source = None, "", None, None, None
                if not args.compare_only:
                    big_url = f"{base}/#/edit/{name}/{v1}?param={MAP}"
                    for _ in range(args.repeat):
                        ref_url = f"{base}/#/edit/{name}/{v1}?param={CURVE}"
                        t_big = timed_goto(page, big_url, OPEN_JS, page_clock=True)
                        c_big, cell = page.evaluate(CURSOR_JS, 40)
                        s_big, turn_big, mesh, source, _ = page.evaluate(SURFACE_JS)
                        t_ref = timed_goto(page, ref_url, OPEN_JS, page_clock=True)
                        c_ref, _ = page.evaluate(CURSOR_JS, 40)
                        results["open"].append((t_big, t_ref))
                        results["cursor"].append((c_big, c_ref))
                        # 3-D: the reference is the 3-D surface of paper-default's 9 × 7 map of the same parameter
                        page.goto(f"{base}/#/edit/paper-default/1?param={MAP}")
                        page.wait_for_function(OPEN_JS, timeout=60_000)
                        s_ref, turn_ref, *_ = page.evaluate(SURFACE_JS)
                        results["3-D"].append((s_big, s_ref))
                        turns.append((turn_big, turn_ref))
                        nav_3d.append(timed_goto(page, big_url, SURFACE_READY_JS))
                        d_wall = timed_goto(
                            page,
                            f"{base}/#/calibrations/{name}?from={v1}&to={v2}",
                            f"() => !!document.querySelector('[data-testid=\"diff-param-{MAP}\"] td.diffcell')"
                            " && window.__shiftcal.diff && window.__shiftcal.diff.shownAt !== undefined",
                        )
                        split = page.evaluate("window.__shiftcal.diff")
                        # the page's own clock: navigation start → the grid painted with the first change
                        d_big = float(split["shownAt"])
                        diff_wall.append(d_wall)
                        d_ref = timed_goto(
                            page,
                            f"{base}/#/calibrations/{name}?from={v2}&to={v2}",
                            "() => { const a = document.getElementById('app'); return a.dataset.ready === '1'"
                            " && a.dataset.route === location.hash; }",
                            page_clock=True,
                        )
                        results["diff"].append((d_big, d_ref))
                        diff_split.append(split)
                        load.append(os.getloadavg()[0])
                    # once: plotly's WebGL surface of the same mesh, as the 3-D view drew it before
                    plotly_ms, renderer = None, ""
                    if not args.no_plotly_3d:
                        page.goto(big_url)
                        page.wait_for_function(SURFACE_READY_JS, timeout=60_000)
                        plotly_ms, renderer = page.evaluate(PLOTLY_3D_JS)
                estimate_panels = ["mass", "grade"]
                timed_compare(page, base, runs, [])  # plotly and the traces' first fetch once
                page_b = None
                if other is not None:
                    ctx_b = b.new_context(viewport={"width": 1366, "height": 768}, bypass_csp=True)
                    rb = ctx_b.request.post(
                        f"{other[1]}/api/auth/login", data={"name": "admin", "password": ADMIN_PASSWORD}
                    )
                    if not rb.ok:
                        raise SystemExit(f"sign-in on the second server failed: {rb.status} {rb.text()}")
                    page_b = ctx_b.new_page()
                    timed_compare(page_b, other[1], runs, [])
                for _ in range(args.repeat):
                    full = timed_compare(page, base, runs, [])
                    ref = timed_compare(page, base, runs, estimate_panels)
                    results["compare"].append((full, ref))
                    if page_b is not None:
                        full_b = timed_compare(page_b, other[1], runs, [])
                        ref_b = timed_compare(page_b, other[1], runs, estimate_panels)
                        against.append((full_b, ref_b))
                    load.append(os.getloadavg()[0])
                b.close()
            print(
                f"ShiftCal UI speed, {args.size} × {args.size} map vs a reference measured in the same run, "
                f"median of {args.repeat}, Chromium headless 1366 × 768, load average {min(load):.1f}–{max(load):.1f}"
            )
            print(f"{'what':<8} {'ms':>9} {'ref ms':>9} {'ratio':>7} {'goal ms':>8}  verdict")
            for k, vals in results.items():
                if not vals:
                    continue
                big = statistics.median(v[0] for v in vals)
                ref = statistics.median(v[1] for v in vals)
                ok = "ok" if big <= GOALS_MS[k] else "OVER"
                print(f"{k:<8} {big:>9.1f} {ref:>9.1f} {big / max(ref, 1e-9):>7.2f} {GOALS_MS[k]:>8.0f}  {ok}")
            if against:
                big = statistics.median(v[0] for v in against)
                ref = statistics.median(v[1] for v in against)
                mine = statistics.median(v[0] for v in results["compare"])
                print(
                    f"compare of {args.against_frontend}: {big:.1f} ms, reference {ref:.1f} ms, ratio "
                    f"{big / max(ref, 1e-9):.2f}; this frontend / that one: {mine / max(big, 1e-9):.3f} "
                    f"(alternating, same runs, same load)"
                )
                # draw only (figure built → drawn), all panels: every other measurement of each page is the full view
                d_mine = statistics.median(draws[page][1::2])
                d_other = statistics.median(draws[page_b][1::2])
                f_mine = statistics.median(fetches[page][1::2])
                f_other = statistics.median(fetches[page_b][1::2])
                print(
                    f"compare draw, all panels: this frontend {d_mine:.1f} ms, that one {d_other:.1f} ms, "
                    f"ratio {d_mine / max(d_other, 1e-9):.3f}; fetch (waiting for the server): {f_mine:.1f} ms "
                    f"and {f_other:.1f} ms"
                )
            print(
                "(open/cursor reference: the 6-point curve; 3-D reference: paper-default's 9 × 7 map; "
                f"diff reference: the calibrations view with an empty diff; cursor: last cell {cell}; compare: "
                f"3 runs of hill-10deg at {', '.join(f'{m / 1000:g}' for m in COMPARE_MASSES_KG)} t, reference: the same "
                "without the mass and gradient panels)"
            )
            if not turns:
                return 0
            tb = statistics.median(t[0] for t in turns)
            tr = statistics.median(t[1] for t in turns)
            print(
                f"3-D: Canvas 2D mesh {mesh} of the {source} map; one turn of the view {tb:.1f} ms "
                f"(9 × 7: {tr:.1f} ms, ratio {tb / max(tr, 1e-9):.2f}); navigation → 3-D view drawn "
                f"{statistics.median(nav_3d):.0f} ms"
            )
            if plotly_ms is not None:
                s_big = statistics.median(v[0] for v in results["3-D"])
                print(
                    f"3-D for comparison: plotly's WebGL surface of the same {mesh} mesh {plotly_ms:.0f} ms "
                    f"({plotly_ms / max(s_big, 1e-9):.0f} × the Canvas 2D view; renderer {renderer or 'none'})"
                )
            if diff_split and all(diff_split):
                f = statistics.median(d["fetch_ms"] for d in diff_split)
                r = statistics.median(d["render_ms"] for d in diff_split)
                g = statistics.median(d.get("paint_ms") or 0.0 for d in diff_split)
                s0 = statistics.median(d["started_at"] for d in diff_split)
                print(
                    f"diff of {diff_split[0]['cells']} changed cells: {s0:.0f} ms navigation → the rest of the view is "
                    f"drawn (calibration list, version history; the diff is asked for beside them), {f:.0f} ms more "
                    f"waiting for the server's diff and the "
                    f"two versions (GET …/diff, …/versions/n), {r:.0f} ms building the view, {g:.0f} ms painting "
                    f"the grid's first window; the Δ heat map follows (polled from outside, navigation → first change "
                    f"in the DOM: {statistics.median(diff_wall):.0f} ms)"
                )
        finally:
            live_server.stop_server(proc)
            if other is not None:
                live_server.stop_server(other[0])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
