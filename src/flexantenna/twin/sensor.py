"""The six-axis F/T sensor model: noise, bias with drift, quantisation, range, latency."""

from __future__ import annotations

from collections import deque

import numpy as np

from ..params import SensorParams

__all__ = ["FTSensor"]

_BLOCK = 2048
Reading = tuple[float, float, float, float, float, float]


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
        self._res = [*p.resolution_force_n, *([p.resolution_torque_nm] * 3)]
        self._range = [*p.range_force_n, *([p.range_torque_nm] * 3)]
        bias_sigma = np.array([p.bias_force_n] * 3 + [p.bias_torque_nm] * 3)
        self.bias = rng.standard_normal(6) * bias_sigma
        self._noise: list[list[float]] = []
        self._k = 0
        self._delay: deque[Reading] = deque()

    def _refill(self) -> None:
        noise = self.rng.standard_normal((_BLOCK, 6)) * self._sigma
        walk = np.cumsum(self.rng.standard_normal((_BLOCK, 6)) * self._drift, axis=0)
        self._noise = (noise + walk + self.bias).tolist()
        self.bias = self.bias + walk[-1]
        self._k = 0

    def read(self, true_load: tuple[float, ...]) -> Reading:
        """One sample ``(Fx, Fy, Fz, Tx, Ty, Tz)`` of the true load (N, N m)."""
        if self._k >= len(self._noise):
            self._refill()
        noise = self._noise[self._k]
        self._k += 1
        out = []
        for v, n, res, lim in zip(true_load, noise, self._res, self._range, strict=True):
            v += n
            if res > 0.0:
                v = round(v / res) * res
            out.append(lim if v > lim else (-lim if v < -lim else v))
        y: Reading = (out[0], out[1], out[2], out[3], out[4], out[5])
        lag = self.params.latency_samples
        if lag == 0:
            return y
        self._delay.append(y)
        return self._delay[0] if len(self._delay) <= lag else self._delay.popleft()
