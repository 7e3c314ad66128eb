"""The contact-point estimator (Sec. 6.3).

After the impact the antenna pushes on and holds for the window ``dt``; the F/T torque
rings at the first contact frequency.  Its FFT gives ``w1``; the ``w1 -> lc`` table gives
up to two candidates (one on each side of the peak of ``w1(lc)``); the static ratio
torque / force chooses between them.

Frequency resolution: the raw FFT bin is ``1/dt`` (1.43 Hz for 0.7 s, Sec. 7.2.2).  This
estimator zero-pads and interpolates the peak (parabola through the log magnitudes of
the three highest bins), which resolves a clean ringing to a small fraction of a bin;
``interpolate=False`` gives the paper's plain bin.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..design.tables import DesignTables
from .modal import damped_mode_crb
from .settings import EstimateSource
from .stage_settings import HoldSettings

__all__ = [
    "SEARCH_BAND",
    "ContactEstimate",
    "choose_estimate",
    "contact_uncertainty_m",
    "estimate_contact",
    "estimate_window",
    "is_consistent",
    "lever_arm_drifted",
    "peak_frequency_hz",
    "ring_frequency_std_rad_s",
    "with_uncertainty",
]

SEARCH_BAND = (0.8, 1.2)
"""The FFT peak is searched from 0.8 x the table's lowest first frequency to 1.2 x its
highest: a little beyond what any contact point gives, so a peak at the edge is found."""

FloatArray = NDArray[np.float64]

FREQUENCY_FLOOR = 0.0015
"""Relative error of a measured pinned frequency that no window removes: the rod rings a
little off the exact pinned beam, because the motor is held by its loop, not clamped (the
error measured on the twin where the Cramer-Rao bound is far smaller: docs/estimation.md)."""
FEW_CYCLES = 3.0
"""Below this many periods in the window the interpolated FFT peak is biased ..."""
FEW_CYCLES_BIAS_BINS = 0.17
"""... by up to this fraction of a bin (``1 / window``), the largest bias on clean damped
rings of 1.5-2 periods over every phase and damping ratios 0.005-0.05
(docs/estimation.md).  A long rod's low contact frequencies fall there."""
STATIC_RELATIVE_ERROR = 0.10
"""Relative error of the static lever arm torque / force: the shear channel's bias (its
tare and its drift, 1-2 mN) against a static load of 0.03 N at the tip (the error measured
on the fine grid: docs/estimation.md)."""


@dataclass(frozen=True)
class ContactEstimate:
    """Result of the contact-point estimator.

    Attributes
    ----------
    contact_m : float
        The chosen estimate of ``l_c`` (m); NaN if none could be made.
    frequency_hz : float
        The measured first contact frequency (Hz).
    candidates_m : tuple of float
        The candidates from the frequency table (m), rising branch first.
    static_m : float
        The static estimate ``torque / force`` (m), over the second half of the window.
    uncertainty_m : float
        Half-width of the contact points the window cannot tell from the estimate (m):
        the points of the chosen branch whose ``w1`` lies within one standard deviation
        of the measured one, and the other branch too where the static ratio cannot tell
        the two apart (:func:`contact_uncertainty_m`); NaN if not computed.
    """

    contact_m: float
    frequency_hz: float
    candidates_m: tuple[float, ...]
    static_m: float
    uncertainty_m: float = math.nan


