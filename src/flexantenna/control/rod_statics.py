"""What the rod shows at rest: ``EI`` and the clamp from static presses on rigid objects,
and, with that ``EI``, the tip mass free sweeps then see (:mod:`.identify` uses both)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from .free_rod import FREE_RING_MODES, SKIP_S, _residual, _rod_modes, _Sweep
from .settings import SettingsError

__all__ = ["TIP_MASS_START", "StaticRodFit", "TipMassFit", "fit_static_rod", "fit_tip_mass"]

FloatArray = NDArray[np.float64]

TIP_MASS_START = 0.03
"""The tip-mass fit's start (in the rod's mass): inside its bounds, where the finite
differences of its Jacobian see both sides."""


@dataclass(frozen=True)
class StaticRodFit:
    """What static presses on rigid objects say of the rod: ``d theta / d tau = lc / (3 EI)
    + 1 / k`` at each press, the contact ``lc`` placed by its lever arm.

    Attributes
    ----------
    flexural_rigidity_n_m2, flexural_rigidity_std_n_m2 : float
        ``EI`` (N m^2) and its standard deviation.
    clamp_compliance_rad_per_nm, clamp_compliance_std_rad_per_nm : float
        The clamp's ``1 / k`` (rad / N m) and its deviation; 0 and NaN where it was not
        fitted (one press, or ``clamp`` given).
    chi2 : float
        The weighted residual's sum of squares (about the presses less the parameters,
        where the model holds).
    presses : int
        How many presses.
    """

    flexural_rigidity_n_m2: float
    flexural_rigidity_std_n_m2: float
    clamp_compliance_rad_per_nm: float
    clamp_compliance_std_rad_per_nm: float
    chi2: float
    presses: int

    @property
    def clamp_resolved(self) -> bool:
        """The clamp's compliance lies more than three of its deviations above zero."""
        c, s = self.clamp_compliance_rad_per_nm, self.clamp_compliance_std_rad_per_nm
        return math.isfinite(s) and c > 3.0 * s


def fit_static_rod(
    lever_m: NDArray[np.float64] | list[float],
    lever_std_m: NDArray[np.float64] | list[float],
    compliance_rad_per_nm: NDArray[np.float64] | list[float],
    compliance_std_rad_per_nm: NDArray[np.float64] | list[float],
    *,
    clamp_compliance_rad_per_nm: float | None = None,
) -> StaticRodFit:
    """``EI`` and the clamp's compliance from presses on rigid objects: the straight line
    ``C = lc / (3 EI) + c`` through the presses' (lever arm, compliance), both with errors
    (weighted least squares, each press weighted by ``sigma_C^2 + (sigma_lc / 3 EI)^2``,
    iterated on the slope).

    Parameters
    ----------
    lever_m, lever_std_m : sequence of float
        Each press's lever arm (m) and its deviation.
    compliance_rad_per_nm, compliance_std_rad_per_nm : sequence of float
        Its rotational compliance (rad / N m) and deviation.
    clamp_compliance_rad_per_nm : float, optional
        The clamp's compliance, if known (0: rigid); otherwise it is fitted, which takes
        two presses at different contacts.
    """
    lc, lc_sd, comp, comp_sd = (
        np.asarray(a, dtype=float)
        for a in (lever_m, lever_std_m, compliance_rad_per_nm, compliance_std_rad_per_nm)
    )
    n = lc.size
    if not (lc.shape == lc_sd.shape == comp.shape == comp_sd.shape) or n < 1:
        raise SettingsError("identify: the presses' lever arms and compliances differ in number")
    if not (np.all(np.isfinite(lc)) and np.all(np.isfinite(comp)) and np.all(lc > 0)):
        raise SettingsError("identify: a press measured no lever arm or compliance")
    fit_clamp = clamp_compliance_rad_per_nm is None
    if fit_clamp and (n < 2 or np.ptp(lc) < 3.0 * float(np.max(lc_sd))):
        raise SettingsError(
            "identify: the clamp's compliance needs presses at two contact points or more, "
            "apart by more than their lever arms' errors"
        )
    c_known = 0.0 if fit_clamp else float(clamp_compliance_rad_per_nm)  # type: ignore[arg-type]
    X = np.column_stack([lc, np.ones(n)]) if fit_clamp else lc[:, None]
    y = comp - c_known
    slope = float(np.sum(lc * y) / np.sum(lc * lc))
    for _ in range(5):
        w = 1.0 / (comp_sd**2 + (slope * lc_sd) ** 2)
        cov = np.linalg.inv(X.T @ (w[:, None] * X))
        coef = cov @ (X.T @ (w * y))
        slope = float(coef[0])
    r = y - X @ coef
    chi2 = float(np.sum(w * r * r))
    ei = 1.0 / (3.0 * slope)
    ei_std = ei * math.sqrt(float(cov[0, 0])) / abs(slope)
    clamp, clamp_std = (
        (float(coef[1]), math.sqrt(float(cov[1, 1]))) if fit_clamp else (c_known, math.nan)
    )
    return StaticRodFit(ei, ei_std, clamp, clamp_std, chi2, n)


