"""The six-axis F/T sensor model: noise, bias with drift, quantisation, range, latency."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator

import numpy as np

from ..params import SensorParams

__all__ = ["FTSensor"]

_BLOCK = 2048
_CHUNKS = 32
"""The next block of noise is drawn in ``2 _CHUNKS`` pieces spread over the present one (a
piece every ``_BLOCK / (2 _CHUNKS)`` samples), not in one go at the sample that needs it:
a real-time loop would stall there."""
_EVERY = _BLOCK // (2 * _CHUNKS)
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
        self._res = (*p.resolution_force_n, *([p.resolution_torque_nm] * 3))
        self._range = (*p.range_force_n, *([p.range_torque_nm] * 3))
        self._quantised = all(r > 0.0 for r in self._res)
        self._lag = p.latency_samples
        bias_sigma = np.array([p.bias_force_n] * 3 + [p.bias_torque_nm] * 3)
        self.bias = rng.standard_normal(6) * bias_sigma
        self._noise: list[list[float]] = []
        self._k = 0
        self._delay: deque[Reading] = deque()
        self._pending: Iterator[None] | None = None  # drawing the next block
        self._ready: tuple[list[list[float]], np.ndarray] | None = None

    def _next_block(self) -> Iterator[None]:
        """Draw the next block, pausing after each piece: noise, then the drift's steps,
        each from the generator in the order one draw of the block takes them, and the
        drift's running sum carried across pieces, so that the numbers are those of one
        go.  Leaves the rows (with the bias) and the drift's last value in ``_ready``."""
        n = _BLOCK // _CHUNKS
        noise = []
        for _ in range(_CHUNKS):
            noise.append(self.rng.standard_normal((n, 6)) * self._sigma)
            yield
        rows: list[list[float]] = []
        walk = np.cumsum(self.rng.standard_normal((n, 6)) * self._drift, axis=0)
        for j in range(_CHUNKS):
            if j:
                steps = self.rng.standard_normal((n, 6)) * self._drift
                walk = np.cumsum(np.vstack([walk[-1:], steps]), axis=0)[1:]
            rows += (noise[j] + walk + self.bias).tolist()
            yield
        self._ready = (rows, walk[-1])

    def _refill(self) -> None:
        """The block drawn during the last one becomes the present one (the first is
        drawn now), and the next one starts."""
        for _ in self._pending if self._pending is not None else self._next_block():
            pass
        assert self._ready is not None
        self._noise, last = self._ready
        self.bias = self.bias + last
        self._ready = None
        self._pending = self._next_block()
        self._k = 0

    def read(self, true_load: tuple[float, ...]) -> Reading:
        """One sample ``(Fx, Fy, Fz, Tx, Ty, Tz)`` of the true load (N, N m)."""
        k = self._k
        if k >= len(self._noise):
            self._refill()
            k = 0
        self._k = k + 1
        if k % _EVERY == _EVERY // 2 and self._pending is not None:
            next(self._pending, None)  # a piece of the next block
        noise = self._noise[k]
        y: Reading
        if not math.isfinite(sum(true_load)):  # a diverged simulation: no reading (NaN),
            y = (math.nan,) * 6  # which the safety layer stops on as an invalid sensor
        elif self._quantised:  # every channel: the loop below unrolled (it runs every sample)
            r0, r1, r2, r3, r4, r5 = self._res
            l0, l1, l2, l3, l4, l5 = self._range
            a = round((true_load[0] + noise[0]) / r0) * r0
            b = round((true_load[1] + noise[1]) / r1) * r1
            c = round((true_load[2] + noise[2]) / r2) * r2
            d = round((true_load[3] + noise[3]) / r3) * r3
            e = round((true_load[4] + noise[4]) / r4) * r4
            f = round((true_load[5] + noise[5]) / r5) * r5
            y = (
                l0 if a > l0 else (-l0 if a < -l0 else a),
                l1 if b > l1 else (-l1 if b < -l1 else b),
                l2 if c > l2 else (-l2 if c < -l2 else c),
                l3 if d > l3 else (-l3 if d < -l3 else d),
                l4 if e > l4 else (-l4 if e < -l4 else e),
                l5 if f > l5 else (-l5 if f < -l5 else f),
            )
        else:
            out = []
            for v, n, res, lim in zip(true_load, noise, self._res, self._range, strict=True):
                v += n
                if res > 0.0:
                    v = round(v / res) * res
                out.append(lim if v > lim else (-lim if v < -lim else v))
            y = (out[0], out[1], out[2], out[3], out[4], out[5])
        lag = self._lag
        if lag == 0:
            return y
        self._delay.append(y)
        return self._delay[0] if len(self._delay) <= lag else self._delay.popleft()
