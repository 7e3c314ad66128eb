"""Where the rod touches, from static and dynamic information together.

Between two static loads on the same contact, the base torque ``tau``, the shear force
``F`` and the motor angle ``theta`` change together (a rod pinned at ``lc`` on an object of
stiffness ``k_o``, clamped to the hub through a rotational compliance ``c_clamp``):

- the **lever arm** ``d tau / d F = lc``, whatever the rod, the object or the sensor's tare
  (the bias cancels in the difference);
- the **rotational compliance** ``d theta / d tau = lc / (3 EI) + 1 / (k_o lc^2) + c_clamp``
  (Kaneko's active antenna): on a rigid object it gives ``lc`` through the rod's ``EI``;
  with the lever arm, the object's stiffness.

Each load level is the constant of a fit through the window (the ring of the pinned mode,
decaying, fitted and taken out), with its standard error (:mod:`.levels`); or the two
ratios are slopes along the press itself (:mod:`.ramp`).  The channels are fused with
the ring's frequency by likelihood over ``lc`` (:func:`.fusion.fuse_contact`): the
frequency's two branches about the peak of ``w1(lc)`` are told apart by the static
channels, and where ``w1`` is flat the static channels carry the estimate.
``docs/estimation.md`` derives the channels and gives their errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .fusion import AGREE_SIGMAS, ContactFusion
from .levels import LoadLevel, interpolated_level, levels_through_ring, load_level

__all__ = [
    "COMPLIANCE_FLOOR",
    "LEVER_FLOOR",
    "ContactChannels",
    "LoadLevel",
    "StaticChannels",
    "channels_from_ratios",
    "interpolated_level",
    "levels_through_ring",
    "load_level",
    "static_channels",
    "weight_shift_rad",
]

FloatArray = NDArray[np.float64]

LEVER_FLOOR = 2e-3
"""Relative error of the lever arm beyond what the levels' fits report: with it the
lever's errors over their deviations have unit spread on the twin's fine grid (0.5 %
rms error against 0.38 % reported; docs/estimation.md)."""
COMPLIANCE_FLOOR = 1e-4
"""The same for the rotational compliance, whose fits' errors alone already have unit
spread there: a floor for round-off and what the twin does not have."""


@dataclass(frozen=True)
class StaticChannels:
    """What two static loads on one contact say.

    Attributes
    ----------
    lever_m, lever_std_m : float
        ``d tau / d F`` (m); NaN where the force did not change measurably.
    compliance_rad_per_nm, compliance_std_rad_per_nm : float
        ``d theta / d tau`` (rad / N m).
    contact_compliance_m, contact_compliance_std_m : float
        The contact point the compliance gives on a rigid object,
        ``3 EI (d theta / d tau - c_clamp)`` (m).
    object_compliance_m_per_n, object_compliance_std_m_per_n : float
        ``1 / k_o``: what the compliance holds beyond the rod's at the lever arm and the
        clamp's, ``(d theta / d tau - c_clamp) lever^2 - lever^3 / (3 EI)`` (m/N).
    object_stiffness_n_per_m : float
        ``k_o`` where its compliance is resolved (more than :data:`AGREE_SIGMAS` standard
        deviations above zero); ``inf`` where the object reads as rigid.
    object_stiffness_min_n_per_m : float
        A lower bound on ``k_o`` (its compliance plus :data:`AGREE_SIGMAS` deviations).
    delta_force_n : float
        The change of the shear force between the two loads (N).
    """

    lever_m: float
    lever_std_m: float
    compliance_rad_per_nm: float
    compliance_std_rad_per_nm: float
    contact_compliance_m: float
    contact_compliance_std_m: float
    object_compliance_m_per_n: float
    object_compliance_std_m_per_n: float
    object_stiffness_n_per_m: float
    object_stiffness_min_n_per_m: float
    delta_force_n: float

    @property
    def object_rigid(self) -> bool:
        """The object's compliance is below what the two loads resolve."""
        return math.isinf(self.object_stiffness_n_per_m)


