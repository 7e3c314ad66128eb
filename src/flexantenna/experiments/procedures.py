"""The paper's procedure beside this project's on the same runs (``reproduce``'s second grid),
and the contact error of any campaign, grid by grid (``flexantenna campaign``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..control.settings import AXES
from . import paper_data
from .paper_tables import _SHORT, ResultTable, _contacts, _mean, _mean_of, _values

__all__ = [
    "PAPER_GRID",
    "PROBE_GRID",
    "PROJECT_GRID",
    "contact_errors_by_grid",
    "procedures_table",
    "split_procedures",
]

Row = Mapping[str, Any]

PAPER_GRID = "paper"
"""The grid of ``campaigns/paper.toml`` that runs the paper's procedure."""
PROJECT_GRID = "project"
"""Its grid that runs this project's default procedure on the same scenarios and seeds."""
PROBE_GRID = "probe"
"""Its grid that runs this project's procedure with the static probe, the same again."""


def split_procedures(rows: Sequence[Row]) -> tuple[list[Row], list[Row]]:
    """The rows of the paper's procedure and of this project's (by grid name).

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    """
    return (
        [r for r in rows if r["grid"] == PAPER_GRID],
        [r for r in rows if r["grid"] == PROJECT_GRID],
    )


def probe_rows(rows: Sequence[Row]) -> list[Row]:
    """The rows of this project's procedure with the static probe (by grid name).

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    """
    return [r for r in rows if r["grid"] == PROBE_GRID]


