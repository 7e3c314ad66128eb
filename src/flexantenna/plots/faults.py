"""The fault campaign's figure: how every case ended, at every axis and contact point."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

__all__ = ["plot_fault_matrix"]

_OUTCOMES = ("completed", "stopped safely", "not safe")
_COLORS = ("#7fbf7b", "#abd9e9", "#d7191c")


def _outcome(row: Mapping[str, Any]) -> int:
    if not row["safe"]:
        return 2
    return 0 if row["final_state"] == "completed" else 1


def plot_fault_matrix(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """One cell per case and (axis, contact point): green completed, blue stopped safely (the
    final state written in it), red not safe.

    Parameters
    ----------
    rows : sequence of mapping
        The fault table's rows (:meth:`~flexantenna.experiments.faults.FaultOutcome.row`).
    """
    cases = list(dict.fromkeys(str(r["case"]) for r in rows))
    columns = list(dict.fromkeys((str(r["axis"]), r["contact_nd"]) for r in rows))
    grid = np.full((len(cases), len(columns)), np.nan)
    labels: dict[tuple[int, int], str] = {}
    for r in rows:
        i, j = cases.index(str(r["case"])), columns.index((str(r["axis"]), r["contact_nd"]))
        grid[i, j] = _outcome(r)
        if r["final_state"] != "completed" or not r["safe"]:
            labels[(i, j)] = str(r["final_state"]).replace("_", " ")
    fig, ax = plt.subplots(
        figsize=(2.0 + 1.3 * len(columns), 1.5 + 0.32 * len(cases)), layout="constrained"
    )
    ax.imshow(np.ma.masked_invalid(grid), cmap=ListedColormap(_COLORS), vmin=0, vmax=2,
              aspect="auto")  # fmt: skip
    for (i, j), text in labels.items():
        ax.text(j, i, text, ha="center", va="center", fontsize=6)
    ax.set_yticks(range(len(cases)), cases, fontsize=7)
    ax.set_xticks(
        range(len(columns)),
        [f"{a}\nlc = {lc:g}" if lc is not None else f"{a}\nno object" for a, lc in columns],
        fontsize=7,
    )
    ax.xaxis.tick_top()
    handles = [Rectangle((0, 0), 1, 1, color=c) for c in _COLORS]
    ax.legend(handles, _OUTCOMES, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    safe = sum(1 for r in rows if r["safe"])
    ax.set_title(f"Fault campaign: {safe} of {len(rows)} runs safe", fontsize=9)
    return fig
