"""Fault injection: a wrapper that makes any backend misbehave on a schedule.

:class:`FaultyBackend` wraps a :class:`~flexantenna.backend.Backend` (the twin, or a real
rig in a test stand) and, inside each :class:`Fault`'s time window, corrupts what the
controller reads (the F/T sample, the encoders, the timing) or what the motors receive.
Safety code is tested by injecting the fault it guards against and asserting the safe
outcome, never by reading the code.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from .backend import Backend, LinkLostError, Sample
from .errors import UserError

__all__ = ["FAULT_KINDS", "Fault", "FaultKind", "FaultyBackend"]

FaultKind = Literal[
    "nan",
    "frozen",
    "zeroed",
    "dropout",
    "bias_ramp",
    "noise",
    "latency",
    "encoder_glitch",
    "missed_deadline",
    "voltage_limit",
    "link_lost",
]
"""What goes wrong:

- ``nan``: the F/T channels read NaN;
- ``frozen``: they keep the value they had when the fault began (a stuck DAQ buffer);
- ``zeroed``: they read exactly 0 (a disconnected amplifier);
- ``dropout``: no new sample arrives: the previous one, timestamp and all, is returned again;
- ``bias_ramp``: ``magnitude`` per second is added to the channels (N/s, N m/s);
- ``noise``: white noise of standard deviation ``magnitude`` is added to the channels (N,
  N m; a noisier sensor or amplifier, on any backend);
- ``latency``: the F/T sample arrives ``magnitude`` samples late;
- ``encoder_glitch``: the encoder counts jump by ``magnitude`` counts;
- ``missed_deadline``: the loop is late: each command is held for two samples and the
  controller sees the time jump;
- ``voltage_limit``: the drives deliver at most ``magnitude`` volts;
- ``link_lost``: the robot stops answering (a plant, a motor link or a sensor gone):
  the first step in the window raises :class:`~flexantenna.backend.LinkLostError`.
