"""ShiftCal backend: the numeric core (``backend.sim``, ``backend.tcu``, ``backend.truck``) and the web server
(``backend.api``).

Compiled-code cache: numba's ``cache=True`` keys a cached function on its own source file only, so a
change in a function it calls from another module would load stale machine code. The cache
directory is therefore keyed on a hash of all numeric-core sources (set before numba is imported;
an explicit ``NUMBA_CACHE_DIR`` wins).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


def _numba_cache_dir() -> str:
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for sub in ("sim", "tcu", "truck"):
        for path in sorted((root / sub).glob("*.py")):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if not os.access(os.path.dirname(base) if not os.path.isdir(base) else base, os.W_OK):
        base = tempfile.gettempdir()
    return os.path.join(base, "shiftcal", "numba-" + h.hexdigest()[:16])


def _prune_old_caches(current: str, max_age_s: float = 7 * 86400.0) -> None:
    """Remove compiled caches of other source versions that nobody used for a week."""
    import shutil
    import time

    parent = os.path.dirname(current)
    try:
        names = os.listdir(parent)
    except OSError:
        return
    now = time.time()
    for name in names:
        path = os.path.join(parent, name)
        if name.startswith("numba-") and path != current:
            try:
                if now - os.path.getmtime(path) > max_age_s:
                    shutil.rmtree(path, ignore_errors=True)
            except OSError:
                pass


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    _prune_old_caches(os.environ["NUMBA_CACHE_DIR"])
