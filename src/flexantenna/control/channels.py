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
decaying, fitted and taken out), with its standard error.  The channels are fused with
the ring's frequency by likelihood over ``lc`` (:func:`.fusion.fuse_contact`): the
frequency's two
branches about the peak of ``w1(lc)`` are told apart by the static channels, and where
``w1`` is flat the static channels carry the estimate.  ``docs/estimation.md`` derives the
channels and gives their errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .fusion import AGREE_SIGMAS, ContactFusion

__all__ = [
    "COMPLIANCE_FLOOR",
    "LEVER_FLOOR",
    "ContactChannels",
    "LoadLevel",
    "StaticChannels",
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
_DECAYS = 10
"""Decay rates the ring's fit tries (a geometric grid up to 0.3 of its frequency)."""


@dataclass(frozen=True)
class LoadLevel:
    """One static load on the contact: the levels of the three signals, with their
    standard errors.

    Attributes
    ----------
    torque_nm, torque_std_nm : float
        The coupling torque's level (N m).
    force_n, force_std_n : float
        The shear force's level (N).
    angle_rad, angle_std_rad : float
        The motor angle's level (rad).
    samples : int
        How many samples the window held.
    torque_force_corr, torque_angle_corr : float
        The correlation of the torque's error with the force's and the angle's (from the
        residuals: a fluctuation of the load moves the three together).
    """

    torque_nm: float
    torque_std_nm: float
    force_n: float
    force_std_n: float
    angle_rad: float
    angle_std_rad: float
    samples: int
    torque_force_corr: float = 0.0
    torque_angle_corr: float = 0.0


def levels_through_ring(
    signals: FloatArray, sample_time_s: float, w_rad_s: float
) -> tuple[FloatArray, FloatArray]:
    """The levels of the signals of one window at its middle, under the same decaying ring
    at ``w_rad_s``, and their standard errors.

    Each signal is fitted by least squares with ``c + d (t - t_mid) + e (t - t_mid)^2 +
    exp(-s t) (a cos wt + b sin wt)``: the quadratic takes up a load that still creeps (the
    motor's loop settling against the contact), so that every signal is read at the same
    instant, ``t_mid``; the decay ``s`` is one for all the signals, from a grid, the one
    that leaves the least residual summed over the signals (each relative to its own
    spread).  The noise is taken white in time, from each residual (:func:`load_level` also
    takes the residuals' covariance across the signals).  Without a frequency (NaN) the
    ring is left out.

    Parameters
    ----------
    signals : ndarray, shape (n, m)
        The window's ``m`` signals, n >= 4 samples.
    sample_time_s : float
        Sampling time (s).
    w_rad_s : float
        The ring's frequency (rad/s), or NaN.
    """
    y = np.asarray(signals, dtype=float)
    if y.ndim != 2 or y.shape[0] < 4:
        raise ValueError(f"levels_through_ring: signals of shape {y.shape}; (n >= 4, m) needed")
    levels, cov = _fit_levels(y, sample_time_s, w_rad_s)
    return levels, np.sqrt(np.diag(cov))


def _fit_levels(
    signals: FloatArray, sample_time_s: float, w_rad_s: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`levels_through_ring`'s levels and their errors' covariance across the signals
    (from the residuals' covariance, the noise taken white in time)."""
    y = np.asarray(signals, dtype=float)
    n = y.shape[0]
    t = np.arange(n) * sample_time_s
    u = t - t[-1] / 2
    base = [np.ones(n), u, u * u]
    with_ring = math.isfinite(w_rad_s) and w_rad_s > 0 and n >= 8
    decays = [0.0, *np.geomspace(0.2, 0.3 * w_rad_s, _DECAYS)] if with_ring else []
    bases = [np.column_stack(base)] + [
        np.column_stack(
            [*base, np.exp(-d * t) * np.cos(w_rad_s * t), np.exp(-d * t) * np.sin(w_rad_s * t)]
        )
        for d in decays
    ]
    spread = np.maximum(np.var(y, axis=0), np.finfo(float).tiny)
    best: tuple[float, FloatArray, FloatArray] | None = None  # score, levels, covariance
    for a in bases:
        try:
            inv = np.linalg.inv(a.T @ a)
        except np.linalg.LinAlgError:
            continue
        coef = inv @ (a.T @ y)
        r = y - a @ coef
        noise_cov = (r.T @ r) / max(n - a.shape[1], 1)
        score = float(np.sum(np.diag(noise_cov) / spread))
        if best is None or score < best[0]:
            best = (score, coef[0], noise_cov * inv[0, 0])
    assert best is not None  # (the quadratic alone is well posed for n >= 4)
    return best[1], best[2]


def load_level(
    torque_nm: FloatArray,
    force_n: FloatArray,
    angle_rad: FloatArray,
    sample_time_s: float,
    w_rad_s: float,
) -> LoadLevel:
    """The three signals' levels over one window (:func:`levels_through_ring`).

    Parameters
    ----------
    torque_nm, force_n, angle_rad : ndarray, shape (n,)
        The coupling torque (N m), shear force (N) and motor angle (rad) over the window.
    sample_time_s : float
        Sampling time (s).
    w_rad_s : float
        The ring's frequency (rad/s), or NaN.
    """
    sizes = {np.size(torque_nm), np.size(force_n), np.size(angle_rad)}
    if len(sizes) != 1:
        raise ValueError(f"load_level: the three signals differ in length ({sorted(sizes)})")
    y = np.column_stack([torque_nm, force_n, angle_rad])
    if y.shape[0] < 4:
        raise ValueError(f"load_level: {y.shape[0]} samples; 4 or more needed")
    levels, cov = _fit_levels(y, sample_time_s, w_rad_s)
    errors = np.sqrt(np.diag(cov))
    return LoadLevel(
        float(levels[0]), float(errors[0]), float(levels[1]), float(errors[1]),
        float(levels[2]), float(errors[2]), samples=int(np.size(torque_nm)),
        torque_force_corr=_corr(cov, errors, 1), torque_angle_corr=_corr(cov, errors, 2),
    )  # fmt: skip


def _corr(cov: FloatArray, errors: FloatArray, j: int) -> float:
    """The correlation of signal 0's error with signal ``j``'s (0 where either is 0)."""
    scale = float(errors[0] * errors[j])
    return float(np.clip(cov[0, j] / scale, -1.0, 1.0)) if scale > 0 else 0.0


def interpolated_level(before: LoadLevel, after: LoadLevel, fraction: float) -> LoadLevel:
    """One load measured twice, before and after another, interpolated to the other's
    instant: a drift of the sensor's bias (or a creep of the contact) that is linear in
    time cancels in the difference from the other load.

    Parameters
    ----------
    before, after : LoadLevel
        The same load, measured before and after.
    fraction : float
        Where the other load's instant lies between theirs (0: at ``before``'s, 1: at
        ``after``'s).
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"interpolated_level: fraction={fraction!r} must lie in [0, 1]")
    u, v = 1.0 - fraction, fraction

    def mix(x: float, y: float) -> float:
        return u * x + v * y

    def spread(x: float, y: float) -> float:
        return math.hypot(u * x, v * y)

    torque = spread(before.torque_std_nm, after.torque_std_nm)
    force = spread(before.force_std_n, after.force_std_n)
    angle = spread(before.angle_std_rad, after.angle_std_rad)

    def corr(x: LoadLevel, y: LoadLevel, other: float, cx: float, cy: float) -> float:
        # The mixed covariance over the mixed deviations.
        cov = u * u * cx * x.torque_std_nm + v * v * cy * y.torque_std_nm
        return 0.0 if torque * other == 0 else cov / (torque * other)

    return LoadLevel(
        mix(before.torque_nm, after.torque_nm), torque,
        mix(before.force_n, after.force_n), force,
        mix(before.angle_rad, after.angle_rad), angle,
        samples=before.samples + after.samples,
        torque_force_corr=corr(
            before, after, force,
            before.torque_force_corr * before.force_std_n,
            after.torque_force_corr * after.force_std_n,
        ),
        torque_angle_corr=corr(
            before, after, angle,
            before.torque_angle_corr * before.angle_std_rad,
            after.torque_angle_corr * after.angle_std_rad,
        ),
    )  # fmt: skip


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
    lever_std = math.hypot(lever_std, LEVER_FLOOR * lever)
    comp, comp_std = _ratio(d_th, d_th_std, d_tau, d_tau_std, cov_ta)
    comp_std = math.hypot(comp_std, COMPLIANCE_FLOOR * comp)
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
        delta_force_n=d_f,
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