def _ratio(
    num: float, num_std: float, den: float, den_std: float, cov: float = 0.0
) -> tuple[float, float]:
    """``num / den`` and its standard deviation (first order, with the covariance of their
    errors; NaN unless ``den`` is resolved, beyond three of its deviations)."""
    if not (math.isfinite(den) and abs(den) > 3.0 * den_std and den != 0.0):
        return math.nan, math.nan
    r = num / den
    var = (num_std**2 - 2.0 * r * cov + (r * den_std) ** 2) / den**2
    return r, math.sqrt(max(var, 0.0))


def weight_shift_rad(
    contact_m: float,
    length_m: float,
    flexural_rigidity_nm2: float,
    weight_a_n_per_m: float,
    weight_b_n_per_m: float,
    *,
    tip_weight_a_n: float = 0.0,
    tip_weight_b_n: float = 0.0,
    clamp_compliance_rad_per_nm: float = 0.0,
) -> float:
    """How much less the motor turns between two loads because the rod's own weight across
    it changed (the elevation's ``rho g cos(theta)``): the cantilever's sag at the contact
    over ``lc`` (rad; positive where the rod weighs less at the second load).  Under a
    uniform load ``q`` the sag is ``q lc^2 (6 L^2 - 4 L lc + lc^2) / (24 EI)``; under a
    tip mass's weight ``P``, ``P lc^2 (3 L - lc) / (6 EI)``; a compliant clamp turns the
    whole rod by ``c (q L^2 / 2 + P L)``.

    Parameters
    ----------
    contact_m : float
        The contact point (m).
    length_m : float
        The rod's length (m).
    flexural_rigidity_nm2 : float
        Its ``EI`` (N m^2).
    weight_a_n_per_m, weight_b_n_per_m : float
        The weight per length across the rod at the two loads (N/m).
    tip_weight_a_n, tip_weight_b_n : float
        The tip mass's weight across the rod at the two loads (N).
    clamp_compliance_rad_per_nm : float
        The clamp's ``1 / k`` (rad / N m; 0: rigid).
    """
    lc, L, ei = contact_m, length_m, flexural_rigidity_nm2
    dq = weight_a_n_per_m - weight_b_n_per_m
    dp = tip_weight_a_n - tip_weight_b_n
    rod = dq * lc * (6 * L * L - 4 * L * lc + lc * lc) / (24 * ei)
    tip = dp * lc * (3 * L - lc) / (6 * ei)
    clamp = clamp_compliance_rad_per_nm * (dq * L * L / 2 + dp * L)
    return rod + tip + clamp


def static_channels(
    a: LoadLevel,
    b: LoadLevel,
    flexural_rigidity_nm2: float,
    *,
    clamp_compliance_rad_per_nm: float = 0.0,
    weight_shift_rad: float = 0.0,
    flexural_rigidity_rel_std: float = 0.0,
) -> StaticChannels:
    """The lever arm, the rotational compliance and the object's stiffness between two
    loads on the same contact.

    Parameters
    ----------
    a, b : LoadLevel
        The two loads (either order).
    flexural_rigidity_nm2 : float
        The rod's ``EI`` (N m^2).
    clamp_compliance_rad_per_nm : float
        The clamp's rotational compliance (rad / N m; 0: rigid).
    weight_shift_rad : float
        What the rod's own weight saved the motor's turn from ``a`` to ``b``
        (:func:`weight_shift_rad`; 0 on the azimuth).
    flexural_rigidity_rel_std : float
        The relative standard deviation of ``EI``: the compliance's contact point and the
        object's compliance carry it (0: ``EI`` exact).
    """
    ei = flexural_rigidity_nm2
    ei_rel = flexural_rigidity_rel_std
    d_tau = b.torque_nm - a.torque_nm
    d_tau_std = math.hypot(a.torque_std_nm, b.torque_std_nm)
    d_f = b.force_n - a.force_n
    d_f_std = math.hypot(a.force_std_n, b.force_std_n)
    d_th = b.angle_rad - a.angle_rad + weight_shift_rad
    d_th_std = math.hypot(a.angle_std_rad, b.angle_std_rad)
    # The two windows' errors are independent; within one, a load's fluctuation moves
    # the torque with the force and the angle.
    cov_tf, cov_ta = (
        sum(x.torque_force_corr * x.torque_std_nm * x.force_std_n for x in (a, b)),
        sum(x.torque_angle_corr * x.torque_std_nm * x.angle_std_rad for x in (a, b)),
    )
    lever, lever_std = _ratio(d_tau, d_tau_std, d_f, d_f_std, cov_tf)
    comp, comp_std = _ratio(d_th, d_th_std, d_tau, d_tau_std, cov_ta)
    return channels_from_ratios(
        lever, lever_std, comp, comp_std, d_f, ei,
        clamp_compliance_rad_per_nm=clamp_compliance_rad_per_nm, flexural_rigidity_rel_std=ei_rel,
    )  # fmt: skip


