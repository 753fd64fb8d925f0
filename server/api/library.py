"""The run library: saved run records as JSON files in a data directory (atomic writes)."""

from __future__ import annotations

import errno
import json
import os
import re
import secrets
import tempfile
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .errors import ApiError

_ID = re.compile(r"^r_[A-Za-z0-9_-]{6,64}$")
DISK_FULL = frozenset({errno.ENOSPC, errno.EDQUOT})  # a write refused for want of space (507 disk_full)


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same directory, fsync, rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def summarise(record: dict[str, Any], run_id: str, name: str, size: int) -> dict[str, Any]:
    """The library's summary of a run record (tolerant of missing optional fields).

    ``events`` counts the changes as the page shows them: a slider drag's intermediate values (``drag``) and its
    final value are one.
    """
    config = record.get("config") or {}
    lanes = [lane.get("name", f"lane {j}") for j, lane in enumerate(config.get("lanes") or [])]
    scenario = config.get("scenario") or {}
    steps = record.get("steps")
    if not isinstance(steps, int):
        steps = record.get("step_index") if isinstance(record.get("step_index"), int) else None
    dt = scenario.get("dt")
    duration = steps * dt if isinstance(steps, int) and isinstance(dt, int | float) else None
    return {
        "id": run_id,
        "name": name,
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "preset": config.get("preset"),
        "lanes": lanes,
        "duration": duration,
        "steps": steps,
        "events": sum(not (isinstance(e, dict) and e.get("drag")) for e in record.get("events") or []),
        "digest": record.get("digest"),
        "bytes": size,
    }


class RunLibrary:
    """Saved runs under ``root/runs``: ``{id}.json`` plus a ``{id}.summary.json`` sidecar.

    Parameters
    ----------
    root : Path
        The data directory; created on first save.
    max_bytes : int
        Total size of the saved files at most [bytes]; a save beyond it is refused (507 ``library_full``).

    Notes
    -----
    Temporary files left by a crash during :func:`atomic_write` (``.*.tmp``) are removed when the library
    opens, so one data directory serves one server.
    """

    def __init__(self, root: Path, max_bytes: int = 2**31) -> None:
        self.dir = Path(root) / "runs"
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        if self.dir.is_dir():
            for stale in self.dir.glob(".*.tmp"):
                stale.unlink(missing_ok=True)

    def used_bytes(self) -> int:
        """Bytes of every saved file (runs and their summaries)."""
        return sum(p.stat().st_size for p in self.dir.glob("r_*.json")) if self.dir.is_dir() else 0

    def _path(self, run_id: str, suffix: str = ".json") -> Path:
        if not _ID.match(run_id):
            raise ApiError("not_found", f"no saved run {run_id!r}", "run_id")
        return self.dir / f"{run_id}{suffix}"

    def save(self, record: dict[str, Any], name: str) -> dict[str, Any]:
        """Store a run record; returns its summary."""
        run_id = "r_" + secrets.token_urlsafe(9)
        data = json.dumps(record, allow_nan=False, separators=(",", ":")).encode()
        summary = summarise(record, run_id, name, len(data))
        with self._lock:
            used = self.used_bytes()
            if used + len(data) > self.max_bytes:
                raise ApiError(
                    "library_full",
                    f"the run library is full: it holds {used} bytes and this run has {len(data)}, above the "
                    f"limit of {self.max_bytes} bytes; delete saved runs first",
                    "library",
                    {"max_bytes": self.max_bytes},
                )
            try:
                atomic_write(self._path(run_id), data)
                atomic_write(self._path(run_id, ".summary.json"), json.dumps(summary, allow_nan=False).encode())
            except OSError as exc:
                if exc.errno not in DISK_FULL:
                    raise
                self._path(run_id).unlink(missing_ok=True)  # no run without its summary; the others are untouched
                raise ApiError(
                    "disk_full",
                    f"the server's disk is full, so the run was not saved ({len(data)} bytes); the session and the "
                    "saved runs are as they were: free space on the server or delete saved runs, then save again",
                    "library",
                ) from None
        return summary

    def list(self) -> list[dict[str, Any]]:
        """Summaries of every saved run, newest first."""
        out = []
        if not self.dir.is_dir():
            return out
        for p in self.dir.glob("r_*.summary.json"):
            try:
                summary = json.loads(p.read_text())
            except (OSError, ValueError):
                continue
            if (self.dir / f"{summary.get('id')}.json").is_file():
                out.append(summary)
        return sorted(out, key=lambda s: (s.get("created") or "", s.get("id")), reverse=True)

    def read(self, run_id: str) -> bytes:
        """The stored JSON of a run."""
        try:
            return self._path(run_id).read_bytes()
        except FileNotFoundError:
            raise ApiError("not_found", f"no saved run {run_id!r}", "run_id") from None

    def delete(self, run_id: str) -> None:
        """Remove a saved run."""
        with self._lock:
            path = self._path(run_id)
            if not path.is_file():
                raise ApiError("not_found", f"no saved run {run_id!r}", "run_id")
            path.unlink()
            self._path(run_id, ".summary.json").unlink(missing_ok=True)
