"""The truncated plant along the contact point: ``a, b, c, d``, ``alpha``, ``beta`` (the data
of Fig. 5 and Fig. A2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..beam.grids import contact_grid
from ..params.robot import RobotParams
from .transfer import truncation_coefficients
from .truncated import alpha_rad_s, beta_squared_rad2_s2

__all__ = ["TruncationCurves", "truncation_curves"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TruncationCurves:
    """``a, b, c, d`` and ``alpha, beta`` against the contact point (Fig. 5, Fig. A2).

    Attributes
    ----------
    contact_nd : ndarray, shape (C,)
        Contact grid.
    a, b, c, d : ndarray, shape (C,)
        Nondimensional truncation coefficients.
    alpha_rad_s : ndarray, shape (C,)
        Truncated-plant pole.
    theta_e_deg : ndarray, shape (E,)
        Surface angles of the ``beta`` curves.
    beta_rad_s : ndarray, shape (E, C)
        Truncated-plant zero at each angle.
    """

    contact_nd: FloatArray
    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    alpha_rad_s: FloatArray
    theta_e_deg: FloatArray
    beta_rad_s: FloatArray


def truncation_curves(params: RobotParams, *, step: float = 0.002) -> TruncationCurves:
    """Sample the truncation coefficients and ``alpha, beta`` on a contact grid.

    Parameters
    ----------
    params : RobotParams
        The robot.
    step : float
        The contact grid's spacing.
    """
    lc = contact_grid(step)
    a, b, c, d = truncation_coefficients(params, lc)
    scales = params.beam.scales
    theta = np.array([-90.0, 0.0, 90.0])
    g_sin = params.gravity_nd * np.sin(np.radians(theta))[:, None]
    beta2 = beta_squared_rad2_s2(a[None, :], b[None, :], c[None, :], d[None, :], g_sin, scales)
    return TruncationCurves(
        lc, a, b, c, d, alpha_rad_s(a, scales), theta, np.sqrt(np.clip(beta2, 0, None))
    )
