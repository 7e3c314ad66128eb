"""One load on the contact, read over a window: the levels of the torque, the shear force
and the motor angle under the ring of the pinned mode (decaying, fitted and taken out) and
a creep, with their standard errors and the covariance of their errors
(:mod:`.channels` makes the lever arm and the compliance of two of them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["LoadLevel", "interpolated_level", "levels_through_ring", "load_level"]

FloatArray = NDArray[np.float64]

_DECAYS = 10
"""Decay rates the ring's fit tries (a geometric grid up to 0.3 of its frequency)."""


@dataclass(frozen=True)
class LoadLevel:
    """One static load on the contact: the levels of the three signals, with their
    standard errors.

    Attributes
    ----------
    torque_nm, torque_std_nm : float
        The coupling torque's level (N m).
    force_n, force_std_n : float
        The shear force's level (N).
    angle_rad, angle_std_rad : float
        The motor angle's level (rad).
    samples : int
        How many samples the window held.
    torque_force_corr, torque_angle_corr : float
        The correlation of the torque's error with the force's and the angle's (from the
        residuals: a fluctuation of the load moves the three together).
    """

    torque_nm: float
    torque_std_nm: float
    force_n: float
    force_std_n: float
    angle_rad: float
    angle_std_rad: float
    samples: int
    torque_force_corr: float = 0.0
    torque_angle_corr: float = 0.0


def levels_through_ring(
    signals: FloatArray, sample_time_s: float, w_rad_s: float
) -> tuple[FloatArray, FloatArray]:
    """The levels of the signals of one window at its middle, under the same decaying ring
    at ``w_rad_s``, and their standard errors.

    Each signal is fitted by least squares with ``c + d (t - t_mid) + e (t - t_mid)^2 +
    exp(-s t) (a cos wt + b sin wt)``: the quadratic takes up a load that still creeps (the
    motor's loop settling against the contact), so that every signal is read at the same
    instant, ``t_mid``; the decay ``s`` is one for all the signals, from a grid, the one
    that leaves the least residual summed over the signals (each relative to its own
    spread).  The noise is taken white in time, from each residual (:func:`load_level` also
    takes the residuals' covariance across the signals).  Without a frequency (NaN) the
    ring is left out.

    Parameters
    ----------
    signals : ndarray, shape (n, m)
        The window's ``m`` signals, n >= 4 samples.
    sample_time_s : float
        Sampling time (s).
    w_rad_s : float
        The ring's frequency (rad/s), or NaN.
    """
    y = np.asarray(signals, dtype=float)
    if y.ndim != 2 or y.shape[0] < 4:
        raise ValueError(f"levels_through_ring: signals of shape {y.shape}; (n >= 4, m) needed")
    levels, cov = _fit_levels(y, sample_time_s, w_rad_s)
    return levels, np.sqrt(np.diag(cov))


