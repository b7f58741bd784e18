"""Alembic revision scripts of the store (see :mod:`calib_store.migrations`); Alembic skips this file."""
