"""The store's schema migrations: Alembic revision scripts in ``versions/``, run by :func:`calib_store.db.upgrade`.

Each script is frozen: it spells out its DDL as of the release that shipped it and never reads
:mod:`calib_store.tables`.  Revisions are numbered ``0001``, ``0002`` ... in one line (no branches); the file of
revision ``NNNN`` is ``versions/NNNN_<name>.py``.  How to add one: ``docs/ARCHITECTURE.md``, "Schema migrations".
"""
