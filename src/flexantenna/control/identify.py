"""Self-calibration of the rod: its ``EI`` and density from free sweeps (an extension beyond
the paper).

A free sweep that starts abruptly (:data:`TAP_RAMP_S`) taps the rod: it rings at its free
modes while the motor sweeps at constant speed.  The rod's response to the *measured* motor
angle is predicted by a fine lumped model of the uniform rod (:func:`~flexantenna.beam.
lumped.uniform_free_model`, 60 masses, driven exactly as the impact detector's model is,
:class:`~.impact.DiscreteFreeRod`), with the rod's time scale ``T = sqrt(rho L^4 / EI)``
and a modal damping ratio as unknowns; the torque scale ``rho L^3 / T^2``, an offset, a
drift and the weight's ``cos(theta_el)`` enter linearly, and for ``T`` also the free ring
of the first two modes (any amplitude and phase: the model's own start, an abrupt sampled
angle, is the least certain part).  Least squares over the sweeps give ``T`` (so
``EI / rho``), the damping and ``rho``.  The damping acts on the motion relative to the
base.  Because the model is driven by the measured angle, the motor under its loop needs
no model (a clamped-base frequency would read 0.56 % low: the loop does not clamp the motor
at the rod's 10 Hz).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.optimize
import scipy.signal
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from ..backend import Backend
from ..beam.lumped import uniform_free_model
from ..design.config import ControllerConfig
from ..params.robot import BeamParams
from .calibrate import free_sweeps
from .impact import DiscreteFreeRod
from .settings import Axis, ExperimentSettings, SettingsError

__all__ = [
    "N_MASSES",
    "TAP_RAMP_S",
    "DiscreteFreeRod",
    "RodIdentification",
    "StaticRodFit",
    "TipMassFit",
    "fit_rod",
    "fit_static_rod",
    "fit_tip_mass",
    "identify_rod",
    "uniform_free_model",
]

FloatArray = NDArray[np.float64]

TAP_RAMP_S = 0.005
"""The sweep's start: fast enough to ring the rod (an SNR of about 10 at its first mode)."""
N_MASSES = 60
"""Masses of the model of the uniform rod (its first free frequency within 0.02 %)."""
FREE_RING_MODES = 2
"""Modes whose free ring (any amplitude and phase) the fit may add to the prediction."""
TIP_MASS_START = 0.03
"""The tip-mass fit's start (in the rod's mass): inside its bounds, where the finite
differences of its Jacobian see both sides."""
_DECLARED_ROUNDS = 4
"""Fits at most, each with the declared tip mass and clamp in the units of the last one's
rod (one where neither is declared)."""
SKIP_S = 0.01
"""The start of each sweep left out of the fit (the tap itself, where the encoder's steps
are largest against the motion)."""


@dataclass(frozen=True)
class RodIdentification:
    """What :func:`identify_rod` found.

    Attributes
    ----------
    time_scale_s : float
        ``T = sqrt(rho L^4 / EI)`` (s), and its standard deviation ``time_scale_std_s``.
    density_kg_m : float
        ``rho`` (kg/m), and ``density_std_kg_m``.
    flexural_rigidity_n_m2 : float
        ``EI = rho L^4 / T^2`` (N m^2).
    damping_ratio : float
        The rod's modal damping.
    residual_nm : float
        Standard deviation of the fit's residual (N m): the sensor's noise if the model fits.
    samples : int
        Samples fitted.
    static : StaticRodFit or None
        What presses on rigid objects gave (``EI`` and the clamp), where there were any:
        ``EI`` is then theirs, and the density ``EI T^2 / L^4``.
    tip_mass : TipMassFit or None
        The tip mass the sweeps give with the presses' ``EI`` (none: no presses, or the
        model declares one): reported, not written into the model.
    """

    time_scale_s: float
    time_scale_std_s: float
    density_kg_m: float
    density_std_kg_m: float
    flexural_rigidity_n_m2: float
    damping_ratio: float
    residual_nm: float
    samples: int
    static: StaticRodFit | None = None
    tip_mass: TipMassFit | None = None


