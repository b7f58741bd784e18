"""Export of a version to a file and import of a file as a new version."""

from __future__ import annotations

from collections.abc import Callable, Collection
from typing import Any

from pydantic import ValidationError
from sqlalchemy import select
from sqlmodel import Session

from calib_store import tables as T
from calib_store.diff import Diff, diff_datasets
from calib_store.edits import (
    DEFAULT_LIMITS,
    DEFINITION_FIELDS,
    Limits,
    _run_derive,
    check_author,
    check_size,
    create_version,
)
from calib_store.encoding import decode_dataset
from calib_store.errors import ImportFailed, NoChange, TooLarge
from calib_store.formats.common import ExportContext, HistoryItem, ImportReport, SkippedItem
from calib_store.info import VersionInfo
from calib_store.model import Dataset, Parameter
from calib_store.rows import cal_row, dt, end_read, version_row
from calib_store.validation import _CONTROL, TEXT_MAX_CHARS, Problem, check_texts, validate_dataset
from calib_store.version_cache import load_shared

Derive = Callable[[Dataset], Dataset]


def _export_context(session: Session, name: str, n: int) -> tuple[ExportContext, Dataset]:
    cal = cal_row(session, name)
    row = version_row(session, cal.id, name, n, data=True)
    c, v = T.CHANGE, T.VERSION
    changes: dict[int, list[str]] = {}
    for r in session.connection().execute(
        select(c.c.number, c.c.parameter)
        .where(c.c.calibration_id == cal.id, c.c.number <= n)
        .order_by(c.c.number, c.c.parameter)
    ):
        changes.setdefault(r.number, []).append(r.parameter)
    # The version chain: follow parent links from n back to the root.
    rows = {
        r.number: r
        for r in session.connection().execute(
            select(v.c.number, v.c.parent, v.c.author, v.c.message, v.c.created_at, v.c.released_at).where(
                v.c.calibration_id == cal.id, v.c.number <= n
            )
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
            created_at=dt(r.created_at),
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
        created_at=dt(row.created_at),
        content_hash=row.content_hash,
        released=row.released_at is not None,
        description=cal.description,
        history=history,
    )
    return ctx, decode_dataset(row.data, session)


def export_version(
    session: Session, name: str, n: int | None, fmt: str, *, encoding: str | None = None
) -> tuple[bytes, str, str]:
    """Version ``n`` (head when None) as a file: ``(content, media_type, filename)``.

    ``fmt`` is one of ``dcm``, ``cdfx``, ``csv``, ``json``, ``h``; ``encoding`` (DCM only) one of
    ``ascii`` (default), ``latin-1``, ``utf-8``.
    """
    from calib_store.formats import registry

    writer = registry.writer(fmt)
    if n is None:
        n = cal_row(session, name).head_version
    ctx, ds = _export_context(session, name, n)
    end_read(session)
    ctx.encoding = encoding or ""
    content = writer.write(ds, ctx)
    media = writer.media_type
    if fmt == "dcm":
        media = f"text/plain; charset={ctx.encoding or 'ascii'}".replace("latin-1", "iso-8859-1")
    return content, media, f"{name}_v{n}.{writer.extension}"


_BLOCK_MARKS = {"dcm": (b"\nEND", 1), "cdfx": (b"<SW-INSTANCE>", 1), "json": (b'"kind"', 1)}


def _precheck_size(fmt: str, content: bytes, limits: Limits) -> None:
    """Refuse a file with far more blocks than the parameter limit before spending seconds parsing it."""
    mark = _BLOCK_MARKS.get(fmt)
    if mark is None:
        return
    blocks = content.count(mark[0])
    if blocks > 2 * limits.max_parameters + 100:  # generous: some blocks are not parameters
        raise TooLarge(
            f"the file holds about {blocks} parameter blocks; this server accepts at most "
            f"{limits.max_parameters} parameters"
        )


def _parse(reader, filename: str, content: bytes, base: Dataset):
    """The reader's result; any failure of a hostile file becomes :class:`ImportFailed` naming it."""
    try:
        return reader.read(content, base=base)
    except ImportFailed:
        raise
    except RecursionError:
        raise ImportFailed(f"cannot read {filename!r}: nested too deeply") from None
    except (
        ValueError,
        TypeError,
        ArithmeticError,
        KeyError,
        IndexError,
        AttributeError,
        UnicodeError,
        ValidationError,
    ) as exc:
        raise ImportFailed(f"cannot read {filename!r}: {type(exc).__name__}: {str(exc)[:500]}") from None


#: text fields of a parameter held to the store's text rules (:func:`calib_store.validation.check_texts`)
_TEXT_FIELDS = (
    "description",
    "group",
    "unit",
    "unit_x",
    "unit_y",
    "x_label",
    "y_label",
    "display_name",
    "comment",
    "category",
)


def _text_problem(p: Parameter) -> str | None:
    """Why the store would refuse the texts of ``p`` (control characters, length), or None."""
    problems = check_texts({f: getattr(p, f) for f in _TEXT_FIELDS}, where=p.name)
    for e in p.verbal:
        problems += check_texts({"verbal text": e.text}, where=p.name)
    if p.kind in ("text", "enum") and isinstance(p.values, str):
        bad = _CONTROL.search(p.values)
        if bad:
            return (
                f"text value contains the control character U+{ord(bad.group()):04X} at position "
                f"{bad.start()}, which the store does not accept (only tab is allowed)"
            )
        if len(p.values) > TEXT_MAX_CHARS:
            return f"text value has {len(p.values)} characters; the store accepts at most {TEXT_MAX_CHARS}"
    if problems:
        return "; ".join(pr.message for pr in problems)
    return None


def plan_import(
    session: Session,
    name: str,
    filename: str,
    content: bytes,
    *,
    base_version: int | None = None,
    fmt: str | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[int, Dataset, Dataset, ImportReport]:
    """Read a file onto a base version without writing: ``(base_version, base, merged, report)``.

    The file's parameters become changes onto the base: parameters the base has are replaced in the value
    fields the format carries (DCM: values, axes and their links, texts, function group, display name,
    comments, variants; CDFX and JSON: everything but the definition), parameters it lacks are added
    (``report.added``); nothing is removed.  The definition of an existing parameter (kind, units, limits)
    is kept: where the file differs, ``report.notes`` says so (change it with the definition operation).
    A block whose texts the store refuses (control characters, too long) is skipped with the reason.
    Function versions, the file header and the CDF origin replace the base's where the file has them.
    ``merged`` is neither derived nor validated (see :func:`preview_import`).

    Raises
    ------
    ImportFailed
        Unknown format or unparsable file.
    TooLarge
        The file holds more parameters than ``limits`` allow.
    NotFound
        Unknown calibration or version.
    """
    from calib_store.formats import registry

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
    carried = [f for f in parsed.carried if f not in DEFINITION_FIELDS]
    fuzzy_changed = parsed.fuzzy is not None and parsed.fuzzy != base.fuzzy
    for pname, p in parsed.parameters.items():
        old = params.get(pname)
        why = _text_problem(p)
        if why is not None:
            report.skipped.append(SkippedItem(name=pname, reason=why))
            continue
        if old is None:
            params[pname] = p
            report.added.append(pname)
            report.imported.append(pname)
            continue
        new = Parameter.model_validate({**old.model_dump(), **{f: getattr(p, f) for f in carried}})
        kept = [f for f in DEFINITION_FIELDS if f in parsed.carried and getattr(p, f) != getattr(old, f)]
        if kept and not old.derived:
            report.notes.append(
                SkippedItem(
                    name=pname,
                    reason=(
                        "definition kept ("
                        + ", ".join(f"{f} {getattr(old, f)!r}, file {getattr(p, f)!r}" for f in kept)
                        + "): change it with the definition operation"
                    ),
                )
            )
        if old.derived:
            if new == old:
                report.imported.append(pname)
            elif fuzzy_changed:
                report.notes.append(
                    SkippedItem(name=pname, reason="derived parameter: recomputed from the imported fuzzy system")
                )
            else:
                report.skipped.append(
                    SkippedItem(
                        name=pname,
                        reason="derived parameter (compiled from the fuzzy system): file "
                        "values differ and were not taken",
                    )
                )
            continue
        params[pname] = new
        report.imported.append(pname)
        if new != old:
            report.changed.append(pname)
    fuzzy = base.fuzzy
    if parsed.fuzzy is not None:
        fuzzy = parsed.fuzzy
        report.fuzzy_imported = True
    update: dict[str, Any] = {"parameters": params, "fuzzy": fuzzy}
    if parsed.functions:
        update["functions"] = {**base.functions, **parsed.functions}
    if parsed.header:
        update["header"] = parsed.header
    if parsed.origin:
        update["origin"] = parsed.origin
    return base_version, base, base.model_copy(update=update), report


def preview_import(
    session: Session,
    name: str,
    filename: str,
    content: bytes,
    *,
    base_version: int | None = None,
    derive: Derive | None = None,
    fmt: str | None = None,
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[int, ImportReport, Diff, list[Problem]]:
    """What :func:`import_file` would write, without writing: ``(base_version, report, diff, problems)``.

    ``diff`` goes from the base version to the dataset the import would store (shared axes linked and the
    fuzzy map recompiled when the fuzzy system changed); ``problems`` lists every plausibility problem
    (an import with problems would be refused with 422; an empty diff, too: it changes nothing).

    Raises
    ------
    ImportFailed, TooLarge, NotFound
        As :func:`plan_import`.
    """
    from calib_store.axes import link_axes

    base_version, base, merged, report = plan_import(
        session, name, filename, content, base_version=base_version, fmt=fmt, limits=limits
    )
    new, problems = link_axes(base, merged)
    new, more = _run_derive(base, new, derive)
    problems += more + validate_dataset(new)
    return base_version, report, diff_datasets(base, new, from_version=base_version), problems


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

    What is taken from the file is described in :func:`plan_import`; blocks the dataset model cannot hold
    are listed in ``report.skipped`` with the reason, lost attributes and kept definitions in
    ``report.notes``.

    Raises
    ------
    ImportFailed
        Unknown format or unparsable file.
    NoChange
        The file changes nothing (carries the report).
    ValidationFailed
        As :func:`create_version`.
    TooLarge
        The file holds more parameters than ``limits`` allow.
    Conflict, NotFound
        As :func:`create_version`.
    """
    check_author(author)
    base_version, _base, ds, report = plan_import(
        session, name, filename, content, base_version=base_version, fmt=fmt, limits=limits
    )
    try:
        info = create_version(
            session,
            name,
            base_version=base_version,
            author=author,
            message=message or _CONTROL.sub("?", f"import {filename}")[:200],
            _dataset=ds,
            derive=derive,
            required=required,
            limits=limits,
        )
    except NoChange as exc:
        raise NoChange(
            f"the file changes nothing against version {base_version}; no version was written", exc.problems, report
        ) from None
    return info, report
