"""Figures of a campaign, equivalent to the paper's Figs. 4 (with the measurements), 11, 13,
15 and 16.  Each reads the campaign's rows (dicts with the columns of
:data:`~flexantenna.experiments.store.ROW_SCHEMA`) and returns a Figure; the paper's own
numbers (Tables 4-6) are drawn beside ours."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..backend import AXES
from ..beam.curves import FrequencyCurves
from ..experiments import paper_data

__all__ = [
    "plot_contact_error",
    "plot_fig4_measured",
    "plot_fig11",
    "plot_fig13",
    "plot_fig15",
    "plot_fig16",
]

Row = Mapping[str, Any]
COLORS = {"azimuth": "#1f77b4", "elevation": "#d62728"}


def _finite(rows: Sequence[Row], name: str, axis: str) -> np.ndarray:
    vals = [r[name] for r in rows if r["axis"] == axis and r[name] is not None]
    return np.asarray([v for v in vals if math.isfinite(v)], dtype=float)


def _hist(
    rows: Sequence[Row],
    name: str,
    width: float,
    paper_means: Mapping[str, float],
    xlabel: str,
    title: str,
    ideal: float | None = None,
) -> Figure:
    fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
    data = [_finite(rows, name, a) for a in AXES]
    top = max([float(d.max()) for d in data if d.size] + [width])
    bins = np.arange(0.0, top + width, width).tolist()
    ax.hist(
        data,
        bins=bins,
        stacked=True,
        color=[COLORS[a] for a in AXES],
        label=[
            f"{a} (n={d.size}, mean {np.mean(d):.3g})" if d.size else a
            for a, d in zip(AXES, data, strict=True)
        ],
        edgecolor="white",
    )
    for a, d in zip(AXES, data, strict=True):
        if d.size:
            ax.axvline(float(np.mean(d)), color=COLORS[a], lw=1.5, label=f"{a}: mean, this twin")
        ax.axvline(paper_means[a], color=COLORS[a], ls="--", lw=1.5, label=f"{a}: mean, paper")
    if ideal is not None:
        ax.axvline(ideal, color="k", ls=":", lw=1.5, label=f"ideal (paper's simulation) {ideal} s")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("experiments")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def plot_fig11(rows: Sequence[Row]) -> Figure:
    """Fig. 11: histogram of the impact-detection delay, both axes stacked."""
    means: dict[str, float] = {a: paper_data.TABLE4_MEAN[a][0] for a in AXES}
    return _hist(
        rows,
        "impact_delay_ms",
        0.5,
        means,
        r"delay in detecting the contact instant $\Delta t_i$ (ms)",
        "Impact-detection delay, all experiments (Fig. 11)",
    )


def plot_fig15(rows: Sequence[Row]) -> Figure:
    """Fig. 15: histogram of the outer loop's 5 % settling time, both axes stacked."""
    settled = [r for r in rows if r["settled"]]
    return _hist(
        settled,
        "settling_time_s",
        0.025,
        paper_data.TABLE6_MEAN_S,
        r"settling time $t_s$ of the force (s)",
        "Force settling time, all experiments that settled (Fig. 15)",
        ideal=paper_data.IDEAL_SETTLING_S,
    )


def plot_fig13(
    rows: Sequence[Row],
    length_m: float,
    project_rows: Sequence[Row] = (),
    probe_rows: Sequence[Row] = (),
) -> Figure:
    """Fig. 13: estimated contact point against the real one, every experiment; with
    ``project_rows``, a second panel of both procedures' errors along the rod (and of the
    static probe's fused estimate, with ``probe_rows``).

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows (the paper's procedure).
    length_m : float
        The rod's length (m).
    project_rows : sequence of mapping
        The same runs with this project's procedure (none: one panel).
    probe_rows : sequence of mapping
        The same runs with the static probe.
    """
    if project_rows:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13.0, 6.0), layout="constrained")
        _fig13_errors(ax2, rows, project_rows, length_m, probe_rows)
    else:
        fig, ax = plt.subplots(figsize=(7.0, 6.0), layout="constrained")
    lo, hi = 0.0, length_m * 1e3
    ax.plot([lo, hi], [lo, hi], "k-", lw=1.0, label=r"$l_c = l_c^*$")
    ax.fill_between(
        [lo, hi], [lo - 10, hi - 10], [lo + 10, hi + 10], color="0.85", label="+-10 mm (2 % of L)"
    )
    marker = {"azimuth": "o", "elevation": "s"}
    for a in AXES:
        sel = [r for r in rows if r["axis"] == a and r["contact_estimate_mm"] is not None]
        x = [r["contact_true_mm"] for r in sel]
        y = [r["contact_estimate_mm"] for r in sel]
        ax.plot(
            x, y, marker[a], color=COLORS[a], ms=5, alpha=0.7, ls="none", label=f"{a}, this twin"
        )
        sel_p = [r for r in project_rows if r["axis"] == a and r["contact_estimate_mm"] is not None]
        if sel_p:
            ax.plot(
                [r["contact_true_mm"] for r in sel_p],
                [r["contact_estimate_mm"] for r in sel_p],
                "x",
                color=COLORS[a],
                ms=6,
                ls="none",
                label=f"{a}, this project's procedure",
            )
        px = [lc * length_m * 1e3 for lc in paper_data.TABLE5_MM]
        py = [v[a][0] for v in paper_data.TABLE5_MM.values()]
        ax.plot(
            px,
            py,
            marker[a],
            color=COLORS[a],
            mfc="none",
            ms=9,
            ls="none",
            label=f"{a}, paper (mean, Table 5)",
        )
    ax.set_xlabel(r"real contact point $l_c^*$ (mm)")
    ax.set_ylabel(r"estimated contact point $l_c$ (mm)")
    ax.set_xlim(100, hi)
    ax.set_ylim(100, hi)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("Estimated against real contact point (Fig. 13)")
    return fig


