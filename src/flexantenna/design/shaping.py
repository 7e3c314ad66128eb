"""Shaped transitions for stage 3: a drive-limited smooth move, convolved with an input shaper.

The move is a rest-to-rest transition, an acceleration phase and a deceleration phase with
their own limits (the drive pushing against the rod's load has less to give than braking
with it), tabulated and convolved with the impulses ``(A_i, t_i)`` of a zero-vibration
shaper at the measured pinned frequency: the sum of the impulses' responses
of an undamped mode at that frequency cancels after the last one, so the move leaves no
ring of that mode behind (Singer and Seering 1990).  ZV has two impulses half a period
apart; ZVD three, a period in all, and its residual vibration stays small for a
frequency error about twice as large.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError

__all__ = [
    "EDGE_FRACTION",
    "GRID_PER_SAMPLE",
    "ShapedMove",
    "ShaperKind",
    "residual_vibration",
    "shaper_impulses",
]

ShaperKind = Literal["none", "zv", "zvd"]
FloatArray = NDArray[np.float64]


def shaper_impulses(
    kind: ShaperKind, frequency_rad_s: float, damping_ratio: float = 0.0
) -> tuple[tuple[float, float], ...]:
    """The shaper's impulses ``((A_i, t_i), ...)``, amplitudes summing to 1, times in s.

    Parameters
    ----------
    kind : {"none", "zv", "zvd"}
        The shaper.
    frequency_rad_s : float
        The mode's damped frequency (rad/s), > 0.
    damping_ratio : float
        Its damping ratio in [0, 1) (0: the shaper assumes none).
    """
    if kind == "none":
        return ((1.0, 0.0),)
    if not (math.isfinite(frequency_rad_s) and frequency_rad_s > 0):
        raise UserError(f"shaper: frequency_rad_s={frequency_rad_s!r} must be > 0")
    if not 0.0 <= damping_ratio < 1.0:
        raise UserError(f"shaper: damping_ratio={damping_ratio!r} must lie in [0, 1)")
    k = math.exp(-damping_ratio * math.pi / math.sqrt(1.0 - damping_ratio**2))
    half = math.pi / frequency_rad_s
    if kind == "zv":
        return ((1.0 / (1 + k), 0.0), (k / (1 + k), half))
    if kind == "zvd":
        n = (1 + k) ** 2
        return ((1.0 / n, 0.0), (2 * k / n, half), (k * k / n, 2 * half))
    raise UserError(f"shaper: kind={kind!r} must be 'none', 'zv' or 'zvd'")


def residual_vibration(
    impulses: tuple[tuple[float, float], ...], frequency_rad_s: float, damping_ratio: float = 0.0
) -> float:
    """The ring a mode of this frequency is left with after the impulses, relative to one
    unit impulse (0: none; 1: as unshaped).

    Parameters
    ----------
    impulses : tuple of (float, float)
        ``(A_i, t_i)`` as :func:`shaper_impulses` returns.
    frequency_rad_s : float
        The mode's (true) natural frequency (rad/s).
    damping_ratio : float
        The mode's damping ratio.
    """
    wd = frequency_rad_s * math.sqrt(1.0 - damping_ratio**2)
    t_end = impulses[-1][1]
    decay = [a * math.exp(-damping_ratio * frequency_rad_s * (t_end - t)) for a, t in impulses]
    c = sum(d * math.cos(wd * t) for d, (_, t) in zip(decay, impulses, strict=True))
    s = sum(d * math.sin(wd * t) for d, (_, t) in zip(decay, impulses, strict=True))
    return math.hypot(c, s)


EDGE_FRACTION = 0.1
"""The share of each acceleration phase spent ramping the acceleration up or down (a
raised-cosine edge): 0 is bang-bang (the fastest, but its jumps of acceleration excite every
mode), 0.5 a pure sine lobe."""

GRID_PER_SAMPLE = 20
"""The move is tabulated this many times per control sample: the shaper's delays are then
placed to ``Ts / 40``, 1 % of the half period at 100 Hz."""


def _plateau(u: FloatArray) -> FloatArray:
    """The acceleration's shape on [0, 1]: raised-cosine edges of :data:`EDGE_FRACTION`."""
    r = EDGE_FRACTION
    w = np.ones_like(u)
    up, down = u < r, u > 1.0 - r
    w[up] = np.sin(np.pi * u[up] / (2 * r)) ** 2
    w[down] = np.sin(np.pi * (1.0 - u[down]) / (2 * r)) ** 2
    return w