@dataclass(frozen=True)
class _Sweep:
    angles_rad: FloatArray
    torque_nm: FloatArray
    elevation_rad: FloatArray
    time_s: FloatArray


@dataclass(frozen=True)
class _RodModes:
    """The fine free rod's modes: squared frequencies, modal inputs and outputs (times
    ``rho L^3 / T^2``: N m), the angle's direct torque, and the sorted frequencies."""

    w2: FloatArray
    b: FloatArray
    d: FloatArray
    c_m: float
    free_rad_nd: FloatArray


@lru_cache(maxsize=8)
def _rod_modes(tip_mass_nd: float = 0.0, clamp_compliance_nd: float = 0.0) -> _RodModes:
    model = uniform_free_model(N_MASSES, tip_mass_nd, clamp_compliance_nd)
    w2, v = (a.real for a in np.linalg.eig(model.K))
    arrays = (
        w2,
        np.linalg.solve(v, model.k_m),
        model.c_q @ v,
        np.sort(np.sqrt(np.linalg.eigvals(model.K).real)),
    )
    for a in arrays:  # (shared by every fit through the cache)
        a.setflags(write=False)
    return _RodModes(arrays[0], arrays[1], arrays[2], model.c_m, arrays[3])


def _modal_filters(
    T: float, zeta: float, rho_l3: float, ts: float, modes: _RodModes
) -> list[tuple[FloatArray, FloatArray]]:
    """The free rod's torque response to the motor angle, one second-order IIR filter per
    mode (each discretised exactly for a first-order hold on the angle, as
    :meth:`~.impact.DiscreteFreeRod.from_matrices` does one mode: all modes in one batch of
    matrix exponentials, and each transfer function from its 2 x 2 state matrix's trace and
    determinant)."""
    h = ts / T
    w2, b, d = modes.w2, modes.b, modes.d * (rho_l3 / T**2)
    damp = 2 * zeta * np.sqrt(w2)  # each mode's damping, on the motion relative to the base
    n = w2.size
    aug = np.zeros((n, 4, 4))
    aug[:, 0, 1] = h
    aug[:, 1, 0] = -w2 * h
    aug[:, 1, 1] = -damp * h
    aug[:, 1, 2] = b * h
    aug[:, 1, 3] = damp * (b / w2)
    aug[:, 2, 3] = 1.0
    E = scipy.linalg.expm(aug)
    P, g2 = E[:, :2, :2], E[:, :2, 3]
    g0 = E[:, :2, 2] - g2
    # x+ = P x + g0 u_k + g2 u_k+1 with y = c x, c = (d, 0): in standard form with
    # xi = x - g2 u, the input vector is P g2 + g0 and the feedthrough d g2[0].
    Bs = np.einsum("nij,nj->ni", P, g2) + g0
    feed = d * g2[:, 0]

    def char(M: FloatArray) -> FloatArray:  # (1, -trace, det) of each 2 x 2
        tr = M[:, 0, 0] + M[:, 1, 1]
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        return np.stack([np.ones(n), -tr, det], axis=1)

    den = char(P)
    closed = P.copy()
    closed[:, :, 0] -= Bs * d[:, None]  # P - B c, c = (d, 0)
    num = char(closed) + (feed - 1.0)[:, None] * den
    return [(num[i], den[i]) for i in range(n)]


def _prediction(
    sweeps: list[_Sweep], T: float, zeta: float, rho_l3: float, ts: float, modes: _RodModes
) -> list[FloatArray]:
    """Predicted torque of each sweep, from rest at its first angle (a rigid rotation
    bears no torque, so the response is that of the angle's change)."""
    filters = _modal_filters(T, zeta, rho_l3, ts, modes)
    out = []
    for s in sweeps:
        u = s.angles_rad - s.angles_rad[0]
        y = np.zeros(u.size)
        for num, den in filters:
            y += scipy.signal.lfilter(num, den, u)
        y += modes.c_m * (rho_l3 / T**2) * u
        out.append(y)
    return out


