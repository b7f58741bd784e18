"""Resolving a (calibration name, version) reference to an exact version, its dataset and the typed
calibration the simulator runs, with a cache.

Versions are immutable once written (an edit is a new version number), so a resolved
``(name, number, content hash)`` is cached for the life of the process together with its converted
``TcuCalibration`` (the conversion is done once per version, not per run).  Only "head" needs a
database query, and a cheap one (the head number of the calibration row).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from fastapi import HTTPException
from sqlmodel import Session

from calib_store.model import Dataset

_LOOKUP_SQL = (
    "SELECT c.head_version, v.number, v.content_hash FROM calib_calibration c "
    "LEFT JOIN calib_version v ON v.calibration_id = c.id AND v.number = COALESCE(?, c.head_version) "
    "WHERE c.name = ?"
)


@dataclass
class ResolvedCalibration:
    """An exact calibration version."""

    name: str
    version: int
    content_hash: str
    dataset: Dataset
    _tcu: Any = field(default=None, repr=False)
    _tcu_pickle: bytes | None = field(default=None, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def tcu(self):
        """The simulator's typed calibration (converted once; 422 if the dataset cannot drive the TCU)."""
        if self._tcu is None:
            with self._lock:
                if self._tcu is None:
                    from backend.tcu.calibration import from_dataset

                    try:
                        self._tcu = from_dataset(self.dataset)
                    except (KeyError, ValueError, TypeError) as exc:
                        raise HTTPException(
                            422, f"calibration {self.name!r} v{self.version} cannot drive the TCU: {exc}"
                        ) from exc
        return self._tcu

    def tcu_pickle(self) -> bytes:
        """The pickled typed calibration (sent to worker processes, which cache it by content hash)."""
        if self._tcu_pickle is None:
            import pickle

            self._tcu_pickle = pickle.dumps(self.tcu(), protocol=pickle.HIGHEST_PROTOCOL)
        return self._tcu_pickle


class CalibrationResolver:
    """Thread-safe LRU cache of resolved calibration versions."""

    def __init__(self, max_entries: int = 64) -> None:
        self._cache: OrderedDict[tuple[str, int, str], ResolvedCalibration] = OrderedDict()
        self._lock = threading.Lock()
        self._max = max_entries

    def _lookup(self, session: Session, name: str, version: int | None, field: str) -> tuple[int, str]:
        """(version number, content hash) in one small query, without decoding the dataset; 404 if unknown."""
        with session.get_bind().connect() as conn:
            row = conn.exec_driver_sql(_LOOKUP_SQL, (version, name)).first()
            conn.rollback()
        if row is None:
            raise HTTPException(404, f"{field}: unknown calibration {name!r}")
        head, number, content_hash = row
        if content_hash is None:
            raise HTTPException(404, f"version: calibration {name!r} has no version {version} (head is {head})")
        return int(number), str(content_hash)

    def resolve(self, session: Session, name: str, version: int | None, *, field: str = "calibration"
                ) -> ResolvedCalibration:
        """The exact version ``version`` (head when ``None``) of calibration ``name``.

        The cache is keyed by name, number and content hash, so a deleted and re-created version can
        never be served stale.

        Raises
        ------
        fastapi.HTTPException
            404 naming the calibration or version when unknown.
        """
        from calib_store import repository
        from calib_store.errors import NotFound

        number, content_hash = self._lookup(session, name, version, field)
        key = (name, number, content_hash)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
        try:
            vinfo, dataset = repository.get_version(session, name, number)
        except NotFound as exc:
            raise HTTPException(404, f"{field}: {exc.message}") from exc
        finally:
            session.rollback()
        resolved = ResolvedCalibration(name=name, version=number, content_hash=str(vinfo.content_hash),
                                       dataset=dataset)
        with self._lock:
            self._cache[key] = resolved
            while len(self._cache) > self._max:
                self._cache.popitem(last=False)
        return resolved

    def forget(self, name: str) -> None:
        """Drop cached versions of ``name``."""
        with self._lock:
            for key in [k for k in self._cache if k[0] == name]:
                del self._cache[key]
