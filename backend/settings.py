"""Server settings, read from the environment (prefix ``SHIFTCAL_``) with pydantic-settings."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1", "testserver")
"""Default ``SHIFTCAL_ALLOWED_HOSTS``: the loopback names (and ``testserver``, the name Starlette's test
client sends, which no public DNS name can take)."""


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

    Sign-in and hardening (see ``docs/AUTH.md``):

    auth : {"on", "off"}
        ``on`` (default): accounts, roles and sign-in.  ``off``: single-user local use, every request acts
        as ``local_user`` with the admin role; the server then listens on 127.0.0.1 only.
    admin_password : str or None
        Password of the ``admin`` account created on the first start with no users
        (``SHIFTCAL_ADMIN_PASSWORD``); unset: one is generated and printed once.
    local_user : str or None
        Name recorded for changes with auth off (default: the operating-system user).
    allowed_hosts : list of str
        ``Host`` header values served (``SHIFTCAL_ALLOWED_HOSTS``, comma separated; ``*`` allows any, a
        leading ``*.`` a subdomain); the default is the loopback names.  Others get 400.
    allowed_origins : list of str
        Further origins allowed on state-changing requests besides the server's own.
    session_hours : float
        Lifetime of a browser session.
    token_max_days : int
        Longest lifetime of a personal API token.
    cookie_secure : bool
        Mark the session cookie ``Secure``.
    four_eyes_release : bool
        A version may not be released by the user who wrote it.
    read_only_calibrations : list of str
        Calibrations that nobody may change (copy them instead); default ``paper-default``.
    login_attempts : int
        Failed logins per account (and per client address) within ``login_window_s`` before 429.
    simulations_per_minute, sweeps_per_minute : int
        Per-user rate limits of ``POST /api/simulations`` and ``POST /api/sweeps`` (429 with Retry-After).
    oidc_issuer, oidc_client_id, oidc_client_secret : str or None
        OpenID Connect provider; sign-in through it is offered when all three are set.
    oidc_redirect_url : str or None
        The callback URL registered at the provider (default: ``<request base>/api/auth/oidc/callback``).
    oidc_default_role : str
        Role of an account created at its first OpenID Connect sign-in.
    oidc_username_claim : str
        ID-token claim used as the user name (``preferred_username``, else ``email``, else ``sub``).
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

    auth: Literal["on", "off"] = "on"
    admin_password: str | None = Field(None, min_length=8)
    local_user: str | None = None
    allowed_hosts: Annotated[list[str], NoDecode] = Field(default_factory=lambda: list(LOOPBACK_HOSTS))
    allowed_origins: Annotated[list[str], NoDecode] = Field(default_factory=list)
    session_hours: float = Field(12.0, gt=0, le=24 * 30)
    token_max_days: int = Field(365, ge=1, le=3650)
    cookie_secure: bool = True
    four_eyes_release: bool = False
    read_only_calibrations: Annotated[list[str], NoDecode] = Field(default_factory=lambda: ["paper-default"])
    login_attempts: int = Field(5, ge=1)
    login_window_s: float = Field(300.0, gt=0)
    simulations_per_minute: int = Field(120, ge=1)
    sweeps_per_minute: int = Field(10, ge=1)
    oidc_issuer: str | None = None
    oidc_client_id: str | None = None
    oidc_client_secret: str | None = None
    oidc_redirect_url: str | None = None
    oidc_default_role: Literal["viewer", "engineer", "releaser", "admin"] = "viewer"
    oidc_username_claim: str = "preferred_username"

    @field_validator("allowed_hosts", "allowed_origins", "read_only_calibrations", mode="before")
    @classmethod
    def _comma_list(cls, v):
        if isinstance(v, str):
            return [p.strip() for p in v.split(",") if p.strip()]
        return v

    @property
    def auth_on(self) -> bool:
        return self.auth == "on"

    @property
    def oidc_enabled(self) -> bool:
        return bool(self.oidc_issuer and self.oidc_client_id and self.oidc_client_secret)


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached; tests build their own ``Settings``)."""
    return Settings()