def _fit_levels(
    signals: FloatArray, sample_time_s: float, w_rad_s: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`levels_through_ring`'s levels and their errors' covariance across the signals
    (from the residuals' covariance, the noise taken white in time)."""
    y = np.asarray(signals, dtype=float)
    n = y.shape[0]
    t = np.arange(n) * sample_time_s
    u = t - t[-1] / 2
    base = [np.ones(n), u, u * u]
    with_ring = math.isfinite(w_rad_s) and w_rad_s > 0 and n >= 8
    decays = [0.0, *np.geomspace(0.2, 0.3 * w_rad_s, _DECAYS)] if with_ring else []
    bases = [np.column_stack(base)] + [
        np.column_stack(
            [*base, np.exp(-d * t) * np.cos(w_rad_s * t), np.exp(-d * t) * np.sin(w_rad_s * t)]
        )
        for d in decays
    ]
    spread = np.maximum(np.var(y, axis=0), np.finfo(float).tiny)
    best: tuple[float, FloatArray, FloatArray] | None = None  # score, levels, covariance
    for a in bases:
        try:
            inv = np.linalg.inv(a.T @ a)
        except np.linalg.LinAlgError:
            continue
        coef = inv @ (a.T @ y)
        r = y - a @ coef
        noise_cov = (r.T @ r) / max(n - a.shape[1], 1)
        score = float(np.sum(np.diag(noise_cov) / spread))
        if best is None or score < best[0]:
            best = (score, coef[0], noise_cov * inv[0, 0])
    assert best is not None  # (the quadratic alone is well posed for n >= 4)
    return best[1], best[2]


def load_level(
    torque_nm: FloatArray,
    force_n: FloatArray,
    angle_rad: FloatArray,
    sample_time_s: float,
    w_rad_s: float,
) -> LoadLevel:
    """The three signals' levels over one window (:func:`levels_through_ring`).

    Parameters
    ----------
    torque_nm, force_n, angle_rad : ndarray, shape (n,)
        The coupling torque (N m), shear force (N) and motor angle (rad) over the window.
    sample_time_s : float
        Sampling time (s).
    w_rad_s : float
        The ring's frequency (rad/s), or NaN.
    """
    sizes = {np.size(torque_nm), np.size(force_n), np.size(angle_rad)}
    if len(sizes) != 1:
        raise ValueError(f"load_level: the three signals differ in length ({sorted(sizes)})")
    y = np.column_stack([torque_nm, force_n, angle_rad])
    if y.shape[0] < 4:
        raise ValueError(f"load_level: {y.shape[0]} samples; 4 or more needed")
    levels, cov = _fit_levels(y, sample_time_s, w_rad_s)
    errors = np.sqrt(np.diag(cov))
    return LoadLevel(
        float(levels[0]), float(errors[0]), float(levels[1]), float(errors[1]),
        float(levels[2]), float(errors[2]), samples=int(np.size(torque_nm)),
        torque_force_corr=_corr(cov, errors, 1), torque_angle_corr=_corr(cov, errors, 2),
    )  # fmt: skip


def _corr(cov: FloatArray, errors: FloatArray, j: int) -> float:
    """The correlation of signal 0's error with signal ``j``'s (0 where either is 0)."""
    scale = float(errors[0] * errors[j])
    return float(np.clip(cov[0, j] / scale, -1.0, 1.0)) if scale > 0 else 0.0


def interpolated_level(before: LoadLevel, after: LoadLevel, fraction: float) -> LoadLevel:
    """One load measured twice, before and after another, interpolated to the other's
    instant: a drift of the sensor's bias (or a creep of the contact) that is linear in
    time cancels in the difference from the other load.

    Parameters
    ----------
    before, after : LoadLevel
        The same load, measured before and after.
    fraction : float
        Where the other load's instant lies between theirs (0: at ``before``'s, 1: at
        ``after``'s).
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"interpolated_level: fraction={fraction!r} must lie in [0, 1]")
    u, v = 1.0 - fraction, fraction

    def mix(x: float, y: float) -> float:
        return u * x + v * y

    def spread(x: float, y: float) -> float:
        return math.hypot(u * x, v * y)

    torque = spread(before.torque_std_nm, after.torque_std_nm)
    force = spread(before.force_std_n, after.force_std_n)
    angle = spread(before.angle_std_rad, after.angle_std_rad)

    def corr(x: LoadLevel, y: LoadLevel, other: float, cx: float, cy: float) -> float:
        # The mixed covariance over the mixed deviations.
        cov = u * u * cx * x.torque_std_nm + v * v * cy * y.torque_std_nm
        return 0.0 if torque * other == 0 else cov / (torque * other)

    return LoadLevel(
        mix(before.torque_nm, after.torque_nm), torque,
        mix(before.force_n, after.force_n), force,
        mix(before.angle_rad, after.angle_rad), angle,
        samples=before.samples + after.samples,
        torque_force_corr=corr(
            before, after, force,
            before.torque_force_corr * before.force_std_n,
            after.torque_force_corr * after.force_std_n,
        ),
        torque_angle_corr=corr(
            before, after, angle,
            before.torque_angle_corr * before.angle_std_rad,
            after.torque_angle_corr * after.angle_std_rad,
        ),
    )  # fmt: skip
