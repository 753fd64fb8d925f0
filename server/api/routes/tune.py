"""Tuning jobs: start a sweep, study or robustness run; progress and rows; cancel; result files; open a point.

Every job belongs to a session or to the teacher (:func:`server.api.deps.is_teacher`): a route names the asking
session (``?session=``, or the body's ``session``) and sees only that session's jobs, the teacher every job.
"""

from __future__ import annotations

import asyncio
import functools
from typing import Annotated, NamedTuple

from fastapi import APIRouter, Depends, Query, Request, Response
from starlette.requests import HTTPConnection

from omr_core.config import ConfigError
from omr_core.disturbances import Noise
from omr_core.tuning import METRICS, TuneResult, dumps, to_csv
from omr_core.tuning.evaluate import DEFAULT_METRICS, METRIC_UNITS
from omr_core.tuning.importance import MIN_TRIALS, param_importances
from omr_core.tuning.space import tunable_parameters
from omr_core.tuning.specs import DEFAULT_DRAWS, MAX_POINTS, StudySpec, SweepSpec, with_window

from ..deps import Control, ManagerDep, SettingsDep, TeacherDep
from ..errors import ApiError, api_error, declared
from ..models import SessionPublic
from ..tune import TuneCreate, TuneJob, TuneJobPublic, TuneJobs, TuneOpen, TuneResume, TuneRows
from .runs import read_limited

router = APIRouter(prefix="/api/tune", tags=["tune"], dependencies=[Control])


def get_jobs(conn: HTTPConnection) -> TuneJobs:
    """The app's tuning jobs."""
    return conn.app.state.tune


JobsDep = Annotated[TuneJobs, Depends(get_jobs)]


class Asker(NamedTuple):
    """Who asks: the session named (None: none) and whether the caller is the teacher."""

    session: str | None
    teacher: bool

    def for_session(self, what: str) -> None:
        """Refuse (403 ``forbidden``) ``what`` to a caller who is not the teacher and names no session."""
        if self.session is None and not self.teacher:
            raise ApiError("forbidden", f"only the teacher {what}: name your session (session)", "session")


def get_asker(
    manager: ManagerDep, teacher: TeacherDep, session: Annotated[str | None, Query(max_length=64)] = None
) -> Asker:
    """The asking session of ``?session=`` (404 ``not_found`` if it is not live) and the teacher flag."""
    if session is not None:
        manager.get(session)
    return Asker(session, teacher)


AskerDep = Annotated[Asker, Depends(get_asker)]


def get_job(job_id: str, jobs: JobsDep, asker: AskerDep) -> TuneJob:
    """The job of the path's ``job_id`` if the asker may see it; 404 ``not_found`` otherwise, as for no job."""
    return jobs.get(job_id, *asker)


JobDep = Annotated[TuneJob, Depends(get_job)]


@router.get("/options")
def options() -> dict:
    """What a job may name: metrics and their units, tunable parameters (bounds, units), draws, limits, noise σ.

    ``noise_sigma`` is the ``Noise`` model's JSON schema (σ bounds, units, defaults) that a robustness job's
    ``noise.sigma`` follows; the Tune view builds its σ fields from it.
    """
    return {
        "metrics": list(METRICS),
        "metric_units": METRIC_UNITS,
        "default_metrics": DEFAULT_METRICS,
        "parameters": tunable_parameters(),
        "default_draws": [d.model_dump() for d in DEFAULT_DRAWS],
        "max_points": MAX_POINTS,
        "importance_min_rows": MIN_TRIALS,
        "noise_sigma": Noise.model_json_schema(),
    }


@router.post("/jobs", status_code=201, responses=declared(403, 404, 409, 503))
async def start_job(body: TuneCreate, jobs: JobsDep, manager: ManagerDep, teacher: TeacherDep) -> TuneJobPublic:
    """Start a job on a live session's current config (the session's job), or the teacher's on a preset or config.

    A spec without a ``window`` scores the preset's window after its start transient (the page's metrics
    card's default), else the whole run; the job's spec, and so its result file, records the window used.
    """
    if body.session is not None:
        base = manager.get(body.session).sim.config
    else:
        Asker(None, teacher).for_session("starts a job on a preset or a config")
        base = manager.config_from(body.preset, body.config)
    try:
        spec = with_window(body.spec, base)
    except ConfigError as exc:
        raise api_error(exc, field="spec.window") from None
    await manager.wait_ready()
    return jobs.start(base, spec, body.session).public()


@router.get("/jobs", responses=declared(403, 404))
def list_jobs(jobs: JobsDep, asker: AskerDep) -> list[TuneJobPublic]:
    """The asking session's jobs, newest first; without ``session``, the teacher's list of every job."""
    asker.for_session("lists every session's jobs")
    return [j.public() for j in jobs.of(asker.session)]


