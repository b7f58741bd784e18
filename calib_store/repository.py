"""The calibration store: named calibrations holding immutable versions 1..N of a dataset.

Storage
-------
Each version row holds its SHA-256 content hash, parent, author, message and time. The dataset, as
zlib-compressed JSON (a few kB), sits in a side table keyed like the version, so listing scans small rows.
Large parameters (JSON of 4 kB and more, e.g. the 99 × 99 compiled offset map, ~26 kB compressed) are
stored once by content in ``calib_blob``: the version's JSON holds a ``"@blob:<sha256>"`` placeholder
for each, and ``calib_blob_ref`` lists the blobs a version uses. A blob goes when the last version
using it is deleted. Schema-1 rows (full JSON) still read. An index table ``calib_change`` lists the
parameters each version added, changed or removed against its parent, so the history of a parameter
needs no old datasets. Reading one version is one indexed row, one query for its blobs and one
``model_validate_json``. The calibration row keeps head, reference and counts, so listing needs no
aggregate over the versions.

Concurrency
-----------
A write first updates its calibration row, which takes SQLite's write lock (others wait up to the busy
timeout), so the head it then reads is current; if the writer's base is not the head it gets
:class:`~calib_store.errors.Conflict` carrying the diff base→head and nothing is written.  The unique key
``(calibration, number)`` is the last line of defence.  Write functions commit the session (each is one unit
of work) and end any read transaction the session had open before.

Released versions (the frozen reference page) cannot be changed or deleted; database triggers enforce this
as well as the API.
"""

from __future__ import annotations

import hashlib
import re
import threading
import weakref
import zlib
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from typing import Any

from pydantic import TypeAdapter, ValidationError
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from calib_store.diff import Diff, changed_parameter_names, diff_datasets
from calib_store.errors import AlreadyExists, Conflict, Frozen, NotFound, ValidationFailed
from calib_store.formats.common import ExportContext, HistoryItem, ImportReport, SkippedItem
from calib_store.hashing import CACHE, Fragments, content_hash
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.model import Dataset, FuzzySystem, Parameter
from calib_store.validation import Problem, validate_dataset

Derive = Callable[[Dataset], Dataset]
FUZZY_KEY = "@fuzzy"
#: Calibration names: used in URLs and file names.
CALIBRATION_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}$")
_CAL_COLS = (
    "id, name, description, created_at, updated_at, head_version, reference_version, version_count, "
    "last_author, last_message"
)


# --------------------------------------------------------------------------------------------- helpers


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def _dt(s: str | None) -> datetime | None:
    return datetime.fromisoformat(s) if s else None


#: parameters whose JSON is at least this long are stored once by content (``calib_blob``)
BLOB_MIN_BYTES = 4096
_BLOBBED = b"\x00B2"  # marks version data with blob references (a zlib stream never starts with 0x00)
_BLOB_REF = re.compile(r'"@blob:([0-9a-f]{64})"')


def encode_dataset(ds: Dataset) -> tuple[bytes, dict[str, str]]:
    """The stored form of a dataset: compressed JSON, and the large parameters apart.

    Returns ``(data, blobs)``. ``blobs`` maps the SHA-256 of each large parameter's JSON to that JSON.
    In ``data`` such a parameter is the placeholder ``"@blob:<hash>"``. Without large parameters,
    ``data`` is the plain compressed JSON of schema 1.
    """
    full = ds.model_dump_json()
    blobs: dict[str, str] = {}
    if _BLOB_REF.search(full):  # a text value that looks like a placeholder: keep this version whole
        return zlib.compress(full.encode(), 1), {}
    for p in ds.parameters.values():
        pj = p.model_dump_json()
        if len(pj) < BLOB_MIN_BYTES or pj not in full:
            continue
        digest = hashlib.sha256(pj.encode()).hexdigest()
        full = full.replace(pj, f'"@blob:{digest}"', 1)
        blobs[digest] = pj
    if not blobs:
        return zlib.compress(full.encode(), 1), {}
    return _BLOBBED + zlib.compress(full.encode(), 1), blobs


