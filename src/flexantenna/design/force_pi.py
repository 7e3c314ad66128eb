"""The robust PI force (torque) controller of Sec. 6.4.

``C(s) = K_c (s + a_c) / s`` closes the loop around ``G_M(s) G_a(s)`` with
``G_M = 1/(1 + eps s)^2`` (the inner loop) and ``G_a = K_a (s^2 + beta^2)/(s^2 + alpha^2)``.
The characteristic polynomial (eq. 94) is

    Q(s) = s (1 + eps s)^2 (s^2 + alpha^2) + K_c K_a (s + a_c)(s^2 + beta^2).

``K_c`` and ``a_c`` place a double root at ``p_F``: ``Q(p_F) = 0`` and ``Q'(p_F) = 0``
(eq. 95-98).  With ``P(s) = s (1 + eps s)^2 (s^2 + alpha^2)`` and
``Z(s) = K_a (s^2 + beta^2)`` this gives ``K_c = (P Z' / Z - P') / Z`` and
``a_c = -P / (K_c Z) - p_F`` at ``s = p_F``.  Robust stability (Sec. 6.4.1): the loop is
stable for every plant with ``alpha > beta`` when ``0 < a_c eps < 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import UserError
from ..lazy import lazy_module

if TYPE_CHECKING:
    import control
else:
    control = lazy_module("control")

__all__ = [
    "ForcePI",
    "characteristic_polynomial",
    "closed_torque_loop",
    "design_force_pi",
    "double_root_gains",
    "inner_loop_model",
    "settling_time_s",
    "torque_reference_nm",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ForcePI:
    """A PI force controller ``C(s) = K_c (s + a_c) / s``.

    Attributes
    ----------
    kc_rad_per_nm : float
        ``K_c`` (rad / (N m)): ``C`` maps the torque error (N m) to the motor reference
        (rad); ``K_c a_c`` is the integral gain (rad / (N m s)).
    ac_per_s : float
        ``a_c`` (1/s), the zero of the PI.
    eps_s : float
        Inner-loop time constant ``eps`` (s) the design assumed.
    """

    kc_rad_per_nm: float
    ac_per_s: float
    eps_s: float

    @property
    def ac_eps(self) -> float:
        """``a_c eps``; robust when in (0, 2) (eq. 92)."""
        return self.ac_per_s * self.eps_s

    @property
    def robust(self) -> bool:
        """Whether the robust stability condition ``0 < a_c eps < 2`` holds (and K_c > 0)."""
        return self.kc_rad_per_nm > 0 and 0.0 < self.ac_eps < 2.0

    def tf(self) -> control.TransferFunction:
        """``C(s)`` as a python-control transfer function."""
        return control.tf([self.kc_rad_per_nm, self.kc_rad_per_nm * self.ac_per_s], [1.0, 0.0])


def characteristic_polynomial(
    alpha_rad_s: float, beta_sq: float, ka: float, kc: float, ac: float, eps: float
) -> FloatArray:
    """Coefficients of ``Q(s)`` (eq. 90), highest power first, shape (6,).

    Parameters
    ----------
    alpha_rad_s : float
        The truncated plant's pole (rad/s).
    beta_sq : float
        Its zero squared (rad^2/s^2).
    ka : float
        Its gain ``K_a`` (N m / rad).
    kc : float
        The PI gain ``K_c`` (rad / N m).
    ac : float
        The PI zero ``a_c`` (1/s).
    eps : float
        The inner loop's time constant (s).
    """
    kk = ka * kc
    return np.array(
        [
            eps**2,
            2 * eps,
            1 + alpha_rad_s**2 * eps**2 + kk,
            2 * eps * alpha_rad_s**2 + kk * ac,
            alpha_rad_s**2 + kk * beta_sq,
            kk * ac * beta_sq,
        ]
    )


def double_root_gains(
    alpha_rad_s: ArrayLike,
    beta_sq_rad2_s2: ArrayLike,
    ka_nm_per_rad: ArrayLike,
    *,
    eps_s: float,
    pole_rad_s: float,
) -> tuple[FloatArray, FloatArray]:
    """Vectorised eq. (97)-(98): ``K_c`` (rad / N m) and ``a_c`` (1/s), broadcast shapes.

    Parameters
    ----------
    alpha_rad_s : array_like
        Plant pole ``alpha`` (rad/s).
    beta_sq_rad2_s2 : array_like
        Plant zero squared, ``beta^2`` (rad^2/s^2).
    ka_nm_per_rad : array_like
        Plant gain ``K_a`` (N m / rad), > 0.
    eps_s : float
        Inner-loop time constant (s), > 0.
    pole_rad_s : float
        The double pole ``p_F`` (1/s), < 0.
    """
    if not (eps_s > 0 and pole_rad_s < 0):
        raise UserError(f"need {eps_s=} > 0 and {pole_rad_s=} < 0")
    a2 = np.asarray(alpha_rad_s, dtype=float) ** 2
    b2 = np.asarray(beta_sq_rad2_s2, dtype=float)
    ka = np.asarray(ka_nm_per_rad, dtype=float)
    if np.any(ka <= 0):
        raise UserError(f"{ka_nm_per_rad=} must be > 0")
    p, e = pole_rad_s, eps_s
    m = 1.0 + e * p
    P = p * m * m * (p * p + a2)
    dP = m * m * (p * p + a2) + 2.0 * e * p * m * (p * p + a2) + 2.0 * p * p * m * m
    Z = ka * (p * p + b2)
    dZ = 2.0 * ka * p
    kc: FloatArray = (P * dZ / Z - dP) / Z
    ac: FloatArray = -P / (kc * Z) - p
    return kc, ac


def design_force_pi(
    alpha_rad_s: float, beta_rad_s: float, ka_nm_per_rad: float, *, eps_s: float, pole_rad_s: float
) -> ForcePI:
    """``K_c``, ``a_c`` that put a double closed-loop root at ``p_F`` (eq. 95-98).

    Parameters
    ----------
    alpha_rad_s, beta_rad_s : float
        Pole and zero of the truncated plant (rad/s).
    ka_nm_per_rad : float
        Plant gain ``K_a`` (N m / rad).
    eps_s : float
        Inner-loop time constant (s), > 0.
    pole_rad_s : float
        The double pole ``p_F`` (1/s), < 0.
    """
    kc, ac = double_root_gains(
        alpha_rad_s, beta_rad_s**2, ka_nm_per_rad, eps_s=eps_s, pole_rad_s=pole_rad_s
    )
    return ForcePI(float(kc), float(ac), eps_s)


def inner_loop_model(eps_s: float) -> control.TransferFunction:
    """``G_M(s) = 1 / (1 + eps s)^2`` (eq. 82)."""
    return control.tf([1.0], [eps_s**2, 2 * eps_s, 1.0])


def closed_torque_loop(
    pi: ForcePI, plant: control.LTI, *, eps_s: float | None = None
) -> control.LTI:
    """``Gamma / Gamma* = C G_M G / (1 + C G_M G)`` for a plant ``G`` (N m / rad).

    Parameters
    ----------
    pi : ForcePI
        The controller.
    plant : control.LTI
        ``G`` (N m / rad): the truncated or the full model.
    eps_s : float, optional
        The inner loop's time constant (s); the PI's own if None.
    """
    g_m = inner_loop_model(pi.eps_s if eps_s is None else eps_s)
    open_loop = control.series(pi.tf(), g_m, plant)
    return control.feedback(open_loop, 1)


def settling_time_s(
    system: control.LTI, *, band: float = 0.05, horizon_s: float = 3.0, dt_s: float = 2e-5
) -> float:
    """Settling time of the unit step response into ``band`` of the final value (s).

    The horizon must be long enough for the slowest mode; the lightly damped pair near
    ``j alpha`` rings with small amplitude and is resolved by the fine ``dt_s``.

    Parameters
    ----------
    system : control.LTI
        A stable system with unit DC gain.
    band : float
        The band, a fraction of the final value.
    horizon_s : float
        How long to simulate (s).
    dt_s : float
        The time step (s).
    """
    t = np.arange(0.0, horizon_s, dt_s)
    info = control.step_info(system, T=t, SettlingTimeThreshold=band)
    return float(info["SettlingTime"])


def torque_reference_nm(force_n: ArrayLike, contact_m: float) -> FloatArray:
    """``Gamma* = F* l_c`` (Sec. 6.4): torque reference (N m) for a force (N) at ``l_c`` (m).

    Parameters
    ----------
    force_n : array_like
        Force target(s) (N).
    contact_m : float
        The contact point ``l_c`` (m), > 0.
    """
    if not (math.isfinite(contact_m) and contact_m > 0):
        raise UserError(f"{contact_m=} must be > 0")
    out: FloatArray = np.asarray(force_n, dtype=float) * contact_m
    return out
