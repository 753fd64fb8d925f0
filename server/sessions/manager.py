"""The session manager: creation from presets, configs and run records; limits; reaping; shutdown."""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import os
import threading
import time
from collections import Counter
from collections.abc import Awaitable, Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from pydantic import ValidationError

from omr_core import runs
from omr_core.config import RunConfig
from omr_core.scenarios import PRESETS, get_preset
from omr_core.tuning.runner import watch_parent
from omr_core.warmup import Warmup

from ..api.errors import ApiError, api_error
from ..api.library import RunLibrary
from ..config import Settings
from ..scene.scene import SessionScene
from . import ids
from .changes import check_cost
from .session import Session

DEFAULT_PRESET = "fig8_figure_eight"


T = TypeVar("T")


class SessionManager:
    """Owns every live session, the kernel warm-up state and the run library.

    Parameters
    ----------
    settings : Settings
        Limits, rates and the data directory.
    on_delete : callable, optional
        Told the id of every session deleted (the tuning jobs cancel that session's jobs).
    """

    def __init__(self, settings: Settings, on_delete: Callable[[str], None] | None = None) -> None:
        self.settings = settings
        self.on_delete = on_delete
        self.sessions: dict[str, Session] = {}
        self.library = RunLibrary(settings.data_dir, settings.max_library_bytes)
        self.ready = threading.Event()
        self.warmup = Warmup()
        self._lock = asyncio.Lock()
        self._reaper: asyncio.Task | None = None
        self._busy: set[str] = set()  # the one-at-a-time slots held (import_slot, export_slot)
        # Exports (JSON, CSV, MCAP) run one at a time: building a record and the CSV are server-thread work, and
        # two exports at once starved the live sessions of the GIL (benchmarks/attack_cost.py, export flood);
        # the JSON text and the MCAP file are then written in the export process (write_export).
        self.exporting = asyncio.Lock()
        self._replayer = ThreadPoolExecutor(1, thread_name_prefix="replay")  # imports parse and replay here
        self._parser = _file_process()  # and are parsed here
        self._exporter = _file_process()  # JSON and MCAP exports are written here
        self.replays_cancelled = 0
        self.connections: Counter[tuple[str, str]] = Counter()

    # --- life cycle ------------------------------------------------------------------------------------

    async def start(self) -> None:
        """Warm the kernels in a thread; start the idle reaper."""
        if self.settings.warm_kernels:
            asyncio.get_running_loop().run_in_executor(None, self._warm)
        else:
            self.ready.set()
        self._reaper = asyncio.create_task(self._reap_forever())

    def _warm(self) -> None:
        self.warmup.run(self.ready.set)  # ready after the kernel; the margin check compiles on in this thread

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
        self._replayer.shutdown(wait=False, cancel_futures=True)
        self._parser.shutdown(wait=False, cancel_futures=True)
        self._exporter.shutdown(wait=False, cancel_futures=True)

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
        """The session ``sid`` (404 if unknown; for an id no server makes, with the rule of ids)."""
        ids.check(sid)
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
                raise api_error(exc) from None
        return config

    def check_limits(self, config: RunConfig) -> None:
        """Refuse what exceeds this server's limits: sessions, then the cost model (lanes, horizon, memory, frames)."""
        s = self.settings
        if len(self.sessions) >= s.max_sessions:
            raise ApiError(
                "limit",
                f"at most {s.max_sessions} sessions on this server; close one first",
                "sessions",
                {"max": s.max_sessions},
            )
        check_cost(config, s, "config")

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
        if self.on_delete is not None:
            self.on_delete(sid)
        await session.hub.close_all()
        await asyncio.get_running_loop().run_in_executor(None, session.stop)

    # --- websocket connections -------------------------------------------------------------------------

    def admit(self, sid: str, kind: str) -> str | None:
        """Count a new websocket connection to a session, unless it has ``max_clients`` of that kind.

        Parameters
        ----------
        sid : str
            The session.
        kind : {"ws", "viser"}
            The dashboard websocket or the 3D viewer's.

        Returns
        -------
        str or None
            None if admitted (call :meth:`release` when it closes), else the close reason.
        """
        key = (sid, kind)
        if self.connections[key] >= self.settings.max_clients:
            return f"too many connections to this session: at most {self.settings.max_clients}"
        self.connections[key] += 1
        return None

    def release(self, sid: str, kind: str) -> None:
        """Forget a connection counted by :meth:`admit`."""
        key = (sid, kind)
        self.connections[key] -= 1
        if self.connections[key] <= 0:
            del self.connections[key]

    # --- runs --------------------------------------------------------------------------------------------

    @contextlib.contextmanager
    def _slot(self, name: str, field: str, busy: str) -> Iterator[None]:
        """Hold the server's one slot ``name``, or refuse (409 ``limit``, with ``busy`` as the message)."""
        if name in self._busy:
            raise ApiError("limit", busy, field, {"max": 1})
        self._busy.add(name)
        try:
            yield
        finally:
            self._busy.discard(name)

    def import_slot(self) -> contextlib.AbstractContextManager[None]:
        """Hold the server's one import slot (reading, parsing and replaying a run file), or refuse (409)."""
        return self._slot(
            "import", "body", "another run file is being imported (one at a time on this server); retry when it is done"
        )

    def export_slot(self) -> contextlib.AbstractContextManager[None]:
        """Hold the server's one MCAP conversion slot (seconds of CPU per large run, omr_core.mcapfile), or refuse."""
        return self._slot(
            "mcap", "export.mcap", "another run is being converted to MCAP (one at a time on this server); retry soon"
        )

    async def import_run(
        self, raw: bytes | bytearray, disconnected: Callable[[], Awaitable[bool]] | None = None
    ) -> tuple[Session, dict[str, Any]]:
        """Validate a run file, check every limit, replay it within the budget, open a session that replays it.

        Parameters
        ----------
        raw : bytes-like
            The run file.
        disconnected : async callable, optional
            Polled while the replay runs; once it returns True the replay is cancelled.

        Returns
        -------
        tuple
            The new session and the replay verdict (``ReplayPublic`` fields).
        """
        await self.wait_ready()
        loop = asyncio.get_running_loop()
        record = await self._parse(raw)
        del raw  # the caller passes the only reference: the file's bytes are freed before the replay
        self.check_limits(record.config)
        config = record.config
        events = sorted([*record.events, *(d for d in record.disturbances if not d.scheduled)], key=lambda e: e.step)
        cancel = threading.Event()
        job = loop.run_in_executor(self._replayer, self._replay, record, cancel)
        del record
        try:
            replay = await _until_done(job, disconnected)
        except _Disconnected:
            cancel.set()
            with contextlib.suppress(runs.ReplayCancelled):
                await job
            self.replays_cancelled += 1
            raise ApiError("cancelled", "the client disconnected, so the replay was stopped", "body") from None
        finally:
            cancel.set()  # no-op once the replay is done; stops it if this request is cancelled
        session = await self.create(config, scheduled=events, replay=replay)
        return session, replay

    async def _parse(self, raw: bytes | bytearray) -> runs.RunRecord:
        """The run file parsed in the parser process (:func:`_parser_pool`); one that died is replaced."""
        limit = self.settings.max_upload_bytes
        try:
            return await asyncio.get_running_loop().run_in_executor(self._parser, runs.load_run, raw, limit)
        except runs.RunError as exc:
            raise _run_error(exc, self.settings) from None
        except BrokenProcessPool:
            self._parser = _file_process()
            raise ApiError("invalid_run", PARSER_DIED, "body", {"max_bytes": limit}) from None

    async def write_export(self, write: Callable[[dict[str, Any]], T], record: dict[str, Any]) -> T:
        """``write(record)`` (``runs.dumps``, ``mcapfile.mcap_bytes``) in the export process.

        One that died is replaced, and this export is refused (409 ``limit``: retry).
        """
        try:
            return await asyncio.get_running_loop().run_in_executor(self._exporter, write, record)
        except BrokenProcessPool:
            self._exporter = _file_process()
            raise ApiError("limit", EXPORTER_DIED, "export", {"max": 1}) from None

    def _replay(self, record: runs.RunRecord, cancel: threading.Event) -> dict[str, Any]:
        """The replay verdict (``ReplayPublic`` fields; the re-simulation itself is not kept)."""
        try:
            result = runs.replay(
                record,
                budget=self.settings.max_replay_steps,
                cancel=cancel,
                max_memory=self.settings.budget.session_bytes,  # as the session it opens (omr_core.cost)
            )
        except runs.RunError as exc:
            raise _run_error(exc, self.settings) from None
        return {
            "matches": result.matches,
            "digest": result.digest,
            "expected": result.expected,
            "reason": result.reason,
            "sections": result.sections,
        }