def decode_dataset(blob: bytes, session: Session | None = None) -> Dataset:
    """Inverse of :func:`encode_dataset`; ``session`` reads the referenced large parameters."""
    if not blob.startswith(_BLOBBED):
        return Dataset.model_validate_json(zlib.decompress(blob))
    doc = zlib.decompress(blob[len(_BLOBBED):]).decode()
    wanted = sorted(set(_BLOB_REF.findall(doc)))
    if session is None:
        raise ValueError("this version references stored parameter blobs: decoding needs a session")
    found = _fetch_blobs(session, wanted)
    missing = [h for h in wanted if h not in found]
    if missing:
        raise ValueError(f"stored parameter blob {missing[0]} is missing")
    doc = _BLOB_REF.sub(lambda m: found[m.group(1)], doc)
    return Dataset.model_validate_json(doc)


def _fetch_blobs(session: Session, hashes: list[str]) -> dict[str, str]:
    if not hashes:
        return {}
    marks = ", ".join(f":h{i}" for i in range(len(hashes)))
    rows = _exec(session, f"SELECT hash, data FROM calib_blob WHERE hash IN ({marks})",
                 {f"h{i}": h for i, h in enumerate(hashes)}).all()
    return {r.hash: zlib.decompress(r.data).decode() for r in rows}


def _store_blobs(session: Session, cal_id: int, number: int, blobs: Mapping[str, str]) -> None:
    """Blobs not stored yet are written (compressed once); the version references all of its blobs."""
    if not blobs:
        return
    hashes = sorted(blobs)
    marks = ", ".join(f":h{i}" for i in range(len(hashes)))
    have = {r.hash for r in _exec(session, f"SELECT hash FROM calib_blob WHERE hash IN ({marks})",
                                  {f"h{i}": h for i, h in enumerate(hashes)}).all()}
    conn = session.connection()
    new = [{"h": h, "d": zlib.compress(blobs[h].encode(), 1)} for h in hashes if h not in have]
    if new:
        conn.execute(text("INSERT INTO calib_blob (hash, data) VALUES (:h, :d)"), new)
    conn.execute(text("INSERT INTO calib_blob_ref (calibration_id, number, hash) VALUES (:c, :n, :h)"),
                 [{"c": cal_id, "n": number, "h": h} for h in hashes])


def _drop_unreferenced_blobs(session: Session) -> None:
    _exec(session, "DELETE FROM calib_blob WHERE NOT EXISTS "
                   "(SELECT 1 FROM calib_blob_ref r WHERE r.hash = calib_blob.hash)")


def _exec(session: Session, sql: str, params: Mapping[str, Any] | None = None):
    return session.connection().execute(text(sql), dict(params or {}))


def _cal_row(session: Session, name: str):
    row = _exec(session, f"SELECT {_CAL_COLS} FROM calib_calibration WHERE name = :n", {"n": name}).first()
    if row is None:
        raise NotFound(f"calibration {name!r} not found")
    return row


def _cal_info(row, parameter_count: int | None = None) -> CalibrationInfo:
    return CalibrationInfo.model_construct(
        name=row.name,
        description=row.description,
        head_version=row.head_version,
        reference_version=row.reference_version,
        version_count=row.version_count,
        last_author=row.last_author,
        last_message=row.last_message,
        updated_at=_dt(row.updated_at),
        parameter_count=parameter_count,
    )


def _version_info(name: str, row) -> VersionInfo:
    return VersionInfo.model_construct(
        calibration=name,
        number=row.number,
        parent=row.parent,
        author=row.author,
        message=row.message,
        created_at=_dt(row.created_at),
        content_hash=row.content_hash,
        released=row.released_at is not None,
        released_at=_dt(row.released_at),
        released_by=getattr(row, "released_by", None),
    )


_VERSION_LIST = TypeAdapter(list[VersionInfo])
_VCOLS = "number, parent, author, message, created_at, content_hash, released_at, released_by"


