"""Fixtures of the browser tests: a real uvicorn server on a temporary database, Debian's Chromium
driven by Playwright, console-error recording, screenshots and performance figures.

Sign-in is on, as in production: the server's first start creates ``admin`` with
``SHIFTCAL_ADMIN_PASSWORD``; ``api`` carries a personal API token of ``admin`` made with
``shiftcal user token``, and ``page`` is signed in through ``POST /api/auth/login`` (session cookie).

Artifacts (screenshots, ``perf.json``) go to ``tests/browser/artifacts/`` (git-ignored).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from bench.live_server import live_server

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"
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
VIEWPORT = {"width": 1366, "height": 768}
ADMIN = "admin"
ADMIN_PASSWORD = "browser-test-admin-pw"


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).resolve().parent
    for item in items:
        if Path(str(item.fspath)).resolve().parent == here:
            item.add_marker(pytest.mark.browser)


@pytest.fixture(scope="session")
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS


@pytest.fixture(scope="session")
def perf(artifacts):
    """Collects performance figures; written to artifacts/perf.json at the end of the session."""
    figures: dict = {}
    yield figures
    path = artifacts / "perf.json"
    old = {}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except ValueError:
            old = {}
    old.update(figures)
    path.write_text(json.dumps(old, indent=2, sort_keys=True))
    print(f"\nperformance figures written to {path}:\n{json.dumps(figures, indent=2, sort_keys=True)}")


@pytest.fixture(scope="session")
def server(tmp_path_factory):
    """Base URL of a uvicorn server (``backend.main:app``) on a fresh SQLite database."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"Chromium not found at {CHROMIUM}")
    tmp = tmp_path_factory.mktemp("server")
    env = dict(
        SHIFTCAL_DATABASE_URL=f"sqlite:///{tmp / 't.sqlite3'}",
        SHIFTCAL_ADMIN_PASSWORD=ADMIN_PASSWORD,
        # tests post runs and sweeps faster than a person would
        SHIFTCAL_SIMULATIONS_PER_MINUTE="100000",
        SHIFTCAL_SWEEPS_PER_MINUTE="100000",
    )
    # a loaded 2-core CI machine: the first start compiles and hashes
    try:
        with live_server(env, cwd=REPO, log_path=tmp / "server.log", startup_s=180) as (base, started_env):
            server_env[base] = started_env
            yield base
    finally:
        shutil.copy(tmp / "server.log", ARTIFACTS / "server.log") if ARTIFACTS.exists() else None


server_env: dict[str, dict] = {}
"""The environment each server was started with (its database), by base URL."""


def cli(server: str, *args: str, stdin: str | None = None) -> str:
    """Run ``shiftcal ARGS`` on the server's database; its standard output."""
    out = subprocess.run(
        [sys.executable, "-m", "backend.cli", *args],
        cwd=REPO,
        env=server_env[server],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return out.stdout


@pytest.fixture(scope="session")
def api(server):
    """An httpx client of the server signed in as ``admin`` with a personal API token."""
    token = cli(server, "user", "token", ADMIN, "--label", "browser tests", "--days", "1").strip()
    with httpx.Client(base_url=server, timeout=120, headers={"Authorization": f"Bearer {token}"}) as client:
        yield client


def sign_in(ctx, server: str, name: str = ADMIN, password: str = ADMIN_PASSWORD) -> None:
    """Sign a browser context in (the session cookie lands in the context's cookie jar)."""
    r = ctx.request.post(f"{server}/api/auth/login", data={"name": name, "password": password})
    assert r.ok, r.text()


@pytest.fixture(scope="session")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


class ConsoleLog:
    """Console errors, uncaught exceptions and failed requests of one page."""

    def __init__(self):
        self.errors: list[str] = []
        self.allowed: list[re.Pattern] = []

    def allow(self, pattern: str) -> None:
        """Accept console errors matching ``pattern`` (e.g. the 422 a test provokes on purpose)."""
        self.allowed.append(re.compile(pattern))

    def unexpected(self) -> list[str]:
        return [e for e in self.errors if not any(p.search(e) for p in self.allowed)]


@pytest.fixture
def console():
    return ConsoleLog()


@pytest.fixture
def page(browser, server, console):
    """A 1366×768 page on the server; fails the test on any console error it did not allow."""
    # bypass_csp: Playwright's wait_for_function evaluates its predicate with eval() inside the page, which
    # the app's Content-Security-Policy forbids; tests/browser/test_auth.py drives the app under its policy
    ctx = browser.new_context(viewport=VIEWPORT, base_url=server, accept_downloads=True, bypass_csp=True)
    sign_in(ctx, server)
    pg = ctx.new_page()
    pg.set_default_timeout(20_000)
    pg.on("console", lambda m: console.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
    pg.on("pageerror", lambda e: console.errors.append(f"pageerror: {e}"))
    # requests cancelled by a navigation (ERR_ABORTED: reloads, downloads, closed event streams) are not failures
    pg.on(
        "requestfailed",
        lambda r: (
            console.errors.append(f"requestfailed: {r.url} {r.failure}")
            if "ERR_ABORTED" not in str(r.failure)
            else None
        ),
    )
    pg.on("response", lambda r: console.errors.append(f"HTTP {r.status} {r.url}") if r.status >= 500 else None)
    yield pg
    ctx.close()
    bad = console.unexpected()
    assert not bad, "console errors:\n" + "\n".join(bad)


def wait_ready(page, view: str | None = None, timeout_ms: int = 20_000) -> None:
    """Waits until the router has finished rendering the view of the current ``location.hash``.

    A view rendered for an earlier hash does not count: after a navigation the hash changes at once,
    the re-render follows on a later task.
    """
    page.wait_for_function(
        """(view) => { const a = document.getElementById('app');
            return !!a && a.dataset.ready === '1' && a.dataset.route === location.hash
                   && (view === null || a.dataset.view === view); }""",
        arg=view,
        timeout=timeout_ms,
    )


def shot(page, artifacts: Path, name: str, full_page: bool = False) -> Path:
    path = artifacts / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    return path


def wait_hash(page, hash_: str, timeout_ms: int = 60_000) -> None:
    """Waits until ``location.hash`` is ``hash_`` (a save navigates to the new version when the server
    answers). On timeout the failure names the hash shown and the toasts on screen."""
    try:
        page.wait_for_function("(h) => location.hash === h", arg=hash_, timeout=timeout_ms)
    except Exception as e:  # playwright TimeoutError: report what the page shows instead
        toasts = page.evaluate("[...document.querySelectorAll('.toast')].map((t) => t.textContent)")
        raise AssertionError(
            f"location.hash is {page.evaluate('location.hash')!r}, not {hash_!r}; toasts: {toasts}"
        ) from e
