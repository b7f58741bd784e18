"""Start-up of the application: database engine and schema, the ``paper-default`` seed, calibration upgrades."""

from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy.engine import Engine
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlmodel import Session

from backend.services.runner import package_version
from backend.settings import Settings

log = logging.getLogger("shiftcal")


def open_database(settings: Settings, engine: Engine | None) -> Engine:
    """Engine, schema (upgraded to the head revision) and the seed, serialised across worker processes."""
    from calib_store.db import init_db, make_engine

    engine = engine if engine is not None else make_engine(settings.database_url)
    with _init_lock(engine):
        applied = init_db(engine)  # the schema revisions (calib_store/migrations): store, run and sweep tables
        if applied:
            log.info("schema upgraded to revision %s (applied %s)", applied[-1], ", ".join(applied))
        _seed(engine)
        _upgrade_calibrations(engine)
        _first_start(engine, settings)
    return engine


def _first_start(engine: Engine, settings: Settings) -> None:
    """Sign-in on and no accounts: create ``admin`` and show a generated password once (stderr and log)."""
    import sys

    from backend.services.auth import ensure_admin

    generated = ensure_admin(engine, settings)
    if generated:
        msg = (
            f"ShiftCal first start: created the account 'admin' with the password  {generated}  "
            "(shown only this once; change it with 'shiftcal user passwd admin')"
        )
        print(msg, file=sys.stderr, flush=True)
        log.warning("first start: created the account 'admin' (its generated password was printed on stderr)")


@contextmanager
def _init_lock(engine: Engine):
    """An exclusive file lock beside an SQLite file database (uvicorn workers start at the same time)."""
    db = engine.url.database if engine.url.get_backend_name() == "sqlite" else None
    if not db or db == ":memory:":
        yield
        return
    import fcntl

    lock_path = Path(db).expanduser().with_name(Path(db).name + ".init-lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _seed(engine: Engine) -> None:
    from backend.tcu.defaults import paper_default_dataset
    from calib_store import repository
    from calib_store.errors import AlreadyExists

    with Session(engine) as session:
        try:
            created = repository.seed_if_empty(session, paper_default_dataset())
        except (AlreadyExists, IntegrityError):  # another worker process seeded it at the same moment
            session.rollback()
            created = None
        except OperationalError as exc:  # locked by a concurrent seeder: it will have seeded
            session.rollback()
            log.warning("seeding skipped: %s", exc)
            created = None
    if created is not None:
        log.info("seeded calibration %r (v%s)", created.name, created.head_version)


def upgrade_changes(head, defaults) -> dict[str, dict]:
    """Parameters to add to a stored dataset so that this release's TCU can run it.

    A parameter this release introduced (absent from ``head``) comes in with its default; one whose
    kind or axes layout changed is replaced by the default. Derived parameters are recomputed by the
    store, and nothing else is touched: the engineer's values stay.
    """
    changes: dict[str, dict] = {}
    for name, p in defaults.parameters.items():
        if p.derived:
            continue
        old = head.parameters.get(name)
        if old is None:
            changes[name] = p.model_dump()
        elif old.kind != p.kind or (old.y is None) != (p.y is None):
            changes[name] = {k: v for k, v in p.model_dump().items() if k != "name"}
    return changes


def _upgrade_calibrations(engine: Engine) -> None:
    """Bring every stored calibration up to this release's parameter set, as a new version.

    Calibrations are never changed in place: each that lacks parameters gets a new version by
    ``ShiftCal`` naming what was added, so an upgrade is visible in the history and can be diffed.
    """
    import backend.sim  # noqa: F401  (import order, as in _seed)
    from backend.tcu.defaults import paper_default_dataset
    from backend.tcu.fuzzy import with_compiled_offset_map
    from calib_store import repository
    from calib_store.errors import StoreError

    defaults = paper_default_dataset()
    with Session(engine) as session:
        for cal in repository.list_calibrations(session):
            if not cal.head_version:
                continue
            info, head = repository.get_version(session, cal.name, cal.head_version)
            changes = upgrade_changes(head, defaults)
            if not changes:
                continue
            names = ", ".join(sorted(changes))
            try:
                v = repository.create_version(
                    session,
                    cal.name,
                    base_version=info.number,
                    author="ShiftCal",
                    message=f"upgrade to ShiftCal {package_version()}: parameters added or reshaped with defaults: "
                    f"{names}"[:2000],
                    changes=changes,
                    derive=with_compiled_offset_map,
                    definitions=True,
                )  # a reshaped parameter gets this release's definition
            except StoreError as exc:  # a concurrent edit or an implausible combination: leave it as it is
                session.rollback()
                log.warning("calibration %r not upgraded: %s", cal.name, exc)
            else:
                log.info("calibration %r upgraded to v%s (%s)", cal.name, v.number, names)
