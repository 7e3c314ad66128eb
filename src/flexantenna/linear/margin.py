"""The property ``alpha > beta`` (Fig. 5) over all contact points and surface angles.

``alpha^2 - beta^2 = -(b + c g_nd sin theta_e) / (T^2 d)``, so the property is
``b(lc) + c(lc) g_nd sin(theta_e) < 0``: it depends on the beam only through ``g_nd``.  It
holds for every ``theta_e`` in [-90, 90] deg as long as ``g_nd < min_lc |b| / |c|``
(:attr:`AlphaBetaMargin.critical_gravity_nd`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..beam.grids import contact_grid
from ..params.robot import RobotParams
from ..units import DEG
from .transfer import truncation_coefficients
from .truncated import alpha_rad_s, beta_squared_rad2_s2

__all__ = ["AlphaBetaMargin", "alpha_beta_margin"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AlphaBetaMargin:
    """Smallest ``alpha - beta`` over a grid of contact points and surface angles.

    Attributes
    ----------
    min_margin_rad_s : float
        ``min (alpha - beta)`` (rad/s); negative or NaN (``beta^2 < 0``) means it fails.
    at_contact_nd : float
        Where the minimum occurs: contact point.
    at_theta_e_deg : float
        And surface angle (deg).
    holds : bool
        ``alpha > beta`` at every grid point.
    critical_gravity_nd : float
        ``min_lc |b| / |c|``: the property holds for all ``theta_e`` while ``g_nd`` is below.
    gravity_nd : float
        This beam's ``g_nd``.
    """

    min_margin_rad_s: float
    at_contact_nd: float
    at_theta_e_deg: float
    holds: bool
    critical_gravity_nd: float
    gravity_nd: float


def alpha_beta_margin(
    params: RobotParams, *, contact_step: float = 0.001, theta_step_deg: float = 1.0
) -> AlphaBetaMargin:
    """Check ``alpha > beta`` for lc in (0, 1] and theta_e in [-90, 90] deg.

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_step : float
        Spacing of the contact grid.
    theta_step_deg : float
        Spacing of the surface angles (deg).
    """
    lc = contact_grid(contact_step)
    n_e = round(180.0 / theta_step_deg)
    theta = np.linspace(-90.0, 90.0, n_e + 1) * DEG
    a, b, c, d = truncation_coefficients(params, lc)
    scales = params.beam.scales
    g = params.gravity_nd
    alpha = alpha_rad_s(a, scales)[:, None]
    beta2 = beta_squared_rad2_s2(
        a[:, None], b[:, None], c[:, None], d[:, None], g * np.sin(theta)[None, :], scales
    )
    beta = np.where(beta2 >= 0, np.sqrt(np.abs(beta2)), np.nan)
    margin = alpha - beta
    filled = np.where(np.isnan(margin), -np.inf, margin)
    i, j = np.unravel_index(int(np.argmin(filled)), margin.shape)
    with np.errstate(divide="ignore"):
        ratio = np.where(c != 0, np.abs(b) / np.abs(c), np.inf)
    return AlphaBetaMargin(
        min_margin_rad_s=float(margin[i, j]),
        at_contact_nd=float(lc[i]),
        at_theta_e_deg=float(theta[j] / DEG),
        holds=bool(np.all(filled > 0)),
        critical_gravity_nd=float(np.min(ratio))
        if math.isfinite(float(np.min(ratio)))
        else math.inf,
        gravity_nd=g,
    )
