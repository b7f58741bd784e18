"""``/api/users`` (accounts and roles), ``/api/audit`` (the audit log) and the administrator's deletion of a
calibration, ``DELETE /api/calibrations/{name}``."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query
from fastapi import Path as PathParam
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from backend.api.deps import SessionDep
from backend.services import auth as A
from backend.services.errors import Conflicting, InvalidRequest
from calib_store import accounts, audit, repository
from calib_store.accounts import Role

router = APIRouter(tags=["users"])

UserName = Annotated[str, PathParam(max_length=64, examples=["j.doe"])]


class UserInfo(BaseModel):
    name: str
    display_name: str
    role: Role
    has_password: bool
    oidc: bool
    disabled: bool
    created_at: datetime
    updated_at: datetime


class CreateUser(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {"name": "j.doe", "role": "engineer", "password": "a long passphrase", "display_name": "Jane Doe"}
            ]
        },
    )

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.@-]*$")
    role: Role = "viewer"
    password: str | None = Field(
        None, min_length=8, max_length=1024, description="omit for an account that signs in only through OpenID Connect"
    )
    display_name: str = Field("", max_length=200)


class UpdateUser(BaseModel):
    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [{"role": "releaser"}]})

    role: Role | None = None
    disabled: StrictBool | None = None
    password: str | None = Field(None, min_length=8, max_length=1024)
    display_name: str | None = Field(None, max_length=200)


class AuditEntryOut(BaseModel):
    id: int
    at: datetime
    actor: str
    role: str
    action: str
    target: str
    outcome: str
    client: str
    content_hash: str
    details: dict
    prev_hash: str
    entry_hash: str


class AuditCheck(BaseModel):
    ok: bool
    entries: int
    first_bad_id: int | None
    reason: str
    head_hash: str


class Deleted(BaseModel):
    name: str
    versions_deleted: int
    released: bool


def _info(u: accounts.User) -> UserInfo:
    return UserInfo(
        name=u.name,
        display_name=u.display_name,
        role=u.role,
        has_password=u.has_password,
        oidc=u.oidc_subject is not None,
        disabled=u.disabled,
        created_at=u.created_at,
        updated_at=u.updated_at,
    )


@router.get("/users", operation_id="list_users", response_model=list[UserInfo], summary="Accounts")
def list_users(session: SessionDep):
    """Every account with its role (no secrets)."""
    return [_info(u) for u in accounts.list_users(session)]


@router.post(
    "/users",
    operation_id="create_user",
    response_model=UserInfo,
    status_code=201,
    summary="Create an account",
    responses={409: {"description": "the name is taken"}},
)
def create_user(body: CreateUser, session: SessionDep):
    """A new account with a role and (optionally) a password, hashed with argon2id."""
    pw = A.hash_password(body.password) if body.password else None
    return _info(accounts.create_user(session, body.name, body.role, password_hash=pw, display_name=body.display_name))


@router.patch(
    "/users/{name}",
    operation_id="update_user",
    response_model=UserInfo,
    summary="Change an account's role, password or state",
    responses={404: {"description": "no such user"}},
)
def update_user(name: UserName, body: UpdateUser, principal: A.Actor, session: SessionDep):
    """Set the role, disable or enable, set a new password (ends the account's browser sessions).  An
    administrator cannot demote or disable themself (so that one administrator always remains)."""
    if name == principal.name and (body.disabled or (body.role and body.role != "admin")):
        raise Conflicting("you cannot demote or disable your own account; another administrator can")
    pw = A.hash_password(body.password) if body.password else None
    return _info(
        accounts.update_user(
            session, name, role=body.role, disabled=body.disabled, password_hash=pw, display_name=body.display_name
        )
    )


@router.get("/audit", operation_id="list_audit", response_model=list[AuditEntryOut], summary="The audit log")
def list_audit(
    session: SessionDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
    actor: Annotated[str | None, Query(max_length=64)] = None,
    action: Annotated[str | None, Query(max_length=64)] = None,
):
    """Entries newest first: who, what, when, from where, the content hash, and the chain hashes."""
    return [e.as_dict() for e in audit.list_entries(session, limit=limit, offset=offset, actor=actor, action=action)]


@router.get(
    "/audit/export",
    operation_id="export_audit",
    summary="The audit log as CSV",
    response_class=Response,
    responses={200: {"content": {"text/csv": {}}, "description": "CSV file"}},
)
def export_audit(session: SessionDep):
    """The whole log, oldest first, as CSV with the chain hashes (re-checkable offline)."""
    return Response(
        audit.export_csv(session),
        media_type="text/csv",
        headers={"Content-Disposition": 'attachment; filename="shiftcal_audit.csv"'},
    )


@router.get("/audit/verify", operation_id="verify_audit", response_model=AuditCheck, summary="Check the hash chain")
def verify_audit(session: SessionDep):
    """Recompute the chain; ``ok`` is false with the first entry that was changed, removed or inserted."""
    c = audit.verify_chain(session)
    return AuditCheck(ok=c.ok, entries=c.entries, first_bad_id=c.first_bad_id, reason=c.reason, head_hash=c.head_hash)


@router.delete(
    "/calibrations/{name}",
    operation_id="delete_calibration",
    response_model=Deleted,
    summary="Delete a calibration (administrators)",
    responses={
        404: {"description": "unknown calibration"},
        422: {"description": "a calibration with released versions needs a reason"},
    },
)
def delete_calibration(
    name: Annotated[str, PathParam(max_length=128)],
    principal: A.Actor,
    session: SessionDep,
    reason: Annotated[str, Query(max_length=500, description="why; required when a version is released")] = "",
):
    """Delete the calibration and all its versions.  One with a released version needs a ``reason``;
    the deletion and its reason are recorded in the audit log."""
    cal = repository.get_calibration(session, name)
    released = cal.reference_version is not None
    if released and not reason.strip():
        raise InvalidRequest(
            f"reason: {name!r} has released versions (reference v{cal.reference_version}); deleting it needs a reason"
        )
    if released:
        n = accounts.delete_calibration_with_released(session, name, actor=principal.name, reason=reason)
    else:
        n = cal.version_count
        repository.delete_calibration(session, name)
    return Deleted(name=name, versions_deleted=n, released=released)