def _version_row(session: Session, cal_id: int, name: str, n: int, *, data: bool = False):
    if not isinstance(n, int) or not 1 <= n < 2**63:
        raise NotFound(f"calibration {name!r} has no version {n}")
    if data:
        sql = (
            f"SELECT {', '.join('v.' + c for c in _VCOLS.split(', '))}, d.data FROM calib_version v "
            "JOIN calib_version_data d ON d.calibration_id = v.calibration_id AND d.number = v.number "
            "WHERE v.calibration_id = :c AND v.number = :n"
        )
    else:
        sql = f"SELECT {_VCOLS} FROM calib_version WHERE calibration_id = :c AND number = :n"
    row = _exec(session, sql, {"c": cal_id, "n": n}).first()
    if row is None:
        raise NotFound(f"calibration {name!r} has no version {n}")
    return row


def _load_shared(session: Session, cal_id: int, name: str, n: int) -> tuple[Dataset, Fragments | None]:
    """Dataset of version ``n`` from the decoded-version cache (read-only use!), else from the database."""
    row = _version_row(session, cal_id, name, n)
    hit = CACHE.get(row.content_hash)
    if hit is not None:
        return hit
    ds = decode_dataset(_version_row(session, cal_id, name, n, data=True).data, session)
    CACHE.put(row.content_hash, ds)
    return ds, None


def _begin_write(session: Session) -> None:
    """End a read transaction left open, then start a write transaction holding SQLite's write lock."""
    if session.in_transaction():
        session.commit()


def _lock_calibration(session: Session, name: str):
    """Take the write lock by touching the calibration row; return the (current) row."""
    _begin_write(session)
    res = _exec(session, "UPDATE calib_calibration SET updated_at = updated_at WHERE name = :n", {"n": name})
    if res.rowcount == 0:
        session.rollback()
        raise NotFound(f"calibration {name!r} not found")
    return _cal_row(session, name)