@dataclass(frozen=True)
class TipMassFit:
    """A tip mass found in free sweeps with the rod's ``EI`` given (:func:`fit_tip_mass`).

    Attributes
    ----------
    tip_mass_nd, tip_mass_std_nd : float
        The tip mass in units of the rod's mass, and its deviation.
    time_scale_s : float
        The rod's ``T`` with that tip mass (s); its density is ``EI T^2 / L^4``.
    damping_ratio : float
        The modal damping.
    residual_nm : float
        The fit's residual (N m).
    """

    tip_mass_nd: float
    tip_mass_std_nd: float
    time_scale_s: float
    damping_ratio: float
    residual_nm: float

    @property
    def resolved(self) -> bool:
        """The tip mass lies more than three of its deviations above zero."""
        return self.tip_mass_nd > 3.0 * self.tip_mass_std_nd


def fit_tip_mass(
    sweeps: list[_Sweep],
    *,
    flexural_rigidity_nm2: float,
    length_m: float,
    time_scale_s: float,
    damping_ratio: float,
    ts: float,
    clamp_compliance_nd: float = 0.0,
) -> TipMassFit:
    """The tip mass, the time scale and the damping from free sweeps, the rod's ``EI``
    given (by static presses): the torque's scale ``rho L^3 / T^2`` is then ``EI / L``
    whatever ``T``, so the sweeps' amplitude as well as their frequency carry the mass.

    Parameters
    ----------
    sweeps : list
        The sweeps.
    flexural_rigidity_nm2 : float
        ``EI`` (N m^2).
    length_m : float
        ``L`` (m).
    time_scale_s, damping_ratio : float
        The starting point (a uniform rod's fit).
    ts : float
        The sampling time (s).
    clamp_compliance_nd : float
        The clamp's ``EI / (k L)`` (0: rigid).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit_tip_mass(
            sweeps, flexural_rigidity_nm2, length_m, time_scale_s, damping_ratio, ts,
            clamp_compliance_nd,
        )  # fmt: skip


def _fit_tip_mass(
    sweeps: list[_Sweep],
    ei: float,
    length_m: float,
    T0: float,
    zeta0: float,
    ts: float,
    clamp_nd: float,
) -> TipMassFit:
    skip = round(SKIP_S / ts)

    def residual(v: FloatArray) -> FloatArray:
        T = T0 * float(v[0])
        rho_l3 = ei * T**2 / length_m
        modes = _rod_modes(float(v[2]), clamp_nd)
        x = np.array([T, float(v[1])])
        return _residual(sweeps, x, rho_l3, ts, skip, modes, free_ring=FREE_RING_MODES, scale=1.0)[
            0
        ]

    start = np.array([1.0, zeta0, TIP_MASS_START])
    sol = scipy.optimize.least_squares(
        residual, start, bounds=([0.5, 0.0, 0.0], [2.0, 0.3, 1.0]),
        x_scale=[1e-3, 1e-3, 1e-2], diff_step=[1e-4] * 3,
    )  # fmt: skip
    r = np.asarray(sol.fun, dtype=float)
    jac = np.asarray(sol.jac, dtype=float)  # (dense: the finite differences')
    dof = max(r.size - 3 - (3 + 2 * FREE_RING_MODES) * len(sweeps), 1)
    sigma2 = float(r @ r) / dof
    cov = np.linalg.pinv(jac.T @ jac) * sigma2
    return TipMassFit(
        tip_mass_nd=float(sol.x[2]),
        tip_mass_std_nd=math.sqrt(max(float(cov[2, 2]), 0.0)),
        time_scale_s=T0 * float(sol.x[0]),
        damping_ratio=float(sol.x[1]),
        residual_nm=math.sqrt(sigma2),
    )
