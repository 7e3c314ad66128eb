"""Sampled robustness of the fast force loop: the loop on the twin's model.

The symbolic Routh proof (:func:`~flexantenna.design.symbolic_proof`) covers the
paper's PI on the first-mode truncation.  The fast controller's
feedback is the integral loop through the inner loop, the coupling-torque compensation and
the damper; what it closes around is the rod as the twin models it (a finite-element beam
on the motor's inertia, the contact a spring of any stiffness, modal damping), sampled with
a zero-order hold at ``Ts``.  For each true contact, contact-point error (the controller's
gains and damper designed at ``lc (1 + error)``), contact stiffness and rod damping, the
sampled closed loop is built (:func:`closed_loop`) and its spectral radius checked: the loop
is stable when it is below 1.  The motor's friction is left out (its linearisation is the
compensated drive); the force loop's integrator is taken as running (the dead band only
stops it), the inner loop's as held (as it is once the transition is over).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..control.inner import DiscreteInnerLoop
from ..design.config import ControllerConfig
from ..design.damper_table import damper_table
from ..design.damping import damper_filter
from ..design.fast_force import CROSSOVER_RAD_S
from ..params import SystemParams
from ..twin.plane import ContactSpring, PlaneModel

__all__ = ["RobustnessCase", "closed_loop", "sampled_robustness"]

FloatArray = NDArray[np.float64]

RIGID_N_M = 1e8
"""The stiffest contact tried (N/m): rigid, for the sampled loop."""


@dataclass(frozen=True)
class RobustnessCase:
    """One sampled loop and its verdict.

    Attributes
    ----------
    axis : str
        The pushing axis.
    contact_nd : float
        The true contact point.
    estimate_error : float
        The relative error of the contact point the controller was designed for.
    stiffness_n_m : float
        The contact stiffness (N/m).
    rod_damping : float
        The rod's modal damping ratio.
    damper : bool
        Whether the active damper was in the loop.
    spectral_radius : float
        The sampled loop's largest ``|z|``: stable below 1.
    pinned_damping : float
        The least damping ratio of its oscillatory poles.
    theta_e_rad : float
        The surface angle the gain was scheduled on (rad).
    """

    axis: str
    contact_nd: float
    estimate_error: float
    stiffness_n_m: float
    rod_damping: float
    damper: bool
    spectral_radius: float
    pinned_damping: float
    theta_e_rad: float = 0.0

    @property
    def stable(self) -> bool:
        """Whether the sampled loop is stable."""
        return self.spectral_radius < 1.0


def closed_loop(
    params: SystemParams,
    config: ControllerConfig,
    axis: int,
    contact_nd: float,
    *,
    estimate_nd: float,
    stiffness_n_m: float,
    damper: bool,
    noise_nm: float,
    theta_e_rad: float = 0.0,
) -> FloatArray:
    """The sampled fast force loop's state matrix.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin (the plant: ``params.twin``'s rod and damping).
    config : ControllerConfig
        The controller.
    axis : {0, 1}
        The pushing axis.
    contact_nd : float
        The true contact point (fraction of L).
    estimate_nd : float
        The contact point the controller schedules on.
    stiffness_n_m : float
        The contact's stiffness (N/m).
    damper : bool
        Whether the active damper is in the loop.
    noise_nm : float
        The torque noise the damper's budget is computed for (N m).
    theta_e_rad : float
        The surface angle the controller's gain is scheduled on (rad): ``G(0)`` carries the
        rod's weight there (the twin's plant takes gravity as a load, not a stiffness).
    """
    ts = params.control.sample_time_s
    motor = params.azimuth if axis == 0 else params.elevation
    s_c = contact_nd * params.beam.length_m
    model = PlaneModel(params.twin_beam, motor, params.twin.rod, (s_c,))
    k = stiffness_n_m  # (exact: the sampled model is the matrix exponential)
    beam = params.twin_beam
    m_local = beam.linear_density_kg_m * beam.length_m / params.twin.rod.n_elements
    c = 2.0 * params.twin.contact.damping_ratio * math.sqrt(k * m_local)
    mode = model.mode(ContactSpring(s_c, k, c), False, ts)
    nx = model.n_x
    Gx, Gtau = mode.G[:, :nx], mode.G[:, nx]
    torque_x, torque_tau = mode.out[0, :nx], float(mode.out[0, nx])
    # The controller at the estimate.
    loop = DiscreteInnerLoop(config.inner[axis], ts)
    Ai, Bi, Ci, Di = (np.asarray(x, dtype=float) for x in (loop._A, loop._B, loop._C, loop._D))
    # Once the transition is over the inner loop's integrator is held (the force loop
    # integrates): in the controller's modal coordinates its mode is a constant, left out
    # of the deviations; the derivative filter's mode runs on.
    lam, V = np.linalg.eig(Ai)
    Vinv = np.linalg.inv(V)
    f = [i for i in range(lam.size) if abs(lam[i] - 1.0) > 1e-9]
    Ai = np.real(np.diag(lam[f]))
    Bi, Ci = np.real((Vinv @ Bi)[f]), np.real((Ci[None, :] @ V)[0, f])
    g0 = config.tables.static_gain_nm_per_rad(estimate_nd, theta_e_rad)
    ki = CROSSOVER_RAD_S / g0
    gain = motor.torque_constant_output_nm_per_v
    if damper:
        d = damper_table(config.robot, config.inner[axis].motor).choose(estimate_nd, noise_nm)
        filt = damper_filter(d.gain_v_s_per_nm, d.filter_rad_s, ts)
        Ad, Bd, Cd, Dd = (np.asarray(x, dtype=float) for x in (filt.A, filt.B, filt.C, filt.D))
    else:
        Ad, Bd, Cd, Dd = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    ni, nd = Ai.shape[0], Ad.shape[0]
    # State z = [x, xi, u, xd, tau_prev]; the torque read at k is torque_x x + torque_tau
    # tau_prev (the input held over the sample that ended there).
    n = nx + ni + 1 + nd + 1
    ix, ii, iu, idd, it = 0, nx, nx + ni, nx + ni + 1, n - 1
    gam = np.zeros(n)
    gam[ix:ii], gam[it] = torque_x, torque_tau
    theta = np.zeros(n)
    theta[0] = 1.0
    # V = C_i xi + D_r u + D_y theta + Gamma / gain + (C_d xd + D_d Gamma);  tau = gain V.
    v = Di[0] * np.eye(n)[iu] + Di[1] * theta + (1.0 / gain + float(Dd[0, 0])) * gam
    v[ii:iu] += Ci
    if nd:
        v[idd:it] += Cd[0]
    tau = gain * v
    M = np.zeros((n, n))
    M[ix:ii] = Gx @ np.eye(nx, n) + np.outer(Gtau, tau)
    M[ii:iu] = (
        Ai @ np.eye(ni, n, ii) + np.outer(Bi[:, 0], np.eye(n)[iu]) + np.outer(Bi[:, 1], theta)
    )
    M[iu] = np.eye(n)[iu] - ki * ts * gam
    if nd:
        M[idd:it] = Ad @ np.eye(nd, n, idd) + np.outer(Bd[:, 0], gam)
    M[it] = tau
    return M


def sampled_robustness(
    params: SystemParams,
    *,
    axes: Sequence[str] = ("azimuth", "elevation"),
    contacts: Sequence[float] = (0.2, 0.3, 0.5, 0.7, 0.9, 1.0),
    errors: Sequence[float] = (-0.2, 0.0, 0.2),
    stiffnesses_n_m: Sequence[float] = (100.0, 1e3, 1e4, 1e5, 1e6, RIGID_N_M),
    rod_dampings: Sequence[float] = (0.005, 0.02),
    noise_nm: float = 5e-4,
    surface_angles_rad: Sequence[float] = (-1.0, 0.0, 1.0),
) -> list[RobustnessCase]:
    """Every combination's sampled loop, with and without the damper.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    axes : sequence of str
        The pushing axes.
    contacts : sequence of float
        True contact points.
    errors : sequence of float
        Relative errors of the contact point the controller is designed for.
    stiffnesses_n_m : sequence of float
        Contact stiffnesses (N/m).
    rod_dampings : sequence of float
        The rod's modal damping ratios.
    noise_nm : float
        The torque noise the damper is designed for (N m).
    surface_angles_rad : sequence of float
        Surface angles the elevation's gain is scheduled on (rad; the azimuth has no
        gravity in its gain and takes 0 only).
    """
    config = ControllerConfig.design(params, sensor_range=params.twin.sensor.range_ft)
    ts = params.control.sample_time_s
    out = []
    for zeta in rod_dampings:
        rod = dataclasses.replace(params.twin.rod, damping_ratio=zeta)
        p = dataclasses.replace(params, twin=dataclasses.replace(params.twin, rod=rod))
        for axis, lc, err, k, damp, th in itertools.product(
            axes, contacts, errors, stiffnesses_n_m, (False, True), surface_angles_rad
        ):
            a = 0 if axis == "azimuth" else 1
            if a == 0 and th != surface_angles_rad[0]:
                continue
            M = closed_loop(
                p, config, a, lc, estimate_nd=min(lc * (1 + err), 1.0), stiffness_n_m=k,
                damper=damp, noise_nm=noise_nm, theta_e_rad=th if a == 1 else 0.0,
            )  # fmt: skip
            z = np.linalg.eigvals(M).astype(complex)
            s = np.log(z[np.abs(z) > 0]) / ts
            osc = s[s.imag > 20.0]
            zeta_min = float(np.min(-osc.real / np.abs(osc))) if osc.size else math.nan
            radius = float(np.max(np.abs(z)))
            th_used = th if a == 1 else 0.0
            out.append(RobustnessCase(axis, lc, err, k, zeta, damp, radius, zeta_min, th_used))
    return out