class _Disconnected(Exception):
    """The client of a request went away."""


async def _until_done(job: asyncio.Future, disconnected: Callable[[], Awaitable[bool]] | None) -> Any:
    """Await ``job``, polling ``disconnected`` every 0.1 s (raise :class:`_Disconnected` when it says so)."""
    while True:
        done, _ = await asyncio.wait({job}, timeout=0.1)
        if done:
            return job.result()
        if disconnected is not None and await disconnected():
            raise _Disconnected


EXPORTER_DIED = "the export process stopped before it finished (out of memory?); retry, or export a shorter run"
PARSER_DIED = "the run file's parser stopped before it finished (out of memory?); nothing was imported"


def _file_process() -> ProcessPoolExecutor:
    """One process (started at its first use) that parses run files or writes exports, and exits with the server.

    msgspec holds the GIL while it parses, and a large file takes tens of milliseconds of CPU (20 MiB of tiny
    keys: about 40 ms) that a loaded machine stretches to hundreds: in a thread of the server the live
    sessions' frames waited that long (benchmarks/attack_cost.py, many-key import); here they do not. An
    export's JSON text or MCAP file is seconds of CPU for a large run, and in a thread of the server two of
    them at once starved the live sessions of the GIL (attack_cost.py, export flood).
    """
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no copy of the server's threads
    return ProcessPoolExecutor(1, mp_context=ctx, initializer=watch_parent, initargs=(os.getpid(),))


def _run_error(exc: runs.RunError, settings: Settings) -> ApiError:
    """The protocol error of a refused run file (``exc.kind`` is the code)."""
    allowed: dict[str, Any] = exc.allowed.wire() if exc.allowed else {}
    if exc.kind == "too_large" and exc.field == "file":
        allowed["max_bytes"] = settings.max_upload_bytes
    elif exc.kind == "limit" and exc.field == "steps":
        allowed["max"] = settings.max_replay_steps
    elif exc.kind == "limit":
        allowed["max_bytes"] = settings.max_upload_bytes
    return api_error(exc, field="body" if exc.field == "file" else None, allowed=allowed or None)
