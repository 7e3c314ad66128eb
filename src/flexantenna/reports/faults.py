"""``flexantenna faults``: the fault campaign's table (Markdown and JSON) and figure."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..experiments.faults import FaultOutcome
from ..files import staging, write_text
from ..jsonutil import jsonable
from ..plots.faults import plot_fault_matrix
from .files import save_figures

__all__ = ["fault_table_markdown", "write_faults"]


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float):
        return "-" if v != v else f"{v:.2f}"
    return "-" if v is None else str(v).replace("|", "\\|")


def fault_table_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The fault table as Markdown: one row per run.

    Parameters
    ----------
    rows : sequence of dict
        :meth:`~flexantenna.experiments.faults.FaultOutcome.row` of every run.
    """
    cols = [
        ("case", "case"),
        ("axis", "axis"),
        ("contact_nd", "λc"),
        ("final_state", "ended"),
        ("reaction", "reaction"),
        ("peak_force_1ms_n", "peak 1 ms force (N)"),
        ("force_limit_n", "limit (N)"),
        ("time_over_limit_ms", "over limit (ms)"),
        ("over_limit_after_trip_ms", "after trip (ms)"),
        ("stopping_time_ms", "drive stops in (ms)"),
        ("force_error_pct", "force error (%)"),
        ("impact_delay_ms", "delay (ms)"),
        ("contact_error_mm", "contact error (mm)"),
        ("settling_time_s", "settling (s)"),
        ("ended_out_of_contact", "out of contact"),
        ("ended_at_rest", "at rest"),
        ("closest_stoppable_nd", "stoppable from λc"),
        ("safe", "safe"),
        ("reason", "why not"),
        ("acceptance_missed", "acceptance missed"),
        ("ended_after_fault_s", "ended after the fault (s)"),
    ]
    safe = sum(1 for r in rows if r["safe"])
    completed = sum(1 for r in rows if r["final_state"] == "completed")
    accepted = sum(
        1 for r in rows if r["final_state"] == "completed" and not r["acceptance_missed"]
    )
    lines = [
        f"**Fault campaign: {safe} of {len(rows)} runs safe** (completed with the force "
        "asked for, within 5 %, or a model wrong by design that stayed stable; or stopped "
        "with the rod out of contact and the motors at rest, or, the link lost, at rest "
        "under the force limit with the drives off; and after a trip under the force limit "
        "within 2 ms of the drive's stopping time). "
        f"**{accepted} of {completed} completed runs within the whole acceptance** (force "
        "error 5 %, impact delay 3 ms beyond the sensor's latency, contact error 9.5 mm, "
        "settling 0.5 s; a miss is the run's quality, listed under acceptance missed)",
        "",
        "| " + " | ".join(label for _, label in cols) + " |",
        "|" + "|".join("---" for _ in cols) + "|",
    ]
    lines += ["| " + " | ".join(_cell(r.get(k)) for k, _ in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_faults(
    outcomes: Sequence[FaultOutcome],
    out_dir: str | Path,
    wire_rows: Sequence[dict[str, Any]] = (),
) -> list[str]:
    """Write ``faults.md``, ``faults.json`` and ``faults.png`` (together); return the names.

    Parameters
    ----------
    outcomes : sequence of FaultOutcome
        The campaign's runs on the twin in process.
    out_dir : str or Path
        The directory (created).
    wire_rows : sequence of dict
        The rows of its runs over the wire
        (:meth:`~flexantenna.experiments.wire_faults.WireOutcome.row`).
    """
    rows = [o.row() for o in outcomes] + list(wire_rows)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with staging(out) as stage:
        write_text(stage / "faults.md", fault_table_markdown(rows))
        summary = {"runs": len(rows), "safe": sum(1 for r in rows if r["safe"]), "rows": rows}
        write_text(stage / "faults.json", json.dumps(jsonable(summary), indent=2) + "\n")
        names = ["faults.md", "faults.json"]
        names += save_figures({"faults.png": plot_fault_matrix(rows)}, stage)
    return names