def _residual(
    sweeps: list[_Sweep],
    x: FloatArray,
    rho_l3: float,
    ts: float,
    skip: int,
    modes: _RodModes,
    *,
    free_ring: int = 0,
    scale: float | None = None,
) -> tuple[FloatArray, float, float]:
    """Residual after the linear parameters, the torque-scale factor found, and that
    factor's standard deviation (linear least squares, at fixed ``T`` and damping).

    ``free_ring`` modes may add their free ring with any amplitude and phase: what the
    model's own start (an abrupt, sampled angle) may have got wrong.  They make ``T``
    robust (docs/reproduction.md) but take part of the amplitude, so ``rho`` is fitted
    without them.  A given ``scale`` is taken as known (its deviation then 0)."""
    T, zeta = float(x[0]), float(x[1])
    preds = _prediction(sweeps, T, zeta, rho_l3, ts, modes)
    w = modes.free_rad_nd[:free_ring] / T
    per = 3 + 2 * free_ring
    cols, rhs, blocks = [], [], []
    for i, (s, p) in enumerate(zip(sweeps, preds, strict=True)):
        n = s.torque_nm.size - skip
        nuis = np.zeros((n, per * len(sweeps)))
        t = s.time_s[skip:] - s.time_s[skip]
        nuis[:, per * i] = 1.0
        nuis[:, per * i + 1] = t
        nuis[:, per * i + 2] = np.cos(s.elevation_rad[skip:]) - math.cos(float(s.elevation_rad[0]))
        for j, wj in enumerate(w):
            env = np.exp(-zeta * wj * t)
            wd = wj * math.sqrt(max(1 - zeta**2, 0.0))
            nuis[:, per * i + 3 + 2 * j] = env * np.cos(wd * t)
            nuis[:, per * i + 4 + 2 * j] = env * np.sin(wd * t)
        if scale is None:
            blocks.append(np.column_stack([p[skip:], nuis]))
            rhs.append(s.torque_nm[skip:])
        else:
            blocks.append(nuis)
            rhs.append(s.torque_nm[skip:] - scale * p[skip:])
        cols.append(n)
    X, y = np.vstack(blocks), np.concatenate(rhs)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r: FloatArray = y - X @ coef
    if scale is not None:
        return r, scale, 0.0
    sigma2 = float(r @ r) / max(r.size - X.shape[1], 1)
    var = float(np.linalg.pinv(X.T @ X)[0, 0]) * sigma2
    return r, float(coef[0]), math.sqrt(max(var, 0.0))


def fit_rod(
    sweeps: list[_Sweep],
    *,
    density_kg_m: float,
    length_m: float,
    time_scale_s: float,
    ts: float,
    tip_mass_nd: float = 0.0,
    clamp_compliance_nd: float = 0.0,
) -> RodIdentification:
    """Fit ``T``, the damping and ``rho`` to recorded free sweeps.

    Parameters
    ----------
    sweeps : list
        The sweeps (motor angle, measured torque, elevation, time).
    density_kg_m, length_m : float
        The model's density and length (the starting point; ``L`` is not fitted).
    time_scale_s : float
        The model's ``T`` (the starting point).
    ts : float
        The sampling time (s).
    tip_mass_nd, clamp_compliance_nd : float
        The model's tip mass (in units of its rod's mass) and clamp compliance
        (``EI / (k L)``), taken as known: free sweeps do not tell them from the rod's
        ``EI`` and density (docs/estimation.md).
    """
    modes = _rod_modes(float(tip_mass_nd), float(clamp_compliance_nd))
    # One BLAS thread: the fit's least squares (thousands of rows, a few dozen columns)
    # run several times slower on more (docs/estimation.md), and the result is then the
    # same whatever the machine's default.
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit_rod(sweeps, density_kg_m, length_m, time_scale_s, ts, modes)


