"""Stage 3 with the paper's PI beside the fast controller: Table 6 of both on the
same scenarios and seeds (``reproduce``'s ``fast`` grid), and a campaign's force-control
numbers, grid by grid (``flexantenna campaign``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..control.settings import AXES
from .paper_tables import _SHORT, ResultTable, _contacts, _mean, _values

__all__ = [
    "FAST_GRID",
    "GOAL_INSTANT_S",
    "GOAL_MEAN_S",
    "GOAL_SETTLING_S",
    "controllers_table",
    "fast_rows",
    "force_control_by_grid",
]

Row = Mapping[str, Any]

FAST_GRID = "fast"
"""The grid of ``campaigns/paper.toml`` that runs the fast controller on the same runs."""

GOAL_SETTLING_S, GOAL_MEAN_S, GOAL_INSTANT_S, GOAL_FORCE_PCT = 0.15, 0.12, 0.3, 2.0
"""The fast controller's goal: settling (s) everywhere, its mean (s), the instantaneous
settling (s), the force error (%)."""


def fast_rows(rows: Sequence[Row]) -> list[Row]:
    """The rows of the fast controller's grid.

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    """
    return [r for r in rows if r["grid"] == FAST_GRID]


def controllers_table(paper: Sequence[Row], fast: Sequence[Row]) -> ResultTable:
    """Table 6 of both controllers: the mean 5 % settling time per contact point and axis
    (period mean and instantaneous), over the force targets.

    Parameters
    ----------
    paper, fast : sequence of mapping
        The rows of each controller on the same scenarios.
    """
    columns, labels = ["lambda_c"], ["λc"]
    for a in AXES:
        s = _SHORT[a]
        columns += [f"{s}_paper_s", f"{s}_fast_s", f"{s}_paper_instant_s", f"{s}_fast_instant_s"]
        labels += [f"{a} paper's PI (s)", "fast (s)", "instantaneous, PI (s)", "fast (s)"]
    body: list[tuple[Any, ...]] = []
    for lc in _contacts([*paper, *fast]):
        row: list[Any] = [lc]
        for a in AXES:
            for rows, key in (
                (paper, "settling_time_s"),
                (fast, "settling_time_s"),
                (paper, "settling_time_instant_s"),
                (fast, "settling_time_instant_s"),
            ):
                row.append(_mean(_values(rows, key, axis=a, contact_nd=lc, settled=True)))
        body.append(tuple(row))
    means = ["mean"] + [
        _mean(np.asarray([r[i] for r in body if r[i] is not None], dtype=float))
        for i in range(1, len(columns))
    ]
    body.append(tuple(means))
    return ResultTable(
        "table6_controllers",
        "Table 6, both controllers on the same runs: mean 5 % settling time of the force",
        tuple(columns),
        tuple(labels),
        tuple(body),
        "The paper's PI (double pole at p_F on the first-mode truncation, a step of the "
        "reference) and the fast controller (a shaped, drive-limited transition fed forward "
        "through the full model's DC gain, an integral loop, the active damper; "
        "docs/force-control.md), on the same scenarios and seeds; the period-mean "
        "settling as in Table 6, and the instantaneous (1 ms) force's.",
    )


def _finite(rows: Sequence[Row], key: str) -> list[float]:
    out = []
    for r in rows:
        v = r.get(key)
        if v is not None and math.isfinite(float(v)):
            out.append(float(v))
    return out


def force_control_by_grid(rows: Sequence[Row]) -> dict[str, dict[str, Any]]:
    """Per grid: how its runs ended and how they meet the force-control goal (``GOAL_*``).

    Settling (period mean and instantaneous), force error, contact lost, and for a kick
    test the identified damping's gain over the rod's own against half the
    actuator-limited bound.  A run that did not complete counts as missing every goal.

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    """
    out: dict[str, dict[str, Any]] = {}
    for grid in sorted({str(r["grid"]) for r in rows}):
        sel = [r for r in rows if r["grid"] == grid]
        done = [r for r in sel if r["final_state"] == "completed"]
        ts = _finite(done, "settling_time_s")
        ti = _finite(done, "settling_time_instant_s")
        fe = [abs(v) for v in _finite(done, "force_error_pct")]
        entry: dict[str, Any] = {
            "runs": len(sel),
            "completed": len(done),
            "ended": {
                s: sum(r["final_state"] == s for r in sel) for s in {r["final_state"] for r in sel}
            },
            "settling_mean_s": float(np.mean(ts)) if ts else math.nan,
            "settling_median_s": float(np.median(ts)) if ts else math.nan,
            "settling_max_s": max(ts) if ts else math.nan,
            "within_settling_goal": sum(v <= GOAL_SETTLING_S for v in ts),
            "within_instant_goal": sum(v <= GOAL_INSTANT_S for v in ti),
            "within_force_goal": sum(v <= GOAL_FORCE_PCT for v in fe),
            "contact_lost_runs": sum(v > 0 for v in _finite(done, "contact_lost_pct")),
        }
        kicks = [
            r for r in done if math.isfinite(float(r.get("pinned_mode_damping_ratio") or math.nan))
        ]
        if kicks:
            gain = [
                float(r["pinned_mode_damping_ratio"]) - float(r["rod_damping_ratio"]) for r in kicks
            ]
            half = [0.5 * float(r["damping_bound_actuator"]) for r in kicks]
            entry["kick"] = [
                {
                    "axis": r["axis"],
                    "contact_nd": float(r["contact_nd"]),
                    "identified": float(r["pinned_mode_damping_ratio"]),
                    "rod": float(r["rod_damping_ratio"]),
                    "gain": g,
                    "half_actuator_bound": h,
                    "ideal_bound": float(r["damping_bound_ideal"]),
                }
                for r, g, h in zip(kicks, gain, half, strict=True)
            ]
            entry["kick_meets_half_bound"] = sum(g >= h for g, h in zip(gain, half, strict=True))
        out[grid] = entry
    return out
