"""Where points run: worker threads over the compiled kernel (default), worker processes, or a Dask cluster.

The kernel is compiled with ``nogil=True``, so threads of one process run simulations in parallel; the
default uses every core. :class:`ProcessRunner` runs points in worker processes at a lower OS priority: what
a server uses, so a sweep never competes with its live sessions for the interpreter or for the CPUs.
:class:`DaskRunner` sends points in batches (one task simulates several points, so
a task is long against the scheduler's overhead) to ``dask.distributed`` workers, each a process that loads
the compiled kernel from numba's cache. A point's configuration travels as JSON (float64 written as its
shortest repr, so it reads back to the same bits): results are identical, point for point, to a local run.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Protocol

from ..config import RunConfig
from ..engine import warm
from .evaluate import Outcome, Window, evaluate

OnDone = Callable[[int, list[Outcome]], None]
TASKS_PER_WORKER = 4  # Dask: points are cut into about this many batches per worker thread


@dataclass(frozen=True)
class Work:
    """Points to simulate: their configurations and what every point measures.

    Parameters
    ----------
    configs : sequence of RunConfig
        One configuration per point (point i is ``configs[i]``).
    window : Window
        Metrics window.
    metrics : list of str
        Metric names.
    """

    configs: Sequence[RunConfig]
    window: Window
    metrics: list[str]


class Runner(Protocol):
    """Runs point configurations and reports each as it finishes."""

    workers: int

    def run(self, work: Work, on_done: OnDone, cancel: threading.Event | None = None) -> None:
        """Simulate every point; call ``on_done(i, outcomes)`` in the caller's thread as point i finishes."""
        ...


