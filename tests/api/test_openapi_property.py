"""Property test of the whole API from its own OpenAPI schema (schemathesis 4): no 500 on any request.

Bounded to about a minute: few examples per operation, and a server configured with small work limits
(2,000 simulation steps per run, 4 runs per sweep, one sweep at a time) so that generated requests which
are valid still finish quickly.  The sweep event stream is covered by ``test_sweeps.py`` instead (an SSE
stream of a running sweep lasts as long as the sweep).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from backend.main import create_app
from backend.settings import Settings

_TMP = tempfile.TemporaryDirectory(prefix="shiftcal-schemathesis-")
_URL = f"sqlite:///{Path(_TMP.name) / 'prop.sqlite3'}"


def _admin_token() -> str:
    """A personal API token of an admin account on the test database (sign-in is on)."""
    from datetime import timedelta

    from sqlmodel import Session

    from calib_store import accounts
    from calib_store.db import init_db, make_engine

    engine = make_engine(_URL)
    init_db(engine)
    with Session(engine) as session:
        user = accounts.create_user(session, "prop-admin", "admin")
        secret, _ = accounts.issue_token(session, user, lifetime=timedelta(days=1))
    engine.dispose()
    return secret


AUTH = {"Authorization": f"Bearer {_admin_token()}"}
app = create_app(
    Settings(
        database_url=_URL,
        warm_up=False,
        sim_processes=0,
        sweep_workers=0,
        max_sim_steps=2000,
        max_sweep_runs=4,
        max_active_sweeps=1,
        max_upload_bytes=200_000,
    )
)

schema = schemathesis.openapi.from_asgi("/openapi.json", app).exclude(operation_id="sweep_events")


@schemathesis.check
def no_server_error_but_a_full_queue(ctx, response, case):
    """5xx fails, except the documented 503 with ``Retry-After`` when the sweep queue is full (a
    generated sweep can still be running when the next one is posted, e.g. while the kernel compiles)."""
    if response.status_code == 503 and "retry-after" in {k.lower() for k in response.headers}:
        return None
    return not_a_server_error(ctx, response, case)


@schema.parametrize()
@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_error(case):
    case.call_and_validate(
        headers=AUTH, checks=[no_server_error_but_a_full_queue], excluded_checks=[not_a_server_error]
    )