def peak_frequency_hz(
    signal: FloatArray,
    sample_time_s: float,
    *,
    band_hz: tuple[float, float],
    interpolate: bool = True,
    pad: int = 8,
) -> float:
    """Frequency of the largest spectral peak of ``signal`` inside ``band_hz`` (Hz).

    Parameters
    ----------
    signal : ndarray, shape (N,)
        The samples (the hold window's torque).
    sample_time_s : float
        Sampling time (s).
    band_hz : tuple of float
        Where to look for the peak (Hz).
    interpolate : bool
        Zero-pad and fit a parabola to the peak (else the plain FFT bin).
    pad : int
        Zero-padding factor when interpolating.
    """
    y = np.asarray(signal, dtype=float)
    n = y.size
    t = np.arange(n)
    y = y - np.polyval(np.polyfit(t, y, 1), t)  # remove offset and drift
    y = y * np.hanning(n)
    n_fft = n * (pad if interpolate else 1)
    spec = np.abs(np.fft.rfft(y, n_fft))
    freqs = np.fft.rfftfreq(n_fft, sample_time_s)
    inside = np.flatnonzero((freqs >= band_hz[0]) & (freqs <= band_hz[1]))
    if inside.size == 0:
        return math.nan
    k = int(inside[np.argmax(spec[inside])])
    if not interpolate or k == 0 or k >= spec.size - 1:
        return float(freqs[k])
    a, b, c = np.log(spec[k - 1 : k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    return float(freqs[k] + shift * (freqs[1] - freqs[0]))


def estimate_contact(
    tables: DesignTables,
    torque_nm: FloatArray,
    force_n: FloatArray,
    sample_time_s: float,
    *,
    interpolate: bool = True,
    table: Literal["exact", "paper"] = "exact",
    uncertainty: bool = True,
) -> ContactEstimate:
    """Estimate ``l_c`` from the hold window's torque and force (gravity corrected, tared).

    Parameters
    ----------
    tables : DesignTables
        Holds ``w1(lc)`` of the controller's model.
    torque_nm, force_n : ndarray, shape (n,)
        Coupling torque (N m) and transverse force (N) over the hold window.
    sample_time_s : float
        Sampling time (s).
    interpolate : bool
        Interpolate the spectral peak (see the module docstring).
    table : {"exact", "paper"}
        Invert the measured frequency through the exact pinned beam's ``w1(lc)``
        (``DesignTables.w1_exact_rad_s``), or through the lumped model's, as the paper does.
    uncertainty : bool
        Compute :attr:`ContactEstimate.uncertainty_m` (the supervisor leaves it to
        :func:`with_uncertainty` after the run, off the real-time tick).
    """
    L = tables.params.beam.length_m
    w = tables.w1_exact_rad_s if table == "exact" else tables.w1_rad_s
    lo, hi = SEARCH_BAND
    band = (float(w.min()) / (2 * math.pi) * lo, float(w.max()) / (2 * math.pi) * hi)
    f1 = peak_frequency_hz(torque_nm, sample_time_s, band_hz=band, interpolate=interpolate)
    cand = tables.contact_candidates(2 * math.pi * f1, table=table) if math.isfinite(f1) else None
    candidates = (
        tuple(c * L for c in (cand.rising_nd, cand.falling_nd) if c is not None) if cand else ()
    )
    # The static ratio over the second half of the window: the impact and its rebounds,
    # early in the window, would bias both means.
    half = torque_nm.size // 2
    force = float(np.mean(force_n[half:]))
    static = abs(float(np.mean(torque_nm[half:])) / force) if force != 0 else math.nan
    if not candidates:
        chosen = static if math.isfinite(static) else math.nan
    elif len(candidates) == 1 or not math.isfinite(static):
        chosen = candidates[0] if len(candidates) == 1 else candidates[-1]
    else:
        chosen = min(candidates, key=lambda c: abs(c - static))
    est = ContactEstimate(chosen, f1, candidates, static)
    return (
        with_uncertainty(tables, est, torque_nm, sample_time_s, table=table) if uncertainty else est
    )


def with_uncertainty(
    tables: DesignTables,
    estimate: ContactEstimate,
    torque_nm: FloatArray,
    sample_time_s: float,
    *,
    table: Literal["exact", "paper"] = "exact",
) -> ContactEstimate:
    """``estimate`` with its :attr:`~ContactEstimate.uncertainty_m`, from the window's torque.

    Parameters
    ----------
    tables : DesignTables
        The tables the estimate came from.
    estimate : ContactEstimate
        The estimate (from the frequency or the static ratio).
    torque_nm : ndarray, shape (n,)
        The window's torque (N m).
    sample_time_s : float
        Sampling time (s).
    table : {"exact", "paper"}
        Which ``w1(lc)`` the estimate inverted.
    """
    f1 = estimate.frequency_hz
    w_table = tables.w1_exact_rad_s if table == "exact" else tables.w1_rad_s
    sigma_w = (
        ring_frequency_std_rad_s(
            np.asarray(torque_nm, dtype=float), sample_time_s, 2 * math.pi * f1
        )
        if math.isfinite(f1) and len(torque_nm) > 8
        else math.nan
    )
    L = tables.params.beam.length_m
    unc = contact_uncertainty_m(estimate, w_table, tables.contact_nd * L, sigma_w)
    return dataclasses.replace(estimate, uncertainty_m=unc)


def ring_frequency_std_rad_s(signal: FloatArray, sample_time_s: float, w_rad_s: float) -> float:
    """Standard deviation of a ring's measured frequency ``w_rad_s`` (rad/s): the
    Cramer-Rao bound of the damped sinusoid that best fits ``signal`` at that frequency
    (its amplitude, its decay from a grid, the residual as its noise), the floor
    :data:`FREQUENCY_FLOOR` beneath it, and the peak's bias when the window holds fewer
    than :data:`FEW_CYCLES` periods.  Linear least squares only (the supervisor leaves it
    to :func:`with_uncertainty` after the run).

    Parameters
    ----------
    signal : ndarray, shape (n,)
        The window.
    sample_time_s : float
        Sampling time (s).
    w_rad_s : float
        The measured frequency (rad/s).
    """
    y = np.asarray(signal, dtype=float)
    n = y.size
    t = np.arange(n) * sample_time_s
    # The slow part (a quadratic) projected out once; for each decay only the ring's two
    # columns are projected and fitted (2 x 2 normal equations): about 0.2 ms in all.
    q, _ = np.linalg.qr(np.column_stack([np.ones(n), t, t**2]))
    y_p = y - q @ (q.T @ y)
    cos_wt, sin_wt = np.cos(w_rad_s * t), np.sin(w_rad_s * t)
    best = (float(y_p @ y_p), 0.0, 0.0)  # residual, amplitude, decay
    for decay in np.geomspace(0.2, 0.3 * w_rad_s, 12):
        env = np.exp(-decay * t)
        a = np.column_stack([env * cos_wt, env * sin_wt])
        a -= q @ (q.T @ a)
        gram = a.T @ a
        if abs(np.linalg.det(gram)) < 1e-300:
            continue
        coef = np.linalg.solve(gram, a.T @ y_p)
        r = y_p - a @ coef
        res = float(r @ r)
        if res < best[0]:
            best = (res, float(math.hypot(coef[0], coef[1])), float(decay))
    res, amp, decay = best
    noise = math.sqrt(res / max(n - 5, 1))
    if not (amp > 0 and noise > 0):
        return FREQUENCY_FLOOR * w_rad_s
    crb = damped_mode_crb(amp, w_rad_s, decay, noise, n, sample_time_s)
    sigma = math.hypot(crb, FREQUENCY_FLOOR * w_rad_s)
    if w_rad_s * n * sample_time_s / (2 * math.pi) < FEW_CYCLES:
        sigma = math.hypot(sigma, FEW_CYCLES_BIAS_BINS * 2 * math.pi / (n * sample_time_s))
    return sigma


def contact_uncertainty_m(
    estimate: ContactEstimate, w1_rad_s: FloatArray, contact_m: FloatArray, sigma_w_rad_s: float
) -> float:
    """Half-width of the contact points consistent with the window (m).

    On the branch of ``w1(lc)`` the estimate lies on, the points whose frequency is within
    ``sigma_w_rad_s`` of the measured one; where the other branch's candidate lies within
    the static ratio's error (:data:`STATIC_RELATIVE_ERROR`) of it, the other branch's
    too.  An estimate from the static ratio alone carries the static
    ratio's error.

    Parameters
    ----------
    estimate : ContactEstimate
        The estimate.
    w1_rad_s : ndarray, shape (C,)
        The table's ``w1`` (rad/s).
    contact_m : ndarray, shape (C,)
        Its contact points (m).
    sigma_w_rad_s : float
        The measured frequency's standard deviation (rad/s).
    """
    lc, static = estimate.contact_m, estimate.static_m
    static_err = STATIC_RELATIVE_ERROR * abs(static) if math.isfinite(static) else math.inf
    if not math.isfinite(lc):
        return math.nan
    if not estimate.candidates_m or not math.isfinite(sigma_w_rad_s):
        return static_err
    if lc not in estimate.candidates_m:  # the static ratio stood in for the frequency
        return static_err
    w = 2 * math.pi * estimate.frequency_hz
    k = int(np.argmax(w1_rad_s))
    branches = [np.arange(0, k + 1), np.arange(k, w1_rad_s.size)]
    on = 0 if lc <= contact_m[k] else 1
    keep = [on]
    if len(estimate.candidates_m) == 2:
        other = max(estimate.candidates_m, key=lambda c: abs(c - lc))
        if abs(other - static) <= static_err:
            keep.append(1 - on)  # the static ratio's error could reach it
    points = [lc]
    for b in keep:
        idx = branches[b]
        near = idx[np.abs(w1_rad_s[idx] - w) <= sigma_w_rad_s]
        if near.size == 0:  # the measured frequency is beyond the branch: its end
            near = idx[[int(np.argmin(np.abs(w1_rad_s[idx] - w)))]]
        points += [float(contact_m[near].min()), float(contact_m[near].max())]
    return float(max(abs(p - lc) for p in points))


def estimate_window(
    tables: DesignTables,
    torque_nm: FloatArray,
    force_n: FloatArray,
    sample_time_s: float,
    settings: HoldSettings,
) -> ContactEstimate:
    """:func:`estimate_contact` of a hold window, as ``settings`` say (``estimator``,
    ``interpolate_fft``).

    Parameters
    ----------
    tables : DesignTables
        The controller's tables.
    torque_nm, force_n : ndarray, shape (n,)
        The window (tared, weight corrected), from the impact on.
    sample_time_s : float
        The sampling time (s).
    settings : HoldSettings
        Stage 2's settings.
    """
    return estimate_contact(
        tables,
        torque_nm,
        force_n,
        sample_time_s,
        interpolate=settings.interpolate_fft,
        table=settings.estimator,
        uncertainty=False,  # not on the real-time tick: with_uncertainty after the run
    )


def is_consistent(estimate: ContactEstimate, length_m: float, fraction: float) -> bool:
    """Whether the frequency estimate agrees with the static one within ``fraction * L``.

    The two estimators measure different things: the frequency of the rod pinned at the
    contact, and the lever arm torque / force.  When the rod does not stay on the object
    through the window (it bounced off after the impact), the torque rings at some other
    frequency and the table returns a point far from the lever arm.  An estimate with no
    frequency candidate, or no finite static estimate, is not contradicted: it is
    consistent.

    Parameters
    ----------
    estimate : ContactEstimate
        The estimate of the hold window.
    length_m : float
        The rod's length L (m).
    fraction : float
        How far (a fraction of L) the frequency estimate may be from the static one.
    """
    if not estimate.candidates_m or not math.isfinite(estimate.static_m):
        return True
    return abs(estimate.contact_m - estimate.static_m) <= fraction * length_m


def choose_estimate(
    estimate: ContactEstimate, length_m: float, fraction: float | None
) -> tuple[ContactEstimate, EstimateSource]:
    """The estimate stage 3 uses, and where it came from: the frequency estimate, unless it
    has no candidate or disagrees with the static one by more than ``fraction * L``
    (:func:`is_consistent`; None: never), when the static one is used.

    Parameters
    ----------
    estimate : ContactEstimate
        The estimate of the hold window.
    length_m : float
        The rod's length L (m).
    fraction : float or None
        See :func:`is_consistent`; None gives the paper's procedure.
    """
    if not estimate.candidates_m:
        return estimate, "static (no frequency candidate)"
    if fraction is not None and not is_consistent(estimate, length_m, fraction):
        static_err = STATIC_RELATIVE_ERROR * abs(estimate.static_m)
        return dataclasses.replace(
            estimate, contact_m=estimate.static_m, uncertainty_m=static_err
        ), ("static (frequency inconsistent)")
    return estimate, "frequency"


def lever_arm_drifted(
    torque_mean_nm: float,
    force_mean_n: float,
    direction: int,
    estimate_m: float,
    fraction: float | None,
    length_m: float,
) -> bool:
    """Whether the static lever arm (mean torque over mean force) is off the estimate by
    more than ``fraction * L``: in stage 3, a drifted sensor or a wrong estimate.

    Parameters
    ----------
    torque_mean_nm, force_mean_n : float
        The recent measured torque's mean (N m) and force's (N); NaN for none.
    direction : {+1, -1}
        The push direction (the sign of a pushing load).
    estimate_m : float
        The lever arm the force loop is scheduled on (m).
    fraction : float or None
        The tolerance as a fraction of L; None: no check.
    length_m : float
        The rod's length L (m).
    """
    if fraction is None or math.isnan(force_mean_n):
        return False
    force = force_mean_n * direction
    if force <= 0:
        return False
    lever = torque_mean_nm * direction / force
    return abs(lever - estimate_m) > fraction * length_m
