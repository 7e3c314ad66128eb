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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..design.tables import DesignTables
from .settings import EstimateSource, ExperimentSettings

__all__ = [
    "SEARCH_BAND",
    "ContactEstimate",
    "choose_estimate",
    "estimate_contact",
    "estimate_window",
    "is_consistent",
    "lever_arm_drifted",
    "peak_frequency_hz",
]

SEARCH_BAND = (0.8, 1.2)
"""The FFT peak is searched from 0.8 x the table's lowest first frequency to 1.2 x its
highest: a little beyond what any contact point gives, so a peak at the edge is found."""

FloatArray = NDArray[np.float64]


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
    """

    contact_m: float
    frequency_hz: float
    candidates_m: tuple[float, ...]
    static_m: float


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
    return ContactEstimate(chosen, f1, candidates, static)


def estimate_window(
    tables: DesignTables,
    torque_nm: FloatArray,
    force_n: FloatArray,
    sample_time_s: float,
    settings: ExperimentSettings,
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
    settings : ExperimentSettings
        The procedure.
    """
    return estimate_contact(
        tables,
        torque_nm,
        force_n,
        sample_time_s,
        interpolate=settings.interpolate_fft,
        table=settings.estimator,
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
        return dataclasses.replace(estimate, contact_m=estimate.static_m), (
            "static (frequency inconsistent)"
        )
    return estimate, "frequency"


def lever_arm_drifted(
    torque_nm: Sequence[float],
    force_n: Sequence[float],
    direction: int,
    estimate_m: float,
    fraction: float | None,
    length_m: float,
) -> bool:
    """Whether the static lever arm (mean torque over mean force) is off the estimate by
    more than ``fraction * L``: in stage 3, a drifted sensor or a wrong estimate.

    Parameters
    ----------
    torque_nm, force_n : sequence of float
        The recent measured torque (N m) and force (N).
    direction : {+1, -1}
        The push direction (the sign of a pushing load).
    estimate_m : float
        The lever arm the force loop is scheduled on (m).
    fraction : float or None
        The tolerance as a fraction of L; None: no check.
    length_m : float
        The rod's length L (m).
    """
    if fraction is None or not len(force_n):
        return False
    force = float(np.mean(force_n)) * direction
    if force <= 0:
        return False
    lever = float(np.mean(torque_nm)) * direction / force
    return abs(lever - estimate_m) > fraction * length_m