def procedures_table(
    paper: Sequence[Row], project: Sequence[Row], length_m: float, probe: Sequence[Row] = ()
) -> ResultTable:
    """Table 5, both procedures on the same runs: the contact error and the detection delay
    of the paper's procedure and of this project's, per contact point and axis; with
    ``probe``, the error and uncertainty of this project's procedure with the static probe.

    Parameters
    ----------
    paper, project : sequence of mapping
        The rows of each procedure (:func:`split_procedures`).
    length_m : float
        The rod's length (m).
    probe : sequence of mapping
        The same runs with the static probe (:func:`probe_rows`; none: no columns).
    """
    L_mm = length_m * 1e3
    columns, labels = ["lambda_c", "lc_star_mm"], ["λc", "lc* (mm)"]
    for a in AXES:
        s = _SHORT[a]
        columns += [
            f"{s}_error_mm_published",
            f"{s}_error_mm_paper_procedure",
            f"{s}_error_mm_project",
            f"{s}_uncertainty_mm_project",
            f"{s}_delay_ms_paper_procedure",
            f"{s}_delay_ms_project",
        ]
        labels += [
            f"{a} error (mm), paper",
            "its procedure here",
            "this project",
            "± (mm)",
            "delay (ms), its procedure",
            "this project",
        ]
        if probe:
            columns += [f"{s}_error_mm_probe", f"{s}_uncertainty_mm_probe"]
            labels += ["error (mm), with the probe", "± (mm)"]
    body: list[tuple[Any, ...]] = []
    for lc in _contacts([*paper, *project]):
        row: list[Any] = [lc, lc * L_mm]
        for a in AXES:
            published = paper_data.TABLE5_MM.get(lc, {}).get(a, (None, None, None))[1]
            row += [
                published,
                _mean(_values(paper, "contact_error_mm", axis=a, contact_nd=lc)),
                _mean(_values(project, "contact_error_mm", axis=a, contact_nd=lc)),
                _mean(_values(project, "contact_uncertainty_mm", axis=a, contact_nd=lc)),
                _mean(_values(paper, "impact_delay_ms", axis=a, contact_nd=lc)),
                _mean(_values(project, "impact_delay_ms", axis=a, contact_nd=lc)),
            ]
            if probe:
                row += [
                    _mean(_values(probe, "contact_error_mm", axis=a, contact_nd=lc)),
                    _mean(_values(probe, "contact_uncertainty_mm", axis=a, contact_nd=lc)),
                ]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean |error|", None]
    for i in range(2, len(columns)):
        is_error = "error" in columns[i]
        mean_row.append(
            _mean_of([abs(r[i]) if r[i] is not None and is_error else r[i] for r in body])
        )
    body.append(tuple(mean_row))
    notes = (
        "The same scenarios and noise seeds run twice on the twin: with the paper's "
        "procedure (its lumped-model w1 -> lc table, its impact test with a calibrated "
        "threshold) and with this project's defaults (the exact pinned beam's table and the "
        "CUSUM impact test; docs/estimation.md). Errors are means over forces and "
        "repetitions; the last row is the mean of the absolute errors (and of the "
        "uncertainties and delays). ± is the estimator's own uncertainty."
        + (
            " With the probe: this project's procedure with the static probe after the hold "
            "(a 0.6 N press; the lever arm and the rotational compliance fused with the "
            "frequency; docs/estimation.md)."
            if probe
            else ""
        )
    )
    return ResultTable(
        "table5_procedures",
        "Table 5, both procedures. Stage 2: contact error and detection delay, the paper's "
        "procedure and this project's",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def _number(value: Any) -> float:
    """A row's value as a float (None: NaN)."""
    return math.nan if value is None else float(value)


def contact_errors_by_grid(rows: Sequence[Row]) -> dict[str, dict[str, float]]:
    """Per grid: how many estimates, their mean and largest absolute error (mm), the
    fractions within 1 and 2 mm, the share the estimator's own uncertainty covers (and
    twice it), the mean estimation window (s); and, where the static probe ran, each
    channel's mean and largest error alone (``frequency_``, ``lever_``, ``compliance_``).

    Parameters
    ----------
    rows : sequence of mapping
        A campaign's rows.
    """
    out: dict[str, dict[str, float]] = {}
    for grid in sorted({str(r["grid"]) for r in rows}):
        sel = [r for r in rows if r["grid"] == grid and r["contact_error_mm"] is not None]
        err = np.abs(np.array([float(r["contact_error_mm"]) for r in sel], dtype=float))
        err = err[np.isfinite(err)]
        unc = np.array([_number(r.get("contact_uncertainty_mm")) for r in sel], dtype=float)
        raw = np.array([float(r["contact_error_mm"]) for r in sel], dtype=float)
        ok = np.isfinite(raw) & np.isfinite(unc)
        windows = [_number(r.get("estimation_window_s")) for r in sel]
        win = [w for w in windows if math.isfinite(w)]
        out[grid] = {
            "estimates": float(err.size),
            "mean_abs_error_mm": float(np.mean(err)) if err.size else float("nan"),
            "max_abs_error_mm": float(np.max(err)) if err.size else float("nan"),
            "within_1mm": float(np.mean(err <= 1.0)) if err.size else float("nan"),
            "within_2mm": float(np.mean(err <= 2.0)) if err.size else float("nan"),
            "covered_by_uncertainty": float(np.mean(np.abs(raw[ok]) <= unc[ok]))
            if ok.any()
            else float("nan"),
            "covered_by_twice_the_uncertainty": float(np.mean(np.abs(raw[ok]) <= 2 * unc[ok]))
            if ok.any()
            else float("nan"),
            "estimation_window_s": float(np.mean(win)) if win else float("nan"),
        }
        if any(r.get("fused_channels") for r in sel):
            true = np.array([_number(r.get("contact_true_mm")) for r in sel], dtype=float)
            for channel in ("frequency", "lever", "compliance"):
                alone = np.array(
                    [_number(r.get(f"contact_{channel}_mm")) for r in sel], dtype=float
                )
                e = np.abs(alone - true)
                e = e[np.isfinite(e)]
                out[grid][f"{channel}_mean_abs_error_mm"] = (
                    float(np.mean(e)) if e.size else float("nan")
                )
                out[grid][f"{channel}_max_abs_error_mm"] = (
                    float(np.max(e)) if e.size else float("nan")
                )
    return out
