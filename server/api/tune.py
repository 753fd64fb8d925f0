"""Tuning jobs of the server: sweeps, studies and robustness runs on a background thread each, with progress.

A job runs :mod:`omr_core.tuning` on its own thread with its own runner: local worker threads
(``OMR_TUNE_WORKERS``, default one, so live sessions keep their cores) or a Dask cluster (``OMR_TUNE_DASK``).
Its rows are kept in the order they finish, so a client polls ``rows?since=n`` for the new ones. A job belongs
to the session it was started from (or a result file opened for), else to the teacher: only its session and
the teacher see it (:meth:`TuneJobs.get`), and deleting the session cancels it (:meth:`TuneJobs.cancel_of`). A finished
job's result is written to ``<data_dir>/tune/<id>.json`` (plus CSV); a result file can be opened again.
Cost is bounded before any work: jobs at once, jobs kept, points (the specification's own limit) and the cost
model of every point (omr_core.tuning.jobcost: horizon, lane-steps, memory of the points in flight of all jobs).
"""

from __future__ import annotations

import re
import secrets
import threading
import time
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from omr_core.config import ConfigError, RunConfig
from omr_core.tuning import Row, TuneResult, load, make_runner, run_robust, run_study, run_sweep, save
from omr_core.tuning.jobcost import JobCost, check_job, points_of
from omr_core.tuning.results import MAX_BYTES as RESULT_MAX_BYTES
from omr_core.tuning.specs import MAX_POINTS, RobustSpec, StudySpec, SweepSpec
from omr_core.tuning.study import stored_problem

from ..config import Settings
from .errors import ApiError, api_error

JobStatus = Literal["running", "complete", "cancelled", "failed"]
SpecIn = Annotated[SweepSpec | StudySpec | RobustSpec, Field(discriminator="kind")]


class TuneCreate(BaseModel):
    """Start a job on a preset (default), a full config or a live session's current config."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    spec: SpecIn
    preset: str | None = Field(None, max_length=64)
    config: RunConfig | None = None
    session: str | None = Field(None, max_length=64, description="Take the base config from this session.")

    @model_validator(mode="after")
    def _one_base(self) -> TuneCreate:
        if sum(x is not None for x in (self.preset, self.config, self.session)) > 1:
            raise ValueError("give at most one of 'preset', 'config' and 'session'")
        return self


class TuneJobPublic(BaseModel):
    """A job as the API shows it (without its rows)."""

    id: str
    kind: str
    status: JobStatus
    done: int = Field(description="Points (trials, samples) finished.")
    total: int
    created: float
    error: str | None = None
    spec: dict[str, Any]
    base: dict[str, Any]
    summary: dict[str, Any] | None = None
    session: str | None = Field(None, description="The session the job belongs to (None: the teacher's).")


class TuneRows(BaseModel):
    """Rows ``since`` onwards, in the order they finished, and the job's state."""

    job: TuneJobPublic
    since: int
    rows: list[Row]


class TuneOpen(BaseModel):
    """Open a sweep or study row as a lane of a live session."""

    model_config = ConfigDict(extra="forbid")
    session: str = Field(max_length=64)


class TuneResume(BaseModel):
    """Resume a study from its journal, up to ``n_trials`` finished trials."""

    model_config = ConfigDict(extra="forbid")
    n_trials: int = Field(ge=1, le=MAX_POINTS, description="Total trials (those in the journal count).")


JOB_ID = re.compile(r"^[A-Za-z0-9_-]{16}$")  # secrets.token_urlsafe(12)


