"""0005 audit_log_filters: indexes for the audit log's listing by actor and by action.

``GET /api/audit?actor=...`` and ``?action=...`` (:func:`calib_store.audit.list_entries`) read the newest
entries of one actor or one action; without an index both scanned the whole append-only log, which only grows.
``(actor, id)`` and ``(action, id)`` find them and give them in ``id`` order.  Never edit this file.
"""

from __future__ import annotations

from alembic import op

revision = "0005"
down_revision = "0004"


def upgrade() -> None:
    op.create_index("ix_audit_log_actor", "audit_log", ["actor", "id"])
    op.create_index("ix_audit_log_action", "audit_log", ["action", "id"])
