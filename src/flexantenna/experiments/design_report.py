"""The design at one operating point (``flexantenna design``) and the design figures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..design.force_pi import ForcePI, closed_torque_loop, design_force_pi, settling_time_s
from ..linear.transfer import (
    ContactTransfer,
    TruncationKind,
    contact_transfer,
    truncation_coefficients,
)
from ..params import SystemParams

__all__ = [
    "DesignPoint",
    "TruncationCurves",
    "design_point",
    "truncation_curves",
    "write_design_figures",
]

FloatArray = NDArray[np.float64]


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
    """

    transfer: ContactTransfer
    pi: ForcePI
    settling_time_s: float
    settling_time_full_s: float
    closed_loop_poles: NDArray[np.complex128]
    closed_loop_poles_full: NDArray[np.complex128]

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
            "Kc": self.pi.kc_rad_per_nm,
            "ac_per_s": self.pi.ac_per_s,
            "ac_eps": self.pi.ac_eps,
            "robust": self.pi.robust and self.transfer.alpha_rad_s > self.transfer.beta_rad_s,
            "settling_time_s": self.settling_time_s,
            "settling_time_full_s": self.settling_time_full_s,
            "closed_loop_poles": pairs(self.closed_loop_poles),
            "closed_loop_poles_full": pairs(self.closed_loop_poles_full),
        }


def design_point(
    params: SystemParams,
    contact_nd: float,
    *,
    theta_e_rad: float = 0.0,
    truncation: TruncationKind = "high_frequency",
) -> DesignPoint:
    """Design the PI at ``(lc, theta_e)`` and evaluate its closed loop, truncated and full."""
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
    )


@dataclass(frozen=True)
class TruncationCurves:
    """``a, b, c, d`` and ``alpha, beta`` against the contact point (Fig. 5, Fig. A2).

    Attributes
    ----------
    contact_nd : ndarray, shape (C,)
        Contact grid.
    a, b, c, d : ndarray, shape (C,)
        Nondimensional truncation coefficients.
    alpha_rad_s : ndarray, shape (C,)
        Truncated-plant pole.
    theta_e_deg : ndarray, shape (E,)
        Surface angles of the ``beta`` curves.
    beta_rad_s : ndarray, shape (E, C)
        Truncated-plant zero at each angle.
    """

    contact_nd: FloatArray
    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    alpha_rad_s: FloatArray
    theta_e_deg: FloatArray
    beta_rad_s: FloatArray


def truncation_curves(params: SystemParams, *, step: float = 0.002) -> TruncationCurves:
    """Sample the truncation coefficients and ``alpha, beta`` on a contact grid."""
    n = round(1.0 / step)
    lc = np.arange(1, n + 1, dtype=np.float64) / n
    a, b, c, d = truncation_coefficients(params, lc)
    T = params.beam.scales.time_s
    theta = np.array([-90.0, 0.0, 90.0])
    g_sin = params.gravity_nd * np.sin(np.radians(theta))[:, None]
    beta2 = (a[None, :] + (b[None, :] + c[None, :] * g_sin) / d[None, :]) / T**2
    return TruncationCurves(lc, a, b, c, d, np.sqrt(a) / T, theta, np.sqrt(np.clip(beta2, 0, None)))


def write_design_figures(out_dir: str | Path, params: SystemParams | None = None) -> list[str]:
    """Write Fig. 5, Fig. A2, the inner-loop and torque-loop step responses; return names."""
    from ..design.inner_loop import design_inner_loop, discrete_check
    from ..plots.design import plot_fig5, plot_fig_a2, plot_inner_loop_step, plot_torque_loop_step

    params = params if params is not None else SystemParams()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curves = truncation_curves(params)
    inner = [design_inner_loop(m, params.control) for m in (params.azimuth, params.elevation)]
    checks = [discrete_check(d, params.control.sample_time_s) for d in inner]
    points = [design_point(params, lc) for lc in (0.5, 0.9)]
    figures = {
        "fig5_alpha_beta.png": plot_fig5(curves),
        "figA2_truncation_coefficients.png": plot_fig_a2(curves),
        "inner_loop_step.png": plot_inner_loop_step(inner, checks, labels=["azimuth", "elevation"]),
        "torque_loop_step.png": plot_torque_loop_step(points),
    }
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=120)
    return list(figures)
