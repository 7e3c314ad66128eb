"""Design figures: Fig. 5, Fig. A2, inner-loop and closed torque-loop step responses."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..design.inner_loop import DiscreteCheck
from ..design.point import DesignPoint
from ..linear.curves import TruncationCurves

__all__ = ["plot_fig5", "plot_fig_a2", "plot_inner_loop_step", "plot_torque_loop_step"]


def plot_fig5(curves: TruncationCurves) -> Figure:
    """Fig. 5: ``alpha(lc)`` and ``beta(lc, theta_e)`` of the truncated plant."""
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    ax.plot(curves.contact_nd, curves.alpha_rad_s, "k-", lw=2, label=r"$\alpha$ (poles)")
    for th, beta in zip(curves.theta_e_deg, curves.beta_rad_s, strict=True):
        ax.plot(curves.contact_nd, beta, "--", lw=1.3, label=rf"$\beta$, $\theta_e$ = {th:+.0f}°")
    ax.set_xlabel(r"contact point $\lambda_c$ (-)")
    ax.set_ylabel("frequency (rad/s)")
    ax.set_xlim(0, 1)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(r"Truncated plant: $\alpha > \beta$ for every contact point (Fig. 5)")
    return fig


def plot_fig_a2(curves: TruncationCurves) -> Figure:
    """Fig. A2: the nondimensional coefficients ``a, b, c, d`` against the contact point."""
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.0), layout="constrained")
    for ax, name, values in zip(
        axes.flat, "abcd", (curves.a, curves.b, curves.c, curves.d), strict=True
    ):
        ax.plot(curves.contact_nd, values, "-", lw=1.5)
        ax.set_xlabel(r"contact point $\lambda_c$ (-)")
        ax.set_ylabel(f"{name}" + r"$(\lambda_c)$ (nondimensional)")
        ax.set_xlim(0, 1)
        ax.grid(True, alpha=0.3)
        ax.set_title(f"({name})")
    axes[1, 1].set_ylim(0, min(float(np.max(curves.d)), 5 * float(np.median(curves.d))))
    fig.suptitle("First-mode truncation coefficients (Fig. A2)")
    return fig


def plot_inner_loop_step(checks: Sequence[DiscreteCheck], *, labels: Sequence[str]) -> Figure:
    """Unit step of the inner loop: continuous design vs the loop sampled at ``Ts``.

    Parameters
    ----------
    checks : sequence of DiscreteCheck
        One per axis (:func:`~flexantenna.design.inner_loop.discrete_check`).
    labels : sequence of str
        Their names.
    """
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    first = checks[0]
    ax.plot(first.time_s, first.step_continuous, "k-", lw=2, label=r"designed $1/(1+\epsilon s)^2$")
    for check, label in zip(checks, labels, strict=True):
        ts = check.sample_time_s
        ax.step(
            check.time_s,
            check.step_sampled,
            where="post",
            lw=1.2,
            label=f"{label}, sampled at {ts * 1e3:g} ms (max error {check.max_step_error:.3f})",
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"motor angle / reference $\theta_m / \theta_m^*$ (-)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Inner position loop: unit step")
    return fig


def plot_torque_loop_step(points: Sequence[DesignPoint]) -> Figure:
    """Unit step of the closed torque loop: truncated plant vs the full lumped model.

    Parameters
    ----------
    points : sequence of DesignPoint
        The operating points (:func:`~flexantenna.design.point.design_point`).
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    for p in points:
        lc = p.transfer.contact_nd
        for y, style, name, ts in (
            (p.step_truncated, "-", "first-mode plant", p.settling_time_s),
            (p.step_full, "--", "full lumped plant", p.settling_time_full_s),
        ):
            ax.plot(
                p.step_time_s,
                y,
                style,
                lw=1.2,
                label=rf"$\lambda_c$={lc:g}, {name}, $t_s$={ts:.3f} s",
            )
    ax.axhspan(0.95, 1.05, color="0.85", zorder=0, label="5 % band")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"torque / reference $\Gamma / \Gamma^*$ (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(r"Closed torque loop, PI tuned for a double pole at $p_F$")
    return fig
