"""The CUSUM impact test (``detector = "cusum"``): Page's two-sided CUSUM with a jump test
on the free-model residual's innovations, in units of the measured noise, its thresholds
from a false-alarm rate (Siegmund's approximation of the run length, the Gaussian tail),
and the calibration of the free model's own error on free sweeps."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq
from scipy.special import ndtri

from ..errors import UserError

__all__ = [
    "BASELINE_TIME_S",
    "CUSUM_DRIFT",
    "MIN_NOISE_NM",
    "CusumTest",
    "calibrate_model_error_nm",
    "cusum_run_length",
    "noise_from_samples",
]

CUSUM_DRIFT = 1.0
"""The CUSUM's reference value ``nu`` (noise units): tuned to a shift of 2 sigma."""
BASELINE_TIME_S = 0.05
"""Time constant of the baseline the innovations are taken from (s): slower than an
impact's rise (1-3 ms), faster than the free model's error over a sweep."""
MIN_NOISE_NM = 1e-6
"""Floor of the measured torque noise (N m): a reading that never changed (a simulation
without noise) would otherwise make every model error an impact."""


def cusum_run_length(threshold: float, drift: float) -> float:
    """Mean number of samples to a false alarm of a one-sided CUSUM on unit Gaussian
    increments (Siegmund's approximation).

    Parameters
    ----------
    threshold : float
        ``h`` (noise units).
    drift : float
        ``nu`` (noise units), > 0.
    """
    b = 2.0 * drift * (threshold + 1.166)
    return (math.exp(b) - b - 1.0) / (2.0 * drift**2)


@dataclass
class CusumTest:
    """A two-sided CUSUM with a jump test on the residual's innovations (noise units).

    Parameters
    ----------
    threshold : float
        ``h``: the CUSUM fires when either sum exceeds it.
    jump : float
        One innovation beyond this fires at once.
    drift : float
        ``nu``, subtracted from each innovation before it is summed.
    baseline_gain : float
        Weight of each new residual in the baseline (``Ts / BASELINE_TIME_S``); the
        baseline holds while a sum is building.
    """

    threshold: float
    jump: float
    drift: float = CUSUM_DRIFT
    baseline_gain: float = 0.02
    noise_nm: float = field(default=math.nan, init=False)
    statistic: float = field(default=0.0, init=False)
    innovation: float = field(default=0.0, init=False)
    _baseline: float = field(default=0.0, init=False, repr=False)
    _up: float = field(default=0.0, init=False, repr=False)
    _down: float = field(default=0.0, init=False, repr=False)

    @classmethod
    def for_rate(cls, false_alarm_rate_per_s: float, sample_time_s: float) -> CusumTest:
        """The test whose false alarms in free motion come at ``false_alarm_rate_per_s``:
        half of it from the two sums, half from the jump test.

        Parameters
        ----------
        false_alarm_rate_per_s : float
            The design rate (1/s), > 0.
        sample_time_s : float
            The sampling time (s).
        """
        p = false_alarm_rate_per_s * sample_time_s  # per sample
        run = 4.0 / p  # each of the two sums gets a quarter of the budget
        h = brentq(lambda h: cusum_run_length(h, CUSUM_DRIFT) - run, 0.0, 200.0)
        return cls(
            threshold=float(h),
            jump=float(-ndtri(p / 4.0)),  # both tails share the other half
            baseline_gain=min(1.0, sample_time_s / BASELINE_TIME_S),
        )

    def set_noise(self, noise_nm: float) -> None:
        """Set the torque noise the innovations are scaled by (N m).

        Parameters
        ----------
        noise_nm : float
            The standard deviation of one sample (N m).
        """
        self.noise_nm = max(float(noise_nm), MIN_NOISE_NM) if math.isfinite(noise_nm) else math.nan
        # The reading is tared at rest, where the free model predicts no torque: the
        # residual starts about zero.
        self._baseline = 0.0
        self._up = self._down = self.statistic = 0.0

    def update(self, residual_nm: float) -> bool:
        """Feed one residual; True when the test fires.

        Parameters
        ----------
        residual_nm : float
            The free-model residual (N m).
        """
        if not math.isfinite(self.noise_nm):
            raise RuntimeError("CusumTest: set_noise() before update()")
        e = self.innovation = (residual_nm - self._baseline) / self.noise_nm
        self._up = max(0.0, self._up + e - self.drift)
        self._down = max(0.0, self._down - e - self.drift)
        self.statistic = max(self._up, self._down)
        if self._up == 0.0 and self._down == 0.0:
            self._baseline += self.baseline_gain * (residual_nm - self._baseline)
        return self.statistic > self.threshold or abs(e) > self.jump


def noise_from_samples(torque_nm: NDArray[np.float64]) -> float:
    """The white noise of a reading at rest (N m): the spread of its first differences
    over root 2, blind to a slow drift.

    Parameters
    ----------
    torque_nm : ndarray, shape (n,)
        The reading, n >= 3.
    """
    return float(np.std(np.diff(np.asarray(torque_nm, dtype=float)))) / math.sqrt(2.0)


def _peak(test: CusumTest, residual_nm: NDArray[np.float64], noise_nm: float) -> float:
    """How close ``test`` comes to firing over one record: the largest of its sum over
    ``h`` and its innovation over ``J`` (1: it fires)."""
    test.set_noise(noise_nm)
    peak = 0.0
    for r in residual_nm:
        if not math.isfinite(r):
            continue
        fired = test.update(float(r))
        peak = max(peak, test.statistic / test.threshold, abs(test.innovation) / test.jump)
        if fired:
            return max(peak, 1.0)
    return peak


def calibrate_model_error_nm(
    residuals_nm: list[NDArray[np.float64]],
    noises_nm: list[float],
    test: CusumTest,
    *,
    margin: float = 1.3,
) -> float:
    """The smallest model error (N m) that, added in quadrature to each free sweep's
    measured noise, keeps ``test`` below ``1 / margin`` of its thresholds over every free
    sweep (a few sweeps certify little: the margin is on how near the test came, not on
    whether it fired).

    The CUSUM test is designed for white noise about a slowly moving baseline; a free
    model that is wrong (a tip mass it does not know, a density off) leaves a residual
    that oscillates at the rod's first free mode, which the test would take for an
    impact.  0 when the sweeps are quiet at the measured noise alone.

    Parameters
    ----------
    residuals_nm : list of ndarray
        The free-model residual over each free sweep (N m).
    noises_nm : list of float
        Each sweep's noise, measured over its tare (N m).
    test : CusumTest
        The test (its thresholds; its state is reset here).
    margin : float
        Safety factor, >= 1.
    """

    def quiet(extra: float) -> bool:
        return all(
            _peak(test, r, math.hypot(n, extra)) < 1.0 / margin
            for r, n in zip(residuals_nm, noises_nm, strict=True)
        )

    if quiet(0.0):
        return 0.0
    hi = max(max(noises_nm, default=MIN_NOISE_NM), MIN_NOISE_NM)
    while not quiet(hi):
        hi *= 2.0
        if hi > 1.0:
            raise UserError(
                "calibrating the CUSUM test: a free sweep's residual reached 1 N m above its "
                "noise (an object in the way? the calibration needs free air)"
            )
    lo = 0.0
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if quiet(mid) else (mid, hi)
    return hi
