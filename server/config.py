"""Server settings (environment prefix ``OMR_``, CLI flags override them)."""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from omr_core import runs

REPO_ROOT = Path(__file__).resolve().parent.parent


class Settings(BaseSettings):
    """Every tunable of the dashboard server; see docs/protocol.md §6."""

    model_config = SettingsConfigDict(env_prefix="OMR_", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface to bind (loopback by default).")
    port: int = Field(8000, ge=0, le=65535, description="TCP port.")
    token: str | None = Field(None, description="Control token; without it everyone controls.")
    watch_token: str | None = Field(
        None, description="Watch token (needs `token`); drawn at random at start when not given."
    )
    data_dir: Path = Field(Path("data"), description="Directory of the run library.")
    web_dir: Path = Field(REPO_ROOT / "web", description="Directory of the page (index.html, js/, css/).")
    max_sessions: int = Field(16, ge=1, le=1000)
    max_lanes: int = Field(8, ge=1, le=8)
    max_horizon: float = Field(3600.0, gt=0, le=3600.0, description="Longest horizon [s].")
    max_upload_mb: float = Field(
        runs.MAX_BYTES / 2**20,
        gt=0,
        description="Largest run file accepted by import [MiB]; the default exceeds any file the tool exports.",
    )
    max_message_bytes: int = Field(1_048_576, ge=1024, description="Largest websocket message accepted [bytes].")
    idle_timeout: float = Field(900.0, gt=0, description="Idle sessions are removed after this [s].")
    frame_rate: float = Field(30.0, gt=0, le=60.0, description="Most frames per second per session [Hz].")
    scene_rate: float = Field(20.0, gt=0, le=30.0, description="Most viser updates per second [Hz].")
    send_queue: int = Field(64, ge=4, le=10_000, description="Messages queued per websocket client.")
    client_timeout: float = Field(60.0, gt=0, description="A client stuck this long is dropped [s].")
    switch_interval: float = Field(0.005, gt=0, le=0.1, description="GIL switch interval of the server [s].")
    warm_kernels: bool = Field(True, description="Compile or load the kernels at start-up.")
    scene: bool = Field(True, description="Start one viser server per session.")

    @model_validator(mode="after")
    def _watch_token(self) -> Settings:
        """With a control token, the watch role gets its own credential (random unless given)."""
        if not self.token:
            if self.watch_token:
                raise ValueError("watch_token needs token: without a control token everyone controls")
        elif not self.watch_token:
            self.watch_token = secrets.token_urlsafe(16)
        elif secrets.compare_digest(self.watch_token.encode(), self.token.encode()):
            raise ValueError("watch_token must differ from token")
        return self

    @property
    def max_upload_bytes(self) -> int:
        """Upload limit in bytes."""
        return int(self.max_upload_mb * 1024 * 1024)


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached)."""
    return Settings()
