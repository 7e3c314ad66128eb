"""Where a campaign's tasks run: this process, a local process pool, or a Dask cluster.

All three take the same tasks (a module-level function and its arguments, which are plain
frozen dataclasses) and yield ``(args, result, error)`` as tasks finish, in whatever order
they finish.  A task that raises yields its error message and does not stop the others.
The functions and arguments travel by reference to the installed ``flexantenna``, so the
workers of a cluster must have the same version installed: :meth:`DaskExecutor.start`
checks that before it submits anything.

Every executor runs each task through :func:`one_blas_thread`, in the process that runs
it: BLAS (numpy's and scipy's OpenBLAS, or MKL) limited to one thread for the task's
duration, with threadpoolctl.  A campaign's rows are then the same on each executor,
whatever the machine's default thread count: a multi-threaded BLAS sums in another order
and moves results by round-off, which a marginal decision (a frequency bin, a candidate)
can turn into a different row.  One thread is also what the tasks want: their matrices
are small, and one process per core is the parallelism.
"""

from __future__ import annotations

import ctypes
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from threadpoolctl import threadpool_limits

from ..._version import __version__
from .definition import CampaignError

__all__ = [
    "PARENT_POLL_S",
    "DaskExecutor",
    "Executor",
    "PoolExecutor",
    "SerialExecutor",
    "default_workers",
    "exit_with_parent",
    "make_executor",
    "one_blas_thread",
]

Task = Callable[..., Any]
Outcome = tuple[tuple[Any, ...], Any, str | None]


