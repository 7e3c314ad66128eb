"""The design figures: Fig. 5, Fig. A2, the inner-loop and the torque-loop step responses."""

from __future__ import annotations

from pathlib import Path

from ..design.inner_loop import design_inner_loop, discrete_check
from ..design.point import design_point
from ..linear.curves import truncation_curves
from ..params.robot import RobotParams
from ..plots.design import plot_fig5, plot_fig_a2, plot_inner_loop_step, plot_torque_loop_step
from .files import save_figures

__all__ = ["write_design_figures"]


def write_design_figures(out_dir: str | Path, params: RobotParams | None = None) -> list[str]:
    """Write Fig. 5, Fig. A2, the inner-loop and torque-loop step responses; return names.

    Parameters
    ----------
    out_dir : str or Path
        The directory (created).
    params : RobotParams, optional
        The robot (default: the prototype).
    """
    params = params if params is not None else RobotParams()
    out = Path(out_dir)
    curves = truncation_curves(params)
    inner = [design_inner_loop(m, params.control) for m in (params.azimuth, params.elevation)]
    checks = [discrete_check(d, params.control.sample_time_s) for d in inner]
    points = [design_point(params, lc) for lc in (0.5, 0.9)]
    figures = {
        "fig5_alpha_beta.png": plot_fig5(curves),
        "figA2_truncation_coefficients.png": plot_fig_a2(curves),
        "inner_loop_step.png": plot_inner_loop_step(checks, labels=["azimuth", "elevation"]),
        "torque_loop_step.png": plot_torque_loop_step(points),
    }
    return save_figures(figures, out, dpi=120)
