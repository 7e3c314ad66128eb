"""The static channels along the press: the lever arm and the rotational compliance as
slopes while the motor turns onto the object, not as differences between two settled loads.

Pinned at ``lc`` on a rigid object, the rod's quasi-static response to a turn of the motor
is linear: the base torque follows the angle through the compliance, ``d tau = d theta /
C``, and the shear follows the torque through the lever arm, ``d F = d tau / lc``.  A turn
slow against the pinned ring but spanning a few of its periods carries both, under the ring
the turn itself excites.  Each slope is one least-squares fit of the window, ``y = c + s x
+ exp(-d t) (a cos wt + b sin wt)``, with the ring's frequency and decay from a grid over
the band the pinned frequencies span (the pair that leaves the least residual); the
quantity in error (the torque against the angle, the force against the torque) is the
regressand.  On the
elevation the weight's sag at the contact, which changes with ``cos theta`` along the turn,
is given back to the angle sample by sample (:func:`~.channels.weight_shift_rad`).

The estimate is ready at the turn's end, without settling twice; docs/estimation.md gives
its errors and how soon.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .channels import StaticChannels, channels_from_ratios, weight_shift_rad
from .levels import LoadLevel

__all__ = ["RAMP_COMPLIANCE_FLOOR", "RAMP_PERIODS", "ramp_channels", "slope_through_ring"]

FloatArray = NDArray[np.float64]

RAMP_PERIODS = 2.5
"""The turn spans at least this many periods of the pinned ring: shorter, the ring and the
turn's own slope cannot be told apart."""
RAMP_COMPLIANCE_FLOOR = 3e-4
"""Relative error of the compliance along a turn beyond what its fit reports: something of
the turn's dynamics that the quasi-static slope leaves in; with it the errors over the
deviations have unit spread on one repetition of the twin's fine grid (docs/estimation.md
gives the bias and the spread)."""
_FREQUENCIES = 25
_REFINE = 9
_DECAYS = 8


def slope_through_ring(
    y: FloatArray,
    x: FloatArray,
    sample_time_s: float,
    band_rad_s: tuple[float, float],
) -> tuple[float, float]:
    """The slope of ``y`` against ``x`` over one window, under a decaying ring whose
    frequency lies in a band, and its standard error (the noise in ``y`` taken white, from
    the residual).

    The ring's frequency is looked for on a geometric grid over the band, then about the
    best of it; its decay on a grid up to 0.3 of it (and none); the pair that leaves the
    least residual is taken.

    Parameters
    ----------
    y, x : ndarray, shape (n,)
        The regressand and the regressor, n >= 8 samples.
    sample_time_s : float
        Sampling time (s).
    band_rad_s : (float, float)
        Where the ring's frequency may lie (rad/s); an empty or non-finite band: no ring.
    """
    y, x = np.asarray(y, dtype=float), np.asarray(x, dtype=float)
    n = y.size
    if x.size != n or n < 8:
        raise ValueError(f"slope_through_ring: {n} and {x.size} samples; 8 or more of each needed")
    t = np.arange(n) * sample_time_s
    base = [np.ones(n), x - float(np.mean(x))]

    def fit(a: FloatArray) -> tuple[float, float, float] | None:
        coef, _, rank, _ = np.linalg.lstsq(a, y, rcond=None)
        if rank < a.shape[1]:
            return None
        r = y - a @ coef
        ss = float(r @ r)
        inv = np.linalg.inv(a.T @ a)
        return ss, float(coef[1]), math.sqrt(ss / max(n - a.shape[1], 1) * inv[1, 1])

    def best_of(ws: FloatArray) -> tuple[tuple[float, float, float] | None, float]:
        best, best_w = None, math.nan
        for w in ws:
            for d in (0.0, *np.geomspace(0.5, 0.3 * w, _DECAYS - 1)):
                ring = np.exp(-d * t)
                got = fit(np.column_stack([*base, ring * np.cos(w * t), ring * np.sin(w * t)]))
                if got is not None and (best is None or got[0] < best[0]):
                    best, best_w = got, float(w)
        return best, best_w

    lo, hi = band_rad_s
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        plain = fit(np.column_stack(base))
        return (plain[1], plain[2]) if plain is not None else (math.nan, math.nan)
    coarse = np.geomspace(lo, hi, _FREQUENCIES)
    step = (hi / lo) ** (1.0 / (_FREQUENCIES - 1))
    _, w0 = best_of(coarse)
    if not math.isfinite(w0):
        return math.nan, math.nan
    best, _ = best_of(w0 * np.geomspace(1.0 / step, step, _REFINE))
    if best is None:
        return math.nan, math.nan
    return best[1], best[2]