def _check_author(author: str) -> None:
    if not author or not author.strip():
        raise ValidationFailed("author is required", [Problem(parameter="author", message="author must not be empty")])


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
) -> tuple[Dataset, list[Problem]]:
    """A new dataset: ``base`` with ``changes`` and (optionally) a new fuzzy system.

    Parameters
    ----------
    base : Dataset
        The dataset of the base version (not modified).
    changes : dict
        ``{name: fields}``.  For an existing parameter ``fields`` replaces the given attributes (``values``,
        ``x``, ``y``, ``unit``, ``min``...); for a new parameter it is the whole parameter (``kind`` and
        ``values`` at least); ``None`` or ``{"remove": True}`` removes the parameter.  Derived parameters
        cannot be edited, removed or un-derived.
    fuzzy : FuzzySystem or dict, optional
        Replaces the fuzzy system.

    Returns
    -------
    dataset, problems
        Problems of the edit itself (unknown fields, derived edits); plausibility is checked separately.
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
        params[key] = new
    new_fuzzy = base.fuzzy
    if fuzzy is not None:
        try:
            new_fuzzy = fuzzy if isinstance(fuzzy, FuzzySystem) else FuzzySystem.model_validate(fuzzy)
        except ValidationError as exc:
            problems += _problems_from_pydantic("fuzzy", exc)
    return Dataset(parameters=params, fuzzy=new_fuzzy), problems


def _run_derive(base: Dataset | None, ds: Dataset, derive: Derive | None) -> tuple[Dataset, list[Problem]]:
    """Apply the derive hook when the fuzzy system changed, for a new dataset, or when nothing is derived."""
    if derive is None:
        return ds, []
    needed = base is None or base.fuzzy != ds.fuzzy or not any(p.derived for p in ds.parameters.values())
    if not needed or ds.fuzzy is None:
        return ds, []
    # An implausible fuzzy system cannot be compiled: report it instead of calling the compiler.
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


def prepare_dataset(base: Dataset | None, ds: Dataset, derive: Derive | None = None) -> Dataset:
    """Derive, then validate; :class:`ValidationFailed` with every problem if implausible."""
    ds, problems = _run_derive(base, ds, derive)
    problems += validate_dataset(ds)
    if problems:
        raise ValidationFailed(f"{len(problems)} plausibility problem(s); nothing was written", problems)
    return ds


# ---------------------------------------------------------------------------------------- read access


def list_calibrations(session: Session) -> list[CalibrationInfo]:
    """All calibrations, by name."""
    rows = _exec(session, f"SELECT {_CAL_COLS} FROM calib_calibration ORDER BY name").all()
    return [_cal_info(r) for r in rows]


def get_calibration(session: Session, name: str) -> CalibrationInfo:
    """One calibration with ``parameter_count`` of its head; :class:`NotFound` if unknown."""
    row = _cal_row(session, name)
    count = None
    if row.head_version:
        count = len(decode_dataset(_version_row(session, row.id, name, row.head_version, data=True).data, session).parameters)
    return _cal_info(row, count)


class _VersionListCache:
    """Per engine and calibration: the VersionInfo of versions 1..k, extended with the versions written since.

    Versions are immutable and numbered 1..head without gaps; only the release stamp changes (once, from
    unreleased to released) and only the head can be deleted.  A listing therefore reads the calibration
    row, the released versions (partial index) and the rows after the cached ones; the last cached version
    is re-read too, so a head deleted and written again is noticed (then the list is rebuilt).
    """

    def __init__(self) -> None:

        self._by_engine: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._lock = threading.Lock()

    def _fetch(self, session: Session, cal_id: int, name: str, first: int) -> list[VersionInfo]:
        sql = (
            "SELECT json_group_array(json_object('calibration', :name, 'number', number, 'parent', parent, "
            "'author', author, 'message', message, 'created_at', created_at, 'content_hash', content_hash, "
            "'released', released_at IS NOT NULL, 'released_at', released_at, 'released_by', released_by)) "
            "FROM (SELECT number, parent, author, message, created_at, content_hash, released_at, released_by "
            "FROM calib_version "
            "WHERE calibration_id = :c AND number >= :first ORDER BY number)"
        )
        blob = _exec(session, sql, {"c": cal_id, "name": name, "first": first}).scalar()
        return _VERSION_LIST.validate_json(blob or "[]")

    def versions(self, session: Session, cal) -> list[VersionInfo]:
        engine = session.get_bind()
        key = (cal.id, cal.created_at, cal.name)
        with self._lock:
            cached = list(self._by_engine.get(engine, {}).get(key, []))
        head = cal.head_version
        cached = cached[:head]
        if cached:
            tail = self._fetch(session, cal.id, cal.name, len(cached))
            last = cached[-1]
            if not tail or (tail[0].created_at, tail[0].content_hash) != (last.created_at, last.content_hash):
                cached, tail = [], self._fetch(session, cal.id, cal.name, 1)
            else:
                tail = tail[1:]
        else:
            tail = self._fetch(session, cal.id, cal.name, 1)
        out = cached + tail
        if len(out) != head or (out and out[-1].number != head):  # not contiguous: never cache it
            return self._fetch(session, cal.id, cal.name, 1)
        if cached:
            released = _exec(
                session,
                "SELECT number, released_at, released_by FROM calib_version WHERE calibration_id = :c "
                "AND released_at IS NOT NULL",
                {"c": cal.id},
            ).all()
            for number, stamp, by in released:
                k = number - 1
                if 0 <= k < len(cached) and not out[k].released:
                    out[k] = out[k].model_copy(update={"released": True, "released_at": _dt(stamp),
                                                       "released_by": by})
        with self._lock:
            self._by_engine.setdefault(engine, {})[key] = out
        return list(out)

    def clear(self) -> None:
        with self._lock:
            self._by_engine.clear()


_VERSION_CACHE = _VersionListCache()


def clear_caches() -> None:
    """Forget cached datasets and version lists (benchmarks measure the cold path with this)."""
    _VERSION_CACHE.clear()
    CACHE.clear()


def list_versions(
    session: Session, name: str, *, limit: int | None = None, offset: int = 0, newest_first: bool = False
) -> list[VersionInfo]:
    """Versions of a calibration (oldest first unless ``newest_first``), optionally a page of them.

    SQLite builds the JSON of the rows and pydantic-core parses it in one call; the versions already
    listed once are kept (they are immutable) and only newer ones and release stamps are read again.
    """
    row = _cal_row(session, name)
    out = _VERSION_CACHE.versions(session, row)
    if newest_first:
        out.reverse()
    end = None if limit is None else offset + int(limit)
    return out[offset:end] if (offset or end is not None) else out


def get_version(session: Session, name: str, n: int | None = None) -> tuple[VersionInfo, Dataset]:
    """Version ``n`` (head when None) and its dataset."""
    cal = _cal_row(session, name)
    n = cal.head_version if n is None else n
    row = _version_row(session, cal.id, name, n, data=True)
    return _version_info(name, row), decode_dataset(row.data, session)


def get_dataset(session: Session, name: str, n: int | None = None) -> Dataset:
    """The dataset of version ``n`` (head when None)."""
    return get_version(session, name, n)[1]


def diff_versions(session: Session, name: str, a: int, b: int) -> Diff:
    """Per-parameter, per-cell difference from version ``a`` to version ``b``."""
    cal = _cal_row(session, name)
    da = _load_shared(session, cal.id, name, a)[0]
    db = da if a == b else _load_shared(session, cal.id, name, b)[0]
    return diff_datasets(da, db, from_version=a, to_version=b)


def compare_with_reference(session: Session, name: str) -> Diff:
    """Difference from the released reference version to the working head (INCA reference vs working page)."""
    cal = _cal_row(session, name)
    if cal.reference_version is None:
        raise NotFound(f"calibration {name!r} has no released reference version")
    return diff_versions(session, name, cal.reference_version, cal.head_version)


def parameter_history(session: Session, name: str, param: str) -> list[HistoryEntry]:
    """Versions that added, changed or removed ``param``: who, when, why (oldest first)."""
    cal = _cal_row(session, name)
    rows = _exec(
        session,
        "SELECT v.number, v.author, v.message, v.created_at, c.change FROM calib_change c "
        "JOIN calib_version v ON v.calibration_id = c.calibration_id AND v.number = c.number "
        "WHERE c.calibration_id = :c AND c.parameter = :p ORDER BY c.number",
        {"c": cal.id, "p": param},
    ).all()
    if not rows:
        raise NotFound(f"calibration {name!r} never had a parameter {param!r}")
    return [
        HistoryEntry.model_construct(
            version=r.number,
            author=r.author,
            message=r.message,
            created_at=_dt(r.created_at),
            change=r.change,
        )
        for r in rows
    ]


# ---------------------------------------------------------------------------------------------- writes


def _insert_version(
    session: Session,
    cal_id: int,
    number: int,
    parent: int | None,
    author: str,
    message: str,
    ds: Dataset,
    changes: Mapping[str, str],
    now: str,
    *,
    digest: str | None = None,
) -> None:
    _exec(
        session,
        "INSERT INTO calib_version (calibration_id, number, parent, author, message, created_at, "
        "content_hash) VALUES (:c, :n, :p, :a, :m, :t, :h)",
        {"c": cal_id, "n": number, "p": parent, "a": author, "m": message, "t": now, "h": digest or ds.content_hash()},
    )
    data, blobs = encode_dataset(ds)
    _exec(
        session,
        "INSERT INTO calib_version_data (calibration_id, number, data) VALUES (:c, :n, :d)",
        {"c": cal_id, "n": number, "d": data},
    )
    _store_blobs(session, cal_id, number, blobs)
    if changes:
        session.connection().execute(
            text("INSERT INTO calib_change (calibration_id, number, parameter, change) VALUES (:c, :n, :p, :k)"),
            [{"c": cal_id, "n": number, "p": p, "k": k} for p, k in changes.items()],
        )
    _exec(
        session,
        "UPDATE calib_calibration SET head_version = :n, version_count = version_count + 1, "
        "last_author = :a, last_message = :m, updated_at = :t WHERE id = :c",
        {"n": number, "a": author, "m": message, "t": now, "c": cal_id},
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
) -> CalibrationInfo:
    """A new calibration whose version 1 is ``dataset`` or a copy of ``from_calibration`` v``from_version``.

    Raises
    ------
    AlreadyExists
        The name is taken.
    NotFound
        The source calibration or version does not exist.
    ValidationFailed
        The name is not an identifier or the dataset is implausible.
    """
    _check_author(author)
    if not CALIBRATION_NAME_RE.match(name or ""):
        raise ValidationFailed(
            "invalid calibration name",
            [
                Problem(
                    parameter="name",
                    message=(
                        f"invalid calibration name {name!r}: up to 128 letters, digits, '_', '-' and '.', not starting with '-' or '.'"
                    ),
                )
            ],
        )
    if (dataset is None) == (from_calibration is None):
        raise ValueError("give exactly one of dataset or from_calibration")
    if dataset is None:
        src_info, dataset = get_version(session, from_calibration, from_version)  # type: ignore[arg-type]
        message = message or f"copied from {from_calibration} v{src_info.number}"
        base: Dataset | None = dataset
    else:
        base = None
    ds = prepare_dataset(base, dataset, derive)
    _begin_write(session)
    now = _now()
    try:
        res = _exec(
            session,
            "INSERT INTO calib_calibration (name, description, created_at, updated_at) VALUES (:n, :d, :t, :t)",
            {"n": name, "d": description, "t": now},
        )
        _insert_version(session, res.lastrowid, 1, None, author, message, ds, changed_parameter_names(None, ds), now)
        session.commit()
    except IntegrityError:
        session.rollback()
        raise AlreadyExists(f"calibration {name!r} already exists") from None
    except BaseException:
        session.rollback()
        raise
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
    if _exec(session, "SELECT 1 FROM calib_calibration LIMIT 1").first() is not None:
        session.commit()
        return None
    try:
        return create_calibration(
            session,
            name,
            author=author,
            message=message,
            description=description,
            dataset=dataset,
            derive=derive,
        )
    except AlreadyExists:  # another process seeded it meanwhile
        return None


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
    _dataset: Dataset | None = None,
) -> VersionInfo:
    """Make version head+1 from ``base_version`` plus ``changes`` (see :func:`apply_changes`).

    Raises
    ------
    Conflict
        ``base_version`` is not the head (someone else wrote first): carries the diff base→head.
    ValidationFailed
        Every plausibility problem of the new dataset; nothing is written.
    NotFound
        Unknown calibration or base version.
    """
    _check_author(author)
    cal = _lock_calibration(session, name)
    try:
        base, base_fragments = _load_shared(session, cal.id, name, base_version)
        if base_version != cal.head_version:
            head = _load_shared(session, cal.id, name, cal.head_version)[0]
            diff = diff_datasets(base, head, from_version=base_version, to_version=cal.head_version)
            raise Conflict(
                f"version {base_version} is not the head of {name!r} (head is {cal.head_version}): "
                "reload, merge the diff and retry",
                head_version=cal.head_version,
                diff=diff,
            )
        if _dataset is not None:
            new, problems = _dataset, []
        else:
            new, problems = apply_changes(base, changes, fuzzy)
        if problems:
            raise ValidationFailed(
                f"{len(problems)} problem(s) in the changes; nothing was written",
                problems + validate_dataset(new),
            )
        new = prepare_dataset(base, new, derive)
        digest, fragments = content_hash(new, base_fragments)
        number = cal.head_version + 1
        now = _now()
        _insert_version(
            session,
            cal.id,
            number,
            base_version,
            author,
            message,
            new,
            changed_parameter_names(base, new),
            now,
            digest=digest,
        )
        session.commit()
        CACHE.put(digest, new, fragments)
    except IntegrityError:
        session.rollback()
        head = get_calibration(session, name).head_version
        raise Conflict(
            f"version {cal.head_version + 1} of {name!r} was written concurrently (head is {head})",
            head_version=head,
            diff=diff_versions(session, name, base_version, head),
        ) from None
    except BaseException:
        session.rollback()
        raise
    return _version_info(name, _version_row(session, cal.id, name, number))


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
    ds = get_dataset(session, name, to_version)
    return create_version(
        session,
        name,
        base_version=base_version,
        author=author,
        message=message or f"roll back to v{to_version}",
        _dataset=ds,
        derive=derive,
    )


def release_version(session: Session, name: str, n: int, *, author: str | None = None) -> VersionInfo:
    """Freeze version ``n`` as the reference (idempotent); the calibration's reference becomes ``n``
    unless a later version is already released."""
    cal = _lock_calibration(session, name)
    try:
        row = _version_row(session, cal.id, name, n)
        if row.released_at is None:
            now = _now()
            _exec(
                session,
                "UPDATE calib_version SET released_at = :t, released_by = :a WHERE calibration_id = :c AND number = :n",
                {"t": now, "a": author, "c": cal.id, "n": n},
            )
            if cal.reference_version is None or n > cal.reference_version:
                _exec(
                    session,
                    "UPDATE calib_calibration SET reference_version = :n WHERE id = :c",
                    {"n": n, "c": cal.id},
                )
        session.commit()
    except BaseException:
        session.rollback()
        raise
    return _version_info(name, _version_row(session, cal.id, name, n))


def delete_version(session: Session, name: str, n: int) -> None:
    """Delete the head version ``n`` (undo of an unreleased last write).

    Raises
    ------
    Frozen
        The version is released.
    Conflict
        ``n`` is not the head, or it is version 1 (delete the calibration instead).
    """
    cal = _lock_calibration(session, name)
    try:
        row = _version_row(session, cal.id, name, n)
        if row.released_at is not None:
            raise Frozen(f"version {n} of {name!r} is released (frozen) and cannot be deleted")
        if n != cal.head_version or n == 1:
            raise Conflict(
                f"only the head version (not v1) can be deleted; head is {cal.head_version}",
                head_version=cal.head_version,
                diff=Diff(),
            )
        _exec(
            session,
            "DELETE FROM calib_version WHERE calibration_id = :c AND number = :n",
            {"c": cal.id, "n": n},
        )
        last = _exec(
            session,
            "SELECT author, message FROM calib_version WHERE calibration_id = :c AND number = :n",
            {"c": cal.id, "n": row.parent or n - 1},
        ).first()
        _exec(
            session,
            "UPDATE calib_calibration SET head_version = :h, version_count = version_count - 1, "
            "last_author = :a, last_message = :m, updated_at = :t WHERE id = :c",
            {"h": n - 1, "a": last.author, "m": last.message, "t": _now(), "c": cal.id},
        )
        _drop_unreferenced_blobs(session)
        session.commit()
    except BaseException:
        session.rollback()
        raise


def delete_calibration(session: Session, name: str) -> None:
    """Delete a calibration and all its versions; :class:`Frozen` if any version is released."""
    cal = _lock_calibration(session, name)
    try:
        if cal.reference_version is not None:
            raise Frozen(f"calibration {name!r} has released versions and cannot be deleted")
        _exec(session, "DELETE FROM calib_calibration WHERE id = :c", {"c": cal.id})
        _drop_unreferenced_blobs(session)
        session.commit()
    except BaseException:
        session.rollback()
        raise


# ------------------------------------------------------------------------------------ export / import


def _export_context(session: Session, name: str, n: int) -> tuple[ExportContext, Dataset]:
    cal = _cal_row(session, name)
    row = _version_row(session, cal.id, name, n, data=True)
    changes: dict[int, list[str]] = {}
    for r in _exec(
        session,
        "SELECT number, parameter FROM calib_change WHERE calibration_id = :c AND "
        "number <= :n ORDER BY number, parameter",
        {"c": cal.id, "n": n},
    ):
        changes.setdefault(r.number, []).append(r.parameter)
    # The version chain: follow parent links from n back to the root.
    rows = {
        r.number: r
        for r in _exec(
            session,
            f"SELECT {_VCOLS} FROM calib_version WHERE calibration_id = :c AND number <= :n",
            {"c": cal.id, "n": n},
        )
    }
    chain = []
    k: int | None = n
    while k is not None and k in rows:
        chain.append(rows[k])
        k = rows[k].parent
    history = [
        HistoryItem(
            number=r.number,
            author=r.author,
            message=r.message,
            created_at=_dt(r.created_at),
            released=r.released_at is not None,
            changed=changes.get(r.number, []),
        )
        for r in reversed(chain)
    ]
    ctx = ExportContext(
        calibration=name,
        version=n,
        author=row.author,
        message=row.message,
        created_at=_dt(row.created_at),
        content_hash=row.content_hash,
        released=row.released_at is not None,
        description=cal.description,
        history=history,
    )
    return ctx, decode_dataset(row.data, session)


def export_version(session: Session, name: str, n: int | None, fmt: str) -> tuple[bytes, str, str]:
    """Version ``n`` (head when None) as a file: ``(content, media_type, filename)``.

    ``fmt`` is one of ``dcm``, ``cdfx``, ``csv``, ``json``, ``h``.
    """
    from calib_store.formats import registry

    writer = registry.writer(fmt)
    if n is None:
        n = _cal_row(session, name).head_version
    ctx, ds = _export_context(session, name, n)
    content = writer.write(ds, ctx)
    return content, writer.media_type, f"{name}_v{n}.{writer.extension}"


def import_file(
    session: Session,
    name: str,
    filename: str,
    content: bytes,
    *,
    author: str,
    message: str = "",
    base_version: int | None = None,
    derive: Derive | None = None,
    fmt: str | None = None,
) -> tuple[VersionInfo, ImportReport]:
    """Import a DCM, CDFX or JSON file into a new version of ``name`` based on ``base_version`` (head).

    The file's parameters become changes onto the base: parameters the base has are replaced in the fields
    the format carries (DCM: values, axes, units, description, function group; CDFX and JSON: everything),
    parameters it lacks are added (listed in ``report.added``); nothing is removed.  Blocks the dataset model
    cannot hold are listed in ``report.skipped`` with the reason, lost attributes in ``report.notes``.

    Raises
    ------
    ImportFailed
        Unknown format or unparsable file.
    Conflict, ValidationFailed, NotFound
        As :func:`create_version`.
    """
    from calib_store.formats import registry

    _check_author(author)
    cal = _cal_row(session, name)
    base_version = cal.head_version if base_version is None else base_version
    base = decode_dataset(_version_row(session, cal.id, name, base_version, data=True).data, session)
    reader = registry.reader_for(filename, content, fmt)
    parsed = reader.read(content, base=base)
    report = ImportReport(format=parsed.format, skipped=list(parsed.skipped), notes=list(parsed.notes))
    params = dict(base.parameters)
    recompute = derive is not None and parsed.fuzzy is not None and parsed.fuzzy != base.fuzzy
    for pname, p in parsed.parameters.items():
        old = params.get(pname)
        if old is None:
            params[pname] = p
            report.added.append(pname)
            report.imported.append(pname)
            continue
        fields = {f: getattr(p, f) for f in parsed.carried}
        new = old.model_copy(update=fields)
        new = Parameter.model_validate(new.model_dump())
        if old.derived:
            if new == old:
                report.imported.append(pname)
            elif recompute:
                report.notes.append(
                    SkippedItem(name=pname, reason="derived parameter: recomputed from the imported fuzzy system")
                )
            else:
                report.skipped.append(
                    SkippedItem(
                        name=pname,
                        reason="derived parameter (compiled from the "
                        "fuzzy system): file values differ and "
                        "were not taken",
                    )
                )
            continue
        params[pname] = new
        report.imported.append(pname)
    fuzzy = base.fuzzy
    if parsed.fuzzy is not None:
        fuzzy = parsed.fuzzy
        report.fuzzy_imported = True
    ds = Dataset(parameters=params, fuzzy=fuzzy)
    info = create_version(
        session,
        name,
        base_version=base_version,
        author=author,
        message=message or f"import {filename}",
        _dataset=ds,
        derive=derive,
    )
    return info, report
