"""``shiftcal user add|passwd|token|list|set``: accounts from the shell, on ``SHIFTCAL_DATABASE_URL``.

Every change is written to the audit log as done by ``shell:<operating-system user>``.
"""

from __future__ import annotations

import argparse
import getpass
import secrets
import sys
from datetime import timedelta

from sqlmodel import Session

from calib_store import accounts, audit
from calib_store.errors import StoreError


def _password(args: argparse.Namespace, stdin=None) -> tuple[str, bool]:
    """The new password and whether it was generated."""
    stdin = stdin or sys.stdin
    if args.password_stdin:
        return stdin.readline().rstrip("\r\n"), False
    if stdin.isatty():
        first = getpass.getpass("password: ")
        if first != getpass.getpass("again: "):
            raise SystemExit("shiftcal user: the passwords differ")
        return first, False
    return secrets.token_urlsafe(15), True


def _actor() -> str:
    try:
        return f"shell:{getpass.getuser()}"
    except Exception:  # noqa: BLE001
        return "shell"


def run(args: argparse.Namespace) -> int:
    from backend.services.auth import hash_password
    from backend.settings import get_settings
    from calib_store.db import init_db, make_engine

    settings = get_settings()
    engine = make_engine(settings.database_url)
    init_db(engine)
    out, err = sys.stdout, sys.stderr
    try:
        with Session(engine) as session:
            cmd = args.user_command
            if cmd == "list":
                for u in accounts.list_users(session):
                    flags = ", ".join(
                        f
                        for f, on in (("disabled", u.disabled), ("oidc", u.oidc_subject), ("password", u.has_password))
                        if on
                    )
                    print(f"{u.name:<24} {u.role:<9} {flags}", file=out)
                return 0
            if cmd == "add":
                pw, generated = _password(args)
                user = accounts.create_user(
                    session, args.name, args.role, password_hash=hash_password(pw), display_name=args.display_name
                )
                audit.append(
                    session,
                    actor=_actor(),
                    action="create_user",
                    target=f"/api/users/{user.name}",
                    details={"role": user.role, "via": "cli"},
                )
                print(f"created {user.name} ({user.role})", file=out)
                if generated:
                    print(f"password: {pw}", file=out)
                return 0
            if cmd == "passwd":
                pw, generated = _password(args)
                accounts.update_user(session, args.name, password_hash=hash_password(pw))
                audit.append(
                    session,
                    actor=_actor(),
                    action="update_user",
                    target=f"/api/users/{args.name}",
                    details={"password": "changed", "via": "cli"},
                )
                print(f"password of {args.name} changed" + (f": {pw}" if generated else ""), file=out)
                return 0
            if cmd == "token":
                user = accounts.get_user(session, args.name)
                if not 1 <= args.days <= settings.token_max_days:
                    raise SystemExit(f"shiftcal user token: --days must be 1..{settings.token_max_days}")
                secret, tok = accounts.issue_token(
                    session, user, kind="api", scope=args.scope, lifetime=timedelta(days=args.days), label=args.label
                )
                audit.append(
                    session,
                    actor=_actor(),
                    action="create_token",
                    target=f"/api/users/{user.name}",
                    details={
                        "token": tok.id,
                        "scope": tok.scope,
                        "expires_at": tok.expires_at.isoformat(),
                        "via": "cli",
                    },
                )
                print(secret, file=out)
                print(
                    f"token {tok.id} of {user.name}, scope {tok.scope}, expires {tok.expires_at:%Y-%m-%d}; "
                    "shown only this once",
                    file=err,
                )
                return 0
            if cmd == "set":
                if args.disable and args.enable:
                    raise SystemExit("shiftcal user set: --disable or --enable, not both")
                disabled = True if args.disable else (False if args.enable else None)
                user = accounts.update_user(session, args.name, role=args.role, disabled=disabled)
                audit.append(
                    session,
                    actor=_actor(),
                    action="update_user",
                    target=f"/api/users/{user.name}",
                    details={"role": user.role, "disabled": user.disabled, "via": "cli"},
                )
                print(f"{user.name}: {user.role}{' (disabled)' if user.disabled else ''}", file=out)
                return 0
    except StoreError as exc:
        print(f"shiftcal user: {exc}", file=err)
        return 2
    finally:
        engine.dispose()
    return 2
