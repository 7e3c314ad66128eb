"""Figures of stage 3 (the paper's PI and the fast force controller): settling along the
rod for every grid of a campaign, the kick test's ring damping against its bounds, and
Fig. 15 with both controllers."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..backend import AXES
from ..experiments import paper_data
from ..experiments.force_tables import GOAL_INSTANT_S, GOAL_MEAN_S, GOAL_SETTLING_S

__all__ = ["plot_fig15_controllers", "plot_ring", "plot_settling"]

Row = Mapping[str, Any]
MARKERS = {"azimuth": "o", "elevation": "s"}


def _value(r: Row, key: str) -> float:
    v = r.get(key)
    return float(v) if v is not None and math.isfinite(float(v)) else math.nan


def plot_settling(rows: Sequence[Row]) -> Figure:
    """Settling time against the contact point, one colour per grid of step runs (the
    period mean left, the instantaneous force right), with the force-control goals (``GOAL_*`` of
    :mod:`~flexantenna.experiments.force_tables`).

    Parameters
    ----------
    rows : sequence of mapping
        A campaign's rows (grids of kick tests are left out).
    """
    fig, axes = plt.subplots(1, 2, figsize=(15.0, 5.0), layout="constrained", sharey=True)
    grids = sorted(
        {str(r["grid"]) for r in rows if not _value(r, "pinned_mode_damping_ratio") > -1}
    )
    cmap = plt.get_cmap("tab10")
    for ax, key, goal, title in (
        (axes[0], "settling_time_s", GOAL_SETTLING_S, "period-mean force"),
        (axes[1], "settling_time_instant_s", GOAL_INSTANT_S, "instantaneous (1 ms) force"),
    ):
        for i, g in enumerate(grids):
            for a in AXES:
                sel = [r for r in rows if r["grid"] == g and r["axis"] == a]
                x = np.array([_value(r, "contact_nd") for r in sel])
                y = np.array([_value(r, key) for r in sel])
                ok = np.isfinite(y)
                jitter = (0.008 if a == "elevation" else -0.008) + 0.003 * (i - len(grids) / 2)
                ax.scatter(x[ok] + jitter, y[ok], s=14, marker=MARKERS[a], color=cmap(i % 10),
                           alpha=0.7, label=f"{g}, {a}")  # fmt: skip
        ax.axhline(goal, color="k", lw=1.0, ls="--", label=f"goal {goal:g} s")
        if key == "settling_time_s":
            ax.axhline(
                GOAL_MEAN_S, color="k", lw=0.8, ls=":", label=f"goal of the mean {GOAL_MEAN_S:g} s"
            )
        ax.set_yscale("log")
        ax.set_xlabel(r"contact point $\lambda_c$")
        ax.set_title(f"5 % settling of the {title}")
        ax.grid(True, alpha=0.3, which="both")
    axes[0].set_ylabel("settling time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=7)
    return fig


def plot_ring(rows: Sequence[Row]) -> Figure:
    """The kick test: the ring's identified damping over the rod's own, against the
    contact point, for every kick grid; with half the actuator-limited bound (the goal)
    and the ideal collocated bound.

    Parameters
    ----------
    rows : sequence of mapping
        A campaign's rows (only kick tests are drawn).
    """
    fig, ax = plt.subplots(figsize=(8.0, 5.0), layout="constrained")
    kicks = [r for r in rows if _value(r, "pinned_mode_damping_ratio") > -1]
    cmap = plt.get_cmap("tab10")
    for i, g in enumerate(sorted({str(r["grid"]) for r in kicks})):
        for a in AXES:
            sel = [r for r in kicks if r["grid"] == g and r["axis"] == a]
            x = np.array([_value(r, "contact_nd") for r in sel])
            gain = np.array(
                [
                    _value(r, "pinned_mode_damping_ratio") - _value(r, "rod_damping_ratio")
                    for r in sel
                ]
            )
            ax.scatter(x + (0.006 if a == "elevation" else -0.006), gain, marker=MARKERS[a],
                       color=cmap(i % 10), label=f"{g}, {a}")  # fmt: skip
    ref = sorted(
        {(_value(r, "contact_nd"), r["axis"]): r for r in kicks}.values(),
        key=lambda r: (r["axis"], _value(r, "contact_nd")),
    )
    for a, ls in (("azimuth", "-"), ("elevation", "--")):
        sel = [r for r in ref if r["axis"] == a]
        xs = [_value(r, "contact_nd") for r in sel]
        ax.plot(xs, [0.5 * _value(r, "damping_bound_actuator") for r in sel], color="k", ls=ls,
                lw=1.2, label=f"half the actuator-limited bound, {a}")  # fmt: skip
        ax.plot(xs, [_value(r, "damping_bound_ideal") for r in sel], color="0.6", ls=ls,
                lw=1.0, label=f"ideal collocated bound, {a}")  # fmt: skip
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set_xlabel(r"contact point $\lambda_c$")
    ax.set_ylabel(r"pinned-mode damping added, $\zeta - \zeta_{rod}$")
    ax.set_title("Kick test: damping the ring after an impulse on the rod in stage 3")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def plot_fig15_controllers(paper: Sequence[Row], fast: Sequence[Row]) -> Figure:
    """Fig. 15 with both controllers: histograms of the 5 % settling time, the paper's PI
    and the fast controller, on the same runs.

    Parameters
    ----------
    paper, fast : sequence of mapping
        The rows of each controller.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    data = {
        name: np.array([_value(r, "settling_time_s") for r in rows if r["settled"]])
        for name, rows in (("paper's PI", paper), ("fast controller", fast))
    }
    top = max([float(np.nanmax(d)) for d in data.values() if d.size] + [0.1])
    bins = np.arange(0.0, top + 0.0125, 0.0125).tolist()
    for (name, d), color in zip(data.items(), ("0.5", "#2ca02c"), strict=True):
        d = d[np.isfinite(d)]
        ax.hist(
            d,
            bins=bins,
            alpha=0.6,
            color=color,
            label=f"{name} (mean {np.mean(d):.3f} s)" if d.size else name,
        )
    ax.axvline(paper_data.IDEAL_SETTLING_S, color="k", ls=":", label="the paper's ideal design")
    ax.axvline(GOAL_SETTLING_S, color="k", ls="--", label=f"goal {GOAL_SETTLING_S:g} s")
    ax.set_xlabel(r"settling time $t_s$ of the force (s)")
    ax.set_ylabel("experiments")
    ax.set_title("Force settling time, both controllers on the same runs (Fig. 15)")
    ax.legend(fontsize=8)
    return fig
