"""Export of a version to a file and import of a file as a new version."""

from __future__ import annotations

from collections.abc import Callable, Collection

from pydantic import ValidationError
from sqlalchemy import select
from sqlmodel import Session

from calib_store import tables as T
from calib_store.edits import DEFAULT_LIMITS, DEFINITION_FIELDS, Limits, check_author, check_size, create_version
from calib_store.encoding import decode_dataset
from calib_store.errors import ImportFailed, NoChange, TooLarge
from calib_store.formats.common import ExportContext, HistoryItem, ImportReport, SkippedItem
from calib_store.info import VersionInfo
from calib_store.model import Dataset, Parameter
from calib_store.rows import cal_row, dt, end_read, version_row
from calib_store.validation import _CONTROL
from calib_store.version_cache import load_shared

Derive = Callable[[Dataset], Dataset]


def _export_context(session: Session, name: str, n: int) -> tuple[ExportContext, Dataset]:
    cal = cal_row(session, name)
    row = version_row(session, cal.id, name, n, data=True)
    c, v = T.CHANGE, T.VERSION
    changes: dict[int, list[str]] = {}
    for r in session.connection().execute(
        select(c.c.number, c.c.parameter).where(c.c.calibration_id == cal.id, c.c.number <= n)
        .order_by(c.c.number, c.c.parameter)
    ):
        changes.setdefault(r.number, []).append(r.parameter)
    # The version chain: follow parent links from n back to the root.
    rows = {
        r.number: r
        for r in session.connection().execute(
            select(v.c.number, v.c.parent, v.c.author, v.c.message, v.c.created_at, v.c.released_at)
            .where(v.c.calibration_id == cal.id, v.c.number <= n))
    }
    chain = []
    k: int | None = n
    while k is not None and k in rows:
        chain.append(rows[k])
        k = rows[k].parent
    history = [
        HistoryItem(number=r.number, author=r.author, message=r.message, created_at=dt(r.created_at),
                    released=r.released_at is not None, changed=changes.get(r.number, []))
        for r in reversed(chain)
    ]
    ctx = ExportContext(
        calibration=name, version=n, author=row.author, message=row.message, created_at=dt(row.created_at),
        content_hash=row.content_hash, released=row.released_at is not None, description=cal.description,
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
        n = cal_row(session, name).head_version
    ctx, ds = _export_context(session, name, n)
    end_read(session)
    content = writer.write(ds, ctx)
    return content, writer.media_type, f"{name}_v{n}.{writer.extension}"


_BLOCK_MARKS = {"dcm": (b"\nEND", 1), "cdfx": (b"<SW-INSTANCE>", 1), "json": (b'"kind"', 1)}


def _precheck_size(fmt: str, content: bytes, limits: Limits) -> None:
    """Refuse a file with far more blocks than the parameter limit before spending seconds parsing it."""
    mark = _BLOCK_MARKS.get(fmt)
    if mark is None:
        return
    blocks = content.count(mark[0])
    if blocks > 2 * limits.max_parameters + 100:  # generous: some blocks are not parameters
        raise TooLarge(f"the file holds about {blocks} parameter blocks; this server accepts at most "
                       f"{limits.max_parameters} parameters")


def _parse(reader, filename: str, content: bytes, base: Dataset):
    """The reader's result; any failure of a hostile file becomes :class:`ImportFailed` naming it."""
    try:
        return reader.read(content, base=base)
    except ImportFailed:
        raise
    except RecursionError:
        raise ImportFailed(f"cannot read {filename!r}: nested too deeply") from None
    except (ValueError, TypeError, ArithmeticError, KeyError, IndexError, AttributeError, UnicodeError,
            ValidationError) as exc:
        raise ImportFailed(f"cannot read {filename!r}: {type(exc).__name__}: {str(exc)[:500]}") from None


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
    required: Collection[str] = (),
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[VersionInfo, ImportReport]:
    """Import a DCM, CDFX or JSON file into a new version of ``name`` based on ``base_version`` (head).

    The file's parameters become changes onto the base: parameters the base has are replaced in the value
    fields the format carries (values, axes, description, function group), parameters it lacks are added
    (listed in ``report.added``); nothing is removed.  The definition of an existing parameter (kind,
    units, limits) is kept: where the file differs, ``report.notes`` says so (change it with the definition
    operation).  Blocks the dataset model cannot hold are listed in ``report.skipped`` with the reason.

    Raises
    ------
    ImportFailed
        Unknown format or unparsable file.
    ValidationFailed
        As :func:`create_version`, also when the file changes nothing.
    TooLarge
        The file holds more parameters than ``limits`` allow.
    Conflict, NotFound
        As :func:`create_version`.
    """
    from calib_store.formats import registry

    check_author(author)
    cal = cal_row(session, name)
    base_version = cal.head_version if base_version is None else base_version
    base = load_shared(session, cal.id, name, base_version)[0]
    end_read(session)
    reader = registry.reader_for(filename, content, fmt)
    _precheck_size(reader.name, content, limits)
    parsed = _parse(reader, filename, content, base)
    if len(parsed.parameters) > limits.max_parameters:
        check_size(Dataset.model_construct(parameters=parsed.parameters, fuzzy=None), limits)
    report = ImportReport(format=parsed.format, skipped=list(parsed.skipped), notes=list(parsed.notes))
    params = dict(base.parameters)
    recompute = derive is not None and parsed.fuzzy is not None and parsed.fuzzy != base.fuzzy
    carried = [f for f in parsed.carried if f not in DEFINITION_FIELDS]
    for pname, p in parsed.parameters.items():
        old = params.get(pname)
        if old is None:
            params[pname] = p
            report.added.append(pname)
            report.imported.append(pname)
            continue
        new = old.model_copy(update={f: getattr(p, f) for f in carried})
        new = Parameter.model_validate(new.model_dump())
        kept = [f for f in DEFINITION_FIELDS if f in parsed.carried and getattr(p, f) != getattr(old, f)]
        if kept and not old.derived:
            report.notes.append(SkippedItem(name=pname, reason=(
                "definition kept (" + ", ".join(f"{f} {getattr(old, f)!r}, file {getattr(p, f)!r}" for f in kept)
                + "): change it with the definition operation")))
        if old.derived:
            if new == old:
                report.imported.append(pname)
            elif recompute:
                report.notes.append(
                    SkippedItem(name=pname, reason="derived parameter: recomputed from the imported fuzzy system")
                )
            else:
                report.skipped.append(
                    SkippedItem(name=pname, reason="derived parameter (compiled from the fuzzy system): file "
                                "values differ and were not taken")
                )
            continue
        params[pname] = new
        report.imported.append(pname)
    fuzzy = base.fuzzy
    if parsed.fuzzy is not None:
        fuzzy = parsed.fuzzy
        report.fuzzy_imported = True
    ds = Dataset(parameters=params, fuzzy=fuzzy)
    try:
        info = create_version(session, name, base_version=base_version, author=author,
                              message=message or _CONTROL.sub("?", f"import {filename}")[:200], _dataset=ds,
                              derive=derive, required=required, limits=limits)
    except NoChange as exc:
        raise NoChange(f"the file changes nothing against version {base_version}; no version was written",
                       exc.problems, report) from None
    return info, report
