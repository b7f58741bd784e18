"""Engines opening a fresh SQLite database together: how many of them fail (issue 12's contention class).

The failure needs CPU contention to show (CI, or this script beside a loaded machine): before the journal-mode
retry in ``calib_store.db``, 4 of 150 rounds of three engines had one fail with "database is locked" at
``PRAGMA journal_mode=WAL``; after it, 0 of 150.

    python bench/sqlite_open_race.py
"""

import threading, traceback, tempfile, os
from calib_store.db import make_engine, init_db

hits = 0
for it in range(150):
    d = tempfile.mkdtemp()
    url = f"sqlite:///{d}/fresh.sqlite3"
    engines = [make_engine(url) for _ in range(3)]
    b = threading.Barrier(3)
    out = []

    def start(e):
        b.wait()
        try:
            out.append(init_db(e))
        except Exception as exc:
            out.append(traceback.format_exc())

    ts = [threading.Thread(target=start, args=(e,)) for e in engines]
    [t.start() for t in ts]
    [t.join() for t in ts]
    for r in out:
        if isinstance(r, str):
            hits += 1
            if hits == 1:
                print(r[-2500:])
    for e in engines:
        e.dispose()
print("hits", hits)