class ThreadRunner:
    """Points on in-process worker threads (the compiled kernel releases the GIL).

    Parameters
    ----------
    workers : int, optional
        Threads; default every core (``os.cpu_count()``).
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)

    def run(self, work: Work, on_done: OnDone, cancel: threading.Event | None = None) -> None:
        """Simulate every config on the threads, at most ``workers`` at a time; see :class:`Runner`."""
        warm()
        with ThreadPoolExecutor(self.workers, thread_name_prefix="omr-tune") as pool:

            def submit(config: RunConfig) -> Future:
                return pool.submit(evaluate, config, work.window, work.metrics)

            for i, outcomes in _bounded(submit, self.workers, work.configs, cancel):
                on_done(i, outcomes)


class ProcessRunner:
    """Points in worker processes at a lower OS priority (a server's tuning jobs: its live sessions first).

    Each worker is a fresh interpreter (``spawn``: no copy of a server's threads) that lowers its own priority
    by ``nice`` and loads the compiled kernel from numba's cache; a point's configuration travels as JSON, as
    with Dask, so the rows equal a local run's point for point.

    Parameters
    ----------
    workers : int, optional
        Processes; default every core.
    nice : int, optional
        Added to each worker's niceness (POSIX ``nice``; 0 keeps the caller's priority).
    """

    def __init__(self, workers: int | None = None, nice: int = 10) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.nice = nice

    def run(self, work: Work, on_done: OnDone, cancel: threading.Event | None = None) -> None:
        """Simulate every config in the worker processes, at most ``workers`` at a time; see :class:`Runner`."""
        ctx = multiprocessing.get_context("spawn")
        window = work.window.model_dump_json()
        start = {"initializer": _worker_start, "initargs": (self.nice, os.getpid())}
        with ProcessPoolExecutor(self.workers, mp_context=ctx, **start) as pool:

            def submit(config: RunConfig) -> Future:
                return pool.submit(run_batch, [(0, config.model_dump_json())], window, work.metrics)

            for i, batch in _bounded(submit, self.workers, work.configs, cancel):
                on_done(i, [Outcome.model_validate(o) for o in batch[0][1]])


PARENT_POLL = 0.5  # seconds between a worker's checks that the process that started it is alive


def watch_parent(parent: int) -> None:
    """In a worker process: exit once ``parent`` dies, even by SIGKILL (a pool's initializer)."""
    threading.Thread(target=_exit_with_parent, args=(parent,), name="omr-parent-watch", daemon=True).start()


def _worker_start(nice: int, parent: int) -> None:
    """A tuning worker process: exit when ``parent`` dies (even by SIGKILL), lower its priority, load the kernels."""
    watch_parent(parent)
    if nice and hasattr(os, "nice"):
        os.nice(nice)
    warm()


def _exit_with_parent(parent: int) -> None:
    """Poll the parent process id; once the worker is re-parented (its parent died), exit at once.

    A worker blocked on the pool's call queue never sees the parent go (it holds the queue's write end
    itself), so it would outlive a killed server, and with it multiprocessing's resource tracker.
    """
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)


def _bounded(
    submit: Callable[[RunConfig], Future], workers: int, configs: Sequence[RunConfig], cancel: threading.Event | None
) -> Iterator[tuple[int, Any]]:
    """Submit every point, at most ``workers`` in flight and none after ``cancel``; yield each result.

    Yields ``(index, result)`` as each point finishes.
    """
    todo = iter(enumerate(configs))
    running: dict[Future, int] = {}
    while True:
        while len(running) < workers and not (cancel and cancel.is_set()):
            item = next(todo, None)
            if item is None:
                break
            running[submit(item[1])] = item[0]
        if not running:
            return
        done, _ = wait(running, return_when=FIRST_COMPLETED)
        for fut in done:
            yield running.pop(fut), fut.result()


def run_batch(batch: list[tuple[int, str]], window: str, metrics: list[str]) -> list[tuple[int, list[dict]]]:
    """Simulate a batch of points in a Dask worker (module-level, so workers import it by name).

    Parameters
    ----------
    batch : list of (int, str)
        Point index and its configuration as JSON.
    window : str
        The :class:`Window` as JSON.
    metrics : list of str
        Metric names.

    Returns
    -------
    list of (int, list of dict)
        Point index and its outcomes as plain data.
    """
    w = Window.model_validate_json(window)
    return [
        (i, [o.model_dump() for o in evaluate(RunConfig.model_validate_json(text), w, metrics)]) for i, text in batch
    ]


class DaskRunner:
    """Points in batches on a ``dask.distributed`` cluster.

    Parameters
    ----------
    address : str or distributed.Client
        Scheduler address (``"tcp://host:8786"``) or a connected client (not closed by :meth:`close`).
    batch : int, optional
        Points per task; default about :data:`TASKS_PER_WORKER` tasks per worker thread.
    """

    def __init__(self, address: Any, batch: int | None = None) -> None:
        from dask.distributed import Client

        self._own = isinstance(address, str)
        self.client = Client(address) if self._own else address
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.batch = batch

    def run(self, work: Work, on_done: OnDone, cancel: threading.Event | None = None) -> None:
        """Simulate every config on the cluster; see :class:`Runner`."""
        from dask.distributed import as_completed

        size = self.batch or max(1, math.ceil(len(work.configs) / (TASKS_PER_WORKER * self.workers)))
        items = [(i, c.model_dump_json()) for i, c in enumerate(work.configs)]
        batches = [items[k : k + size] for k in range(0, len(items), size)]
        w = work.window.model_dump_json()
        futures = [self.client.submit(run_batch, b, w, work.metrics, pure=False) for b in batches]
        for fut in as_completed(futures):
            if cancel and cancel.is_set():
                self.client.cancel(futures)
                return
            for i, outcomes in fut.result():
                on_done(i, [Outcome.model_validate(o) for o in outcomes])

    def close(self) -> None:
        """Close the client if this runner opened it."""
        if self._own:
            self.client.close()


def make_runner(
    dask: str | None = None, workers: int | None = None, nice: int | None = None
) -> ThreadRunner | ProcessRunner | DaskRunner:
    """A Dask runner for a scheduler address, else local worker processes at ``nice``, else local threads.

    Parameters
    ----------
    dask : str, optional
        Scheduler address, e.g. ``"tcp://host:8786"``.
    workers : int, optional
        Local threads or processes (ignored with Dask).
    nice : int, optional
        Run local points in worker processes with this added niceness (None: threads in this process).

    Returns
    -------
    ThreadRunner, ProcessRunner or DaskRunner
        The runner.
    """
    if dask:
        return DaskRunner(dask)
    return ThreadRunner(workers) if nice is None else ProcessRunner(workers, nice)
