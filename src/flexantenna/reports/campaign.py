"""What ``flexantenna campaign`` writes beside its results: the contact error along the rod
(a figure) and its statistics grid by grid (``contact_errors.json``); stage 3's settling
and, for kick tests, the ring's damping (``force_control.json``, ``figures/settling.png``,
``figures/ring.png``)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..experiments.force_tables import force_control_by_grid
from ..experiments.procedures import contact_errors_by_grid
from ..files import write_text
from ..jsonutil import jsonable
from ..plots.campaign import plot_contact_error
from ..plots.force import plot_ring, plot_settling
from .files import save_figures

__all__ = ["write_campaign_outputs"]


def write_campaign_outputs(
    out_dir: str | Path, rows: Sequence[Mapping[str, Any]]
) -> dict[str, dict[str, float]]:
    """Write ``figures/contact_error.png``, ``contact_errors.json``, ``force_control.json``,
    ``figures/settling.png`` (and ``ring.png`` with kick tests); return the contact
    statistics (:func:`~flexantenna.experiments.procedures.contact_errors_by_grid`).

    Parameters
    ----------
    out_dir : str or Path
        The campaign's output directory.
    rows : sequence of mapping
        Its rows.
    """
    out = Path(out_dir)
    stats = contact_errors_by_grid(rows)
    force = force_control_by_grid(rows)
    if rows:
        figures = {
            "contact_error.png": plot_contact_error(rows),
            "settling.png": plot_settling(rows),
        }
        if any("kick" in g for g in force.values()):
            figures["ring.png"] = plot_ring(rows)
        save_figures(figures, out / "figures")
    write_text(out / "contact_errors.json", json.dumps(jsonable(stats), indent=2) + "\n")
    write_text(out / "force_control.json", json.dumps(jsonable(force), indent=2) + "\n")
    return stats