def plot_fig16(rows: Sequence[Row]) -> Figure:
    """Fig. 16: mean force error per contact point and force target, one panel per axis.

    Bars: the error of the force the twin's rod really applied (the twin measures it);
    dots: the paper's formula ``100 (1 - l_c / l_c*)``, which attributes all of the error
    to the contact-point estimate; crosses: that formula on the paper's Table 5.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 4.5), layout="constrained", sharey=True)
    forces = sorted({r["force_n"] for r in rows})
    contacts = sorted({r["contact_nd"] for r in rows})
    width = 0.8 / max(1, len(forces))
    cmap = plt.get_cmap("viridis")
    for ax, a in zip(axes, AXES, strict=True):
        x0 = np.arange(len(contacts))
        for j, f in enumerate(forces):
            true, formula = [], []
            for lc in contacts:
                sel = [
                    r
                    for r in rows
                    if r["axis"] == a and r["contact_nd"] == lc and r["force_n"] == f
                ]
                t = [r["force_error_pct"] for r in sel if r["force_error_pct"] is not None]
                m = [
                    r["measured_force_error_pct"]
                    for r in sel
                    if r["measured_force_error_pct"] is not None
                ]
                true.append(np.mean(t) if t else np.nan)
                formula.append(np.mean(m) if m else np.nan)
            x = x0 + (j - (len(forces) - 1) / 2) * width
            color = cmap(j / max(1, len(forces) - 1) * 0.8)
            ax.bar(x, true, width, color=color, label=f"|F*| = {f:g} N: true force")
            ax.plot(
                x, formula, "o", color="k", ms=3, label="100 (1 - l_c / l_c*)" if j == 0 else None
            )
        paper = [
            -100.0 * paper_data.TABLE5_MM[lc][a][1] / (lc * paper_data.LENGTH_MM)
            if lc in paper_data.TABLE5_MM
            else np.nan
            for lc in contacts
        ]
        ax.plot(
            x0, paper, "x", color="C3", ms=8, mew=2, label="paper: 100 (1 - l_c / l_c*), Table 5"
        )
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(x0, [f"{lc:g}" for lc in contacts])
        ax.set_xlabel(r"contact point $\lambda_c$")
        ax.set_title(a)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].set_ylabel(r"force error $e_F$ (%)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Mean force error in stage 3 (Fig. 16)")
    return fig


def plot_fig4_measured(
    curves: FrequencyCurves,
    twin_contact_nd: np.ndarray,
    twin_w1: np.ndarray,
    rows: Sequence[Row],
    *,
    time_scale_s: float,
    length_m: float,
) -> Figure:
    """Fig. 4 with the experiments on it: exact, lumped model, the twin's rod, and the
    first frequency each experiment's estimator measured (at its true contact point).

    Parameters
    ----------
    curves : FrequencyCurves
        The exact and model curves.
    twin_contact_nd, twin_w1 : ndarray, shape (K,)
        The twin rod's first pinned frequency along the contact point.
    rows : sequence of mapping
        The campaign's rows.
    time_scale_s : float
        The beam's time scale T (s), to make the measured frequencies nondimensional.
    length_m : float
        The rod's length (m).
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    ax.plot(curves.contact_nd, curves.exact[:, 0], "k-", lw=2.0, label="exact Euler-Bernoulli [25]")
    for model in curves.models:
        ax.plot(curves.contact_nd, model.frequencies[:, 0], "--", lw=1.5, label=model.label)
    ax.plot(
        twin_contact_nd,
        twin_w1,
        ":",
        color="C2",
        lw=2.0,
        label="the twin's rod (FEM, contact spring)",
    )
    marker = {"azimuth": "o", "elevation": "s"}
    for a in AXES:
        sel = [r for r in rows if r["axis"] == a and r["frequency_hz"] is not None]
        x = [r["contact_true_mm"] / (length_m * 1e3) for r in sel]
        y = [2 * math.pi * r["frequency_hz"] * time_scale_s for r in sel]
        ax.plot(
            x,
            y,
            marker[a],
            color=COLORS[a],
            mfc="none",
            ms=6,
            ls="none",
            label=f"measured by the estimator, {a}",
        )
    ax.set_xlabel(r"contact point $\lambda_c$ (-)")
    ax.set_ylabel(r"first frequency $\omega_1$ (nondimensional)")
    ax.set_xlim(0.0, 1.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("First contact frequency against the contact point (Fig. 4)")
    return fig


def plot_contact_error(rows: Sequence[Row]) -> Figure:
    """A campaign's contact error along the rod, one panel per axis, one series per grid,
    with the estimator's own uncertainty as bars and the +-1 and +-2 mm lines.

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    """
    fig, axes = plt.subplots(1, 2, figsize=(13.0, 5.0), layout="constrained", sharey=True)
    grids = sorted({str(r["grid"]) for r in rows})
    markers = "osx^vD+*<>"
    errors = [abs(r["contact_error_mm"]) for r in rows if r["contact_error_mm"] is not None]
    finite = [e for e in errors if math.isfinite(e)]
    top = 1.2 * max([*finite, 2.5]) if finite else 2.5
    for ax, a in zip(axes, AXES, strict=True):
        for i, g in enumerate(grids):
            sel = [r for r in rows if r["axis"] == a and r["grid"] == g]
            sel = [r for r in sel if r["contact_error_mm"] is not None]
            if not sel:
                continue
            x = [r["contact_nd"] for r in sel]
            y = [r["contact_error_mm"] for r in sel]
            u = [r.get("contact_uncertainty_mm") or 0.0 for r in sel]
            ax.errorbar(x, y, yerr=u, fmt=markers[i % len(markers)], ms=4, capsize=2,
                        alpha=0.7, label=g)  # fmt: skip
        for level, style in ((1.0, ":"), (2.0, "--")):
            ax.axhline(level, color="0.5", ls=style, lw=0.8)
            ax.axhline(-level, color="0.5", ls=style, lw=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylim(-top, top)
        ax.set_xlabel(r"contact point $\lambda_c = l_c / L$")
        ax.set_title(f"{a}: contact error (bars: the estimator's uncertainty)")
    axes[0].set_ylabel("contact error (mm)")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
            break
    return fig


def _fig13_errors(
    ax: Axes,
    paper: Sequence[Row],
    project: Sequence[Row],
    length_m: float,
    probe: Sequence[Row] = (),
) -> None:
    """Fig. 13's second panel: the contact error along the rod, both procedures (and the
    static probe's), with the project's own uncertainty and the paper's published
    errors."""
    marker = {"azimuth": "o", "elevation": "s"}
    for a in AXES:
        for rows, m, label in (
            (paper, marker[a], "paper's procedure"),
            (project, "x", "this project"),
            (probe, "+", "with the static probe"),
        ):
            sel = [r for r in rows if r["axis"] == a and r["contact_error_mm"] is not None]
            ax.plot(
                [r["contact_true_mm"] for r in sel],
                [r["contact_error_mm"] for r in sel],
                m,
                color=COLORS[a],
                ms=5,
                alpha=0.7,
                ls="none",
                label=f"{a}, {label}",
            )
        sel = [r for r in project if r["axis"] == a and r["contact_uncertainty_mm"] is not None]
        if sel:
            ax.errorbar(
                [r["contact_true_mm"] for r in sel],
                [r["contact_error_mm"] for r in sel],
                yerr=[r["contact_uncertainty_mm"] for r in sel],
                fmt="none",
                ecolor=COLORS[a],
                alpha=0.35,
                capsize=2,
            )
        px = [lc * length_m * 1e3 for lc in paper_data.TABLE5_MM]
        py = [v[a][1] for v in paper_data.TABLE5_MM.values()]
        ax.plot(px, py, marker[a], color=COLORS[a], mfc="none", ms=9, ls="none",
                label=f"{a}, paper (Table 5)")  # fmt: skip
    ax.axhline(0.0, color="k", lw=0.8)
    errors = [
        abs(r["contact_error_mm"])
        for r in [*paper, *project, *probe]
        if r["contact_error_mm"] is not None
    ]
    published = [abs(v[a][1]) for v in paper_data.TABLE5_MM.values() for a in AXES]
    top = 1.2 * max([*errors, *published, 2.0])
    ax.set_ylim(-top, top)  # a wide uncertainty runs off the axes
    ax.set_xlabel(r"real contact point $l_c^*$ (mm)")
    ax.set_ylabel("contact error (mm)")
    ax.set_title("error along the rod (bars: this project's own uncertainty)")
    ax.legend(fontsize=7, ncols=2)
