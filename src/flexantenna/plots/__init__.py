"""Figures: one function per figure; each reads computed results and returns a Figure."""

from .model import plot_fig4, plot_fig_a1

__all__ = ["plot_fig4", "plot_fig_a1"]
