"""The paper's Tables 4-6 from a campaign's rows, aggregated as the paper's are, each of our
columns beside the paper's (:mod:`.paper_data`), and the headline numbers."""

from __future__ import annotations

import csv
import importlib.resources
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.settings import AXES
from ..params import SystemParams
from . import paper_data
from .campaign import Campaign, load_campaign

__all__ = ["ResultTable", "headline", "paper_campaign", "table4", "table5", "table6"]

Row = Mapping[str, Any]
_SHORT = {"azimuth": "az", "elevation": "el"}


def paper_campaign(repeats: int = 1, params: SystemParams | None = None) -> Campaign:
    """The paper's grid (``campaigns/paper.toml``) with ``repeats`` repetitions per cell.

    Parameters
    ----------
    repeats : int
        Repetitions per cell.
    params : SystemParams, optional
        The robot (default: the prototype).
    """
    ref = importlib.resources.files("flexantenna") / "campaigns" / "paper.toml"
    with importlib.resources.as_file(ref) as path:
        campaign = load_campaign(path, params=params)
    return campaign.with_repetitions(repeats)


@dataclass(frozen=True)
class ResultTable:
    """A table of ours beside the paper's.

    Attributes
    ----------
    name : str
        File stem (``table4``).
    title : str
    columns : tuple of str
        Machine names (the CSV header); ``*_paper`` columns hold the paper's numbers.
    labels : tuple of str
        Human headers (the Markdown header).
    rows : tuple of tuple
        Values; None where there is none (no experiment, or no paper number).
    notes : str
        How the numbers were computed.
    """

    name: str
    title: str
    columns: tuple[str, ...]
    labels: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    notes: str

    def to_csv(self) -> str:
        """The CSV text (machine header, full precision)."""
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        w.writerow(self.columns)
        for row in self.rows:
            w.writerow(["" if v is None else v for v in row])
        return buf.getvalue()

    def to_markdown(self, digits: int = 2) -> str:
        """A Markdown table (with the title and notes).

        Parameters
        ----------
        digits : int
            Decimals of every float.
        """

        def cell(v: Any) -> str:
            if v is None:
                text = "-"
            elif isinstance(v, float):
                text = f"{v:.{digits}f}"
            else:
                text = str(v)
            return text.replace("|", "\\|")  # a pipe in a cell would split it

        lines = [f"**{self.title}**", ""]
        lines.append("| " + " | ".join(cell(v) for v in self.labels) + " |")
        lines.append("|" + "|".join("---:" for _ in self.labels) + "|")
        for row in self.rows:
            lines.append("| " + " | ".join(cell(v) for v in row) + " |")
        lines += ["", self.notes, ""]
        return "\n".join(lines)

    def column(self, name: str) -> list[Any]:
        """One column's values.

        Parameters
        ----------
        name : str
            The column's machine name.
        """
        i = self.columns.index(name)
        return [row[i] for row in self.rows]


def _values(rows: Sequence[Row], name: str, **match: Any) -> np.ndarray:
    out = []
    for r in rows:
        if all(r[k] == v for k, v in match.items()):
            v = r[name]
            if v is not None and math.isfinite(v):
                out.append(float(v))
    return np.asarray(out, dtype=float)


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if x.size else None


def _std(x: np.ndarray) -> float | None:
    return float(np.std(x, ddof=1)) if x.size > 1 else None


