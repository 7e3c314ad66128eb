"""Active damping of the pinned mode from the measured coupling torque (the fast force
controller's damper).

**The ideal bound.**  With the motor a perfect position source, the torque per motor
angle is ``G(s)``: collocated, its poles ``+-j w_k`` (the pinned modes) and zeros
``+-j z_k`` (the rod with a free base) alternate.  Integral force feedback
``theta = -(g/s) Gamma`` moves the first pole from ``j alpha`` towards ``j z_1`` through the
left half-plane; the largest damping it reaches is about ``(alpha - z_1) / (2 z_1)``
(Preumont, *Vibration Control of Active Structures*, ch. 13): :func:`ideal_damping_bound`,
on the full model (the first-mode truncation's ``beta`` over-states ``z_1`` near the peak).

**The actuator.**  The motor is not a position source at the pinned frequency (90-700
rad/s): its position loop closes at 60 rad/s, and it is a heavy inertia (reflected ``J``
35 times the rod's) driven by a saturating voltage.  The damper is therefore a voltage
added to the inner loop's output, ``V_d = -c s / (1 + s / w_f)^2 (Gamma - Gamma_plan)``:
on an inertia ``theta ~ n Km V / (J s^2)``, a filtered derivative of the torque is the
integral force feedback of the ideal case, with gain ``g = c n Km / J``.  Its voltage
carries the sensor's torque noise, differentiated.  This module holds the model of the
whole sampled loop (:func:`plant`: the hub and rod; :func:`closed_loop_matrix`: with the
inner loop, its coupling compensation, zero-order hold at ``Ts``); the search over ``c``
and ``w_f`` is :mod:`.damper_table`'s.  The largest damping of the pinned mode it finds
whose noise voltage stays within :data:`DAMPER_VOLTAGE_RMS_V`, and which is safe on the
robust models, is the **actuator-limited bound**.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..errors import UserError
from ..lazy import lazy_module
from ..linear.transfer import contact_transfer
from ..params.robot import MotorParams, RobotParams
from .inner_loop import design_inner_loop

if TYPE_CHECKING:
    import control as ct
else:
    ct = lazy_module("control")

__all__ = [
    "BAND",
    "DAMPER_VOLTAGE_RMS_V",
    "MODEL_ROD_DAMPING",
    "DamperDesign",
    "closed_loop_matrix",
    "damper_biquad",
    "damper_filter",
    "higher_damping",
    "ideal_damping_bound",
    "inner_feedback",
    "noise_gain",
    "pinned_damping",
    "plant",
]

FloatArray = NDArray[np.float64]

DAMPER_VOLTAGE_RMS_V = 0.1
"""The damper's noise voltage may be this large (V rms): three of it fit in what the
drive has left at the largest load (``v_sat - V_f - Gamma / (n Km)`` is 0.33 V at 0.3 N on
the tip)."""

MODEL_ROD_DAMPING = 0.02
"""The rod's own damping ratio the design assumes (the twin's default); the damping added
is nearly independent of it."""


def ideal_damping_bound(params: RobotParams, contact_nd: float, theta_e_rad: float = 0.0) -> float:
    """``(alpha - z_1) / (2 z_1)`` of the full model at a contact: what integral force
    feedback through a perfect position source can give the pinned mode.

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_nd : float
        The contact point (fraction of L).
    theta_e_rad : float
        The surface angle (rad).
    """
    G = contact_transfer(params, contact_nd, theta_e_rad=theta_e_rad).G()
    alpha = float(np.min(np.abs(G.poles())))
    zeros = np.abs(np.asarray(G.zeros()).imag)
    below = zeros[zeros < alpha]
    if below.size == 0:
        return 0.0
    z1 = float(np.max(below))
    return (alpha - z1) / (2 * z1)


def plant(
    params: RobotParams,
    motor: MotorParams,
    contact_nd: float,
    theta_e_rad: float,
    zeta: float,
    higher_scale: float = 1.0,
) -> tuple[ct.StateSpace, float]:
    """Hub and rod: input the drive's voltage, outputs ``[theta, Gamma]``; and ``alpha``.

    ``higher_scale`` multiplies the frequencies of every mode but the pinned one (their
    shapes kept): the lumped model places them 20-50 % below the beam's (docs/force-control.md).

    Parameters
    ----------
    params : RobotParams
        The robot as the controller knows it.
    motor : MotorParams
        The drive (its output-side inertia, friction and torque per volt).
    contact_nd : float
        The contact point (fraction of L).
    theta_e_rad : float
        The surface angle (rad).
    zeta : float
        The rod's modal damping ratio.
    higher_scale : float
        The factor on the higher modes' frequencies.
    """
    G = contact_transfer(params, contact_nd, theta_e_rad=theta_e_rad).G()
    A, B, C, D = (np.asarray(x, dtype=float) for x in (G.A, G.B, G.C, G.D))
    n = A.shape[0] // 2
    K = -A[n:, :n] @ A[:n, n:]
    w2, V = np.linalg.eig(K)
    w2 = w2.real.copy()
    first = int(np.argmin(w2))
    w2[np.arange(w2.size) != first] *= higher_scale**2
    Vinv = np.linalg.inv(V)
    A = A.copy()
    A[n:, :n] = -np.real(V @ np.diag(w2) @ Vinv) @ np.linalg.inv(A[:n, n:])
    A[n:, n:] = -np.real(V @ np.diag(2 * zeta * np.sqrt(w2)) @ Vinv)
    J, Bv = motor.inertia_output_kg_m2, motor.viscous_friction_output_nm_s
    gain = motor.torque_constant_output_nm_per_v
    N = 2 + 2 * n
    Ac, Bc, Cc = np.zeros((N, N)), np.zeros((N, 1)), np.zeros((2, N))
    Ac[0, 1] = 1.0
    Ac[1, 0], Ac[1, 1], Ac[1, 2:] = -D[0, 0] / J, -Bv / J, -C[0] / J
    Bc[1, 0] = gain / J
    Ac[2:, 2:], Ac[2:, 0] = A, B[:, 0]
    Cc[0, 0], Cc[1, 0], Cc[1, 2:] = 1.0, D[0, 0], C[0]
    alpha = float(np.sqrt(w2[first]))
    return ct.ss(Ac, Bc, Cc, np.zeros((2, 1))), alpha


def inner_feedback(motor: MotorParams, params: RobotParams, ts: float) -> ct.StateSpace:
    """The inner loop's feedback path ``-R(s)/(s (tau s + 1))``, sampled with Tustin.

    Parameters
    ----------
    motor : MotorParams
        The drive.
    params : RobotParams
        The robot (its inner-loop pole).
    ts : float
        ``Ts`` (s).
    """
    design = design_inner_loop(motor, params.control)
    return ct.ss(ct.sample_system(-design.feedback_controller(), ts, method="tustin"))


def damper_biquad(
    gain_v_s_per_nm: float, filter_rad_s: float, ts: float
) -> tuple[float, float, float, float, float]:
    """``-c s / (1 + s / w_f)^2`` sampled with Tustin: ``(b0, b1, b2, a1, a2)`` of
    ``V_k = b0 e_k + b1 e_{k-1} + b2 e_{k-2} - a1 V_{k-1} - a2 V_{k-2}`` (V per N m).

    Parameters
    ----------
    gain_v_s_per_nm : float
        ``c`` (V s / (N m)).
    filter_rad_s : float
        ``w_f`` (rad/s), > 0.
    ts : float
        ``Ts`` (s), > 0.
    """
    if not (filter_rad_s > 0 and ts > 0):
        raise UserError(f"damper_biquad: need {filter_rad_s=} > 0 and {ts=} > 0")
    k, w = 2.0 / ts, filter_rad_s
    # H(s) = -c w^2 s / (s + w)^2 with s = k (z - 1) / (z + 1).
    d0 = (k + w) ** 2
    num = -gain_v_s_per_nm * w * w * k
    return (
        num / d0,
        0.0,
        -num / d0,
        2.0 * (w * w - k * k) / d0,
        (k - w) ** 2 / d0,
    )


def damper_filter(gain_v_s_per_nm: float, filter_rad_s: float, ts: float) -> ct.StateSpace:
    """:func:`damper_biquad` as a sampled state space (V per N m).

    Parameters
    ----------
    gain_v_s_per_nm : float
        ``c`` (V s / (N m)).
    filter_rad_s : float
        ``w_f`` (rad/s).
    ts : float
        ``Ts`` (s).
    """
    b0, b1, b2, a1, a2 = damper_biquad(gain_v_s_per_nm, filter_rad_s, ts)
    return ct.ss(ct.tf([b0, b1, b2], [1.0, a1, a2], ts))


def noise_gain(filter_rad_s: float, ts: float) -> float:
    """``sqrt(sum h_k^2)`` of the unit-gain damper (``c = 1``): its noise voltage per unit
    of white torque noise, by the discrete Lyapunov equation.

    Parameters
    ----------
    filter_rad_s : float
        ``w_f`` (rad/s).
    ts : float
        ``Ts`` (s).
    """
    d = damper_filter(1.0, filter_rad_s, ts)
    A, B, C, D = (np.asarray(x, dtype=float) for x in (d.A, d.B, d.C, d.D))
    P = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    return float(np.sqrt(D[0, 0] ** 2 + (C @ P @ C.T)[0, 0]))


def closed_loop_matrix(
    plant_d: ct.StateSpace, inner_d: ct.StateSpace, damper: ct.StateSpace | None, gain: float
) -> FloatArray:
    """The sampled loop's state matrix: plant, inner loop (with the measured torque fed
    forward, ``Gamma / (n Km)``) and damper.

    Parameters
    ----------
    plant_d : control.StateSpace
        :func:`plant`, sampled with a zero-order hold.
    inner_d : control.StateSpace
        :func:`inner_feedback`.
    damper : control.StateSpace or None
        :func:`damper_filter` (None: no damper).
    gain : float
        The drive's ``n Km`` (N m / V).
    """
    P, R = plant_d, inner_d
    nP, nR = P.A.shape[0], R.A.shape[0]
    cy, cg = np.asarray(P.C)[0], np.asarray(P.C)[1]
    if damper is None:
        Ad = np.zeros((0, 0))
        Bd = np.zeros((0, 1))
        Cd = np.zeros((1, 0))
        Dd = 0.0
    else:
        Ad, Bd, Cd = (np.asarray(x, dtype=float) for x in (damper.A, damper.B, damper.C))
        Dd = float(np.asarray(damper.D)[0, 0])
    nd = Ad.shape[0]
    v_row = np.concatenate(
        [float(np.asarray(R.D)[0, 0]) * cy + (1.0 / gain + Dd) * cg, np.asarray(R.C)[0], Cd[0]]
    )
    N = nP + nR + nd
    M = np.zeros((N, N))
    M[:nP] = np.outer(np.asarray(P.B)[:, 0], v_row)
    M[:nP, :nP] += P.A
    M[nP : nP + nR, :nP] = np.outer(np.asarray(R.B)[:, 0], cy)
    M[nP : nP + nR, nP : nP + nR] = R.A
    if nd:
        M[nP + nR :, :nP] = np.outer(Bd[:, 0], cg)
        M[nP + nR :, nP + nR :] = Ad
    return M


BAND = (0.6, 1.6)
"""The pinned mode is the least damped closed-loop pole with ``|s|`` in this band of
``alpha`` (after a merge of root loci, the pole nearest the open-loop one may not be the one
that rings longest)."""


def pinned_damping(M: FloatArray, ts: float, alpha_rad_s: float) -> float:
    """The smallest damping ratio of the sampled loop's poles near the pinned frequency.

    Parameters
    ----------
    M : ndarray
        A sampled loop's state matrix.
    ts : float
        ``Ts`` (s).
    alpha_rad_s : float
        The pinned frequency (rad/s).
    """
    z = np.linalg.eigvals(M).astype(complex)
    s = np.log(z) / ts
    lo, hi = BAND[0] * alpha_rad_s, BAND[1] * alpha_rad_s
    near = s[(np.abs(s) >= lo) & (np.abs(s) <= hi) & (s.imag > 0)]
    if near.size == 0:
        return math.nan
    return float(np.min(-near.real / np.abs(near)))


def higher_damping(M: FloatArray, ts: float, alpha_rad_s: float) -> float:
    """The least damping ratio of the oscillatory poles above the pinned band (-inf if one
    is unstable).

    Parameters
    ----------
    M : ndarray
        A sampled loop's state matrix.
    ts : float
        ``Ts`` (s).
    alpha_rad_s : float
        The pinned frequency (rad/s).
    """
    z = np.linalg.eigvals(M).astype(complex)
    if np.max(np.abs(z)) >= 1.0:
        return -math.inf
    s = np.log(z) / ts
    high = s[(s.imag > 0) & (np.abs(s) > BAND[1] * alpha_rad_s)]
    return float(np.min(-high.real / np.abs(high))) if high.size else math.inf


@dataclass(frozen=True)
class DamperDesign:
    """The damper at one contact and what it is worth.

    Attributes
    ----------
    gain_v_s_per_nm : float
        ``c`` (V s / (N m)); 0: no damper.
    filter_rad_s : float
        ``w_f`` (rad/s).
    pinned_rad_s : float
        The model's pinned frequency ``alpha`` (rad/s).
    rod_damping : float
        The pinned mode's damping in the sampled loop without the damper.
    added_damping : float
        What the damper adds to it (the actuator-limited bound).
    added_damping_no_budget : float
        The same without the noise budget: the loop's bandwidth and sampling only.
    ideal_bound : float
        :func:`ideal_damping_bound`.
    voltage_rms_v : float
        The damper's voltage from the sensor's noise (V rms).
    """

    gain_v_s_per_nm: float
    filter_rad_s: float
    pinned_rad_s: float
    rod_damping: float
    added_damping: float
    added_damping_no_budget: float
    ideal_bound: float
    voltage_rms_v: float
