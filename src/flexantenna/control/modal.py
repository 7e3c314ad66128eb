"""Damped modes fitted to a short record: nonlinear least squares by variable projection.

The hold window's torque and force ring at the same frequencies (the rod pinned at the
contact) on top of a slowly varying static load.  Each channel ``c`` is modelled as

    y_c(t) = sum_r b_cr g_r(t) + sum_j exp(-s_j t) (a_cj cos w_j t + a'_cj sin w_j t)

with known regressors ``g_r`` (a constant, a ramp, the motor angle) and the decays ``s_j``
and frequencies ``w_j`` shared by all channels.  For given ``(w, s)`` the model is linear in
the amplitudes, which are projected out (Golub and Pereyra's variable projection): the
nonlinear search runs over ``2 m`` numbers only.  numpy and scipy provide the linear algebra
and the trust-region search (:func:`scipy.optimize.least_squares`), not the model.

The covariance of ``(w, s)`` is the inverse Gauss-Newton Hessian of the weighted residual
scaled by its measured variance: at the solution it is the Cramer-Rao bound of white
Gaussian noise (:func:`damped_mode_crb` computes that bound independently, from the Fisher
information of the full model).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

__all__ = ["ModeFit", "damped_mode_crb", "fit_damped_modes", "mode_basis"]

FloatArray = NDArray[np.float64]

MAX_DAMPING_RATIO = 0.3
"""The search keeps each decay below this fraction of its frequency: a ring that dies in a
period or two is not a mode the window can resolve."""


@dataclass(frozen=True)
class ModeFit:
    """Damped modes fitted to one or more channels.

    Attributes
    ----------
    frequencies_rad_s : ndarray, shape (m,)
        The damped frequencies ``w_j`` (rad/s).
    decays_1_s : ndarray, shape (m,)
        The decay rates ``s_j`` (1/s).
    frequency_std_rad_s : ndarray, shape (m,)
        Standard deviation of each frequency (rad/s), from the fit's covariance.
    amplitudes : ndarray, shape (channels, m)
        Each mode's initial amplitude in each channel (the channel's unit).
    regressor_coefficients : ndarray, shape (channels, r)
        The coefficients of the regressors.
    residual_std : ndarray, shape (channels,)
        The rms residual of each channel (its unit).
    """

    frequencies_rad_s: FloatArray
    decays_1_s: FloatArray
    frequency_std_rad_s: FloatArray
    amplitudes: FloatArray
    regressor_coefficients: FloatArray
    residual_std: FloatArray

    @property
    def snr(self) -> FloatArray:
        """Each mode's initial amplitude over its channel's residual (channels, m)."""
        return self.amplitudes / self.residual_std[:, None]


def mode_basis(
    t_s: FloatArray, frequencies_rad_s: FloatArray, decays_1_s: FloatArray
) -> FloatArray:
    """The columns ``exp(-s t) cos w t`` and ``exp(-s t) sin w t`` of each mode (n, 2 m).

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        The sample times (s), from the record's start.
    frequencies_rad_s, decays_1_s : ndarray, shape (m,)
        The modes.
    """
    env = np.exp(-np.outer(t_s, decays_1_s))
    phase = np.outer(t_s, frequencies_rad_s)
    out = np.empty((t_s.size, 2 * frequencies_rad_s.size))
    out[:, 0::2] = env * np.cos(phase)
    out[:, 1::2] = env * np.sin(phase)
    return out


def _check(signals: FloatArray, regressors: FloatArray, weights: FloatArray, modes: int) -> None:
    n = signals.shape[1]
    if regressors.shape[0] != n:
        raise ValueError(f"regressors have {regressors.shape[0]} rows, the signals {n} samples")
    if weights.shape != (signals.shape[0],) or np.any(~(weights > 0)):
        raise ValueError("weights must be one positive number per channel")
    if n <= regressors.shape[1] + 2 * modes + 2:
        raise ValueError(
            f"{n} samples cannot fit {modes} modes and {regressors.shape[1]} regressors"
        )


def fit_damped_modes(
    signals: FloatArray,
    sample_time_s: float,
    initial_rad_s: Sequence[float],
    *,
    regressors: FloatArray | None = None,
    weights: Sequence[float] | None = None,
    initial_damping_ratio: float = 0.02,
    bounds_rad_s: Sequence[tuple[float, float]] | None = None,
) -> ModeFit:
    """Fit damped modes, shared by every channel, to ``signals`` (variable projection).

    Parameters
    ----------
    signals : ndarray, shape (channels, n) or (n,)
        The records, uniformly sampled.
    sample_time_s : float
        Sampling time (s).
    initial_rad_s : sequence of float
        A starting frequency for each mode (rad/s), e.g. from spectral peaks.
    regressors : ndarray, shape (n, r), optional
        Known slowly varying components (default: a constant and a ramp).
    weights : sequence of float, optional
        One weight per channel, e.g. the inverse of its noise (default 1).
    initial_damping_ratio : float
        Starting damping ratio of every mode.
    bounds_rad_s : sequence of (float, float), optional
        Where each frequency may go (rad/s); default: anywhere below the Nyquist frequency.
    """
    y = np.atleast_2d(np.asarray(signals, dtype=float))
    n = y.shape[1]
    t: FloatArray = np.arange(n, dtype=np.float64) * sample_time_s
    g = (
        np.column_stack([np.ones(n), t / max(t[-1], sample_time_s)])
        if regressors is None
        else regressors
    )
    g = np.asarray(g, dtype=float)
    w0 = np.asarray(initial_rad_s, dtype=float)
    m = w0.size
    wts = np.ones(y.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    _check(y, g, wts, m)
    yw = y * wts[:, None]
    nyquist = math.pi / sample_time_s

    def design(theta: FloatArray) -> FloatArray:
        th = np.asarray(theta, dtype=np.float64)
        out: FloatArray = np.hstack([g, mode_basis(t, th[:m], th[m:])])
        return out

    def residual(theta: FloatArray) -> FloatArray:
        q, _ = np.linalg.qr(design(theta))
        r: FloatArray = (yw - (yw @ q) @ q.T).ravel()
        return r

    if bounds_rad_s is None:
        w_lo, w_hi = np.full(m, 0.05 * w0.min()), np.full(m, nyquist)
    else:
        w_lo, w_hi = (np.asarray(b, dtype=float) for b in zip(*bounds_rad_s, strict=True))
    lower = np.concatenate([w_lo, np.zeros(m)])
    upper = np.concatenate([w_hi, MAX_DAMPING_RATIO * w_hi])
    start = np.concatenate([w0, initial_damping_ratio * w0])
    start = np.clip(start, lower + 1e-9, upper - 1e-9)
    sol = least_squares(
        residual, start, bounds=(lower, upper), x_scale=np.maximum(start, 1.0), method="trf"
    )
    theta = np.asarray(sol.x, dtype=np.float64)
    a = design(theta)
    coef, *_ = np.linalg.lstsq(a, y.T, rcond=None)
    res = y - (a @ coef).T
    dof = max(y.size - y.shape[0] * a.shape[1] - 2 * m, 1)
    s2 = float(np.sum((res * wts[:, None]) ** 2)) / dof
    jac = np.asarray(sol.jac, dtype=np.float64)
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
        std = np.sqrt(np.clip(np.diag(cov)[:m], 0.0, None))
    except np.linalg.LinAlgError:
        std = np.full(m, math.inf)
    r = g.shape[1]
    modal = coef[r:].T  # (channels, 2 m)
    amps = np.hypot(modal[:, 0::2], modal[:, 1::2])
    return ModeFit(
        frequencies_rad_s=theta[:m].copy(),
        decays_1_s=theta[m:].copy(),
        frequency_std_rad_s=std,
        amplitudes=amps,
        regressor_coefficients=coef[:r].T.copy(),
        residual_std=np.sqrt(np.mean(res**2, axis=1)),
    )


def damped_mode_crb(
    amplitude: float,
    frequency_rad_s: float,
    decay_1_s: float,
    noise_std: float,
    n_samples: int,
    sample_time_s: float,
) -> float:
    """Cramer-Rao bound on the standard deviation of the frequency of one damped sinusoid
    ``A exp(-s t) cos(w t)`` plus a constant, in white Gaussian noise (rad/s).

    The bound is the inverse Fisher information of the five parameters (offset,
    amplitude, phase, frequency, decay), from the model's analytic derivatives: a route
    independent of :func:`fit_damped_modes`.

    Parameters
    ----------
    amplitude : float
        ``A`` (the signal's unit).
    frequency_rad_s : float
        ``w`` (rad/s).
    decay_1_s : float
        ``s`` (1/s).
    noise_std : float
        Standard deviation of the noise per sample (the signal's unit).
    n_samples : int
        Record length.
    sample_time_s : float
        Sampling time (s).
    """
    t = np.arange(n_samples) * sample_time_s
    env = amplitude * np.exp(-decay_1_s * t)
    c, s = np.cos(frequency_rad_s * t), np.sin(frequency_rad_s * t)
    d = np.column_stack(
        [
            np.ones_like(t),  # offset
            env / amplitude * c,  # amplitude
            -env * s,  # phase
            -env * t * s,  # frequency
            -env * t * c,  # decay
        ]
    )
    fisher = d.T @ d / noise_std**2
    return float(math.sqrt(np.linalg.inv(fisher)[3, 3]))
