"""What a run is judged by: the acceptance of a completed run (``ACCEPT_*``,
:func:`meets_acceptance`, :func:`acceptance_misses`) and the time the force stays over
its limit after a trip (:func:`over_limit_after_trip_ms`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .results import RunMetrics

__all__ = [
    "ACCEPT_CONTACT_MM",
    "ACCEPT_DELAY_MS",
    "ACCEPT_FORCE_PCT",
    "ACCEPT_SETTLING_S",
    "acceptance_misses",
    "meets_acceptance",
    "over_limit_after_trip_ms",
]


def over_limit_after_trip_ms(
    truth_time_s: NDArray[np.float64],
    force_1ms_n: NDArray[np.float64],
    limit_n: float,
    trip_time_s: float,
) -> float:
    """How long the force stays over ``limit_n`` from the trip on (ms): the samples from the
    trip to the first one back under the limit.

    Parameters
    ----------
    truth_time_s : ndarray
        Sample times (s).
    force_1ms_n : ndarray
        The 1 ms-averaged true force (N).
    limit_n : float
        The force limit (N).
    trip_time_s : float
        When the limit tripped (s); NaN without a trip.
    """
    if not math.isfinite(trip_time_s):
        return 0.0
    after = force_1ms_n[truth_time_s > trip_time_s + 1e-12] > limit_n
    under = np.flatnonzero(~after)
    n = int(under[0]) if under.size else int(after.size)
    ts = float(truth_time_s[1] - truth_time_s[0]) if truth_time_s.size > 1 else 0.0
    return n * ts * 1e3


ACCEPT_DELAY_MS, ACCEPT_CONTACT_MM, ACCEPT_FORCE_PCT, ACCEPT_SETTLING_S = 3.0, 9.5, 5.0, 0.5
"""The acceptance of a completed run: impact delay (ms), contact error (mm, 2 % of
L), force error (%), 5 % settling time (s)."""


def meets_acceptance(m: RunMetrics, *, sensor_latency_s: float = 0.0) -> bool:
    """Whether a completed run meets the acceptance (``ACCEPT_*``); the delay budget
    grows by the sensor's own latency (no detector sees a touch before its data arrives).

    Parameters
    ----------
    m : RunMetrics
        The run's metrics.
    sensor_latency_s : float
        The F/T sensor's latency (s).
    """
    return not acceptance_misses(m, sensor_latency_s=sensor_latency_s)


def acceptance_misses(m: RunMetrics, *, sensor_latency_s: float = 0.0) -> list[str]:
    """What of the acceptance a completed run missed, one phrase each (empty: none).

    Parameters
    ----------
    m : RunMetrics
        The run's metrics.
    sensor_latency_s : float
        The F/T sensor's latency (s).
    """
    delay_budget = ACCEPT_DELAY_MS + sensor_latency_s * 1e3
    checks = [
        (abs(m.force_error_pct) <= ACCEPT_FORCE_PCT,
         f"force error {m.force_error_pct:+.1f} % (budget {ACCEPT_FORCE_PCT:g} %)"),
        (0 <= m.impact_delay_ms <= delay_budget,
         f"impact detected {m.impact_delay_ms:.2f} ms after the touch (budget {delay_budget:g})"),
        (abs(m.contact_error_mm) <= ACCEPT_CONTACT_MM,
         f"contact error {m.contact_error_mm:+.1f} mm (budget {ACCEPT_CONTACT_MM:g})"),
        (m.settling_time_s <= ACCEPT_SETTLING_S,
         f"settling {m.settling_time_s:.2f} s (budget {ACCEPT_SETTLING_S:g})"),
    ]  # fmt: skip
    return [why for ok, why in checks if not ok]
