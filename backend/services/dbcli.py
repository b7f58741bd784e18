"""``shiftcal db upgrade|current``: the database's schema revision from the shell.

The database is ``--database-url`` or, without it, the server's setting (``SHIFTCAL_DATABASE_URL``, the
default file database otherwise).  ``upgrade`` applies the missing revisions (what the server does at every
start; run it before starting several servers on one team database, or to see an upgrade happen), ``current``
prints the revision and changes nothing (``--check``: exit status 1 when the database is not at this release's
head revision).
"""

from __future__ import annotations

import argparse
import sys
import time


def run(args: argparse.Namespace) -> int:
    from backend.settings import get_settings
    from calib_store.db import SchemaError, make_engine, revision_title, revisions, schema_state, upgrade

    url = args.database_url or get_settings().database_url
    out, err = sys.stdout, sys.stderr
    engine = make_engine(url)
    where = engine.url.render_as_string(hide_password=True)
    titles = {s.revision: revision_title(s) for s in revisions()}
    try:
        if args.db_command == "current":
            state = schema_state(engine)
            if state.revision is None:
                print(f"{where}: no schema (an empty database); this release's head is {state.head}", file=out)
            elif state.legacy is not None:
                print(
                    f"{state.revision} (schema {state.legacy} of the releases before Alembic, in "
                    f"calib_schema_migrations; 'shiftcal db upgrade' moves it to the head {state.head})",
                    file=out,
                )
            else:
                mark = " (head)" if state.at_head else f" (behind the head {state.head}: run 'shiftcal db upgrade')"
                print(f"{titles.get(state.revision, state.revision)}{mark}", file=out)
            return 1 if args.check and not state.at_head else 0
        t0 = time.perf_counter()
        before = schema_state(engine)
        applied = upgrade(engine, args.to)
        ms = 1000 * (time.perf_counter() - t0)
        if before.legacy is not None:
            print(f"{where}: schema {before.legacy} of the releases before Alembic stamped {before.revision}", file=out)
        for rev in applied:
            print(f"applied {titles[rev]}", file=out)
        now = schema_state(engine).revision
        print(
            f"{where}: at {now}{' (head)' if now == before.head else ''}; "
            f"{len(applied)} revision{'s' if len(applied) != 1 else ''} applied in {ms:.0f} ms",
            file=out,
        )
        return 0
    except SchemaError as exc:
        print(f"shiftcal db: {exc}", file=err)
        return 1
    except ValueError as exc:  # an unknown --to revision
        print(f"shiftcal db: {exc}", file=err)
        return 2
    except Exception as exc:  # noqa: BLE001 - no server, refused login, a failing revision: say so, no traceback
        print(f"shiftcal db: {where}: {type(exc).__name__}: {str(exc).strip()[:500]}", file=err)
        return 1
    finally:
        engine.dispose()
