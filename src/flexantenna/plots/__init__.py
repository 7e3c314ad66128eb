"""Figures: one function per figure; each reads computed results and returns a Figure.

Nothing here chooses a matplotlib backend or computes a result.
"""

from .campaign import plot_fig4_measured, plot_fig11, plot_fig13, plot_fig15, plot_fig16
from .design import plot_fig5, plot_fig_a2, plot_inner_loop_step, plot_torque_loop_step
from .model import plot_fig4, plot_fig_a1
from .run import plot_run, plot_run_figures

__all__ = [
    "plot_fig4",
    "plot_fig4_measured",
    "plot_fig5",
    "plot_fig11",
    "plot_fig13",
    "plot_fig15",
    "plot_fig16",
    "plot_fig_a1",
    "plot_fig_a2",
    "plot_inner_loop_step",
    "plot_run",
    "plot_run_figures",
    "plot_torque_loop_step",
]