def channels_from_ratios(
    lever_m: float,
    lever_std_m: float,
    compliance_rad_per_nm: float,
    compliance_std_rad_per_nm: float,
    delta_force_n: float,
    flexural_rigidity_nm2: float,
    *,
    clamp_compliance_rad_per_nm: float = 0.0,
    flexural_rigidity_rel_std: float = 0.0,
) -> StaticChannels:
    """The channels from a measured lever arm and rotational compliance (between two loads,
    or along a press: :mod:`.ramp`): the floors on their deviations, the compliance's
    contact point, the object's compliance and stiffness.

    Parameters
    ----------
    lever_m, lever_std_m : float
        ``d tau / d F`` and its deviation from the measurement (m).
    compliance_rad_per_nm, compliance_std_rad_per_nm : float
        ``d theta / d tau`` and its deviation (rad / N m).
    delta_force_n : float
        The change of the shear force the two were measured over (N).
    flexural_rigidity_nm2 : float
        The rod's ``EI`` (N m^2).
    clamp_compliance_rad_per_nm : float
        The clamp's rotational compliance (rad / N m; 0: rigid).
    flexural_rigidity_rel_std : float
        The relative standard deviation of ``EI`` (0: exact).
    """
    ei, ei_rel = flexural_rigidity_nm2, flexural_rigidity_rel_std
    lever, comp = lever_m, compliance_rad_per_nm
    lever_std = math.hypot(lever_std_m, LEVER_FLOOR * lever)
    comp_std = math.hypot(compliance_std_rad_per_nm, COMPLIANCE_FLOOR * comp)
    rod_comp = comp - clamp_compliance_rad_per_nm
    # 1/k_o = rod_comp lever^2 - lever^3 / (3 EI); its deviation to first order.
    obj = rod_comp * lever**2 - lever**3 / (3.0 * ei)
    d_lever = 2.0 * rod_comp * lever - lever**2 / ei
    obj_std = math.hypot(lever**2 * comp_std, d_lever * lever_std, lever**3 / (3.0 * ei) * ei_rel)
    if not (math.isfinite(obj) and math.isfinite(obj_std)):
        stiffness = stiffness_min = math.nan
    else:
        stiffness = 1.0 / obj if obj > AGREE_SIGMAS * obj_std else math.inf
        upper = obj + AGREE_SIGMAS * obj_std
        stiffness_min = 1.0 / upper if upper > 0 else math.inf
    return StaticChannels(
        lever_m=lever,
        lever_std_m=lever_std,
        compliance_rad_per_nm=comp,
        compliance_std_rad_per_nm=comp_std,
        contact_compliance_m=3.0 * ei * rod_comp,
        contact_compliance_std_m=3.0 * ei * math.hypot(comp_std, rod_comp * ei_rel),
        object_compliance_m_per_n=obj,
        object_compliance_std_m_per_n=obj_std,
        object_stiffness_n_per_m=stiffness,
        object_stiffness_min_n_per_m=stiffness_min,
        delta_force_n=delta_force_n,
    )


@dataclass(frozen=True)
class ContactChannels:
    """A static probe's record: its two loads, what they say, and the fusion.

    Attributes
    ----------
    hold, press : LoadLevel
        The hold's load and the probe's larger one.
    static : StaticChannels
        The lever arm, the compliance, the object's stiffness.
    fusion : ContactFusion
        The contact point from the channels used.
    frequency_contact_m : float
        The frequency's candidate nearest the fused estimate (m; NaN: none).
    frequency_std_rad_s : float
        The ring frequency's standard deviation (rad/s).
    ready_s : float
        When the fused estimate was taken up (s, the run's clock).
    """

    hold: LoadLevel
    press: LoadLevel
    static: StaticChannels
    fusion: ContactFusion
    frequency_contact_m: float
    frequency_std_rad_s: float
    ready_s: float
