"""0004 run_tables: the stored simulation runs, their traces and the sweep jobs, under the migrations.

Releases before Alembic created these three tables outside the store's migrations (``create_all`` of the
models of :mod:`calib_store.runs` at every start, and an ``ALTER TABLE`` at the server's start for the
``created_by`` column that came with accounts).  This revision takes them over, frozen as of that last release:

- on a new database it creates them;
- on a database of an earlier release it creates the ones missing, adds ``simulation_run.created_by`` where a
  database from before accounts still lacks it (``VARCHAR NOT NULL DEFAULT ''``, as the server's start-up of
  those releases added it: such a database keeps that column default, which changes nothing the store writes)
  and the indexes missing.  The types of an existing table are left as they are.

Never edit this file.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"

_RUN_INDEXES = {
    "ix_simulation_run_created_at": ["created_at"],
    "ix_simulation_run_scenario_id": ["scenario_id"],
    "ix_simulation_run_calibration": ["calibration"],
    "ix_simulation_run_version": ["version"],
}


def upgrade() -> None:
    insp = sa.inspect(op.get_bind())
    existing = set(insp.get_table_names())
    if "simulation_run" not in existing:
        op.create_table(
            "simulation_run",
            sa.Column("id", sa.Integer(), nullable=False),
            sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
            sa.Column("scenario_id", sa.String(), nullable=True),
            sa.Column("custom_scenario_json", sa.String(), nullable=True),
            sa.Column("calibration", sa.String(), nullable=False),
            sa.Column("version", sa.Integer(), nullable=False),
            sa.Column("calibration_hash", sa.String(), nullable=False),
            sa.Column("strategy", sa.String(), nullable=False),
            sa.Column("mass_kg", sa.Float(), nullable=True),
            sa.Column("seed", sa.Integer(), nullable=False),
            sa.Column("noise", sa.Boolean(), nullable=False),
            sa.Column("summary_json", sa.String(), nullable=False),
            sa.Column("trace_bytes", sa.Integer(), nullable=False),
            sa.Column("sim_version", sa.String(), nullable=False),
            sa.Column("created_by", sa.String(), nullable=False),
            sa.PrimaryKeyConstraint("id"),
        )
        run_indexes: set[str] = set()
    else:
        if "created_by" not in {c["name"] for c in insp.get_columns("simulation_run")}:
            op.add_column("simulation_run", sa.Column("created_by", sa.String(), server_default="", nullable=False))
        run_indexes = {ix["name"] for ix in insp.get_indexes("simulation_run") if ix["name"]}
    for name, columns in _RUN_INDEXES.items():
        if name not in run_indexes:
            op.create_index(name, "simulation_run", columns)
    if "simulation_trace" not in existing:
        op.create_table(
            "simulation_trace",
            sa.Column("run_id", sa.Integer(), nullable=False),
            sa.Column("blob", sa.LargeBinary(), nullable=False),
            sa.PrimaryKeyConstraint("run_id"),
            sa.ForeignKeyConstraint(["run_id"], ["simulation_run.id"]),
        )
    if "sweep_job" not in existing:
        op.create_table(
            "sweep_job",
            sa.Column("id", sa.Integer(), nullable=False),
            sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
            sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
            sa.Column("status", sa.String(), nullable=False),
            sa.Column("done", sa.Integer(), nullable=False),
            sa.Column("total", sa.Integer(), nullable=False),
            sa.Column("request_json", sa.String(), nullable=False),
            sa.Column("result_json", sa.String(), nullable=True),
            sa.Column("error", sa.String(), nullable=True),
            sa.Column("owner_pid", sa.Integer(), nullable=False),
            sa.PrimaryKeyConstraint("id"),
        )