def _inverse(slope: float, slope_std: float) -> tuple[float, float]:
    """``1 / slope`` and its deviation; NaN unless the slope is resolved (more than three
    of its deviations from zero), as a ratio of two loads is."""
    if not (math.isfinite(slope) and abs(slope) > 3.0 * slope_std):
        return math.nan, math.nan
    return 1.0 / slope, slope_std / slope**2


def _end_level(torque: FloatArray, force: FloatArray, angle: FloatArray, last: bool) -> LoadLevel:
    """The means of a tenth of the window at one end (a record of where the turn went)."""
    m = max(1, torque.size // 10)
    sl = slice(-m, None) if last else slice(0, m)
    return LoadLevel(
        float(np.mean(torque[sl])), math.nan, float(np.mean(force[sl])), math.nan,
        float(np.mean(angle[sl])), math.nan, samples=m,
    )  # fmt: skip


def ramp_channels(
    torque_nm: FloatArray,
    force_n: FloatArray,
    angle_rad: FloatArray,
    sample_time_s: float,
    band_rad_s: tuple[float, float],
    flexural_rigidity_nm2: float,
    *,
    length_m: float = math.nan,
    weight_n_per_m: float = 0.0,
    tip_weight_n: float = 0.0,
    clamp_compliance_rad_per_nm: float = 0.0,
    flexural_rigidity_rel_std: float = 0.0,
) -> tuple[StaticChannels, LoadLevel, LoadLevel]:
    """The lever arm and the compliance as slopes along one turn onto the contact.

    Parameters
    ----------
    torque_nm, force_n, angle_rad : ndarray, shape (n,)
        The coupling torque (N m), shear force (N) and motor angle (rad) over the turn.
    sample_time_s : float
        Sampling time (s).
    band_rad_s : (float, float)
        Where the pinned ring's frequency may lie (rad/s).
    flexural_rigidity_nm2 : float
        The rod's ``EI`` (N m^2).
    length_m : float
        Its length (m), for the weight's share.
    weight_n_per_m, tip_weight_n : float
        The rod's weight per length and the tip mass's weight across the rod where the
        turn is against gravity (the elevation; N/m, N), 0 where not.
    clamp_compliance_rad_per_nm : float
        The clamp's ``1 / k`` (rad / N m; 0: rigid).
    flexural_rigidity_rel_std : float
        How uncertain ``EI`` is (relative standard deviation; 0: exact).

    Returns
    -------
    channels : StaticChannels
        The lever arm, the compliance and what they say of the object.
    start, end : LoadLevel
        The turn's two ends (means of a tenth of it; no deviations).
    """
    tau = np.asarray(torque_nm, dtype=float)
    force = np.asarray(force_n, dtype=float)
    angle = np.asarray(angle_rad, dtype=float)
    if not tau.size == force.size == angle.size:
        raise ValueError("ramp_channels: the three signals differ in length")
    ei, dt = flexural_rigidity_nm2, sample_time_s
    rod = {
        "clamp_compliance_rad_per_nm": clamp_compliance_rad_per_nm,
        "flexural_rigidity_rel_std": flexural_rigidity_rel_std,
    }
    lever, lever_std = _inverse(*slope_through_ring(force, tau, dt, band_rad_s))
    d_force = float(np.ptp(force))

    def channels(turned: FloatArray) -> StaticChannels:
        comp, comp_std = _inverse(*slope_through_ring(tau, turned, dt, band_rad_s))
        comp_std = math.hypot(comp_std, RAMP_COMPLIANCE_FLOOR * comp)
        return channels_from_ratios(lever, lever_std, comp, comp_std, d_force, ei, **rod)

    static = channels(angle)
    if weight_n_per_m or tip_weight_n:
        # The weight's sag at the compliance's contact point, given back to every sample.
        c0, c = math.cos(float(angle[0])), np.cos(angle)
        shift = weight_shift_rad(
            static.contact_compliance_m, length_m, ei,
            weight_n_per_m * c0, weight_n_per_m * c,
            tip_weight_a_n=tip_weight_n * c0, tip_weight_b_n=tip_weight_n * c,
            clamp_compliance_rad_per_nm=clamp_compliance_rad_per_nm,
        )  # fmt: skip
        shifted = angle + np.asarray(shift, dtype=float)
        if np.all(np.isfinite(shifted)):
            static = channels(shifted)
    return static, _end_level(tau, force, angle, False), _end_level(tau, force, angle, True)