def _mean_of(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _contacts(rows: Sequence[Row]) -> list[float]:
    return sorted({float(r["contact_nd"]) for r in rows})


def table4(rows: Sequence[Row]) -> ResultTable:
    """Table 4: mean and sigma of the impact-detection delay per contact point and axis."""
    columns = ["lambda_c"]
    labels = ["λc"]
    for a in AXES:
        s = _SHORT[a]
        columns += [
            f"{s}_delay_mean_ms",
            f"{s}_delay_mean_ms_paper",
            f"{s}_delay_sigma_ms",
            f"{s}_delay_sigma_ms_paper",
            f"{s}_n",
        ]
        labels += [f"{a} Δti (ms)", "paper", "σ (ms)", "paper", "n"]
    body = []
    for lc in _contacts(rows):
        row: list[Any] = [lc]
        for a in AXES:
            d = _values(rows, "impact_delay_ms", axis=a, contact_nd=lc)
            paper = paper_data.TABLE4_MS.get(lc, {}).get(a, (None, None))
            row += [_mean(d), paper[0], _std(d), paper[1], int(d.size)]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean"]
    for k, a in enumerate(AXES):
        base = 1 + 5 * k
        mean_row += [
            _mean_of([r[base] for r in body]),
            paper_data.TABLE4_MEAN[a][0],
            _mean_of([r[base + 2] for r in body]),
            paper_data.TABLE4_MEAN[a][1],
            sum(r[base + 4] for r in body),
        ]
    body.append(tuple(mean_row))
    notes = (
        "Delay between the true first contact (interpolated inside the twin's substep) and "
        "the detector's trigger, over every force and repetition at that contact point; "
        "σ is the sample standard deviation. The mean row is the mean of the rows above, "
        "as the paper's is. "
        + (
            f"{false} experiments had a false impact (a trigger before the contact); their "
            "delays are negative and are in the means."
            if (false := sum(int(r["false_impacts"] or 0) for r in rows))
            else "No experiment had a false impact (a trigger before the contact)."
        )
    )
    return ResultTable(
        "table4",
        "Table 4. Stage 1: delay in detecting the contact instant",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def table5(rows: Sequence[Row], length_m: float) -> ResultTable:
    """Table 5: mean estimated contact point and its error per contact point and axis.

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows (the columns of the store's ``ROW_SCHEMA``).
    length_m : float
        The rod's length (m).
    """
    L_mm = length_m * 1e3
    columns = ["lambda_c", "lc_star_mm"]
    labels = ["λc", "lc* (mm)"]
    for a in AXES:
        s = _SHORT[a]
        columns += [
            f"{s}_estimate_mm",
            f"{s}_estimate_mm_paper",
            f"{s}_error_mm",
            f"{s}_error_mm_paper",
            f"{s}_error_pct_L",
            f"{s}_error_pct_L_paper",
        ]
        labels += [f"{a} lc (mm)", "paper", "error (mm)", "paper", "|error|/L (%)", "paper"]
    body = []
    for lc in _contacts(rows):
        row: list[Any] = [lc, lc * L_mm]
        for a in AXES:
            est = _values(rows, "contact_estimate_mm", axis=a, contact_nd=lc)
            err = _values(rows, "contact_error_mm", axis=a, contact_nd=lc)
            e = _mean(err)
            paper = paper_data.TABLE5_MM.get(lc, {}).get(a, (None, None, None))
            row += [
                _mean(est),
                paper[0],
                e,
                paper[1],
                100.0 * abs(e) / L_mm if e is not None else None,
                paper[2],
            ]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean |error|", None]
    for k, a in enumerate(AXES):
        base = 2 + 6 * k
        errs = [abs(r[base + 2]) for r in body if r[base + 2] is not None]
        mean_row += [
            None,
            None,
            _mean_of(errs),
            paper_data.TABLE5_MEAN[a][0],
            _mean_of([r[base + 4] for r in body]),
            paper_data.TABLE5_MEAN[a][1],
        ]
    body.append(tuple(mean_row))
    notes = (
        "lc* = λc L is where the object stands; the error is the estimate minus the twin's "
        "true contact point (the rod's deflection moves it by a fraction of a millimetre), "
        "averaged over every force and repetition. The last row is the mean of the absolute "
        "errors, as the paper's 'mean errors' row is."
    )
    return ResultTable(
        "table5",
        "Table 5. Stage 2: estimated contact point and its error",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def table6(rows: Sequence[Row]) -> ResultTable:
    """Table 6: mean 5 % settling time of the force per contact point, force and axis."""
    forces = sorted({float(r["force_n"]) for r in rows})
    columns = ["lambda_c"]
    labels = ["λc"]
    for a in AXES:
        for f in forces:
            columns += [f"{_SHORT[a]}_F{f:g}_s", f"{_SHORT[a]}_F{f:g}_s_paper"]
            labels += [f"{a} {f:g} N (s)", "paper"]
    body = []
    unsettled = 0
    for lc in _contacts(rows):
        row: list[Any] = [lc]
        for a in AXES:
            for f in forces:
                sel = [
                    r
                    for r in rows
                    if r["axis"] == a and r["contact_nd"] == lc and r["force_n"] == f
                ]
                unsettled += sum(1 for r in sel if not r["settled"])
                ts = [r["settling_time_s"] for r in sel if r["settled"]]
                paper = paper_data.TABLE6_S.get(lc, {}).get(a)
                p = (
                    paper[paper_data.FORCES_N.index(f)]
                    if paper and f in paper_data.FORCES_N
                    else None
                )
                row += [_mean_of(ts), p]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean"]
    for i in range(1, len(columns)):
        mean_row.append(_mean_of([r[i] for r in body]))
    body.append(tuple(mean_row))
    ours = {
        a: _mean_of([r["settling_time_s"] for r in rows if r["axis"] == a and r["settled"]])
        for a in AXES
    }
    notes = (
        "Time from the start of stage 3 until the true contact force, averaged over one "
        "period of the pinned mode, stays within 5 % of its final value (the mean of the "
        "last 0.5 s). Mean over all cells: "
        + ", ".join(
            f"{a} {ours[a]:.3f} s (paper {paper_data.TABLE6_MEAN_S[a]:.2f} s)"
            if ours[a] is not None
            else f"{a} -"
            for a in AXES
        )
        + f"; the paper's simulated ideal is {paper_data.IDEAL_SETTLING_S} s. "
        + (
            f"{unsettled} experiments did not settle and are not in the means."
            if unsettled
            else "Every experiment settled."
        )
    )
    return ResultTable(
        "table6",
        "Table 6. Stage 3: settling time of the force",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def headline(rows: Sequence[Row], t4: ResultTable, t5: ResultTable) -> dict[str, Any]:
    """The headline numbers per axis, ours beside the paper's.

    Parameters
    ----------
    rows : sequence of mapping
        The campaign's rows.
    t4, t5 : ResultTable
        Tables 4 and 5 of those rows.
    """
    out: dict[str, Any] = {}
    for a in AXES:
        s = _SHORT[a]
        sel = [r for r in rows if r["axis"] == a]
        mean4 = t4.rows[-1]
        mean5 = t5.rows[-1]
        settled = _values([r for r in sel if r["settled"]], "settling_time_s")
        force_err = _values(sel, "force_error_pct")
        out[a] = {
            "experiments": len(sel),
            "completed": sum(1 for r in sel if r["final_state"] == "completed"),
            "false_impacts": sum(int(r["false_impacts"] or 0) for r in sel),
            "impact_delay_ms": {
                "ours": mean4[t4.columns.index(f"{s}_delay_mean_ms")],
                "paper": paper_data.TABLE4_MEAN[a][0],
            },
            "contact_abs_error_mm": {
                "ours": mean5[t5.columns.index(f"{s}_error_mm")],
                "paper": paper_data.TABLE5_MEAN[a][0],
            },
            "settling_time_s": {
                "ours": _mean(settled),
                "paper": paper_data.TABLE6_MEAN_S[a],
                "settled": int(settled.size),
            },
            "force_abs_error_pct": {"ours": _mean(np.abs(force_err))},
        }
    return out