def _error(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def one_blas_thread(fn: Task, *args: Any) -> Any:
    """``fn(*args)`` with BLAS limited to one thread while it runs (then restored).

    Every executor calls its tasks through this, in the process that runs the task (this
    one, a pool worker or a Dask worker), so that a campaign gives the same rows on each.
    It limits the BLAS libraries loaded when the task starts: ``fn`` arrives already
    imported (unpickling it imports its module, and with it numpy and scipy).

    Parameters
    ----------
    fn : callable
        The task.
    args : tuple
        Its arguments (``fn(*args)``).
    """
    with threadpool_limits(limits=1):
        return fn(*args)


class Executor(Protocol):
    """What :func:`~.runner.run_campaign` needs of a place to run tasks."""

    description: str

    def start(self) -> None:
        """Get ready (start processes, connect); may raise CampaignError."""

    def map(self, fn: Task, args: Sequence[tuple[Any, ...]]) -> Iterator[Outcome]:
        """Run ``fn(*a)`` for each ``a``; yield ``(a, result, error)`` as each finishes.

        Parameters
        ----------
        fn : callable
            A module-level function.
        args : sequence of tuple
            One argument tuple per task.
        """
        ...

    def close(self) -> None:
        """Stop; tasks not yet finished are cancelled."""


class SerialExecutor:
    """One task after the other, in this process (``--workers 1``)."""

    description = "in this process"

    def start(self) -> None:
        """Nothing to start."""

    def map(self, fn: Task, args: Sequence[tuple[Any, ...]]) -> Iterator[Outcome]:
        """Run the tasks in order.

        Parameters
        ----------
        fn : callable
            The task.
        args : sequence of tuple
            One argument tuple per task.
        """
        for a in args:
            try:
                result = one_blas_thread(fn, *a)
            except Exception as exc:
                yield a, None, _error(exc)
            else:
                yield a, result, None

    def close(self) -> None:
        """Nothing to stop."""


PARENT_POLL_S = 0.1
"""How often a pool worker checks that the process that started it is still there (where
the kernel cannot be asked to end it with its parent)."""

PR_SET_PDEATHSIG = 1
"""Linux's ``prctl`` option: the signal a process gets when its parent dies."""


def exit_with_parent(parent_pid: int) -> None:
    """In a pool worker: end this process as soon as ``parent_pid`` dies (SIGKILLed, say),
    so that no worker goes on computing for nobody.  On Linux the kernel sends it SIGKILL
    then (``prctl(PR_SET_PDEATHSIG)``); everywhere a thread also checks its parent every
    ``PARENT_POLL_S``.

    Parameters
    ----------
    parent_pid : int
        The process that started the pool.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no libc to ask: the thread below does it
            pass
    if os.getppid() != parent_pid:  # it died before the kernel was asked
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class PoolExecutor:
    """A pool of ``workers`` fresh processes on this machine (started with ``spawn``).

    ``spawn`` starts clean interpreters (no state forked from the caller, no threads
    inherited), the same on every platform.  As with any spawning pool, a script that
    calls :func:`~.runner.run_campaign` must do so under ``if __name__ == "__main__":``.
    """

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise CampaignError(f"workers={workers!r} must be >= 1")
        self.workers = workers
        self.description = f"local process pool, {workers} workers"
        self._pool: ProcessPoolExecutor | None = None

    def start(self) -> None:
        """Start the pool."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=exit_with_parent,
                initargs=(os.getpid(),),
            )

    def map(self, fn: Task, args: Sequence[tuple[Any, ...]]) -> Iterator[Outcome]:
        """Submit all, yield as they finish.

        Parameters
        ----------
        fn : callable
            A module-level function (the spawned processes import it by name).
        args : sequence of tuple
            One argument tuple per task.
        """
        if not args:
            return
        self.start()
        pool = self._pool
        if pool is None:  # pragma: no cover - start() made it
            raise RuntimeError("PoolExecutor: the pool did not start")
        futures: dict[Future[Any], tuple[Any, ...]] = {
            pool.submit(one_blas_thread, fn, *a): a for a in args
        }
        try:
            for fut in as_completed(futures):
                exc = fut.exception()
                if isinstance(exc, BrokenProcessPool):
                    raise CampaignError(
                        "the local worker processes died (a process was killed, or ran out "
                        "of memory; from a script, call run_campaign under "
                        "'if __name__ == \"__main__\":', which spawned processes need)"
                    ) from exc
                if exc is not None:
                    yield futures[fut], None, _error(exc)
                else:
                    yield futures[fut], fut.result(), None
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        """Cancel what has not started; wait for the running tasks' processes to end."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _worker_version() -> str:
    # Runs on a worker, which imports this module from its own installation.
    return __version__


class DaskExecutor:
    """The workers of a running Dask distributed scheduler."""

    def __init__(self, address: str, *, connect_timeout_s: float = 10.0) -> None:
        self.address = address
        self.connect_timeout_s = connect_timeout_s
        self.description = f"dask scheduler {address}"
        self._client: Any = None

    def start(self) -> None:
        """Connect; check that workers are there and run this version of flexantenna."""
        if self._client is not None:
            return
        try:
            dist: Any = importlib.import_module("distributed")
        except ImportError:
            raise CampaignError(
                "running on a Dask cluster needs the 'cluster' extra: "
                "pip install 'flexantenna[cluster]'"
            ) from None
        try:
            client: Any = dist.Client(self.address, timeout=f"{self.connect_timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(
                f"cannot reach the Dask scheduler at {self.address!r}: {exc}"
            ) from exc
        try:
            client.wait_for_workers(1, timeout=self.connect_timeout_s)
        except TimeoutError as exc:
            client.close()
            raise CampaignError(
                f"the Dask scheduler at {self.address} has no workers "
                f"(waited {self.connect_timeout_s:g} s); start some with "
                f"'dask worker {self.address}'"
            ) from exc
        try:
            versions: dict[str, str] = client.run(_worker_version)
        except Exception as exc:
            client.close()
            raise CampaignError(
                f"the workers of {self.address} cannot run flexantenna "
                f"(install it in their environment): {_error(exc)}"
            ) from exc
        wrong = {w: v for w, v in versions.items() if v != __version__}
        if wrong:
            client.close()
            raise CampaignError(
                f"workers of {self.address} run another flexantenna than this one "
                f"({__version__}): {wrong}"
            )
        self.description = f"dask scheduler {self.address}, {len(versions)} workers"
        self._client = client

    def map(self, fn: Task, args: Sequence[tuple[Any, ...]]) -> Iterator[Outcome]:
        """Submit all to the cluster, yield as they finish.

        Parameters
        ----------
        fn : callable
            A module-level function (workers import it by name).
        args : sequence of tuple
            One argument tuple per task.
        """
        dask_completed: Any = importlib.import_module("distributed").as_completed
        if not args:
            return
        self.start()
        client = self._client
        batch = uuid.uuid4().hex[:8]
        futures = {
            client.submit(
                one_blas_thread, fn, *a, key=f"flexantenna-{fn.__name__}-{batch}-{i}", pure=False
            ): a
            for i, a in enumerate(args)
        }
        try:
            for fut in dask_completed(list(futures)):
                a = futures[fut]
                if fut.status == "finished":
                    yield a, fut.result(), None
                else:
                    try:
                        exc = fut.exception()
                    except Exception as other:  # cancelled, lost
                        exc = other
                    yield a, None, _error(exc) if exc is not None else str(fut.status)
                fut.release()
        finally:
            client.cancel(list(futures))

    def close(self) -> None:
        """Disconnect (the cluster keeps running)."""
        if self._client is not None:
            self._client.close()
            self._client = None


def make_executor(*, workers: int | None = None, scheduler: str | None = None) -> Executor:
    """A Dask executor if ``scheduler`` is given, else a pool (or this process, for 1).

    Parameters
    ----------
    workers : int, optional
        Local processes (default: the cores; 1 runs in this process).
    scheduler : str, optional
        A Dask scheduler's address; overrides ``workers``.
    """
    if scheduler is not None:
        return DaskExecutor(scheduler)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise CampaignError(f"workers={n!r} must be >= 1")
    return SerialExecutor() if n == 1 else PoolExecutor(n)
