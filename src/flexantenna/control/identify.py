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

import numpy as np
import scipy.optimize
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from ..backend import Backend
from ..design.config import ControllerConfig
from ..params.robot import BeamParams
from .calibrate import free_sweeps
from .free_rod import FREE_RING_MODES, SKIP_S, _residual, _rod_modes, _RodModes, _Sweep
from .rod_statics import StaticRodFit, TipMassFit, fit_static_rod, fit_tip_mass
from .settings import Axis, ExperimentSettings, SettingsError

__all__ = [
    "TAP_RAMP_S",
    "RodIdentification",
    "StaticRodFit",
    "TipMassFit",
    "fit_rod",
    "fit_static_rod",
    "fit_tip_mass",
    "identify_rod",
]

FloatArray = NDArray[np.float64]

TAP_RAMP_S = 0.005
"""The sweep's start: fast enough to ring the rod (an SNR of about 10 at its first mode)."""
_DECLARED_ROUNDS = 4
"""Fits at most, each with the declared tip mass and clamp in the units of the last one's
rod (one where neither is declared)."""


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
