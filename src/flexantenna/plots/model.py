"""Figures of the beam model: the paper's Fig. 4 and Fig. A1."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..beam.curves import FrequencyCurves

__all__ = ["plot_fig4", "plot_fig_a1"]


def plot_fig4(curves: FrequencyCurves, *, labels: Sequence[str] | None = None) -> Figure:
    """Fig. 4: first frequency ``w1`` against the contact point, exact and lumped models.

    Parameters
    ----------
    curves : FrequencyCurves
        The exact and model curves.
    labels : sequence of str, optional
        Legend texts of the models (their own labels if None).
    """
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    ax.plot(curves.contact_nd, curves.exact[:, 0], "k-", lw=2.0, label="exact Euler-Bernoulli [25]")
    names = labels if labels is not None else [m.label for m in curves.models]
    for model, name in zip(curves.models, names, strict=True):
        ax.plot(curves.contact_nd, model.frequencies[:, 0], "--", lw=1.5, label=name)
    ax.set_xlabel(r"contact point $\lambda_c$ (-)")
    ax.set_ylabel(r"first frequency $\omega_1$ (nondimensional)")
    ax.set_xlim(0.0, 1.0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("First contact frequency: exact beam vs lumped-mass model (Fig. 4)")
    return fig


def plot_fig_a1(curves: FrequencyCurves) -> Figure:
    """Fig. A1: first three frequencies against the contact point, for several models."""
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.5), layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, ax in enumerate(axes):
        ax.plot(curves.contact_nd, curves.exact[:, k], "k-", lw=2.0, label="exact [25]")
        for i, model in enumerate(curves.models):
            if model.frequencies.shape[1] > k:
                y = np.where(np.isfinite(model.frequencies[:, k]), model.frequencies[:, k], np.nan)
                color = colors[i % len(colors)]
                ax.plot(curves.contact_nd, y, "-", color=color, lw=1.2, label=model.label)
        # The model frequencies go to infinity where a mass meets the contact: clip there.
        ax.set_ylim(0.0, 1.6 * float(np.nanmax(curves.exact[:, k])))
        ax.set_xlim(0.0, 1.0)
        ax.set_xlabel(r"contact point $\lambda_c$ (-)")
        ax.set_ylabel(rf"$\omega_{k + 1}$ (nondimensional)")
        ax.set_title(f"({'abc'[k]}) frequency {k + 1}")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Vibration frequencies against the contact point (Fig. A1)")
    return fig
