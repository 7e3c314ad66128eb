"""The contact point from every channel at hand, by likelihood over ``lc``: the ring's
frequency through the table ``w1(lc)`` (two branches about its peak), the static probe's
lever arm and compliance directly (:mod:`.channels`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import log_ndtr

__all__ = ["AGREE_SIGMAS", "ContactFusion", "fuse_contact"]

FloatArray = NDArray[np.float64]

AGREE_SIGMAS = 3.0
"""Channels agree when each lies within this many of its standard deviations of the
fused estimate (beyond it: a contact that slid, an object that moved, a soft object read
as rigid)."""


@dataclass(frozen=True)
class ContactFusion:
    """The contact point from every channel at hand.

    Attributes
    ----------
    contact_m : float
        The most likely ``lc`` (m); NaN if no channel gave one.
    uncertainty_m : float
        Its standard deviation (m): the posterior's spread over the contact grid, or the
        curvature's at the estimate where that is narrower than the grid can show.
    channels : tuple of str
        The channels fused (``frequency``, ``lever``, ``compliance``).
    agree : bool
        Every fused channel lies within :data:`AGREE_SIGMAS` of its deviations of the
        estimate.
    normalized_residuals : tuple of float
        Each fused channel's residual at the estimate over its deviation, in ``channels``'
        order.
    """

    contact_m: float
    uncertainty_m: float
    channels: tuple[str, ...]
    agree: bool
    normalized_residuals: tuple[float, ...]


def fuse_contact(
    contact_grid_m: FloatArray,
    w1_grid_rad_s: FloatArray,
    *,
    frequency_rad_s: float = math.nan,
    frequency_std_rad_s: float = math.nan,
    lever_m: float = math.nan,
    lever_std_m: float = math.nan,
    compliance_m: float = math.nan,
    compliance_std_m: float = math.nan,
    compliance_softness_m3: float = 0.0,
) -> ContactFusion:
    """The most likely contact point given the channels, each Gaussian in what it measures:
    the frequency through the table ``w1(lc)`` (two branches about its peak), the lever
    arm and the compliance's contact point directly.  A channel left NaN (or with no
    finite, positive deviation) is left out.

    Parameters
    ----------
    contact_grid_m : ndarray, shape (C,)
        The contact points of the table (m), increasing.
    w1_grid_rad_s : ndarray, shape (C,)
        The first pinned frequency at each (rad/s).
    frequency_rad_s, frequency_std_rad_s : float
        The ring's measured frequency and its deviation (rad/s).
    lever_m, lever_std_m : float
        The lever arm and its deviation (m).
    compliance_m, compliance_std_m : float
        The compliance's contact point and its deviation (m), on a rigid object.
    compliance_softness_m3 : float
        ``3 EI c`` for the largest compliance ``c`` an object read as rigid may still have
        (m^3; 0: rigid): the compliance's contact point then lies between ``lc`` and
        ``lc + softness / lc^2``, every offset in between equally likely, and its
        likelihood is the Gaussian's integral over them.
    """
    lc = np.asarray(contact_grid_m, dtype=float)
    w1 = np.asarray(w1_grid_rad_s, dtype=float)
    if lc.shape != w1.shape or lc.ndim != 1 or lc.size < 3 or np.any(np.diff(lc) <= 0):
        raise ValueError("fuse_contact: the table's contact points must increase, 3 or more")

    def usable(value: float, std: float) -> bool:
        return math.isfinite(value) and math.isfinite(std) and std > 0

    terms: list[tuple[str, float, float]] = []  # name, measured, deviation
    if usable(frequency_rad_s, frequency_std_rad_s):
        terms.append(("frequency", frequency_rad_s, frequency_std_rad_s))
    if usable(lever_m, lever_std_m):
        terms.append(("lever", lever_m, lever_std_m))
    if usable(compliance_m, compliance_std_m):
        terms.append(("compliance", compliance_m, compliance_std_m))
    if not terms:
        return ContactFusion(math.nan, math.nan, (), False, ())

    softness = compliance_softness_m3 if compliance_softness_m3 > 0 else 0.0

    def offset(x: FloatArray) -> FloatArray:
        """The largest offset of the compliance's contact point at ``x`` (m)."""
        return softness / np.maximum(x, 1e-9) ** 2

    def model(name: str, x: FloatArray) -> FloatArray:
        if name == "frequency":
            return np.asarray(np.interp(x, lc, w1), dtype=float)
        if name == "compliance":
            return x + 0.5 * offset(x)  # the middle of the offsets it allows
        return x

    def deviation(name: str, std: float, x: FloatArray) -> FloatArray:
        """The channel's deviation at ``x``: the uniform offset's spread added."""
        if name == "compliance" and softness:
            return np.hypot(std, offset(x) / math.sqrt(12.0))
        return np.full_like(x, std)

    def log_like(x: FloatArray) -> FloatArray:
        out = np.zeros_like(x)
        for name, value, std in terms:
            if name == "compliance" and softness:
                # The Gaussian integrated over the offsets [0, B]: Phi(a) - Phi(a - B/std)
                # with a = (value - x) / std, taken in logs on the side away from the
                # tail, over B (the uniform density).
                b = offset(x)
                hi, lo = (value - x) / std, (value - x - b) / std
                flip = lo > 0
                top = np.where(flip, -lo, hi)
                bottom = np.where(flip, -hi, lo)
                log_top, log_bottom = log_ndtr(top), log_ndtr(bottom)
                gap = np.minimum(log_bottom - log_top, -1e-300)
                out += log_top + np.log(-np.expm1(gap)) - np.log(b / std)
            else:
                out -= 0.5 * ((model(name, x) - value) / std) ** 2
        return out

    # The most likely point on the table's grid, refined on a fine grid about it.
    ll = log_like(lc)
    i = int(np.argmax(ll))
    lo, hi = lc[max(i - 1, 0)], lc[min(i + 1, lc.size - 1)]
    fine = np.linspace(lo, hi, 401)
    ll_fine = log_like(fine)
    best = float(fine[int(np.argmax(ll_fine))])
    # The spread: the posterior over the table's grid (two modes, a flat frequency), or
    # the curvature at the estimate, whichever is the wider.
    p = np.exp(ll - ll.max())
    p /= p.sum()
    grid_std = math.sqrt(float(np.sum(p * (lc - best) ** 2)))
    h = 1e-6 * float(lc[-1])
    info = 0.0
    at = np.array([best])
    for name, _, std in terms:
        slope = float(
            model(name, np.array([best + h]))[0] - model(name, np.array([best - h]))[0]
        ) / (2 * h)
        info += (slope / float(deviation(name, std, at)[0])) ** 2
    curvature_std = 1.0 / math.sqrt(info) if info > 0 else math.inf
    spacing = float(np.median(np.diff(lc)))
    uncertainty = curvature_std if grid_std <= spacing else max(grid_std, curvature_std)
    residuals = tuple(
        float((model(name, at)[0] - value) / deviation(name, std, at)[0])
        for name, value, std in terms
    )
    agree = all(abs(r) <= AGREE_SIGMAS for r in residuals)
    return ContactFusion(best, uncertainty, tuple(n for n, _, _ in terms), agree, residuals)