@router.get("/jobs/{job_id}", responses=declared(404))
def get_job_public(job: JobDep) -> TuneJobPublic:
    """One job's state and progress."""
    return job.public()


@router.get("/jobs/{job_id}/rows", responses=declared(404))
def job_rows(job: JobDep, since: Annotated[int, Query(ge=0)] = 0) -> TuneRows:
    """Rows from position ``since`` on, in the order they finished."""
    return TuneRows(job=job.public(), since=since, rows=job.rows_since(since))


@router.post("/jobs/{job_id}/cancel", responses=declared(404))
def cancel_job(job: JobDep) -> TuneJobPublic:
    """Stop a running job after the points in flight."""
    job.cancel.set()
    return job.public()


@router.post("/jobs/{job_id}/resume", status_code=201, responses=declared(404, 409, 422))
async def resume_job(job_id: str, body: TuneResume, jobs: JobsDep, asker: AskerDep) -> TuneJobPublic:
    """Resume a study from its journal (after a crash or a cancel): interrupted trials are told failed."""
    return jobs.resume(job_id, body.n_trials, *asker).public()


def _result(job: TuneJob) -> TuneResult:
    if job.result is None:
        raise ApiError("wrong_state", f"the job is {job.status}: no result yet", "job")
    return job.result


def _download(job: TuneJob, body: str, media_type: str, ext: str) -> Response:
    """An attachment ``tune-<id prefix>.<ext>`` holding ``body``."""
    return Response(
        body, media_type=media_type, headers={"Content-Disposition": f'attachment; filename="tune-{job.id[:8]}.{ext}"'}
    )


@router.get("/jobs/{job_id}/result.json", responses=declared(404))
def result_json(job: JobDep) -> Response:
    """The result file (format omr-tune)."""
    return _download(job, dumps(_result(job)), "application/json", "json")


@router.get("/jobs/{job_id}/result.csv", responses=declared(404))
def result_csv(job: JobDep) -> Response:
    """The result's rows as CSV."""
    return _download(job, to_csv(_result(job)), "text/csv", "csv")


@router.get("/jobs/{job_id}/importance", responses=declared(404))
def job_importance(
    job: JobDep,
    metric: Annotated[str, Query(max_length=64)] = "rms_e_p",
    lane: Annotated[str | None, Query(max_length=64)] = None,
) -> dict:
    """Parameter importance for ``metric`` over the job's finished rows so far (Optuna's PED-ANOVA evaluator).

    At most ``MAX_TRIALS`` rows count (about 2.8 s for 2000 rows of 8 parameters); the answer is kept for the
    job's rows so far, so asking again costs nothing until more rows arrive.

    422 ``invalid_value`` for an unknown metric, fewer than two finished rows or no parameter that varies.
    """
    if metric not in METRICS:
        raise ApiError("invalid_value", f"unknown metric {metric!r}", "metric", {"choices": list(METRICS)})
    try:
        return _importance(job, len(job.rows_since(0)), metric, lane)
    except ConfigError as exc:
        raise api_error(exc) from None


@functools.lru_cache(maxsize=32)
def _importance(job: TuneJob, n_rows: int, metric: str, lane: str | None) -> dict:
    """The importances over a job's first ``n_rows`` rows (rows only grow: a finished job computes once)."""
    spec = job.spec
    ranges = spec.axes if isinstance(spec, SweepSpec) else spec.params if isinstance(spec, StudySpec) else []
    log = frozenset(r.name for r in ranges if r.scale == "log")
    return param_importances(job.rows_since(0)[:n_rows], metric, lane, log)


@router.post("/jobs/{job_id}/rows/{index}/open", responses=declared(404, 409))
async def open_row(
    job_id: str, index: int, body: TuneOpen, jobs: JobsDep, manager: ManagerDep, teacher: TeacherDep
) -> SessionPublic:
    """Add a sweep or study point to a live session, the asking one, as a new lane (resets the session)."""
    session = manager.get(body.session)
    lane = jobs.lane_of(jobs.get(job_id, body.session, teacher), index)
    return SessionPublic(**await session.call("lane_add", config=lane, clone=None, name=None))


@router.post(
    "/results",
    status_code=201,
    responses=declared(403, 404, 413, 422),
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {"schema": {"type": "object"}}}}},
)
async def open_result(request: Request, jobs: JobsDep, settings: SettingsDep, asker: AskerDep) -> TuneJobPublic:
    """Open a result file again as a finished job of ``session`` (≤ ``max_upload_bytes``, parsed off the loop)."""
    asker.for_session("opens a result file for no session")
    raw = await read_limited(request, settings.max_upload_bytes)
    return jobs.adopt(await asyncio.to_thread(jobs.read_file, bytes(raw)), asker.session).public()
