"""The loop that runs a supervisor on a backend, sample by sample."""

from __future__ import annotations

from collections.abc import Callable

from ..backend import Backend, Sample
from .supervisor import Supervisor

__all__ = ["run_on_backend"]


def run_on_backend(
    backend: Backend,
    supervisor: Supervisor,
    *,
    max_time_s: float,
    on_tick: Callable[[Sample], None] | None = None,
) -> Supervisor:
    """Run the supervisor on a backend until it is done or ``max_time_s`` passes.

    Every way out of the loop (done, the time limit, an exception, Ctrl-C) closes the
    backend, which leaves both motors at zero volts (:meth:`Backend.close`).

    Parameters
    ----------
    backend : Backend
        The robot (the twin or the hardware).
    supervisor : Supervisor
        The controller.
    max_time_s : float
        Longest run (s); a run still going then ends as ``timeout``.
    on_tick : callable, optional
        Called with each sample after the controller has seen it.
    """
    try:
        sample = backend.reset()
        supervisor.start(backend, sample)
        n = round(max_time_s / backend.sample_time_s)
        for _ in range(n):
            volts = supervisor.tick(sample)
            if on_tick is not None:
                on_tick(sample)
            if supervisor.stage == "done":
                break
            sample = backend.step(*volts)
        else:
            if supervisor.final_state == "running":
                supervisor.final_state = "timeout"
    finally:
        backend.close()
    return supervisor
