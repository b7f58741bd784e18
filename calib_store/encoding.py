"""Stored form of a dataset: compressed JSON, with large parameters kept once by content (blobs).

Each version's dataset, as zlib-compressed JSON (a few kB), sits in ``calib_version_data``. Large
parameters (JSON of 4 kB and more, e.g. the 99 × 99 compiled offset map, ~26 kB compressed) are stored once
by content in ``calib_blob``: the version's JSON holds a ``"@blob:<sha256>"`` placeholder for each, and
``calib_blob_ref`` lists the blobs a version uses.  A blob goes when the last version using it is deleted.
Schema-1 rows (full JSON) still read.
"""

from __future__ import annotations

import hashlib
import re
import zlib
from collections.abc import Mapping

from sqlalchemy import Executable, delete, exists, select
from sqlmodel import Session

from calib_store import tables as T
from calib_store.model import Dataset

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
    doc = zlib.decompress(blob[len(_BLOBBED) :]).decode()
    wanted = sorted(set(_BLOB_REF.findall(doc)))
    if session is None:
        raise ValueError("this version references stored parameter blobs: decoding needs a session")
    found = fetch_blobs(session, wanted)
    missing = [h for h in wanted if h not in found]
    if missing:
        raise ValueError(f"stored parameter blob {missing[0]} is missing")
    doc = _BLOB_REF.sub(lambda m: found[m.group(1)], doc)
    return Dataset.model_validate_json(doc)


def fetch_blobs(session: Session, hashes: list[str]) -> dict[str, str]:
    if not hashes:
        return {}
    rows = session.connection().execute(select(T.BLOB.c.hash, T.BLOB.c.data).where(T.BLOB.c.hash.in_(hashes)))
    return {r.hash: zlib.decompress(r.data).decode() for r in rows}


def _insert_ignoring_duplicates(session: Session, table, rows: list[dict]) -> None:
    """INSERT ... ON CONFLICT DO NOTHING (a blob written meanwhile by a writer of another calibration)."""
    if session.get_bind().dialect.name == "postgresql":
        from sqlalchemy.dialects import postgresql

        stmt: Executable = postgresql.insert(table).on_conflict_do_nothing()
    else:
        from sqlalchemy.dialects import sqlite

        stmt = sqlite.insert(table).on_conflict_do_nothing()
    session.connection().execute(stmt, rows)


def store_blobs(session: Session, cal_id: int, number: int, blobs: Mapping[str, bytes]) -> None:
    """Blobs not stored yet are written; the version references all of its blobs.

    ``blobs`` maps hash → compressed JSON (see :func:`compress_blobs`, done before the write transaction).
    """
    if not blobs:
        return
    hashes = sorted(blobs)
    have = {r.hash for r in session.connection().execute(select(T.BLOB.c.hash).where(T.BLOB.c.hash.in_(hashes)))}
    new = [{"hash": h, "data": blobs[h]} for h in hashes if h not in have]
    if new:
        _insert_ignoring_duplicates(session, T.BLOB, new)
    session.connection().execute(
        T.BLOB_REF.insert(), [{"calibration_id": cal_id, "number": number, "hash": h} for h in hashes]
    )


def compress_blobs(blobs: Mapping[str, str]) -> dict[str, bytes]:
    return {h: zlib.compress(j.encode(), 1) for h, j in blobs.items()}


def drop_unreferenced_blobs(session: Session) -> None:
    ref = T.BLOB_REF
    session.connection().execute(delete(T.BLOB).where(~exists().where(ref.c.hash == T.BLOB.c.hash)))
