"""The first-mode truncated plant's pole, zero and gain from its coefficients (eq. 78).

``G_a(s) = K_a (s^2 + beta^2) / (s^2 + alpha^2)`` with ``alpha^2 = a / T^2``,
``beta^2 = (a + (b + c g_nd sin theta_e) / d) / T^2`` and ``K_a = (rho L^3 / T^2) d``.
Written once here, for floats and arrays alike, and used by the transfer function, the
margin check, the runtime tables and the design curves.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from ..units import Scales

__all__ = ["alpha_rad_s", "beta_squared_rad2_s2", "ka_nm_per_rad"]

X = TypeVar("X", float, NDArray[np.float64])


def alpha_rad_s(a_nd: X, scales: Scales) -> X:
    """``alpha = sqrt(a) / T`` (rad/s), the truncated plant's pole.

    Parameters
    ----------
    a_nd : float or ndarray
        The coefficient ``a`` (nondimensional), >= 0.
    scales : Scales
        The beam's scales.
    """
    root = math.sqrt(a_nd) if isinstance(a_nd, float) else np.sqrt(a_nd)
    return scales.from_nd(root, "angular_velocity")


def beta_squared_rad2_s2(
    a_nd: X, b_nd: X, c_nd: X, d_nd: X, gravity_sin_nd: X, scales: Scales
) -> X:
    """``beta^2 = (a + (b + c g_nd sin theta_e) / d) / T^2`` (rad^2/s^2), the zero squared.

    Parameters
    ----------
    a_nd, b_nd, c_nd, d_nd : float or ndarray
        The truncation coefficients (nondimensional); arrays broadcast together.
    gravity_sin_nd : float or ndarray
        ``g_nd sin(theta_e)`` (nondimensional).
    scales : Scales
        The beam's scales.
    """
    beta_sq_nd = a_nd + (b_nd + c_nd * gravity_sin_nd) / d_nd
    return scales.from_nd(beta_sq_nd, "angular_velocity_squared")


def ka_nm_per_rad(d_nd: X, scales: Scales) -> X:
    """``K_a = (rho L^3 / T^2) d`` (N m / rad), the truncated plant's high-frequency gain.

    Parameters
    ----------
    d_nd : float or ndarray
        The coefficient ``d`` (nondimensional).
    scales : Scales
        The beam's scales.
    """
    return scales.from_nd(d_nd, "torque")