class TuneJob:
    """One job: its owner (a session id, None: the teacher's), thread, progress, rows so far, cancel flag, result."""

    def __init__(
        self,
        base: RunConfig,
        spec: SweepSpec | StudySpec | RobustSpec,
        job_id: str | None = None,
        session: str | None = None,
    ) -> None:
        self.id = job_id or secrets.token_urlsafe(12)
        self.base, self.spec, self.session = base, spec, session
        self.total = points_of(spec)
        self.peak_bytes = 0  # memory of its points in flight while it runs (omr_core.tuning.jobcost)
        self.created = time.time()
        self.status: JobStatus = "running"
        self.error: str | None = None
        self.rows: list[Row] = []
        self.done = 0
        self.result: TuneResult | None = None
        self.cancel = threading.Event()
        self._lock = threading.Lock()
        self.thread: threading.Thread | None = None

    def seen_by(self, session: str | None, teacher: bool) -> bool:
        """Whether the asking ``session`` (None: none named) or the ``teacher`` may see, stop or open this job."""
        return teacher or (session is not None and self.session == session)

    def on_rows(self, done: int, _: int, rows: list[Row]) -> None:
        """Progress callback of the tuning functions."""
        with self._lock:
            self.done = done
            self.rows.extend(rows)

    def finish(self, result: TuneResult) -> None:
        """Adopt the final result."""
        with self._lock:
            self.result = result
            self.done = len({(r.index, r.trial) for r in result.rows})
            self.status = "cancelled" if self.cancel.is_set() or result.status == "cancelled" else "complete"

    def rows_since(self, since: int) -> list[Row]:
        """Rows from position ``since`` of the finishing order."""
        with self._lock:
            return list(self.rows[since:])

    def public(self) -> TuneJobPublic:
        """The API view."""
        return TuneJobPublic(
            id=self.id,
            kind=self.spec.kind,
            status=self.status,
            done=self.done,
            total=self.total,
            created=self.created,
            error=self.error,
            spec=self.spec.model_dump(mode="json"),
            base=self.base.model_dump(mode="json"),
            summary=self.result.summary if self.result else None,
            session=self.session,
        )


