"""What ``flexantenna campaign`` writes beside its results: the contact error along the rod
(a figure) and its statistics grid by grid (``contact_errors.json``)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..experiments.procedures import contact_errors_by_grid
from ..files import write_text
from ..jsonutil import jsonable
from ..plots.campaign import plot_contact_error
from .files import save_figures

__all__ = ["write_campaign_outputs"]


def write_campaign_outputs(
    out_dir: str | Path, rows: Sequence[Mapping[str, Any]]
) -> dict[str, dict[str, float]]:
    """Write ``figures/contact_error.png`` and ``contact_errors.json``; return the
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
    if rows:
        save_figures({"contact_error.png": plot_contact_error(rows)}, out / "figures")
    write_text(out / "contact_errors.json", json.dumps(jsonable(stats), indent=2) + "\n")
    return stats
