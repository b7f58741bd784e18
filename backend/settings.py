"""Server settings, read from the environment (prefix ``SHIFTCAL_``) with pydantic-settings."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Settings of the ShiftCal server.

    ``SHIFTCAL_DATABASE_URL`` selects the database; the default is an SQLite file in ``./data``,
    created and seeded with the ``paper-default`` calibration on first start.

    Attributes
    ----------
    database_url : str
        SQLAlchemy URL (``SHIFTCAL_DATABASE_URL``): ``sqlite:///path.sqlite3``, or
        ``postgresql://user:password@host/db`` (psycopg 3) for a team database.
    max_parameters : int
        Most parameters a calibration dataset may hold; a larger import or edit gets 413.
    max_cells : int
        Most value and axis cells of all parameters of a dataset together (413 beyond).
    max_upload_bytes : int
        Largest request body accepted (uploads included); larger ones get 413.
    max_queued_simulations : int
        Simulation requests in flight per server process; more get 503 with ``Retry-After``.
    sim_processes : int
        Worker processes simulating for ``POST /api/simulations`` (0: threads of the server process).
    sim_threads : int
        Threads for database work per server process (and simulating when ``sim_processes`` is 0).
    sweep_workers : int
        Worker processes for sweeps (0: run sweeps in a thread, debugging only).
    max_active_sweeps : int
        Sweeps queued or running per server process; more get 503.
    max_sim_steps : int
        Most simulation steps (``duration_s / dt_s``) one run may take (at most the schema's 360,000).
    max_sweep_runs : int
        Most runs one sweep may ask for (at most the schema's 2,000).
    workers : int
        uvicorn worker processes started by ``shiftcal serve``.
    frontend_dir : str or None
        Folder of the dashboard (``index.html``); default: ``frontend/`` beside the ``backend`` package,
        else ``./frontend``.
    warm_up : bool
        Compile/load the simulator kernel in a background thread at start.
    """

    model_config = SettingsConfigDict(env_prefix="SHIFTCAL_", env_file=None)

    database_url: str = f"sqlite:///{Path('data') / 'shiftcal.sqlite3'}"
    max_upload_bytes: int = Field(5_000_000, ge=1024)
    max_parameters: int = Field(20_000, ge=100, le=1_000_000)
    max_cells: int = Field(2_000_000, ge=1000, le=100_000_000)
    max_queued_simulations: int = Field(32, ge=1)
    sim_processes: int = Field(2, ge=0, le=64)
    sim_threads: int = Field(2, ge=1, le=64)
    sweep_workers: int = Field(2, ge=0, le=64)
    max_active_sweeps: int = Field(4, ge=1)
    max_sim_steps: int = Field(360_000, ge=1, le=360_000)
    max_sweep_runs: int = Field(2000, ge=1, le=2000)
    workers: int = Field(1, ge=1, le=64)
    frontend_dir: str | None = None
    warm_up: bool = True
    log_level: str = "info"


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached; tests build their own ``Settings``)."""
    return Settings()
