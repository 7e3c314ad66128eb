"""Work too slow for one tick, done beside the loop: the contact estimate, the force law's
design.

A stage starts a :class:`BackgroundJob` and keeps ticking; it takes the result exactly
:data:`BACKGROUND_SAMPLES` samples later, whatever the machine's speed, so a run gives the
same result on a fast machine, a slow one and the twin (which runs faster than real time:
there the pick-up waits for the job).  On a real-time loop the job has those samples' wall
time, while the loop mostly sleeps; one that takes longer makes the pick-up tick late,
which the safety layer counts as any late tick.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["BACKGROUND_SAMPLES", "BackgroundJob"]

T = TypeVar("T")

BACKGROUND_SAMPLES = 2
"""Samples between the start of a job and the tick that takes its result."""


class BackgroundJob(Generic[T]):
    """``fn()`` on its own thread, its result taken :data:`BACKGROUND_SAMPLES` ticks later.

    Parameters
    ----------
    fn : callable
        What to compute (no argument; it must not touch what the loop changes meanwhile).
    name : str
        The thread's name.
    """

    def __init__(self, fn: Callable[[], T], name: str = "flexantenna-background") -> None:
        self._fn = fn
        self._value: T | None = None
        self._error: BaseException | None = None
        self.ticks = 0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._value = self._fn()
        except BaseException as exc:  # handed to the loop's thread by result()
            self._error = exc

    def due(self) -> bool:
        """Count one tick; True on the tick that takes the result."""
        self.ticks += 1
        return self.ticks >= BACKGROUND_SAMPLES

    def result(self) -> T:
        """The job's result (waiting for it if it is not ready); its exception, re-raised."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]
