"""Account writers take SQLite's write lock at BEGIN: a read left open by the caller does not make them fail.

In WAL mode a deferred transaction that has read and then writes fails at once with "database is locked" when
another connection committed in between (the busy timeout does not apply to that upgrade).  Every account
writer therefore ends the caller's read and begins ``BEGIN IMMEDIATE``.
"""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlmodel import Session

from calib_store import accounts
from calib_store.db import init_db, make_engine


@pytest.fixture
def engine(tmp_path):
    eng = make_engine(f"sqlite:///{tmp_path / 'acc.sqlite3'}")
    init_db(eng)
    yield eng
    eng.dispose()


def _stale_read_then_other_writer(engine, session: Session, n: int) -> None:
    """Leave a read transaction open on ``session``, then commit a write from another connection."""
    accounts.count_users(session)  # the caller's read: its snapshot is now older than the next commit
    with Session(engine) as other:
        accounts.create_user(other, f"other-{n}", "viewer")


@pytest.mark.parametrize(
    "writer",
    ["create_user", "update_user", "issue_token", "revoke_token", "save_oidc_state", "purge_expired_sessions"],
)
def test_writer_after_a_stale_read_succeeds(engine, writer):
    with Session(engine) as s:
        alice = accounts.create_user(s, "alice", "engineer")
        _, tok = accounts.issue_token(s, alice, lifetime=timedelta(days=1))
    with Session(engine) as s:
        _stale_read_then_other_writer(engine, s, 1)
        if writer == "create_user":
            u = accounts.create_user(s, "bob", "viewer")
            assert u.name == "bob" and u.role == "viewer"
        elif writer == "update_user":
            assert accounts.update_user(s, "alice", role="releaser").role == "releaser"
        elif writer == "issue_token":
            secret, t = accounts.issue_token(s, alice, lifetime=timedelta(hours=1))
            assert accounts.lookup_token(s, secret)[0].id == t.id
        elif writer == "revoke_token":
            assert accounts.revoke_token(s, tok.id).revoked_at is not None
        elif writer == "save_oidc_state":
            accounts.save_oidc_state(s, "st", "nonce", "verifier")
            assert accounts.pop_oidc_state(s, "st") == ("nonce", "verifier")
        else:
            assert accounts.purge_expired_sessions(s) == 0
    with Session(engine) as s:  # the other connection's account and ours are both stored
        names = {u.name for u in accounts.list_users(s)}
        assert {"alice", "other-1"} <= names
        if writer == "create_user":
            assert "bob" in names


def test_refused_create_leaves_no_lock(engine):
    """A duplicate name is refused, and the lock it took is released (another writer goes on at once)."""
    with Session(engine) as s:
        accounts.create_user(s, "carol", "viewer")
        with pytest.raises(accounts.AlreadyExists):
            accounts.create_user(s, "carol", "viewer")
        assert not s.in_transaction()
    fast = make_engine(engine.url.render_as_string(hide_password=False), busy_timeout_ms=200)
    try:
        with Session(fast) as other:
            assert accounts.create_user(other, "dave", "viewer").name == "dave"
    finally:
        fast.dispose()
