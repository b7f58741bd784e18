"""Writes of the store: new calibrations and versions, definition changes, release, deletion.

Concurrency
-----------
A write computes first and writes last.  It reads the base version (from the decoded-version cache when
it can), ends its read transaction, applies the changes, runs the derive hook (the fuzzy compiler, seconds
for a large system), validates and encodes the new dataset — all without holding anything in the database.
Only then does it open a short write transaction: it locks its calibration's row (SQLite: the database
write lock; PostgreSQL: that row only), re-reads the head and, if the head moved since the base was read,
rolls back and raises :class:`~calib_store.errors.Conflict` carrying the diff base→head.  Otherwise it
inserts the version (a few small rows) and commits.  The unique key ``(calibration, number)`` is the last
line of defence.  A writer that meets a lock beyond the busy timeout is retried, and finally gets
:class:`~calib_store.errors.Busy` (503), never a raw database error.

Value edits and definitions
---------------------------
A value edit (:func:`create_version`, imports) changes values, axes and descriptive texts.  A parameter's
*definition* — ``kind``, ``unit``, ``unit_x``, ``unit_y``, ``min``, ``max`` — is the plausibility schema the
values are checked against, so it is refused inside a value edit and changed only by
:func:`change_definition`, an explicit operation of its own (so that a role can be required for it).
Parameters in ``required`` (those the TCU needs) cannot be removed, and an edit that changes nothing is
refused (no empty versions).

Released versions (the frozen reference page) cannot be changed or deleted; database triggers enforce this
as well as the API.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError
from sqlalchemy import delete, insert, select, update
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from calib_store import tables as T
from calib_store.diff import Diff, changed_parameter_names, diff_datasets
from calib_store.encoding import compress_blobs, drop_unreferenced_blobs, encode_dataset, store_blobs
from calib_store.errors import (
    AlreadyExists,
    Conflict,
    Frozen,
    NoChange,
    NotFound,
    SelfRelease,
    TooLarge,
    ValidationFailed,
)
from calib_store.hashing import CACHE, content_hash
from calib_store.info import CalibrationInfo, VersionInfo
from calib_store.model import Dataset, FuzzySystem, Parameter
from calib_store.reads import get_calibration, get_version
from calib_store.rows import cal_row, end_read, lock_calibration, now, retry_on_contention, version_info, version_row
from calib_store.validation import Problem, check_texts, validate_dataset
from calib_store.version_cache import load_shared

Derive = Callable[[Dataset], Dataset]
FUZZY_KEY = "@fuzzy"
#: Calibration names: used in URLs and file names.
CALIBRATION_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}$")
#: Fields of a parameter that define its plausibility schema (changed only by :func:`change_definition`).
DEFINITION_FIELDS = ("kind", "unit", "unit_x", "unit_y", "min", "max")
#: Fields a value edit may set on an existing parameter.
VALUE_FIELDS = ("values", "x", "y", "description", "group", "x_label", "y_label")


@dataclass(frozen=True)
class Limits:
    """Size limits of a dataset (beyond them a write is refused with :class:`TooLarge`).

    Attributes
    ----------
    max_parameters : int
        Parameters per dataset (the paper's calibration has about 100).
    max_cells : int
        Value and axis cells of all parameters together.
    """

    max_parameters: int = 20_000
    max_cells: int = 2_000_000


DEFAULT_LIMITS = Limits()


def _cells(p: Parameter) -> int:
    v = p.values
    n = 1 if not isinstance(v, list) else sum(len(r) if isinstance(r, list) else 1 for r in v)
    return n + len(p.x or ()) + len(p.y or ())


def check_size(ds: Dataset, limits: Limits = DEFAULT_LIMITS) -> None:
    """:class:`TooLarge` when ``ds`` exceeds ``limits``."""
    n = len(ds.parameters)
    if n > limits.max_parameters:
        raise TooLarge(f"the dataset has {n} parameters; this server accepts at most {limits.max_parameters}")
    cells = sum(_cells(p) for p in ds.parameters.values())
    if cells > limits.max_cells:
        raise TooLarge(f"the dataset has {cells} value and axis cells; this server accepts at most {limits.max_cells}")


def check_author(author: str) -> None:
    problems = check_texts({"author": author}, required=("author",))
    if problems:
        raise ValidationFailed("invalid author", problems)


def _check_message(message: str) -> None:
    problems = check_texts({"message": message})
    if problems:
        raise ValidationFailed("invalid message", problems)


def _problems_from_pydantic(name: str, exc: ValidationError) -> list[Problem]:
    out: list[Problem] = []
    seen: set[str] = set()
    for err in exc.errors():
        loc = [str(p) for p in err["loc"]]
        field = loc[0] if loc else ""
        if field in seen:
            continue
        seen.add(field)
        ints = [int(p) for p in err["loc"][1:] if isinstance(p, int)]
        out.append(
            Problem(
                parameter=name,
                cell=ints or None,
                axis=field if field in ("x", "y") else None,
                message=f"{field}: {err['msg']}" if field else err["msg"],
            )
        )
    return out


# ------------------------------------------------------------------------------------- pure operations


def apply_changes(
    base: Dataset,
    changes: Mapping[str, Mapping[str, Any] | None] | None,
    fuzzy: FuzzySystem | Mapping[str, Any] | None = None,
    *,
    definitions: bool = False,
) -> tuple[Dataset, list[Problem]]:
    """A new dataset: ``base`` with ``changes`` and (optionally) a new fuzzy system.

    Parameters
    ----------
    base : Dataset
        The dataset of the base version (not modified).
    changes : dict
        ``{name: fields}``.  For an existing parameter ``fields`` replaces the given attributes (``values``,
        ``x``, ``y``, ``description``...); for a new parameter it is the whole parameter (``kind`` and
        ``values`` at least); ``None`` or ``{"remove": True}`` removes the parameter.  Derived parameters
        cannot be edited, removed or un-derived.
    fuzzy : FuzzySystem or dict, optional
        Replaces the fuzzy system.
    definitions : bool
        Allow changing the definition fields (:data:`DEFINITION_FIELDS`) of existing parameters; a value
        edit (the default) refuses them naming the field.

    Returns
    -------
    dataset, problems
        Problems of the edit itself (unknown fields, derived edits, definition changes); plausibility is
        checked separately.
    """
    problems: list[Problem] = []
    params = dict(base.parameters)
    for key, change in (changes or {}).items():
        old = params.get(key)
        if change is None or (isinstance(change, Mapping) and change.get("remove") is True):
            if old is None:
                problems.append(Problem(parameter=key, message=f"cannot remove {key!r}: no such parameter"))
            elif old.derived:
                problems.append(
                    Problem(
                        parameter=key,
                        message=f"{key!r} is derived (computed from the fuzzy system) and cannot be removed directly",
                    )
                )
            else:
                del params[key]
            continue
        if not isinstance(change, Mapping):
            problems.append(Problem(parameter=key, message="a change must be an object of parameter fields"))
            continue
        fields = dict(change)
        fields.pop("remove", None)
        if "name" in fields and fields["name"] != key:
            problems.append(
                Problem(
                    parameter=key,
                    message=f"renaming is not supported ({key!r} → {fields['name']!r}): remove and add instead",
                )
            )
            continue
        merged = {**(old.model_dump() if old is not None else {}), **fields, "name": key}
        try:
            new = Parameter.model_validate(merged)
        except ValidationError as exc:
            problems += _problems_from_pydantic(key, exc)
            continue
        if old is not None and old.derived and new != old:
            problems.append(
                Problem(
                    parameter=key,
                    message=f"{key!r} is derived (the compiled fuzzy offset map) "
                    "and cannot be edited directly: change the fuzzy "
                    "system instead",
                )
            )
            continue
        if old is not None and new.derived != old.derived:
            problems.append(Problem(parameter=key, message="the 'derived' flag cannot be changed"))
            continue
        if old is not None and not definitions:
            moved = [f for f in DEFINITION_FIELDS if getattr(new, f) != getattr(old, f)]
            if moved:
                problems.append(
                    Problem(
                        parameter=key,
                        message=f"{', '.join(moved)} of {key!r} belong(s) to its definition (the plausibility "
                        "schema) and cannot be changed in a value edit: use the definition operation "
                        f"(PUT /api/calibrations/{{name}}/parameters/{key}/definition)",
                    )
                )
                continue
        params[key] = new
    new_fuzzy = base.fuzzy
    if fuzzy is not None:
        try:
            new_fuzzy = fuzzy if isinstance(fuzzy, FuzzySystem) else FuzzySystem.model_validate(fuzzy)
        except ValidationError as exc:
            problems += _problems_from_pydantic("fuzzy", exc)
    return base.model_copy(update={"parameters": params, "fuzzy": new_fuzzy}), problems


def check_required(base: Dataset | None, new: Dataset, required: Collection[str]) -> list[Problem]:
    """Problems for the parameters of ``required`` that ``base`` had and ``new`` lacks."""
    if base is None:
        return []
    return [
        Problem(parameter=n, message=f"{n!r} is needed by the TCU and cannot be removed")
        for n in sorted(required)
        if n in base.parameters and n not in new.parameters
    ]


def _run_derive(base: Dataset | None, ds: Dataset, derive: Derive | None) -> tuple[Dataset, list[Problem]]:
    """Apply the derive hook when the fuzzy system changed, for a new dataset, or when nothing is derived."""
    if derive is None:
        return ds, []
    needed = base is None or base.fuzzy != ds.fuzzy or not any(p.derived for p in ds.parameters.values())
    if not needed or ds.fuzzy is None:
        return ds, []
    # An implausible or oversized fuzzy system cannot be compiled: report it instead of calling the compiler.
    from calib_store.validation import check_fuzzy

    if check_fuzzy(ds.fuzzy):
        return ds, []
    try:
        out = derive(ds.model_copy(deep=True))
    except (ValueError, ArithmeticError) as exc:
        return ds, [Problem(parameter="fuzzy", message=f"cannot compile the fuzzy system: {exc}")]
    problems = []
    for n, p in ds.parameters.items():
        q = out.parameters.get(n)
        if not p.derived and q != p:
            problems.append(Problem(parameter=n, message="the derive hook changed a non-derived parameter"))
    if out.fuzzy != ds.fuzzy:
        problems.append(Problem(parameter="fuzzy", message="the derive hook changed the fuzzy system"))
    return out, problems


def prepare_dataset(
    base: Dataset | None, ds: Dataset, derive: Derive | None = None, limits: Limits = DEFAULT_LIMITS
) -> Dataset:
    """Size check, link shared axes, derive, then validate; :class:`ValidationFailed` with every problem."""
    from calib_store.axes import link_axes

    check_size(ds, limits)
    ds, problems = link_axes(base, ds)
    ds, more = _run_derive(base, ds, derive)
    problems += more
    problems += validate_dataset(ds)
    if problems:
        raise ValidationFailed(f"{len(problems)} plausibility problem(s); nothing was written", problems)
    return ds


# ---------------------------------------------------------------------------------------------- writes


@dataclass
class _Prepared:
    """A new version computed outside the write transaction: its rows, ready to insert."""

    dataset: Dataset
    digest: str
    data: bytes
    blobs: dict[str, bytes]
    changes: dict[str, str]
    fragments: Any = None


def _prepare_rows(base: Dataset | None, new: Dataset, fragments=None) -> _Prepared:
    digest, frags = content_hash(new, fragments)
    data, blobs = encode_dataset(new)
    return _Prepared(new, digest, data, compress_blobs(blobs), changed_parameter_names(base, new), frags)


def _insert_version(
    session: Session,
    cal_id: int,
    number: int,
    parent: int | None,
    author: str,
    message: str,
    rows: _Prepared,
    stamp: str,
) -> None:
    conn = session.connection()
    conn.execute(
        insert(T.VERSION).values(
            calibration_id=cal_id,
            number=number,
            parent=parent,
            author=author,
            message=message,
            created_at=stamp,
            content_hash=rows.digest,
        )
    )
    conn.execute(insert(T.VERSION_DATA).values(calibration_id=cal_id, number=number, data=rows.data))
    store_blobs(session, cal_id, number, rows.blobs)
    if rows.changes:
        conn.execute(
            insert(T.CHANGE),
            [
                {"calibration_id": cal_id, "number": number, "parameter": p, "change": k}
                for p, k in rows.changes.items()
            ],
        )
    conn.execute(
        update(T.CAL)
        .where(T.CAL.c.id == cal_id)
        .values(
            head_version=number,
            version_count=T.CAL.c.version_count + 1,
            last_author=author,
            last_message=message,
            updated_at=stamp,
        )
    )


def _check_calibration_name(name: str) -> None:
    if not CALIBRATION_NAME_RE.match(name or ""):
        raise ValidationFailed(
            "invalid calibration name",
            [
                Problem(
                    parameter="name",
                    message=(
                        f"invalid calibration name {name[:200]!r}: up to 128 letters, digits, '_', '-' and '.', "
                        "not starting with '-' or '.'"
                    ),
                )
            ],
        )


def create_calibration(
    session: Session,
    name: str,
    *,
    author: str,
    message: str = "",
    description: str = "",
    from_calibration: str | None = None,
    from_version: int | None = None,
    dataset: Dataset | None = None,
    derive: Derive | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> CalibrationInfo:
    """A new calibration whose version 1 is ``dataset`` or a copy of ``from_calibration`` v``from_version``.

    Raises
    ------
    AlreadyExists
        The name is taken.
    NotFound
        The source calibration or version does not exist.
    ValidationFailed
        The name is not an identifier, a text is invalid or the dataset is implausible.
    """
    check_author(author)
    _check_calibration_name(name)
    problems = check_texts({"message": message, "description": description})
    if problems:
        raise ValidationFailed("invalid text", problems)
    if (dataset is None) == (from_calibration is None):
        raise ValueError("give exactly one of dataset or from_calibration")
    if dataset is None:
        src_info, dataset = get_version(session, from_calibration, from_version)  # type: ignore[arg-type]
        message = message or f"copied from {from_calibration} v{src_info.number}"
        base: Dataset | None = dataset
    else:
        base = None
    end_read(session)
    ds = prepare_dataset(base, dataset, derive, limits)
    rows = _prepare_rows(None, ds)

    def write() -> None:
        end_read(session)
        stamp = now()
        try:
            cal_id = (
                session.connection()
                .execute(
                    insert(T.CAL)
                    .values(
                        name=name,
                        description=description,
                        created_at=stamp,
                        updated_at=stamp,
                        head_version=0,
                        version_count=0,
                        last_author="",
                        last_message="",
                    )
                    .returning(T.CAL.c.id)
                )
                .scalar_one()
            )
            _insert_version(session, cal_id, 1, None, author, message, rows, stamp)
            session.commit()
        except IntegrityError:
            session.rollback()
            raise AlreadyExists(f"calibration {name!r} already exists") from None
        except BaseException:
            session.rollback()
            raise

    retry_on_contention(write)
    return get_calibration(session, name)


def seed_if_empty(
    session: Session,
    dataset: Dataset,
    *,
    name: str = "paper-default",
    author: str = "ShiftCal",
    message: str = "default calibration from the paper (Yue et al. 2024) and DOMAIN.md",
    description: str = "Defaults of the paper: shift schedule, estimator tables, fuzzy offset",
    derive: Derive | None = None,
) -> CalibrationInfo | None:
    """Create ``name`` from ``dataset`` if the store holds no calibration at all; returns it, else None."""
    if session.connection().execute(select(T.CAL.c.id).limit(1)).first() is not None:
        session.commit()
        return None
    try:
        return create_calibration(
            session, name, author=author, message=message, description=description, dataset=dataset, derive=derive
        )
    except AlreadyExists:  # another process seeded it meanwhile
        return None


def _conflict(session: Session, name: str, base_version: int, head_version: int, base: Dataset) -> Conflict:
    cal = cal_row(session, name)
    head = load_shared(session, cal.id, name, head_version)[0]
    end_read(session)
    return Conflict(
        f"version {base_version} is not the head of {name!r} (head is {head_version}): "
        "reload, merge the diff and retry",
        head_version=head_version,
        diff=diff_datasets(base, head, from_version=base_version, to_version=head_version),
    )


def _write_version(
    session: Session, name: str, base_version: int, base: Dataset, author: str, message: str, rows: _Prepared
) -> VersionInfo:
    """The short write transaction: lock, recheck the head, insert, commit (retried on contention)."""

    def write() -> tuple[int, int]:
        cal = lock_calibration(session, name)
        try:
            if cal.head_version != base_version:
                session.rollback()
                return cal.id, -cal.head_version
            number = cal.head_version + 1
            _insert_version(session, cal.id, number, base_version, author, message, rows, now())
            session.commit()
            return cal.id, number
        except IntegrityError:
            session.rollback()
            return cal.id, -cal_row(session, name).head_version
        except BaseException:
            session.rollback()
            raise

    cal_id, number = retry_on_contention(write)
    if number < 0:
        raise _conflict(session, name, base_version, -number, base)
    CACHE.put(rows.digest, rows.dataset, rows.fragments)
    info = version_info(name, version_row(session, cal_id, name, number))
    end_read(session)
    return info


def create_version(
    session: Session,
    name: str,
    *,
    base_version: int,
    author: str,
    message: str = "",
    changes: Mapping[str, Mapping[str, Any] | None] | None = None,
    fuzzy: FuzzySystem | Mapping[str, Any] | None = None,
    derive: Derive | None = None,
    required: Collection[str] = (),
    limits: Limits = DEFAULT_LIMITS,
    definitions: bool = False,
    _dataset: Dataset | None = None,
) -> VersionInfo:
    """Make version head+1 from ``base_version`` plus ``changes`` (see :func:`apply_changes`).

    Everything is computed before the write transaction (see the module docstring).

    Parameters
    ----------
    required : collection of str
        Parameters that cannot be removed (those the TCU needs).
    limits : Limits
        Size limits of the new dataset.
    definitions : bool
        Allow definition fields to change (only :func:`change_definition` sets it).

    Raises
    ------
    Conflict
        ``base_version`` is not the head (someone else wrote first): carries the diff base→head.
    ValidationFailed
        Every problem of the edit and of the new dataset, or an edit that changes nothing; nothing is
        written.
    TooLarge
        The new dataset exceeds ``limits``.
    NotFound
        Unknown calibration or base version.
    Busy
        The database stayed locked by other writers.
    """
    check_author(author)
    _check_message(message)
    cal = cal_row(session, name)
    base, base_fragments, base_hash = load_shared(session, cal.id, name, base_version)
    if base_version != cal.head_version:
        raise _conflict(session, name, base_version, cal.head_version, base)
    end_read(session)
    problems: list[Problem]
    if _dataset is not None:
        new, problems = _dataset, []
    else:
        new, problems = apply_changes(base, changes, fuzzy, definitions=definitions)
    problems += check_required(base, new, required)
    if problems:
        raise ValidationFailed(
            f"{len(problems)} problem(s) in the changes; nothing was written", problems + validate_dataset(new)
        )
    new = prepare_dataset(base, new, derive, limits)
    rows = _prepare_rows(base, new, base_fragments)
    if rows.digest == base_hash:
        raise NoChange(
            "the edit changes nothing; no version was written",
            [Problem(parameter="changes", message=f"the result equals version {base_version}: nothing to write")],
        )
    return _write_version(session, name, base_version, base, author, message, rows)


def change_definition(
    session: Session,
    name: str,
    parameter: str,
    *,
    base_version: int,
    author: str,
    message: str,
    fields: Mapping[str, Any],
    derive: Derive | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> VersionInfo:
    """A new version in which the definition of ``parameter`` (kind, units, limits) changes.

    ``fields`` may hold :data:`DEFINITION_FIELDS`, and ``values``/``x``/``y`` where a new kind or new limits
    need them.  The values are validated against the new definition; ``message`` (the reason) is required.

    Raises
    ------
    NotFound
        Unknown calibration, version or parameter.
    ValidationFailed
        Unknown fields, a derived parameter, no reason given, or an implausible result.
    """
    allowed = set(DEFINITION_FIELDS) | {"values", "x", "y"}
    problems = [
        Problem(parameter=parameter, message=f"{f!r} is not a definition field (allowed: {', '.join(sorted(allowed))})")
        for f in fields
        if f not in allowed
    ]
    if not (message or "").strip():
        problems.append(Problem(parameter="message", message="a definition change needs a reason in 'message'"))
    if problems:
        raise ValidationFailed("invalid definition change", problems)
    cal = cal_row(session, name)
    base = load_shared(session, cal.id, name, base_version)[0]
    end_read(session)
    if parameter not in base.parameters:
        raise NotFound(f"calibration {name!r} v{base_version} has no parameter {parameter!r}")
    return create_version(
        session,
        name,
        base_version=base_version,
        author=author,
        message=message,
        changes={parameter: dict(fields)},
        derive=derive,
        limits=limits,
        definitions=True,
    )


def rollback_version(
    session: Session,
    name: str,
    *,
    to_version: int,
    base_version: int,
    author: str,
    message: str = "",
    derive: Derive | None = None,
) -> VersionInfo:
    """A new head whose content equals version ``to_version`` (nothing is deleted)."""
    ds = get_version(session, name, to_version)[1]
    return create_version(
        session,
        name,
        base_version=base_version,
        author=author,
        message=message or f"roll back to v{to_version}",
        _dataset=ds,
        derive=derive,
    )


def release_version(
    session: Session, name: str, n: int, *, author: str | None = None, four_eyes: bool = False
) -> VersionInfo:
    """Freeze version ``n`` as the reference (idempotent); the calibration's reference becomes ``n``
    unless a later version is already released.

    With ``four_eyes`` the releaser (``author``) must not be the author of version ``n``: checked on the
    same number, under the same lock and in the same transaction as the release, so that no spelling of
    the number in a request and no concurrent write can get between the check and the release.

    Raises
    ------
    SelfRelease
        ``four_eyes`` and ``author`` wrote the unreleased version ``n``.
    NotFound
        No such calibration or version.
    """
    if author is not None:
        check_author(author)
    if four_eyes and author is None:
        raise ValueError("a four-eyes release needs the releaser's name")

    def write() -> VersionInfo:
        cal = lock_calibration(session, name)
        try:
            row = version_row(session, cal.id, name, n)
            if row.released_at is None and four_eyes and row.author == author:
                raise SelfRelease(
                    f"four-eyes release: version {n} of {name!r} was written by {author!r}; "
                    "another releaser must release it"
                )
            if row.released_at is None:
                conn = session.connection()
                v = T.VERSION
                conn.execute(
                    update(v)
                    .where(v.c.calibration_id == cal.id, v.c.number == n)
                    .values(released_at=now(), released_by=author)
                )
                if cal.reference_version is None or n > cal.reference_version:
                    conn.execute(update(T.CAL).where(T.CAL.c.id == cal.id).values(reference_version=n))
            session.commit()
        except BaseException:
            session.rollback()
            raise
        info = version_info(name, version_row(session, cal.id, name, n))
        end_read(session)
        return info

    return retry_on_contention(write)


def delete_version(session: Session, name: str, n: int) -> None:
    """Delete the head version ``n`` (undo of an unreleased last write).

    Raises
    ------
    Frozen
        The version is released.
    Conflict
        ``n`` is not the head, or it is version 1 (delete the calibration instead).
    """

    def write() -> None:
        cal = lock_calibration(session, name)
        try:
            row = version_row(session, cal.id, name, n)
            if row.released_at is not None:
                raise Frozen(f"version {n} of {name!r} is released (frozen) and cannot be deleted")
            if n != cal.head_version or n == 1:
                raise Conflict(
                    f"only the head version (not v1) can be deleted; head is {cal.head_version}",
                    head_version=cal.head_version,
                    diff=Diff(),
                )
            conn = session.connection()
            v = T.VERSION
            conn.execute(delete(v).where(v.c.calibration_id == cal.id, v.c.number == n))
            last = conn.execute(
                select(v.c.author, v.c.message).where(v.c.calibration_id == cal.id, v.c.number == (row.parent or n - 1))
            ).one()  # the parent of a version other than v1 exists (versions are deleted head first)
            conn.execute(
                update(T.CAL)
                .where(T.CAL.c.id == cal.id)
                .values(
                    head_version=n - 1,
                    version_count=T.CAL.c.version_count - 1,
                    last_author=last.author,
                    last_message=last.message,
                    updated_at=now(),
                )
            )
            drop_unreferenced_blobs(session)
            session.commit()
        except BaseException:
            session.rollback()
            raise

    retry_on_contention(write)


def delete_calibration(session: Session, name: str) -> None:
    """Delete a calibration and all its versions; :class:`Frozen` if any version is released."""

    def write() -> None:
        cal = lock_calibration(session, name)
        try:
            if cal.reference_version is not None:
                raise Frozen(f"calibration {name!r} has released versions and cannot be deleted")
            session.connection().execute(delete(T.CAL).where(T.CAL.c.id == cal.id))
            drop_unreferenced_blobs(session)
            session.commit()
        except BaseException:
            session.rollback()
            raise

    retry_on_contention(write)
