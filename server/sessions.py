"""The session manager: creation from presets, configs and run records; limits; reaping; shutdown."""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from typing import Any

from pydantic import ValidationError

from omr_core import runs
from omr_core.config import RunConfig
from omr_core.scenarios import PRESETS, get_preset

from .changes import validation_api_error
from .config import Settings
from .errors import ApiError
from .library import RunLibrary
from .scene import SessionScene
from .session import Session

DEFAULT_PRESET = "fig8_figure_eight"


class SessionManager:
    """Owns every live session, the kernel warm-up state and the run library.

    Parameters
    ----------
    settings : Settings
        Limits, rates and the data directory.
    """

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.sessions: dict[str, Session] = {}
        self.library = RunLibrary(settings.data_dir)
        self.ready = threading.Event()
        self._lock = asyncio.Lock()
        self._reaper: asyncio.Task | None = None

    # --- life cycle ------------------------------------------------------------------------------------

    async def start(self) -> None:
        """Warm the kernels in a thread; start the idle reaper."""
        if self.settings.warm_kernels:
            asyncio.get_running_loop().run_in_executor(None, self._warm)
        else:
            self.ready.set()
        self._reaper = asyncio.create_task(self._reap_forever())

    def _warm(self) -> None:
        from omr_core.engine import warm

        warm()
        self.ready.set()

    async def wait_ready(self, timeout: float = 300.0) -> None:
        """Wait until the kernels are compiled."""
        if not self.ready.is_set():
            ok = await asyncio.get_running_loop().run_in_executor(None, self.ready.wait, timeout)
            if not ok:
                raise ApiError("starting", "the simulation kernels are still compiling; retry shortly")

    async def shutdown(self) -> None:
        """Stop every session (workers, viser servers, websocket clients)."""
        if self._reaper is not None:
            self._reaper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reaper
        for sid in list(self.sessions):
            await self.delete(sid)

    async def _reap_forever(self) -> None:
        period = min(30.0, self.settings.idle_timeout / 4)
        while True:
            await asyncio.sleep(period)
            await self.reap()

    async def reap(self, now: float | None = None) -> list[str]:
        """Remove sessions with no client and no request for ``idle_timeout`` seconds."""
        now = time.monotonic() if now is None else now
        idle = [
            sid
            for sid, s in self.sessions.items()
            if not s.hub.clients and now - s.last_activity > self.settings.idle_timeout
        ]
        for sid in idle:
            await self.delete(sid)
        return idle

    # --- sessions --------------------------------------------------------------------------------------

    def get(self, sid: str) -> Session:
        """The session ``sid`` (404 if unknown)."""
        session = self.sessions.get(sid)
        if session is None:
            raise ApiError("not_found", "no such session (it may have been closed or reaped)", "sid")
        session.last_activity = time.monotonic()
        return session

    def config_from(self, preset: str | None, config: RunConfig | dict[str, Any] | None) -> RunConfig:
        """A validated config from a preset name or a (partial) config."""
        if config is None:
            name = preset or DEFAULT_PRESET
            if name not in PRESETS:
                raise ApiError("not_found", f"unknown preset {name!r}", "preset", {"choices": list(PRESETS)})
            return get_preset(name)
        if isinstance(config, dict):
            try:
                config = RunConfig.model_validate(config)
            except ValidationError as exc:
                raise validation_api_error(exc) from None
        return config

    def check_limits(self, config: RunConfig) -> None:
        """Refuse what exceeds this server's limits."""
        s = self.settings
        if len(self.sessions) >= s.max_sessions:
            raise ApiError(
                "limit",
                f"at most {s.max_sessions} sessions on this server; close one first",
                "sessions",
                {"max": s.max_sessions},
            )
        if len(config.lanes) > s.max_lanes:
            raise ApiError("limit", f"at most {s.max_lanes} lanes per session", "config.lanes", {"max": s.max_lanes})
        if config.scenario.horizon > s.max_horizon:
            raise ApiError(
                "limit",
                f"config.scenario.horizon: at most {s.max_horizon:g} s on this server",
                "config.scenario.horizon",
                {"min": 0, "max": s.max_horizon},
            )

    async def create(
        self, config: RunConfig, scheduled: list[Any] | None = None, replay: dict[str, Any] | None = None
    ) -> Session:
        """Start a session (its worker thread and viser server)."""
        await self.wait_ready()
        async with self._lock:
            self.check_limits(config)
            loop = asyncio.get_running_loop()
            session = await loop.run_in_executor(None, self._build, config, loop, scheduled, replay)
            self.sessions[session.id] = session
        return session

    def _build(
        self,
        config: RunConfig,
        loop: asyncio.AbstractEventLoop,
        scheduled: list[Any] | None,
        replay: dict[str, Any] | None,
    ) -> Session:
        scene = SessionScene() if self.settings.scene else None
        try:
            return Session(config, self.settings, loop, scene, scheduled, replay)
        except BaseException:
            if scene is not None:
                scene.stop()
            raise

    async def delete(self, sid: str) -> None:
        """Stop and forget a session."""
        session = self.get(sid)
        self.sessions.pop(sid, None)
        await session.hub.close_all()
        await asyncio.get_running_loop().run_in_executor(None, session.stop)

    # --- runs --------------------------------------------------------------------------------------------

    async def import_run(self, raw: bytes) -> tuple[Session, dict[str, Any]]:
        """Validate a run file, replay it, and create a session that replays it step by step."""
        if len(raw) > self.settings.max_upload_bytes:
            raise ApiError(
                "too_large", f"the run file has {len(raw)} bytes", "body", {"max_bytes": self.settings.max_upload_bytes}
            )
        await self.wait_ready()
        loop = asyncio.get_running_loop()
        record, result = await loop.run_in_executor(None, self._replay, raw)
        replay = {
            "matches": result.matches,
            "digest": result.digest,
            "expected": result.expected,
            "reason": None if result.matches else result.reason,
        }
        session = await self.create(record.config, scheduled=list(record.events), replay=replay)
        return session, replay

    def _replay(self, raw: bytes) -> tuple[Any, Any]:
        try:
            record = runs.load_run(raw, max_bytes=self.settings.max_upload_bytes)
        except runs.RunError as exc:
            raise _run_error(exc, self.settings.max_upload_bytes) from None
        s = self.settings
        if record.config.scenario.horizon > s.max_horizon or len(record.config.lanes) > s.max_lanes:
            self.check_limits(record.config)
        return record, runs.replay(record)


def _run_error(exc: Any, max_bytes: int) -> ApiError:
    field, message, allowed = exc.field, exc.message, exc.allowed
    if field == "file" and "bytes" in message:
        return ApiError("too_large", f"the run file is too large: {message}", "body", {"max_bytes": max_bytes})
    if field == "file" and message.startswith("not valid JSON"):
        return ApiError("invalid_json", message, "body")
    if field in ("format", "version"):
        return ApiError("unsupported_version", f"{field}: {message}", field, {"text": allowed} if allowed else None)
    if "non-finite" in message or "finite" in message.lower():
        return ApiError("not_finite", f"{field}: {message}", field)
    return ApiError("invalid_run", f"{field}: {message}", field, {"text": allowed} if allowed else None)