def _fit_rod(
    sweeps: list[_Sweep],
    density_kg_m: float,
    length_m: float,
    time_scale_s: float,
    ts: float,
    modes: _RodModes,
) -> RodIdentification:
    rho_l3 = density_kg_m * length_m**3
    skip = round(SKIP_S / ts)

    def cost(v: FloatArray) -> float:
        T, zeta = time_scale_s * float(v[0]), float(v[1])
        if not (0.5 < v[0] < 2.0 and 0.0 <= zeta < 0.3):
            return math.inf
        x = np.array([T, zeta])
        r = _residual(sweeps, x, rho_l3, ts, skip, modes, free_ring=FREE_RING_MODES)[0]
        return float(r @ r)

    best = scipy.optimize.minimize(
        cost, np.array([1.0, 0.02]), method="Nelder-Mead",
        options={"xatol": 1e-7, "fatol": 1e-16, "maxiter": 400},
    )  # fmt: skip
    x = np.array([time_scale_s * best.x[0], best.x[1]])
    ring = FREE_RING_MODES
    r, _, _ = _residual(sweeps, x, rho_l3, ts, skip, modes, free_ring=ring)
    _, scale, scale_std = _residual(sweeps, x, rho_l3, ts, skip, modes)
    dof = max(r.size - 2 - 1 - (3 + 2 * ring) * len(sweeps), 1)
    sigma = math.sqrt(float(r @ r) / dof)
    # Standard deviations from the residual's Jacobian in (T, zeta, scale).
    J = np.zeros((r.size, 2))
    for j, h in enumerate((1e-6 * x[0], 1e-5)):
        dx = np.zeros(2)
        dx[j] = h
        J[:, j] = (_residual(sweeps, x + dx, rho_l3, ts, skip, modes, free_ring=ring)[0] - r) / h
    cov = np.linalg.pinv(J.T @ J) * sigma**2
    T = float(x[0])
    # The torque scale is rho L^3 / T^2 with the model's rho: the factor found is rho's.
    # Its spread at fixed T and damping, and what the spreads of T and of the damping
    # carry into it (the damping's most: the factor follows it closely), through the
    # factor's derivatives in both.
    grad = np.zeros(2)
    for j, h in enumerate((1e-6 * x[0], 1e-5)):
        dx = np.zeros(2)
        dx[j] = h
        grad[j] = (_residual(sweeps, x + dx, rho_l3, ts, skip, modes)[1] - scale) / h
    rho = density_kg_m * scale
    rho_std = density_kg_m * math.sqrt(scale_std**2 + max(float(grad @ cov @ grad), 0.0))
    return RodIdentification(
        time_scale_s=T,
        time_scale_std_s=math.sqrt(max(cov[0, 0], 0.0)),
        density_kg_m=rho,
        density_std_kg_m=rho_std,
        flexural_rigidity_n_m2=rho * length_m**4 / T**2,
        damping_ratio=float(x[1]),
        residual_nm=sigma,
        samples=int(r.size),
    )


