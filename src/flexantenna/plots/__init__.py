"""Figures: one function per figure; each reads computed results and returns a Figure."""

from .design import plot_fig5, plot_fig_a2, plot_inner_loop_step, plot_torque_loop_step
from .model import plot_fig4, plot_fig_a1

__all__ = [
    "plot_fig4",
    "plot_fig5",
    "plot_fig_a1",
    "plot_fig_a2",
    "plot_inner_loop_step",
    "plot_torque_loop_step",
]
