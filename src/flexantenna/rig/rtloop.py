"""Real-time pacing on this PC: absolute deadlines of the monotonic clock, late ticks
measured, the garbage collector frozen, real-time priority and locked memory when allowed.

A relative ``sleep(1 ms)`` loop drifts (each sleep overshoots; ``docs/hardware.md``).
:class:`DeadlineTimer` sleeps to ``t0 + k Ts`` instead, so the rate holds on average; a stall
(the OS or the collector taking the CPU for milliseconds) still makes ticks late, and it
counts them.  Without a hardware sample clock this is the best a general-purpose OS gives;
``docs/hardware.md`` says how to tune a lab PC.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DeadlineTimer", "LoopStats", "realtime"]

SWITCH_INTERVAL_S = 1e-4
"""Python hands the interpreter between threads every 5 ms by default: a receive thread
(the Net F/T client's) would wait that long behind the loop.  During a run, every 0.1 ms."""
SPIN_S = 1e-4
"""The last part of each wait is a busy wait (s): an OS sleep overshoots by tens of us."""


@dataclass
class LoopStats:
    """Periods between ticks and the late ones."""

    periods_s: list[float] = field(default_factory=list)
    late_ticks: int = 0

    def add(self, period_s: float, late: bool) -> None:
        """Record one tick.

        Parameters
        ----------
        period_s : float
            Time since the previous tick (s).
        late : bool
            Whether it was late.
        """
        self.periods_s.append(period_s)
        self.late_ticks += int(late)

    def summary(self) -> dict[str, float | int]:
        """``loop_period_p50_us``, ``_p99_us``, ``_max_us`` and ``late_ticks``."""
        p = np.asarray(self.periods_s) * 1e6
        if p.size == 0:
            return {"loop_period_p50_us": float("nan"), "loop_period_p99_us": float("nan"),
                    "loop_period_max_us": float("nan"), "late_ticks": self.late_ticks}  # fmt: skip
        return {
            "loop_period_p50_us": float(np.percentile(p, 50)),
            "loop_period_p99_us": float(np.percentile(p, 99)),
            "loop_period_max_us": float(p.max()),
            "late_ticks": self.late_ticks,
        }


class DeadlineTimer:
    """Wait for ``t0 + k Ts``; a tick that wakes more than half a period late is late.

    After a stall the timer does not try to catch up with a burst of ticks: the next deadline
    is the first one still ahead (the ticks in between are lost, and counted late).

    Parameters
    ----------
    period_s : float
        The tick period (s).
    realign : bool
        After a tick that overran its period, wait a full period from its end instead of
        keeping the original grid.  A simulated plant uses it: its own stall must not come
        out as two samples in quick succession.
    """

    def __init__(self, period_s: float, *, realign: bool = False) -> None:
        if not period_s > 0:
            raise ValueError(f"DeadlineTimer: period_s={period_s!r} must be > 0")
        self.period_s = period_s
        self.realign = realign
        self.stats = LoopStats()
        self._next: float | None = None
        self._last: float | None = None

    def wait(self) -> float:
        """Sleep to the next deadline; return the time woken (monotonic s)."""
        now = time.monotonic()
        if self._next is None:
            self._next = now
        elif self.realign and now > self._next:  # the last tick overran: a full period on
            self.stats.late_ticks += 1
            self._next = now + self.period_s
        remaining = self._next - now
        if remaining > SPIN_S:
            time.sleep(remaining - SPIN_S)
        while time.monotonic() < self._next:
            pass
        woke = time.monotonic()
        late = woke - self._next > 0.5 * self.period_s
        if self._last is not None:
            self.stats.add(woke - self._last, late)
        self._last = woke
        self._next += self.period_s
        if self._next < woke:  # a stall: skip the deadlines already past
            self._next += self.period_s * (1 + (woke - self._next) // self.period_s)
        return woke


@contextlib.contextmanager
def realtime(*, priority: int | None = None, lock_memory: bool = False) -> Iterator[list[str]]:
    """Run a block as real-time as the OS allows; yields what could not be done.

    The collector is frozen (no collection pauses) and re-enabled after; threads switch
    every :data:`SWITCH_INTERVAL_S`.  ``priority``
    asks for ``SCHED_FIFO`` at that priority and ``lock_memory`` for ``mlockall``; both
    need privileges (``CAP_SYS_NICE``, ``CAP_IPC_LOCK`` or a raised ``ulimit -l``) and are
    skipped, with a note in the yielded list, where refused.

    Parameters
    ----------
    priority : int, optional
        ``SCHED_FIFO`` priority to ask for (1-99).
    lock_memory : bool
        Ask for ``mlockall``.
    """
    notes: list[str] = []
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    gc.collect()
    gc.freeze()
    gc.disable()
    old_policy = None
    if priority is not None:
        try:
            old_policy = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (AttributeError, PermissionError, OSError) as exc:
            notes.append(f"SCHED_FIFO {priority} refused ({exc})")
            old_policy = None
    if lock_memory:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                notes.append(f"mlockall refused ({os.strerror(ctypes.get_errno())})")
        except (OSError, AttributeError) as exc:
            notes.append(f"mlockall unavailable ({exc})")
    try:
        yield notes
    finally:
        if old_policy is not None:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, old_policy[0], old_policy[1])
        gc.enable()
        gc.unfreeze()
        sys.setswitchinterval(switch)
