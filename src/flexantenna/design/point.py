"""The design at one operating point (``flexantenna design``): plant, PI, closed loop."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..lazy import lazy_module
from ..linear.transfer import ContactTransfer, TruncationKind, contact_transfer
from ..params.robot import RobotParams
from .force_pi import ForcePI, closed_torque_loop, design_force_pi, settling_time_s

if TYPE_CHECKING:
    import control
else:
    control = lazy_module("control")

__all__ = ["STEP_TIME_S", "DesignPoint", "design_point"]

FloatArray = NDArray[np.float64]

STEP_TIME_S: FloatArray = np.arange(0.0, 1.0, 1e-4)
"""Where the closed torque loop's step responses are sampled (s)."""


@dataclass(frozen=True)
class DesignPoint:
    """Plant, controller and closed loop at one contact point and surface angle.

    Attributes
    ----------
    transfer : ContactTransfer
        The plant.
    pi : ForcePI
        The PI tuned for it.
    settling_time_s : float
        5 % settling time of the closed torque loop, truncated plant (the "ideal" figure).
    settling_time_full_s : float
        The same with the full lumped model as the plant.
    closed_loop_poles : ndarray, shape (5,)
        Closed-loop poles with the truncated plant (complex, 1/s).
    closed_loop_poles_full : ndarray
        Closed-loop poles with the full plant.
    step_time_s : ndarray, shape (N,)
        Times of the unit step responses (s).
    step_truncated, step_full : ndarray, shape (N,)
        The closed torque loop's unit step response, truncated and full plant (-).
    """

    transfer: ContactTransfer
    pi: ForcePI
    settling_time_s: float
    settling_time_full_s: float
    closed_loop_poles: NDArray[np.complex128]
    closed_loop_poles_full: NDArray[np.complex128]
    step_time_s: FloatArray
    step_truncated: FloatArray
    step_full: FloatArray

    def as_json(self) -> dict[str, Any]:
        """The keys of ``flexantenna design --json``."""
        t = self.transfer.truncation

        def pairs(p: NDArray[np.complex128]) -> list[list[float]]:
            order = np.lexsort((p.imag, p.real))
            return [[float(z.real), float(z.imag)] for z in p[order]]

        return {
            "contact": self.transfer.contact_nd,
            "theta_e_deg": math.degrees(self.transfer.theta_e_rad),
            "truncation": self.transfer.truncation_kind,
            "a_nd": t.a_nd,
            "b_nd": t.b_nd,
            "c_nd": t.c_nd,
            "d_nd": t.d_nd,
            "alpha_rad_s": self.transfer.alpha_rad_s,
            "beta_rad_s": self.transfer.beta_rad_s,
            "Ka_nm_per_rad": self.transfer.ka_nm_per_rad,
            "Kc_rad_per_nm": self.pi.kc_rad_per_nm,
            "ac_per_s": self.pi.ac_per_s,
            "ac_eps": self.pi.ac_eps,
            "robust": self.pi.robust and self.transfer.alpha_rad_s > self.transfer.beta_rad_s,
            "settling_time_s": self.settling_time_s,
            "settling_time_full_s": self.settling_time_full_s,
            "closed_loop_poles": pairs(self.closed_loop_poles),
            "closed_loop_poles_full": pairs(self.closed_loop_poles_full),
        }


def design_point(
    params: RobotParams,
    contact_nd: float,
    *,
    theta_e_rad: float = 0.0,
    truncation: TruncationKind = "high_frequency",
) -> DesignPoint:
    """Design the PI at ``(lc, theta_e)`` and evaluate its closed loop, truncated and full.

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_nd : float
        Contact point (fraction of L).
    theta_e_rad : float
        Angle of the contacted surface (rad).
    truncation : {"high_frequency", "static"}
        Which first-mode truncation.
    """
    plant = contact_transfer(params, contact_nd, theta_e_rad=theta_e_rad, truncation=truncation)
    eps = params.control.inner_time_constant_s
    pi = design_force_pi(
        plant.alpha_rad_s,
        plant.beta_rad_s,
        plant.ka_nm_per_rad,
        eps_s=eps,
        pole_rad_s=params.control.outer_pole_rad_s,
    )
    truncated = closed_torque_loop(pi, plant.G_a())
    full = closed_torque_loop(pi, plant.G())
    return DesignPoint(
        transfer=plant,
        pi=pi,
        settling_time_s=settling_time_s(truncated),
        settling_time_full_s=settling_time_s(full),
        closed_loop_poles=np.asarray(truncated.poles(), dtype=complex),
        closed_loop_poles_full=np.asarray(full.poles(), dtype=complex),
        step_time_s=STEP_TIME_S,
        step_truncated=np.asarray(control.step_response(truncated, T=STEP_TIME_S).outputs),
        step_full=np.asarray(control.step_response(full, T=STEP_TIME_S).outputs),
    )
