"""Sign-in in the browser: sign out, sign in as an engineer on the sign-in page, edit a table, and see one's own
name in the version history; personal API tokens in the account view; the audit log view; and the dashboard
running under its Content-Security-Policy (no bypass) without a single violation."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.browser.conftest import VIEWPORT, shot, sign_in, wait_hash, wait_ready

pytestmark = pytest.mark.browser

ENGINEER, ENGINEER_PASSWORD = "erika", "erika-pass-2026"
CAL = "auth-demo"
PARAM = "SHFT_Up12_kmh"


@pytest.fixture(scope="module")
def engineer(api):
    r = api.post(
        "/api/users",
        json={"name": ENGINEER, "role": "engineer", "password": ENGINEER_PASSWORD, "display_name": "Erika M."},
    )
    assert r.status_code in (201, 409), r.text
    r = api.post("/api/calibrations", json={"name": CAL, "from_calibration": "paper-default"})
    assert r.status_code in (201, 409), r.text
    return ENGINEER


def _topbar_user(page) -> str:
    loc = page.locator('[data-testid="user-name"]')
    loc.wait_for()
    return loc.inner_text()


def test_sign_in_edit_and_see_own_name_in_history(page, api, engineer, console, artifacts):
    console.allow(r"status of 401")  # the sign-in page asks /api/auth/me first and is told: not signed in
    page.goto("/")
    wait_ready(page, "calibrations")
    assert _topbar_user(page).startswith("Administrator")
    assert page.locator("#author-input").count() == 0, "no free-text author field any more"
    page.locator('[data-testid="sign-out"]').click()
    page.locator('[data-testid="login-name"]').wait_for()
    shot(page, artifacts, "auth-01-sign-in")
    # a wrong password is told so, and nothing else happens
    page.fill('[data-testid="login-name"]', engineer)
    page.fill('[data-testid="login-password"]', "not-her-password")
    page.locator('[data-testid="login-submit"]').click()
    err = page.locator('[data-testid="login-error"]')
    err.wait_for()
    assert "Wrong name or password" in err.inner_text()
    page.fill('[data-testid="login-password"]', ENGINEER_PASSWORD)
    page.locator('[data-testid="login-submit"]').click()
    wait_ready(page, "calibrations")
    assert _topbar_user(page).startswith("Erika M.") and "engineer" in _topbar_user(page)

    n = api.get(f"/api/calibrations/{CAL}").json()["head_version"]
    old = api.get(f"/api/calibrations/{CAL}/versions/{n}").json()["dataset"]["parameters"][PARAM]["values"]
    page.goto(f"/#/edit/{CAL}/{n}?param={PARAM}")
    wait_ready(page, "edit")
    new_value = round(old[3] + 0.5, 2)
    page.locator('[data-testid="table-grid"] td[data-cell="v:3"]').click()
    page.keyboard.type(str(new_value))
    page.keyboard.press("Enter")
    page.locator('[data-testid="save-version"]').click()
    dialog = page.locator("dialog.modal")
    assert f"author {engineer}" in dialog.inner_text(), "the save dialog names the signed-in user"
    page.fill("#save-message", "later 1→2 upshift at 60 % pedal")
    page.locator('[data-testid="confirm-save"]').click()
    wait_hash(page, f"#/edit/{CAL}/{n + 1}?param={PARAM}")
    wait_ready(page, "edit")  # the editor re-renders on the new version before we leave it

    page.goto(f"/#/calibrations/{CAL}")
    wait_ready(page, "calibrations")
    row = page.locator(f'[data-testid="version-row-{n + 1}"]')
    row.wait_for()
    assert engineer in row.inner_text() and "later 1→2 upshift" in row.inner_text()
    # an engineer may not release: the button is not offered (and the server would refuse)
    assert page.locator(f'[data-testid="release-v{n + 1}"]').count() == 0
    shot(page, artifacts, "auth-02-history-own-name")
    v = api.get(f"/api/calibrations/{CAL}/versions/{n + 1}").json()
    assert v["author"] == engineer and v["dataset"]["parameters"][PARAM]["values"][3] == new_value
    entry = api.get("/api/audit", params={"actor": engineer, "action": "create_version"}).json()[0]
    assert entry["content_hash"] == v["content_hash"] and entry["client"] == "127.0.0.1"


def test_personal_api_token_created_used_and_revoked(page, api, server, artifacts):
    import httpx

    page.goto("/#/account")
    wait_ready(page, "account")
    assert page.locator('[data-testid="account-name"]').inner_text() == "admin"
    page.fill('[data-testid="token-label"]', "CI pipeline")
    page.select_option('[data-testid="token-scope"]', "viewer")
    page.locator('[data-testid="create-token"]').click()
    secret = page.locator('[data-testid="new-token"]').inner_text().strip()
    assert secret.startswith("sc_")
    shot(page, artifacts, "auth-03-new-token")
    page.locator('[data-testid="token-done"]').click()
    h = {"Authorization": f"Bearer {secret}"}
    me = httpx.get(f"{server}/api/auth/me", headers=h).json()
    assert (me["name"], me["role"]) == ("admin", "viewer")
    assert httpx.post(f"{server}/api/calibrations", json={"name": "x"}, headers=h).status_code == 403
    tid = next(t["id"] for t in api.get("/api/auth/tokens").json() if t["label"] == "CI pipeline" and t["active"])
    row = page.locator(f'[data-testid="token-{tid}"]')
    assert "CI pipeline" in row.inner_text() and "viewer" in row.inner_text()
    page.locator(f'[data-testid="revoke-{tid}"]').click()
    row.locator(".badge", has_text="revoked").wait_for()
    r = httpx.get(f"{server}/api/auth/me", headers=h)
    assert r.status_code == 401 and "revoked" in r.json()["detail"]
    shot(page, artifacts, "auth-04-account")


def test_audit_log_view(page, api, engineer, artifacts):
    page.goto("/#/audit")
    wait_ready(page, "audit")
    badge = page.locator('[data-testid="audit-chain"]')
    assert "chain intact" in badge.inner_text()
    table = page.locator('[data-testid="audit-table"]')
    assert "create_calibration" in table.inner_text() and "admin" in table.inner_text()
    shot(page, artifacts, "auth-05-audit")
    with page.expect_download() as dl:
        page.locator('[data-testid="audit-csv"]').click()
    text = Path(dl.value.path()).read_text(encoding="utf-8")
    assert text.startswith("id,at,actor,role,action,target,outcome,client,content_hash,details,prev_hash,entry_hash")
    assert len(text.splitlines()) - 1 == api.get("/api/audit/verify").json()["entries"]


def test_dashboard_runs_under_its_content_security_policy(browser, server, api, engineer, artifacts):
    """No bypass here: every view renders and plots, and the browser reports no CSP violation."""
    ctx = browser.new_context(viewport=VIEWPORT, base_url=server)
    violations, errors = [], []
    try:
        sign_in(ctx, server)
        pg = ctx.new_page()
        pg.on(
            "console",
            lambda m: (
                (violations if "Content Security Policy" in m.text else errors).append(m.text)
                if m.type in ("error", "warning")
                else None
            ),
        )
        pg.on("pageerror", lambda e: errors.append(str(e)))
        n = api.get(f"/api/calibrations/{CAL}").json()["head_version"]
        for route, ready in [
            ("#/calibrations", '[data-testid="cal-row-paper-default"]'),
            (f"#/edit/{CAL}/{n}?param=GEST_DaccComp_mps2", '[data-testid="param-plot"] .main-svg'),
            (f"#/fuzzy/{CAL}/{n}", '[data-testid="mf-plot-mass"] .main-svg'),
            ("#/run", '[data-testid="calibration-select"]'),
            ("#/account", '[data-testid="tokens-table"]'),
            ("#/audit", '[data-testid="audit-table"]'),
        ]:
            pg.goto(f"/{route}")
            pg.locator(ready).first.wait_for(timeout=30_000)
        shot(pg, artifacts, "auth-06-under-csp")
        assert pg.evaluate("document.getElementById('app').dataset.ready") == "1"
    finally:
        ctx.close()
    assert not violations, violations
    assert not [e for e in errors if "status of 4" not in e], errors


def test_admin_deletes_a_released_calibration_with_a_reason(page, api, console):
    console.allow(r"status of 422")
    name = "to-be-deleted"
    assert api.post("/api/calibrations", json={"name": name}).status_code == 201
    assert api.post(f"/api/calibrations/{name}/versions/1/release").status_code == 200
    page.goto(f"/#/calibrations/{name}")
    wait_ready(page, "calibrations")
    page.locator('[data-testid="delete-calibration"]').click()
    assert "v1 is released" in page.locator("dialog.modal").inner_text()
    page.locator('[data-testid="confirm-delete"]').click()  # no reason: refused, nothing deleted
    page.locator(".toast", has_text="reason").wait_for()
    assert api.get(f"/api/calibrations/{name}").status_code == 200
    page.locator('[data-testid="delete-calibration"]').click()
    page.fill("#delete-reason", "wrong vehicle variant")
    page.locator('[data-testid="confirm-delete"]').click()
    page.locator(f'[data-testid="cal-row-{name}"]').wait_for(state="detached")
    assert api.get(f"/api/calibrations/{name}").status_code == 404
    entry = api.get("/api/audit", params={"action": "delete_calibration"}).json()[0]
    assert entry["actor"] == "admin" and "wrong+vehicle+variant" in entry["details"]["query"]
