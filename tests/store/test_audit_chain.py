"""The audit log at the store level: concurrent writers never fork the chain; the hash formula is the
documented one."""

from __future__ import annotations

import hashlib
import json
import threading

from sqlmodel import Session

from calib_store import audit
from calib_store.db import init_db, make_engine


def test_concurrent_appends_keep_one_chain(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path / 'audit.sqlite3'}")
    init_db(engine)
    errors: list[str] = []

    def writer(k: int) -> None:
        try:
            for i in range(25):
                with Session(engine) as s:
                    audit.append(s, actor=f"writer-{k}", action="create_version", details={"i": i})
        except Exception as exc:  # noqa: BLE001 - collected and reported below
            errors.append(repr(exc))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    with Session(engine) as s:
        check = audit.verify_chain(s)
        entries = list(audit.iter_entries(s))
    assert check.ok and check.entries == 100
    assert len({e.prev_hash for e in entries}) == 100, "no two entries follow the same predecessor"
    engine.dispose()


def test_entry_hash_is_the_documented_formula(engine):
    with Session(engine) as s:
        e = audit.append(
            s,
            actor="ann",
            role="engineer",
            action="create_version",
            target="/api/x",
            client="10.0.0.7",
            content_hash="ab" * 32,
            details={"number": 2},
        )
    canon = json.dumps(
        [e.at, "ann", "engineer", "create_version", "/api/x", "ok", "10.0.0.7", "ab" * 32, '{"number":2}'],
        separators=(",", ":"),
    )
    assert e.prev_hash == "0" * 64
    assert e.entry_hash == hashlib.sha256(f"{'0' * 64}\n{canon}".encode()).hexdigest()
