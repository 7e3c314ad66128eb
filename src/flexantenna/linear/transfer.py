"""Transfer functions of the antenna in rigid contact (paper Sec. 5, eq. 66-81).

Linearising the contact model about ``Delta theta_m = 0`` (``theta_m = theta_e``) gives

    G(s, lc, theta_e) = dGamma_coup / dTheta_m = G_b(s, lc) + G_g(s, lc) g_nd sin(theta_e)

(eq. 72-74).  With ``q'' = -K q + k_m u + k_g g_nd cos(theta_e + u)`` and
``Gamma = c_q . q + c_m u``, the gravity term contributes ``-k_g g_nd sin(theta_e) u`` to the
input, so ``G_b = c_m + c_q (s^2 + K)^-1 k_m`` and ``G_g = -c_q (s^2 + K)^-1 k_g``.

Modal expansion: ``G = d_inf + sum_k (r_k^b + r_k^g g_nd sin theta_e) / (s^2 + a_k)``, with
``a_k = w_k^2``.  The first-mode truncation (eq. 75) keeps ``a = a_1``, ``b = r_1^b``,
``c = r_1^g`` and ``d = d_inf`` (the high-frequency gain, which holds the ``3/lc`` term of
eq. 48).  The ``static`` truncation (an extension, see :data:`TRUNCATIONS`) instead adds the
static contribution of the higher modes to ``d``, so the truncated model keeps the DC gain.

Dimensional form (eq. 77-81), from the units (``Gamma = (rho L^3/T^2) Gamma_nd``,
``s = s_nd / T``)::

    K_a = (rho L^3 / T^2) d,    alpha^2 = a / T^2,
    beta^2 = alpha^2 + (b + c g_nd sin theta_e) / (T^2 d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from ..beam.lumped import LinearBeamModel, LumpedBeam
from ..errors import UserError
from ..lazy import lazy_module
from ..params.robot import RobotParams
from ..units import Scales
from .truncated import alpha_rad_s, beta_squared_rad2_s2, ka_nm_per_rad

if TYPE_CHECKING:
    import control
else:
    control = lazy_module("control")

__all__ = [
    "TRUNCATIONS",
    "ContactTransfer",
    "ModalExpansion",
    "Truncation",
    "TruncationKind",
    "contact_transfer",
    "static_gains_nm_per_rad",
    "truncation_coefficients",
]

FloatArray = NDArray[np.float64]
TruncationKind = Literal["high_frequency", "static"]
TRUNCATIONS: tuple[TruncationKind, ...] = ("high_frequency", "static")
"""``high_frequency``: ``d = d_inf`` (the paper).  ``static``: ``d = d_inf + sum_{k>=2}
r_k^b / a_k``, so the truncated model keeps the full model's DC gain (an extension: it
removes the jump of ``d`` at the masses and the slow closed-loop pole of the full plant)."""


@dataclass(frozen=True)
class ModalExpansion:
    """``G(s) = d_inf + sum_k (r_b[k] + r_g[k] g_nd sin theta_e) / (s^2 + a[k])`` (nondim).

    Attributes
    ----------
    a : ndarray, shape (m,)
        Squared natural frequencies ``w_k^2``, ascending.
    r_b, r_g : ndarray, shape (m,)
        Residues of ``G_b`` and ``G_g``.
    d_inf : float
        High-frequency gain.
    """

    a: FloatArray
    r_b: FloatArray
    r_g: FloatArray
    d_inf: float


@dataclass(frozen=True)
class Truncation:
    """First-mode truncation ``G ~ d + (b + c g_nd sin theta_e) / (s^2 + a)`` (eq. 75).

    Attributes
    ----------
    a_nd, b_nd, c_nd, d_nd : float
        The coefficients of eq. (75), nondimensional (App. C).
    """

    a_nd: float
    b_nd: float
    c_nd: float
    d_nd: float


def _modal(model: LinearBeamModel) -> ModalExpansion:
    if model.order == 0:
        return ModalExpansion(np.zeros(0), np.zeros(0), np.zeros(0), model.c_m)
    a, V = np.linalg.eig(model.K)
    order = np.argsort(a.real)
    a, V = a.real[order], V.real[:, order]
    left = model.c_q @ V
    Vinv = np.linalg.inv(V)
    return ModalExpansion(
        a=a,
        r_b=left * (Vinv @ model.k_m),
        r_g=left * (Vinv @ (-model.k_g)),
        d_inf=model.c_m,
    )


@dataclass(frozen=True)
class ContactTransfer:
    """The contact transfer functions at one contact point and surface angle.

    Build with :func:`contact_transfer`.

    Attributes
    ----------
    model : LinearBeamModel
        The rigid contact model.
    scales : Scales
        The beam's scales.
    g_nd : float
        Nondimensional gravity.
    theta_e_rad : float
        Angle of the contacted surface (rad).
    modal : ModalExpansion
        Modal expansion of ``G``.
    truncation_kind : {"high_frequency", "static"}
        Which ``d`` the first-mode truncation uses (default: the paper's).
    """

    model: LinearBeamModel
    scales: Scales
    g_nd: float
    theta_e_rad: float
    modal: ModalExpansion
    truncation_kind: TruncationKind = "high_frequency"

    @property
    def contact_nd(self) -> float:
        """Contact point ``lambda_c``."""
        lc = self.model.contact_nd
        if lc is None:  # pragma: no cover - contact_transfer builds it from a contact model
            raise RuntimeError("ContactTransfer: built from a free model")
        return lc

    @property
    def gravity_gain_nd(self) -> float:
        """``g_nd sin(theta_e)``."""
        return self.g_nd * math.sin(self.theta_e_rad)

    def _state_space(self, input_vector: FloatArray, feedthrough: float) -> control.StateSpace:
        m = self.model.order
        A = np.block([[np.zeros((m, m)), np.eye(m)], [-self.model.K, np.zeros((m, m))]])
        B = np.concatenate([np.zeros(m), input_vector])[:, None]
        C = np.concatenate([self.model.c_q, np.zeros(m)])[None, :]
        return control.ss(A, B, C, [[feedthrough]])

    def G_b_nd(self) -> control.StateSpace:
        """``G_b(s)`` of eq. (73), nondimensional, as a python-control state space."""
        return self._state_space(self.model.k_m, self.model.c_m)

    def G_g_nd(self) -> control.StateSpace:
        """``G_g(s)`` of eq. (74), nondimensional."""
        return self._state_space(-self.model.k_g, 0.0)

    def G_nd(self) -> control.StateSpace:
        """``G = G_b + G_g g_nd sin(theta_e)`` (eq. 72), nondimensional, all modes."""
        b = self.model.k_m - self.model.k_g * self.gravity_gain_nd
        return self._state_space(b, self.model.c_m)

    def G(self) -> control.StateSpace:
        """The full ``G`` in SI: torque (N m) per motor angle (rad), ``s`` in 1/s."""
        T = self.scales.time_s
        torque = self.scales.factor("torque")
        nd = self.G_nd()
        return control.ss(nd.A / T, nd.B / T, nd.C * torque, nd.D * torque)

    @property
    def truncation(self) -> Truncation:
        """The first-mode coefficients ``a, b, c, d`` (eq. 75)."""
        return _truncate(self.modal, self.truncation_kind)

    @property
    def alpha_rad_s(self) -> float:
        """``alpha = sqrt(a) / T``, the pole of the truncated model (rad/s)."""
        return alpha_rad_s(self.truncation.a_nd, self.scales)

    @property
    def beta_rad_s(self) -> float:
        """``beta``, the zero of the truncated model (rad/s); NaN if ``beta^2 < 0``."""
        beta2 = self.beta_squared_rad2_s2
        return math.sqrt(beta2) if beta2 >= 0 else math.nan

    @property
    def beta_squared_rad2_s2(self) -> float:
        """``beta^2 = alpha^2 + (b + c g_nd sin theta_e) / (T^2 d)`` (rad^2/s^2)."""
        t = self.truncation
        return beta_squared_rad2_s2(
            t.a_nd, t.b_nd, t.c_nd, t.d_nd, self.gravity_gain_nd, self.scales
        )

    @property
    def ka_nm_per_rad(self) -> float:
        """``K_a = (rho L^3 / T^2) d`` (N m / rad), the high-frequency gain."""
        return ka_nm_per_rad(self.truncation.d_nd, self.scales)

    def G_a(self) -> control.TransferFunction:
        """The truncated model ``K_a (s^2 + beta^2) / (s^2 + alpha^2)`` (eq. 78), SI."""
        ka = self.ka_nm_per_rad
        return control.tf(
            [ka, 0.0, ka * self.beta_squared_rad2_s2], [1.0, 0.0, self.alpha_rad_s**2]
        )


def _truncate(md: ModalExpansion, kind: TruncationKind) -> Truncation:
    if kind == "high_frequency":
        d = md.d_inf
    elif kind == "static":
        d = md.d_inf + float(np.sum(md.r_b[1:] / md.a[1:]))
    else:
        raise UserError(f"truncation {kind=} must be one of {TRUNCATIONS}")
    return Truncation(float(md.a[0]), float(md.r_b[0]), float(md.r_g[0]), float(d))


def contact_transfer(
    params: RobotParams,
    contact_nd: float,
    *,
    theta_e_rad: float = 0.0,
    truncation: TruncationKind = "high_frequency",
) -> ContactTransfer:
    """The transfer functions of ``params``' lumped model in rigid contact at ``contact_nd``.

    Parameters
    ----------
    params : RobotParams
        Beam, gravity and lumped layout.
    contact_nd : float
        Contact point ``lambda_c`` in (0, 1].
    theta_e_rad : float
        Angle of the contacted surface (rad), in [-pi/2, pi/2].
    truncation : {"high_frequency", "static"}
        Which ``d`` the first-mode truncation uses (see :data:`TRUNCATIONS`).
    """
    if truncation not in TRUNCATIONS:
        raise UserError(f"{truncation=} must be one of {TRUNCATIONS}")
    if not (math.isfinite(theta_e_rad) and abs(theta_e_rad) <= math.pi / 2 + 1e-12):
        raise UserError(f"{theta_e_rad=} must lie in [-pi/2, pi/2]")
    model = LumpedBeam(params.layout).contact(contact_nd)
    if model.order == 0:
        raise UserError(
            f"contact_nd={contact_nd!r} at the only mass leaves no vibration mode: "
            "there is no first-mode truncation"
        )
    return ContactTransfer(
        model, params.beam.scales, params.gravity_nd, theta_e_rad, _modal(model), truncation
    )


def truncation_coefficients(
    params: RobotParams, contact_nd: FloatArray, *, truncation: TruncationKind = "high_frequency"
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``a, b, c, d`` (nondimensional) at many contact points; each shape (C,).

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_nd : ndarray, shape (C,)
        Contact points.
    truncation : {'high_frequency', 'static'}
        Which first-mode truncation.
    """
    beam = LumpedBeam(params.layout)
    out = np.empty((4, np.size(contact_nd)))
    for i, lc in enumerate(np.asarray(contact_nd, dtype=float)):
        t = _truncate(_modal(beam.contact(float(lc))), truncation)
        out[:, i] = (t.a_nd, t.b_nd, t.c_nd, t.d_nd)
    return out[0], out[1], out[2], out[3]


def static_gains_nm_per_rad(
    params: RobotParams, contact_nd: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The full model's DC gain ``G(0) = G_b(0) + G_g(0) sin(theta_e)`` at many contact points.

    ``G_b(0) = c_m + c_q K^-1 k_m`` and the gravity part ``-c_q K^-1 k_g g_nd``, in SI
    (N m / rad): all modes, not the first-mode truncation.  For a rigid contact the bending
    part is the static stiffness of a beam clamped at the base and pinned at ``lc``,
    ``3 EI / lc`` (a contact at the only mass has no mode and ``G = c_m``).  Returns
    ``(bending, gravity)``, each shape (C,): ``G(0) = bending + gravity * sin(theta_e)``.

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_nd : ndarray, shape (C,)
        Contact points.
    """
    beam = LumpedBeam(params.layout)
    torque = params.beam.scales.factor("torque")
    lcs = np.asarray(contact_nd, dtype=float)
    bending, gravity = np.empty(lcs.size), np.empty(lcs.size)
    for i, lc in enumerate(lcs):
        m = beam.contact(float(lc))
        if m.order == 0:
            bending[i], gravity[i] = m.c_m, 0.0
            continue
        bending[i] = m.c_m + m.c_q @ np.linalg.solve(m.K, m.k_m)
        gravity[i] = -(m.c_q @ np.linalg.solve(m.K, m.k_g)) * params.gravity_nd
    return bending * torque, gravity * torque
