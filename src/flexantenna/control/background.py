"""Work too slow for one tick, done beside the loop: the contact estimate, the force law's
design.

A stage starts a :class:`BackgroundJob` and keeps ticking; it takes the result exactly
:data:`BACKGROUND_SAMPLES` samples later, whatever the machine's speed, so a run gives the
same result on a fast machine, a slow one and the twin (which runs faster than real time:
there the pick-up waits for the job).  On a real-time loop the job has those samples' wall
time, while the loop mostly sleeps; one that takes longer makes the pick-up tick late,
which the safety layer counts as any late tick.

The jobs run on one worker thread per process, started once (:func:`start_worker`, which
the supervisor calls before its first tick): a job is handed to it, not given a thread of
its own, so that starting one costs the loop almost nothing.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

__all__ = ["BACKGROUND_SAMPLES", "BackgroundJob", "start_worker"]

T = TypeVar("T")

BACKGROUND_SAMPLES = 2
"""Samples between the start of a job and the tick that takes its result."""

_jobs: queue.SimpleQueue[BackgroundJob[Any]] = queue.SimpleQueue()
_worker: threading.Thread | None = None
_worker_lock = threading.Lock()


def _serve() -> None:
    while True:
        _jobs.get()._run()


def start_worker() -> None:
    """Start this process's worker thread if it is not running (a daemon: it ends with
    the process)."""
    global _worker
    with _worker_lock:
        if _worker is None or not _worker.is_alive():
            _worker = threading.Thread(target=_serve, name="flexantenna-background", daemon=True)
            _worker.start()


class BackgroundJob(Generic[T]):
    """``fn()`` on the worker thread, its result taken :data:`BACKGROUND_SAMPLES` ticks
    later.

    Parameters
    ----------
    fn : callable
        What to compute (no argument; it must not touch what the loop changes meanwhile).
    name : str
        What it is, for messages.
    """

    def __init__(self, fn: Callable[[], T], name: str = "flexantenna-background") -> None:
        self._fn = fn
        self.name = name
        self._value: T | None = None
        self._error: BaseException | None = None
        self._done = threading.Event()
        self.ticks = 0
        start_worker()
        _jobs.put(self)

    def _run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as exc:  # handed to the loop's thread by result()
            self._error = exc
        finally:
            self._done.set()

    def due(self) -> bool:
        """Count one tick; True on the tick that takes the result."""
        self.ticks += 1
        return self.ticks >= BACKGROUND_SAMPLES

    def result(self) -> T:
        """The job's result (waiting for it if it is not ready); its exception, re-raised."""
        self._done.wait()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]