"""
FAULT_KINDS: tuple[FaultKind, ...] = get_args(FaultKind)

ALL_CHANNELS = (0, 1, 2, 3, 4, 5)


@dataclass(frozen=True)
class Fault:
    """One fault and when it acts.

    Parameters
    ----------
    kind : FaultKind
        What goes wrong (see :data:`FaultKind`).
    start_s : float
        When it begins (s, backend time), >= 0.
    duration_s : float
        How long it lasts (s), > 0; ``inf`` for the rest of the run.
    magnitude : float
        The kind's size (rate, samples, counts or volts; see :data:`FaultKind`).
    channels : tuple of int
        The F/T channels it corrupts (indices into ``Fx, Fy, Fz, Tx, Ty, Tz``).
    """

    kind: FaultKind
    start_s: float
    duration_s: float = math.inf
    magnitude: float = 0.0
    channels: tuple[int, ...] = field(default=ALL_CHANNELS)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise UserError(f"Fault: kind={self.kind!r} must be one of {', '.join(FAULT_KINDS)}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise UserError(f"Fault: start_s={self.start_s!r} must be a finite time >= 0")
        if not self.duration_s > 0:
            raise UserError(f"Fault: duration_s={self.duration_s!r} must be > 0")
        if not math.isfinite(self.magnitude):
            raise UserError(f"Fault: magnitude={self.magnitude!r} must be finite")
        if not self.channels or any(c not in ALL_CHANNELS for c in self.channels):
            raise UserError(f"Fault: channels={self.channels!r} must be indices 0 ... 5")
        if self.kind == "latency" and not (self.magnitude >= 1 and self.magnitude % 1 == 0):
            raise UserError(f"Fault: a latency of {self.magnitude!r} samples must be whole >= 1")
        if self.kind == "noise" and not self.magnitude >= 0:
            raise UserError(f"Fault: a noise of {self.magnitude!r} must be >= 0")
        if self.kind == "voltage_limit" and not self.magnitude >= 0:
            raise UserError(f"Fault: a voltage limit of {self.magnitude!r} V must be >= 0")

    def active(self, time_s: float) -> bool:
        """Whether the fault acts at ``time_s``.

        Parameters
        ----------
        time_s : float
            Backend time (s).
        """
        return self.start_s <= time_s < self.start_s + self.duration_s


class FaultyBackend(Backend):
    """A backend whose faults act on a schedule; otherwise it passes everything through.

    Parameters
    ----------
    backend : Backend
        The backend to corrupt (it is closed with this one).
    faults : sequence of Fault
        What goes wrong, and when.
    seed : int
        Seed of the ``noise`` faults (drawn anew at each reset).
    """

    def __init__(
        self, backend: Backend, faults: tuple[Fault, ...] | list[Fault], *, seed: int = 0
    ) -> None:
        self.inner = backend
        self.faults = tuple(faults)
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self.injected: dict[FaultKind, int] = {}
        self._last: Sample | None = None
        self._frozen: dict[int, tuple[float, ...]] = {}
        self._delayed: dict[int, deque[tuple[float, ...]]] = {}

    @property
    def sample_time_s(self) -> float:
        """Sampling time ``Ts`` (s) of the wrapped backend."""
        return self.inner.sample_time_s

    @property
    def counts_per_rev(self) -> int:
        """Encoder counts per output revolution of the wrapped backend."""
        return self.inner.counts_per_rev

    def reset(self) -> Sample:
        """Reset the wrapped backend and the faults' state."""
        self.injected = {}
        self._rng = np.random.default_rng(self._seed)
        self._last = None
        self._frozen = {}
        self._delayed = {}
        return self._corrupt(self.inner.reset())

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Step the wrapped backend (its voltages limited, its timing late, if a fault says).

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages the controller commands (V).
        """
        t_next = (self._last.time_s if self._last is not None else 0.0) + self.sample_time_s
        volts = (voltage_azimuth_v, voltage_elevation_v)
        for f in self.faults:
            if f.kind == "link_lost" and f.active(t_next):
                self._count(f.kind)
                raise LinkLostError("motors", f"injected: no answer from t = {t_next:.3f} s")
            if f.kind == "voltage_limit" and f.active(t_next):
                volts = tuple(max(-f.magnitude, min(f.magnitude, v)) for v in volts)  # type: ignore[assignment]
                self._count(f.kind)
        sample = self.inner.step(*volts)
        if any(f.kind == "missed_deadline" and f.active(sample.time_s) for f in self.faults):
            self._count("missed_deadline")
            sample = self.inner.step(*volts)  # the command was held for a second sample
        return self._corrupt(sample)

    def close(self) -> None:
        """Close the wrapped backend."""
        self.inner.close()

    # ------------------------------------------------------------------------------
    def _count(self, kind: FaultKind) -> None:
        self.injected[kind] = self.injected.get(kind, 0) + 1

    def _corrupt(self, sample: Sample) -> Sample:
        t = sample.time_s
        ft = list(sample.ft)
        counts = list(sample.encoder_counts)
        for i, f in enumerate(self.faults):
            if not f.active(t):
                self._frozen.pop(i, None)
                continue
            if f.kind == "dropout" and self._last is not None:
                self._count(f.kind)
                return self._last  # nothing new arrived: the controller sees the old sample
            if f.kind == "nan":
                for c in f.channels:
                    ft[c] = math.nan
            elif f.kind == "zeroed":
                for c in f.channels:
                    ft[c] = 0.0
            elif f.kind == "frozen":
                held = self._frozen.setdefault(i, tuple(ft))
                for c in f.channels:
                    ft[c] = held[c]
            elif f.kind == "bias_ramp":
                for c in f.channels:
                    ft[c] += f.magnitude * (t - f.start_s)
            elif f.kind == "noise":
                for c in f.channels:
                    ft[c] += f.magnitude * float(self._rng.standard_normal())
            elif f.kind == "latency":
                queue = self._delayed.setdefault(i, deque())
                queue.append(tuple(ft))
                # The reading of ``lag`` samples ago (the first one, until there is one).
                old = queue.popleft() if len(queue) > int(f.magnitude) else queue[0]
                for c in f.channels:
                    ft[c] = old[c]
            elif f.kind == "encoder_glitch":
                counts = [c + int(f.magnitude) for c in counts]
            else:
                continue
            self._count(f.kind)
        out = sample._replace(ft=tuple(ft), encoder_counts=(counts[0], counts[1]))  # type: ignore[arg-type]
        self._last = out
        return out
