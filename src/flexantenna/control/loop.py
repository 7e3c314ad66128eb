"""The loop that runs a supervisor on a backend, sample by sample."""

from __future__ import annotations

from collections.abc import Callable

from ..backend import Backend, LinkLostError, Sample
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
    backend, which leaves both motors at zero volts (:meth:`Backend.close`).  A link lost
    mid-run (:class:`~flexantenna.backend.LinkLostError`) ends the run in ``link_lost`` at once;
    a backend whose ``link_fault`` names a link lost while the safety layer's stop ran (a
    silent sensor) ends in ``link_lost`` after that stop.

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
        try:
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
        except LinkLostError as exc:
            supervisor.lose_link(exc.link, str(exc))
    finally:
        backend.close()
    fault = getattr(backend, "link_fault", None)
    if fault is not None and supervisor.final_state != "link_lost":
        supervisor.lose_link(*fault, stopped=True)
    return supervisor