def identify_rod(
    config: ControllerConfig,
    backend_for_sweep: Callable[[int], Backend],
    settings: ExperimentSettings,
    *,
    axis: Axis,
    sweeps: int = 2,
    sweep_time_s: float = 0.55,
    static: StaticRodFit | None = None,
) -> RodIdentification:
    """Tap the rod with ``sweeps`` abrupt free sweeps (nothing to touch) and fit it.

    Without ``static``, the sweeps give the time scale, the damping and the density (so
    ``EI``) around the model's declared tip mass and clamp.  With it (presses on rigid
    objects: :func:`fit_static_rod`), ``EI`` and the clamp are the presses'; the sweeps
    give the time scale, and, unless the model declares one, a tip mass
    (:func:`fit_tip_mass`, reported only); the density is ``EI T^2 / L^4``.

    Parameters
    ----------
    config : ControllerConfig
        The controller (its impact detector is not used: it never fires here).
    backend_for_sweep : callable
        ``i -> Backend`` with nothing to touch.
    settings : ExperimentSettings
        The procedure (its sweep speed; its ramp is replaced by :data:`TAP_RAMP_S`).
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    sweeps : int
        How many sweeps.
    sweep_time_s : float
        Length of each (s); the travel limit stops a longer one.
    static : StaticRodFit, optional
        What presses gave.
    """
    tap = dataclasses.replace(settings, sweep_ramp_s=TAP_RAMP_S)
    recorded = []
    for rows in free_sweeps(config, backend_for_sweep, tap, axis, sweeps, sweep_time_s):
        if rows["time_s"].size < 100:
            continue
        angle = rows["angle_rad"]
        elevation = angle if axis == "elevation" else np.zeros(angle.size)
        recorded.append(_Sweep(angle, rows["torque_measured_nm"], elevation, rows["time_s"]))
    if not recorded:
        raise SettingsError("identify: no free sweep lasted 0.1 s (an object in the way?)")
    beam = config.robot.beam
    ts = config.robot.control.sample_time_s
    if static is not None:
        beam = dataclasses.replace(
            beam,
            youngs_modulus_pa=static.flexural_rigidity_n_m2 / beam.area_moment_m4,
            clamp_stiffness_nm_per_rad=1.0 / static.clamp_compliance_rad_per_nm
            if static.clamp_compliance_rad_per_nm > 0
            else math.inf,
        )
    ident = _declared_fit(recorded, beam, ts)
    if static is None:
        return ident
    ei, L, T = static.flexural_rigidity_n_m2, beam.length_m, ident.time_scale_s
    # The tip mass the sweeps then see is reported, not taken: known only to about a fifth
    # of a 10 % mass, it draws the frequency table towards the truth without reaching it,
    # so that the frequency agrees with the static channels and pulls the fusion off
    # (docs/estimation.md).  The density EI T^2 / L^4 keeps the free frequency right.
    tip = None
    if not beam.tip_mass_kg:
        tip = fit_tip_mass(
            recorded, flexural_rigidity_nm2=ei, length_m=L, time_scale_s=T,
            damping_ratio=ident.damping_ratio, ts=ts,
            clamp_compliance_nd=beam.clamp_compliance_nd,
        )  # fmt: skip
    rho = ei * T**2 / L**4
    rel = math.hypot(static.flexural_rigidity_std_n_m2 / ei, 2 * ident.time_scale_std_s / T)
    return dataclasses.replace(
        ident,
        flexural_rigidity_n_m2=ei,
        density_kg_m=rho,
        density_std_kg_m=rho * rel,
        static=static,
        tip_mass=tip,
    )


def _declared_fit(recorded: list[_Sweep], beam: BeamParams, ts: float) -> RodIdentification:
    """:func:`fit_rod` around ``beam``'s declared tip mass (kg) and clamp (N m/rad): they
    are fixed, their nondimensional values are not (they follow the density and the EI
    found), so the fit is repeated on them."""
    density, rigidity = beam.linear_density_kg_m, beam.flexural_rigidity_nm2
    previous = (math.nan, math.nan)
    for _ in range(_DECLARED_ROUNDS):
        declared = (
            beam.tip_mass_kg / (density * beam.length_m),
            rigidity / (beam.clamp_stiffness_nm_per_rad * beam.length_m),
        )
        if np.allclose(declared, previous, rtol=1e-4, atol=0.0):
            break
        ident = fit_rod(
            recorded,
            density_kg_m=beam.linear_density_kg_m,
            length_m=beam.length_m,
            time_scale_s=beam.scales.time_s,
            ts=ts,
            tip_mass_nd=declared[0],
            clamp_compliance_nd=declared[1],
        )
        density, rigidity = ident.density_kg_m, ident.flexural_rigidity_n_m2
        previous = declared
    return ident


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
