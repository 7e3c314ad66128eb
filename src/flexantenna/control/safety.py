"""The supervisor's safety layer: every sample of stages 1-3 is checked, and a violated
limit stops the run with a named state, the sample it tripped at and the value it read.

Modelled on libfranka's reflexes and ISO 10218's stop categories:

- category 0 (``power_off``): the drives are switched off at once (a runaway motor or an
  encoder that jumped: the position cannot be trusted to drive a retract);
- category 1 (``retract_then_off``): a controlled retract on the encoders alone, then off
  (the force sensor cannot be trusted: invalid, saturated, stale, stuck, or loaded in the free
  sweep, which a drifted bias and a contact too gentle to detect both look like);
- category 2 (``retract``): a controlled retract, ending only with the rod released and the
  motors at rest (force or torque over a limit, travel, a lost contact, no contact, ...).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from .settings import FinalState
from .stage_settings import SafetySettings

__all__ = ["RANGE_MARGIN", "REACTIONS", "Reaction", "SafetyMonitor", "Trip"]

RANGE_MARGIN = 1e-9
"""A reading within this fraction of the sensor's range counts as saturated (the sensor
clips at its range, so a reading exactly at it says nothing of the true load)."""

LATE_FACTOR = 1.5
"""A sample that arrives more than 1.5 sample times after the last one means a late loop."""

Reaction = Literal["retract", "retract_then_off", "power_off"]

REACTIONS: dict[FinalState, Reaction] = {
    "speed_limit": "power_off",
    "late_loop": "retract_then_off",
    "invalid_sensor": "retract_then_off",
    "sensor_saturated": "retract_then_off",
    "sensor_stale": "retract_then_off",
    "sensor_stuck": "retract_then_off",
    "unexpected_load": "retract_then_off",
    "estimate_inconsistent": "retract_then_off",
    "link_lost": "power_off",
}
"""The stop of each state that is not a plain retract (category 2)."""


@dataclass(frozen=True)
class Trip:
    """Why a run was stopped.

    Attributes
    ----------
    state : FinalState
        The limit that tripped.
    reaction : Reaction
        The stop it called for.
    sample : int
        The index of the sample that tripped it (0: the first after ``reset``).
    time_s : float
        Its time (s).
    value : float
        What was read (units of the limit; NaN for a non-finite reading).
    limit : float
        The limit it crossed.
    """

    state: FinalState
    reaction: Reaction
    sample: int
    time_s: float
    value: float
    limit: float


class SafetyMonitor:
    """The limits of one run and the sensor's health.

    Parameters
    ----------
    settings : SafetySettings
        The limits.
    sensor_range : sequence of float, shape (6,)
        Saturation of the six F/T channels (N, N m).
    sample_time_s : float
        The loop's period (s).
    channels : sequence of int
        The F/T channels watched for a stuck value (``max_stuck_samples``): those the
        pushing axis reads.
    """

    def __init__(
        self,
        settings: SafetySettings,
        sensor_range: Sequence[float],
        sample_time_s: float,
        channels: Sequence[int] = (),
    ) -> None:
        self.settings = settings
        self._channels = tuple(channels)
        self._stuck = [0] * len(self._channels)
        self._ranges = tuple(r * (1 - RANGE_MARGIN) for r in sensor_range)
        self._ts = sample_time_s
        self._over = 0
        self._drift = 0
        self._stale = 0
        self._repeats = 0
        self._late = 0
        self._last_time: float | None = None
        self._last_ft: tuple[float, ...] | None = None

    def _trip(self, state: FinalState, sample: int, t: float, value: float, limit: float) -> Trip:
        return Trip(state, REACTIONS.get(state, "retract"), sample, t, value, limit)

    def observe(self, time_s: float, ft_raw: Sequence[float]) -> None:
        """Take note of a sample that a stage not guarded by the limits (the tare, a
        retract) saw, so that the next checked one is timed against it.

        Parameters
        ----------
        time_s : float
            Its timestamp (s).
        ft_raw : sequence of float, shape (6,)
            The F/T reading as the sensor gave it (N, N m).
        """
        self._last_time, self._last_ft = time_s, tuple(ft_raw)
        self._late = self._repeats = 0

    def check(
        self,
        sample: int,
        time_s: float,
        ft_raw: Sequence[float],
        torque_nm: float,
        force_n: float,
        travel_rad: float,
        speed_rad_s: float,
        residual_nm: float | None = None,
    ) -> Trip | None:
        """Check one sample; return the trip, or None.

        Parameters
        ----------
        sample : int
            The sample's index.
        time_s : float
            Its timestamp (s).
        ft_raw : sequence of float, shape (6,)
            The F/T reading as the sensor gave it (N, N m), before taring.
        torque_nm, force_n : float
            The axis's gravity-corrected coupling torque (N m) and shear force (N).
        travel_rad : float
            How far the sweeping axis is from where it started (rad).
        speed_rad_s : float
            The faster motor's speed from the encoders (rad/s).
        residual_nm : float, optional
            The impact detector's residual, in the free sweep only (N m).
        """
        st = self.settings
        last_t, last_ft = self._last_time, self._last_ft
        self._last_time, self._last_ft = time_s, tuple(ft_raw)
        if last_t is not None and time_s != last_t:
            # A new sample: after n repeated ones (a dropout) it comes n + 1 samples on.
            gap = time_s - last_t
            late = gap > (self._repeats + LATE_FACTOR) * self._ts
            self._late = self._late + 1 if late else 0
            lost = round(gap / self._ts) - 1 - self._repeats
            n = st.max_late_ticks
            if late and (self._late >= n or lost >= n):
                return self._trip("late_loop", sample, time_s, gap, self._ts)
            self._repeats = 0
        elif last_t is not None:
            self._repeats += 1
        repeated = last_t is not None and (time_s == last_t or tuple(ft_raw) == last_ft)
        if last_ft is not None and not repeated:
            for j, c in enumerate(self._channels):
                self._stuck[j] = self._stuck[j] + 1 if ft_raw[c] == last_ft[c] else 0
            worst = max(self._stuck, default=0)
            if worst >= st.max_stuck_samples:
                return self._trip("sensor_stuck", sample, time_s, worst, st.max_stuck_samples)
        zeroed = all(v == 0.0 for v in ft_raw)
        self._stale = self._stale + 1 if (repeated or zeroed) else 0
        if self._stale > st.max_stale_samples:
            return self._trip("sensor_stale", sample, time_s, self._stale, st.max_stale_samples)
        bad = [v for v in ft_raw if not math.isfinite(v)]
        if bad:
            return self._trip("invalid_sensor", sample, time_s, math.nan, math.nan)
        for v, r in zip(ft_raw, self._ranges, strict=True):
            if abs(v) >= r:
                return self._trip("sensor_saturated", sample, time_s, abs(v), r)
        if abs(speed_rad_s) > st.speed_limit_rad_s:
            return self._trip("speed_limit", sample, time_s, abs(speed_rad_s), st.speed_limit_rad_s)
        torque_over = abs(torque_nm) > st.torque_limit_nm
        if torque_over or abs(force_n) > st.force_limit_n:
            self._over += 1
            if self._over >= st.limit_samples:
                if torque_over:
                    return self._trip(
                        "force_limit", sample, time_s, abs(torque_nm), st.torque_limit_nm
                    )
                return self._trip("force_limit", sample, time_s, abs(force_n), st.force_limit_n)
        else:
            self._over = 0
        if residual_nm is not None and abs(residual_nm) > st.drift_limit_nm:
            self._drift += 1
            if self._drift >= st.limit_samples:
                return self._trip(
                    "unexpected_load", sample, time_s, abs(residual_nm), st.drift_limit_nm
                )
        else:
            self._drift = 0
        if abs(travel_rad) > st.angle_limit_rad:
            return self._trip("motor_limit", sample, time_s, abs(travel_rad), st.angle_limit_rad)
        return None
