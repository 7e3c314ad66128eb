"""The six-axis F/T sensor model: noise, bias with drift, quantisation, range, latency."""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from ..params import SensorParams

__all__ = ["FTSensor"]

FloatArray = NDArray[np.float64]
_BLOCK = 2048


class FTSensor:
    """Turns the true six-axis load into what the DAQ reads, one sample at a time.

    Parameters
    ----------
    params : SensorParams
        The imperfections.
    sample_time_s : float
        Sampling time (s), for the drift.
    rng : numpy.random.Generator
        Source of noise, bias and drift.
    """

    def __init__(
        self, params: SensorParams, sample_time_s: float, rng: np.random.Generator
    ) -> None:
        self.params = params
        self.rng = rng
        p = params
        self._sigma = np.array([*p.noise_force_n, *([p.noise_torque_nm] * 3)])
        self._drift = np.array(
            [p.drift_force_n_per_sqrt_s] * 3 + [p.drift_torque_nm_per_sqrt_s] * 3
        ) * np.sqrt(sample_time_s)
        self._res = np.array([*p.resolution_force_n, *([p.resolution_torque_nm] * 3)])
        self._range = np.array([*p.range_force_n, *([p.range_torque_nm] * 3)])
        self._quantise = bool(np.any(self._res > 0))
        self._safe_res = np.where(self._res > 0, self._res, 1.0)
        bias_sigma = np.array([p.bias_force_n] * 3 + [p.bias_torque_nm] * 3)
        self.bias = rng.standard_normal(6) * bias_sigma
        self._noise = np.zeros((0, 6))
        self._k = 0
        self._delay: deque[FloatArray] = deque()

    def _refill(self) -> None:
        noise = self.rng.standard_normal((_BLOCK, 6)) * self._sigma
        walk = np.cumsum(self.rng.standard_normal((_BLOCK, 6)) * self._drift, axis=0)
        self._noise = noise + walk + self.bias
        self.bias = self.bias + walk[-1]
        self._k = 0

    def read(self, true_load: FloatArray) -> FloatArray:
        """One sample (shape (6,)) of the true load ``[Fx, Fy, Fz, Tx, Ty, Tz]``."""
        if self._k >= self._noise.shape[0]:
            self._refill()
        y = true_load + self._noise[self._k]
        self._k += 1
        if self._quantise:
            y = np.where(self._res > 0, np.round(y / self._safe_res) * self._safe_res, y)
        y = np.clip(y, -self._range, self._range)
        lag = self.params.latency_samples
        if lag == 0:
            return y
        self._delay.append(y)
        out: FloatArray = self._delay[0] if len(self._delay) <= lag else self._delay.popleft()
        return out