class TuneJobs:
    """The server's tuning jobs.

    Parameters
    ----------
    settings : Settings
        Worker threads or Dask address, limits, data directory.
    """

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.folder = Path(settings.data_dir) / "tune"
        self.jobs: dict[str, TuneJob] = {}

    def get(self, job_id: str, session: str | None, teacher: bool) -> TuneJob:
        """The job ``job_id`` as the asking ``session`` (None: none named) or the ``teacher`` may see it.

        Another session's job, or the teacher's, answers the same 404 as an unknown id, so ids cannot be probed.
        """
        job = self.jobs.get(job_id)
        if job is None or not job.seen_by(session, teacher):
            raise ApiError("not_found", "no such tuning job (the server may have restarted)", "job")
        return job

    def of(self, session: str | None) -> list[TuneJob]:
        """The jobs of ``session`` (None: every job), newest first."""
        jobs = (j for j in self.jobs.values() if session is None or j.session == session)
        return sorted(jobs, key=lambda j: -j.created)

    def cancel_of(self, session: str) -> None:
        """Cancel the running jobs of a session (it is being deleted); they stop after their points in flight."""
        for job in self.of(session):
            job.cancel.set()

    def _check(self, base: RunConfig, spec: SweepSpec | StudySpec | RobustSpec) -> JobCost:
        """The job's cost (omr_core.tuning.jobcost), refused above the budget with the running jobs' memory."""
        s = self.settings
        running = [j for j in self.jobs.values() if j.status == "running"]
        if len(running) >= s.max_tune_jobs:
            raise ApiError("limit", f"at most {s.max_tune_jobs} tuning jobs at once; cancel one", "spec")
        try:
            spec.point_config(base, {})
            return check_job(base, spec, s.budget, s.tune_workers, sum(j.peak_bytes for j in running))
        except ConfigError as exc:
            raise api_error(exc, "spec") from None

    def start(
        self,
        base: RunConfig,
        spec: SweepSpec | StudySpec | RobustSpec,
        session: str | None,
        job_id: str | None = None,
    ) -> TuneJob:
        """Check the limits and start a job of ``session`` on its own thread (``job_id``: a resumed study's)."""
        cost = self._check(base, spec)
        self._forget_old()
        job = TuneJob(base, spec, job_id, session)
        job.peak_bytes = cost.peak_bytes
        self.jobs[job.id] = job
        job.thread = threading.Thread(target=self._run, args=(job,), name=f"tune-{job.id[:6]}", daemon=True)
        job.thread.start()
        return job

    def _run(self, job: TuneJob) -> None:
        s = self.settings
        runner = make_runner(s.tune_dask, s.tune_workers, s.tune_nice)
        args = {"runner": runner, "on_rows": job.on_rows, "cancel": job.cancel}
        try:
            if isinstance(job.spec, SweepSpec):
                result = run_sweep(job.base, job.spec, **args)
            elif isinstance(job.spec, StudySpec):
                result = run_study(job.base, job.spec, self.folder / f"{job.id}.journal", **args)
            else:
                result = run_robust(job.base, job.spec, **args)
            job.finish(result)  # kept in memory first: a full disk loses the file, not the result
            try:
                save(result, self.folder / f"{job.id}.json")
            except OSError as exc:
                job.error = f"the result file could not be written ({exc.strerror}); download it as result.json"
        except Exception as exc:  # a job's failure is its status, not the server's
            job.error, job.status = f"{type(exc).__name__}: {exc}", "failed"
        finally:
            if hasattr(runner, "close"):
                runner.close()

    def resume(self, job_id: str, n_trials: int, session: str | None, teacher: bool) -> TuneJob:
        """Run a study again from its journal ``<data_dir>/tune/<job_id>.journal`` (e.g. after a crash).

        The journal holds the study's base and specification; its trials left RUNNING by the dead process are
        told failed (``interrupted`` rows) and the study runs on to ``n_trials`` finished trials. A job still
        kept resumes for its session or the teacher and stays its session's; a journal alone (the server
        restarted, and with it every session) resumes for the teacher only.
        """
        journal = self.folder / f"{job_id}.journal"
        kept = self.jobs.get(job_id)
        mine = kept.seen_by(session, teacher) if kept else teacher
        if not (JOB_ID.match(job_id) and journal.is_file() and mine):
            raise ApiError("not_found", f"no study journal for job {job_id!r}", "job")
        if kept is not None and kept.status == "running":
            raise ApiError(
                "wrong_state", "this study is running", "job", {"states": ["complete", "cancelled", "failed"]}
            )
        try:
            base, spec = stored_problem(journal)
            spec = spec.model_copy(update={"n_trials": n_trials})
        except ConfigError as exc:
            raise api_error(exc, code="invalid_run", field="job") from None
        except (ValueError, KeyError) as exc:
            raise ApiError("invalid_run", f"the journal holds no study this server can resume: {exc}", "job") from None
        self.jobs.pop(job_id, None)
        return self.start(base, spec, kept.session if kept else None, job_id)

    def read_file(self, raw: bytes) -> TuneResult:
        """Parse and check a result file (every row against the job and its base); safe off the event loop."""
        limit = min(self.settings.max_upload_bytes, RESULT_MAX_BYTES)
        if len(raw) > limit:
            raise ApiError("too_large", f"the file has {len(raw)} bytes", "body", {"max_bytes": limit})
        try:
            result = load(raw, limit)
        except ConfigError as exc:
            raise api_error(exc, code="invalid_run") from None
        return result

    def adopt(self, result: TuneResult, session: str | None) -> TuneJob:
        """Keep a read result as a finished job of ``session`` (on the event loop, which alone changes the table)."""
        self._forget_old()
        job = TuneJob(result.base, result.spec, session=session)
        job.on_rows(0, 0, result.rows)
        job.finish(result)
        self.jobs[job.id] = job
        return job

    def _forget_old(self) -> None:
        """Keep at most ``tune_keep`` jobs: forget the oldest finished ones."""
        done = sorted((j for j in self.jobs.values() if j.status != "running"), key=lambda j: j.created)
        for job in done[: max(0, len(self.jobs) + 1 - self.settings.tune_keep)]:
            self.jobs.pop(job.id, None)

    def shutdown(self, timeout: float = 10.0) -> None:
        """Cancel every running job and wait for its thread."""
        for job in self.jobs.values():
            job.cancel.set()
        for job in self.jobs.values():
            if job.thread is not None:
                job.thread.join(timeout)

    def lane_of(self, job: TuneJob, index: int) -> dict[str, Any]:
        """The lane config of a sweep or study row, to add to a live session."""
        if isinstance(job.spec, RobustSpec):
            raise ApiError("wrong_state", "a robustness sample varies the scenario, not a lane", "row")
        rows = job.result.rows if job.result else job.rows_since(0)
        row = next((r for r in rows if r.index == index), None)
        if row is None:
            raise ApiError("not_found", f"no row with index {index} (yet)", "row")
        scenario = [name for name in row.params if name.startswith("scenario.")]
        if scenario:
            raise ApiError("wrong_state", f"this point also varies the scenario ({', '.join(scenario)})", "row")
        try:
            lane = job.spec.point_config(job.base, row.params).lanes[0].model_dump(mode="json")
        except ConfigError as exc:  # values within their bounds that a cross-field rule refuses together
            raise api_error(exc, code="invalid_value", field="row") from None
        lane["name"] = f"{lane['name'][:30]} #{index}"
        del lane["colour"]  # the session picks a colour no lane uses
        return lane
