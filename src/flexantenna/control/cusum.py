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

FloatArray = NDArray[np.float64]

__all__ = [
    "BASELINE_TIME_S",
    "CUSUM_DRIFT",
    "MIN_NOISE_NM",
    "MODEL_REALIZATIONS",
    "CusumTest",
    "calibrate_model_error_nm",
    "cusum_run_length",
    "noise_from_samples",
    "rest_spread_nm",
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


def rest_spread_nm(torque_nm: NDArray[np.float64]) -> float:
    """What the CUSUM test is scaled by: the larger of the reading's white noise
    (:func:`noise_from_samples`) and its spread about a straight line.  At rest the two
    agree; a rod that still rings from an earlier move (a sweep after a retract) has the
    larger spread, and the residual of the sweep that follows carries that ring, which the
    detector's free model, started from rest, does not predict.

    Parameters
    ----------
    torque_nm : ndarray, shape (n,)
        The reading over the tare, n >= 3.
    """
    y = np.asarray(torque_nm, dtype=float)
    t = np.arange(y.size, dtype=float)
    trend = np.polyval(np.polyfit(t, y, 1), t)
    return max(noise_from_samples(y), float(np.std(y - trend)))


def _peaks(
    test: CusumTest, residuals_nm: NDArray[np.float64], noise_nm: float | FloatArray
) -> FloatArray:
    """How close ``test`` comes to firing over each row of ``residuals_nm`` (a record;
    NaN samples are skipped, as the padding of a shorter one): the largest of its sum over
    ``h`` and its innovation over ``J`` until it fires (then at least 1).  Each row starts
    from the test's reset state with its own noise (one for all, or one per row): the
    recursion of :meth:`CusumTest.update`, on all rows at once."""
    r = np.asarray(residuals_nm, dtype=float)
    rows = r.shape[0]
    noise = np.maximum(np.broadcast_to(np.asarray(noise_nm, dtype=float), (rows,)), MIN_NOISE_NM)
    base, up, down = np.zeros(rows), np.zeros(rows), np.zeros(rows)
    peak = np.zeros(rows)
    alive = np.ones(rows, dtype=bool)
    h, jump, nu, gain = test.threshold, test.jump, test.drift, test.baseline_gain
    for k in range(r.shape[1]):
        x = r[:, k]
        ok = alive & np.isfinite(x)
        e = np.where(ok, (x - base) / noise, 0.0)
        up = np.where(ok, np.maximum(0.0, up + e - nu), up)
        down = np.where(ok, np.maximum(0.0, down - e - nu), down)
        stat = np.maximum(up, down)
        peak = np.where(ok, np.maximum(peak, np.maximum(stat / h, np.abs(e) / jump)), peak)
        fired = ok & ((stat > h) | (np.abs(e) > jump))
        peak = np.where(fired, np.maximum(peak, 1.0), peak)
        alive &= ~fired
        rest = ok & ~fired & (up == 0.0) & (down == 0.0)
        base = np.where(rest, base + gain * (x - base), base)
    return peak


MODEL_REALIZATIONS = 64
"""Synthetic sweeps the model error is certified on, beside the real ones: the free
model's error repeats from sweep to sweep (the motion does), the noise does not, so the
sweeps' mean residual plus fresh noise stands for sweeps not run."""


def calibrate_model_error_nm(
    residuals_nm: list[NDArray[np.float64]],
    noises_nm: list[float],
    test: CusumTest,
    *,
    margin: float = 1.3,
    realizations: int = MODEL_REALIZATIONS,
    seed: int = 0,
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
    realizations : int
        Synthetic sweeps (:data:`MODEL_REALIZATIONS`) that must come near firing no more
        often than as many sweeps of white noise alone do (near: within ``1 / margin`` of
        a threshold): the sweeps' mean residual (the model's error, which every sweep
        repeats) plus white noise at the sweeps' median noise, less the share of it the
        mean still holds (0: the real sweeps only).
    seed : int
        The synthetic noise's seed (the calibration is reproducible).
    """
    if len(residuals_nm) != len(noises_nm):
        raise ValueError("calibrate_model_error_nm: one noise per residual")
    longest = max((np.size(r) for r in residuals_nm), default=0)
    real = np.full((len(residuals_nm), longest), np.nan)
    for row, r in zip(real, residuals_nm, strict=True):
        row[: np.size(r)] = r
    noises = np.asarray(noises_nm, dtype=float)
    synthetic = _synthetic_sweeps(residuals_nm, noises_nm, realizations, seed, test, margin)

    def quiet(extra: float) -> bool:
        if np.any(_peaks(test, real, np.hypot(noises, extra)) >= 1.0 / margin):
            return False
        if synthetic is None:
            return True
        records, pure, noise = synthetic
        near = np.sum(_peaks(test, records, math.hypot(noise, extra)) >= 1.0 / margin)
        return bool(near <= pure)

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


def _synthetic_sweeps(
    residuals_nm: list[NDArray[np.float64]],
    noises_nm: list[float],
    count: int,
    seed: int,
    test: CusumTest,
    margin: float,
) -> tuple[FloatArray, int, float] | None:
    """``count`` synthetic records: the sweeps' mean residual (over their common length)
    plus white noise of variance ``sigma^2 (1 - 1/n)`` (the mean of ``n`` sweeps still
    holds ``sigma^2 / n`` of it); how many of ``count`` records of white noise alone come
    within ``1 / margin`` of firing; and ``sigma``, the sweeps' median noise."""
    if count <= 0 or not residuals_nm:
        return None
    n = min(np.size(r) for r in residuals_nm)
    if n == 0:
        return None
    mean = np.mean([np.asarray(r, dtype=float)[:n] for r in residuals_nm], axis=0)
    sigma = float(np.median(noises_nm))
    rng = np.random.default_rng(seed)
    unit = rng.normal(0.0, 1.0, size=(count, n))
    spread = math.sqrt(max(1.0 - 1.0 / len(residuals_nm), 0.0))
    pure = int(np.sum(_peaks(test, sigma * unit, sigma) >= 1.0 / margin))
    return mean + sigma * spread * unit, pure, sigma
