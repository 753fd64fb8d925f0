"""Server settings (environment prefix ``OMR_``, CLI flags override them)."""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from omr_core import runs
from omr_core.config import MAX_HORIZON
from omr_core.cost import MIB, Budget

from .api.boundary import host_name
from .sessions.ids import TAG

REPO_ROOT = Path(__file__).resolve().parent.parent


class Settings(BaseSettings):
    """Every tunable of the dashboard server; see docs/protocol.md §6."""

    model_config = SettingsConfigDict(env_prefix="OMR_", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface to bind (loopback by default).")
    port: int = Field(8000, ge=0, le=65535, description="TCP port.")
    allowed_hosts: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Host names served besides localhost, 127.0.0.1, [::1] and the bound address "
        "(comma-separated in OMR_ALLOWED_HOSTS; '*' allows any, turning the DNS-rebinding check off).",
    )
    token: str | None = Field(None, description="Control token; without it everyone controls.")
    watch_token: str | None = Field(
        None, description="Watch token (needs `token`); drawn at random at start when not given."
    )
    node: str | None = Field(
        None,
        pattern=f"^{TAG}$",
        description="Tag in front of this server's session ids (`TAG.`), 1-12 of a-z 0-9, for a proxy that routes "
        "by it (docs/deploy.md); none: ids as without.",
    )
    workers: int | None = Field(
        None,
        ge=1,
        le=256,
        description="Session worker processes behind HAProxy (`omr-dashboard` only, docs/deploy.md §3); none: "
        "one per core; 1: sessions in this process.",
    )
    data_dir: Path = Field(Path("data"), description="Directory of the run library.")
    web_dir: Path = Field(REPO_ROOT / "web", description="Directory of the page (index.html, js/, css/).")
    lessons_dir: Path = Field(REPO_ROOT / "lessons", description="Directory of the lesson files (*.json).")
    max_sessions: int = Field(16, ge=1, le=1000)
    max_lanes: int = Field(8, ge=1, le=8)
    max_horizon: float = Field(MAX_HORIZON, gt=0, le=MAX_HORIZON, description="Longest horizon [s].")
    max_upload_mb: float = Field(
        runs.MAX_BYTES / 2**20,
        gt=0,
        description="Largest run file accepted by import [MiB]; the default exceeds any file the tool exports.",
    )
    max_replay_steps: int = Field(
        5_000_000,
        ge=1,
        description="Most lane-steps (steps × lanes) an import may replay; the default admits any preset's "
        "horizon with 8 lanes (2.0 M) with a margin of 2.5, a few seconds of one CPU.",
    )
    max_step: int = Field(100_000, ge=1, le=10_000_000, description="Most steps one 'step' command may ask.")
    max_history_values: int = Field(
        1_500_000,
        ge=10_000,
        description="Most values (rows × columns) in the history of one hello or resync.",
    )
    max_clients: int = Field(64, ge=1, le=10_000, description="Websocket connections per session, of each kind.")
    max_library_mb: float = Field(2048.0, gt=0, description="Total size of the run library [MiB].")
    max_message_bytes: int = Field(
        1_048_576, ge=1024, description="Largest websocket message or JSON request body (not an import) [bytes]."
    )
    idle_timeout: float = Field(900.0, gt=0, description="Idle sessions are removed after this [s].")
    frame_rate: float = Field(30.0, gt=0, le=60.0, description="Most frames per second per session [Hz].")
    scene_rate: float = Field(20.0, gt=0, le=30.0, description="Most viser updates per second [Hz].")
    send_queue: int = Field(64, ge=4, le=10_000, description="Messages queued per websocket client.")
    client_timeout: float = Field(60.0, gt=0, description="A client stuck this long is dropped [s].")
    switch_interval: float = Field(0.005, gt=0, le=0.1, description="GIL switch interval of the server [s].")
    warm_kernels: bool = Field(True, description="Compile or load the kernels at start-up.")
    scene: bool = Field(True, description="Start one viser server per session, the 3D scene (--no-scene: none).")
    tune_workers: int = Field(1, ge=1, le=256, description="Worker processes of each tuning job (local runs).")
    tune_nice: int | None = Field(
        10,
        ge=0,
        le=19,
        description="Niceness added to the tuning worker processes, so live sessions come first; null: run "
        "the points on threads of the server process instead.",
    )
    tune_dask: str | None = Field(None, description="Dask scheduler address for tuning jobs, e.g. tcp://host:8786.")
    max_tune_jobs: int = Field(2, ge=1, le=64, description="Tuning jobs running at once.")
    tune_keep: int = Field(32, ge=1, le=1000, description="Tuning jobs kept in memory (oldest finished dropped).")
    max_tune_steps: float = Field(
        Budget().job_steps, gt=0, description="Lane-steps per tuning job at most (points × lanes × steps)."
    )
    max_session_mb: float = Field(
        Budget().session_bytes / MIB,
        ge=1,
        description="Recorded samples of one session, an imported run or one tuning point at most [MiB] "
        "(docs/protocol.md §7.1).",
    )
    max_frame_mb: float = Field(
        Budget().frame_bytes / MIB, ge=1, description="One frame at the fastest playback at most [MiB]."
    )
    max_tune_mb: float = Field(
        Budget().job_bytes / MIB,
        ge=1,
        description="Recorded samples of the points in flight of every running tuning job together [MiB].",
    )

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _host_list(cls, v: Any) -> Any:
        """Split ``OMR_ALLOWED_HOSTS=a,b``; every entry must be a bare host name or address."""
        names = [h.strip() for h in v.split(",")] if isinstance(v, str) else v
        if isinstance(names, list):
            bad = [h for h in names if not isinstance(h, str) or (h != "*" and host_name(h) is None)]
            if bad:
                raise ValueError(f"not host names: {bad!r} (give names like 'lab.local' or '192.168.1.5')")
            return [h for h in names if h]
        return v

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

    @property
    def budget(self) -> Budget:
        """The cost model's limits (omr_core.cost) from these settings."""
        return Budget(
            max_lanes=self.max_lanes,
            max_horizon=self.max_horizon,
            session_bytes=int(self.max_session_mb * MIB),
            frame_bytes=int(self.max_frame_mb * MIB),
            frame_rate=self.frame_rate,
            job_steps=self.max_tune_steps,
            job_bytes=int(self.max_tune_mb * MIB),
        )

    @property
    def max_library_bytes(self) -> int:
        """Run library limit in bytes."""
        return int(self.max_library_mb * 1024 * 1024)


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached)."""
    return Settings()