@dataclass(frozen=True)
class ShapedMove:
    """A rest-to-rest move, tabulated: accelerate, (cruise,) decelerate, then shaped.

    The unshaped move accelerates for ``t1`` at up to ``accel``, cruises if it would exceed
    its speed limit, and decelerates for ``t2`` at up to ``decel`` (each phase a plateau
    with raised-cosine edges, so the acceleration is continuous), ``accel t1 = decel t2``;
    the shaper's impulses then delay and add copies.
    Build with :meth:`plan`.

    Attributes
    ----------
    distance : float
        The whole move (any unit ``u``).
    step_s : float
        The table's spacing (s).
    position, velocity, acceleration : ndarray, shape (N,)
        The shaped move at ``k step_s`` (u, u/s, u/s^2); it ends at rest at ``distance``.
    impulses : tuple of (float, float)
        The shaper's ``(A_i, t_i)``.
    """

    distance: float
    step_s: float
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    impulses: tuple[tuple[float, float], ...]

    @classmethod
    def plan(
        cls,
        distance: float,
        *,
        accel: float,
        decel: float,
        min_duration_s: float,
        impulses: tuple[tuple[float, float], ...],
        step_s: float,
        max_speed: float = math.inf,
    ) -> ShapedMove:
        """The shortest such move within the two accelerations, and at least
        ``min_duration_s`` long before shaping.

        Parameters
        ----------
        distance : float
            The move (u); 0 gives a move that stays.
        accel, decel : float
            The largest acceleration in the first phase and deceleration in the second
            (u/s^2, magnitudes), > 0.
        min_duration_s : float
            The unshaped move takes at least this long (s), > 0.
        impulses : tuple of (float, float)
            The shaper's ``(A_i, t_i)``.
        step_s : float
            The table's spacing (s), > 0.
        max_speed : float
            The largest speed (u/s), > 0: a longer move cruises at it between its
            acceleration and its braking.
        """
        if not (accel > 0 and decel > 0 and min_duration_s > 0 and step_s > 0 and max_speed > 0):
            raise UserError(
                f"ShapedMove: need {accel=}, {decel=}, {min_duration_s=} and {step_s=} > 0"
            )
        mean = 1.0 - EDGE_FRACTION  # the plateau's mean over a phase
        # Distance of the unshaped move: accel t1^2 m1 + decel t2^2 m2 with t2 = t1 accel/decel
        # and m the phase's normalised second moments, both 1/2 mean by symmetry of w.
        ratio = accel / decel
        t1 = math.sqrt(abs(distance) / (0.5 * mean * accel * (1.0 + ratio)))
        t1 = max(t1, min_duration_s / (1.0 + ratio))  # (a move of nothing stays put)
        cruise = 0.0
        if accel * t1 * mean > max_speed:  # too fast: accelerate to max_speed, cruise, brake
            t1 = max_speed / (accel * mean)
            cruise = (abs(distance) - 0.5 * max_speed * t1 * (1.0 + ratio)) / max_speed
        t1 *= max(1.0, min_duration_s / (t1 * (1.0 + ratio) + cruise))
        sign = 1.0 if distance >= 0 else -1.0
        move = cls._build(distance, t1, t1 * ratio, cruise, impulses, step_s)
        # The shaper's copies overlap only in part, so the shaped move may stay well inside
        # the limits: shorten the unshaped one until the shaped one meets them (the
        # acceleration scales as 1/T^2 when the delays are short, less when they are not).
        for _ in range(6):
            a = move.acceleration * sign
            use = max(float(np.max(a)) / accel, float(np.max(-a)) / decel, 1e-12)
            shorter = t1 * math.sqrt(use)
            if use > 0.98 or cruise > 0 or shorter * (1.0 + ratio) < min_duration_s:
                break
            trial = cls._build(distance, shorter, shorter * ratio, 0.0, impulses, step_s)
            a = trial.acceleration * sign
            over = max(float(np.max(a)) / accel, float(np.max(-a)) / decel)
            if over > 1.0 + 1e-6 or float(np.max(np.abs(trial.velocity))) > max_speed:
                break
            move, t1 = trial, shorter
        return move

    @classmethod
    def _build(
        cls,
        distance: float,
        t1: float,
        t2: float,
        cruise: float,
        impulses: tuple[tuple[float, float], ...],
        step_s: float,
    ) -> ShapedMove:
        """The move accelerating for ``t1``, cruising for ``cruise`` and braking for ``t2``,
        shaped, tabulated."""
        n = max(2, math.ceil((t1 + cruise + t2) / step_s))
        t = np.arange(n + 1) * step_s
        t3 = t1 + cruise
        a = np.where(t < t1, _plateau(np.clip(t / t1, 0, 1)), 0.0)
        a -= np.where(t >= t3, _plateau(np.clip((t - t3) / t2, 0, 1)) * t1 / t2, 0.0)
        # Normalise so the unshaped move ends at rest at exactly ``distance``.
        v = np.concatenate([[0.0], np.cumsum((a[1:] + a[:-1]) / 2) * step_s])
        v -= t / t[-1] * v[-1]
        q = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2) * step_s])
        k = distance / q[-1] if q[-1] != 0 else 0.0
        delays = [round(ti / step_s) for _, ti in impulses]
        total = n + 1 + delays[-1]
        shaped = [np.zeros(total) for _ in range(3)]
        for (amp, _), d in zip(impulses, delays, strict=True):
            for out, x in zip(shaped, (q, v, a), strict=True):
                out[d : d + n + 1] += amp * k * x
            shaped[0][d + n + 1 :] += amp * k * q[-1]
        shaped[0][-1] = distance
        return cls(distance, step_s, shaped[0], shaped[1], shaped[2], impulses)

    @property
    def end_s(self) -> float:
        """When the shaped move is over (s)."""
        return (self.position.size - 1) * self.step_s

    def at(self, t_s: float) -> tuple[float, float, float]:
        """``(q, q', q'')`` at ``t_s`` after the start (u, u/s, u/s^2), linearly interpolated.

        Parameters
        ----------
        t_s : float
            Time since the start (s).
        """
        if t_s <= 0.0:
            return 0.0, 0.0, 0.0
        x = t_s / self.step_s
        i = int(x)
        if i >= self.position.size - 1:
            return self.distance, 0.0, 0.0
        f = x - i
        p, v, a = self.position, self.velocity, self.acceleration
        return (
            float(p[i] + f * (p[i + 1] - p[i])),
            float(v[i] + f * (v[i + 1] - v[i])),
            float(a[i] + f * (a[i + 1] - a[i])),
        )
