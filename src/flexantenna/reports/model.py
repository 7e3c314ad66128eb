"""The model report: fit, score and compare the lumped-mass model with the exact beam.

``flexantenna report`` runs :func:`write_model_report`, which writes
``fig4_w1_vs_contact.png``, ``figA1_frequencies.png`` and ``model_summary.json``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..beam.curves import PAPER_N2_LAYOUTS, frequency_curves, layout_label
from ..beam.exact import exact_frequencies
from ..beam.fit import FINE_GRID_STEP, fit_layout, score_layout
from ..beam.lumped import LumpedBeam
from ..files import write_text
from ..params import LumpedLayout, SystemParams
from ..plots.model import plot_fig4, plot_fig_a1
from .files import save_figures

__all__ = ["REFERENCE_CONTACTS", "write_model_report"]

REFERENCE_CONTACTS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.9, 1.0)
"""Where ``model_summary.json`` lists the exact and the model's first frequency."""


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _layout_summary(layout: LumpedLayout) -> dict[str, Any]:
    return {
        "masses": list(layout.masses),
        "positions": list(layout.positions),
        "mse": _finite_or_none(score_layout(layout)),
        "mse_fine": _finite_or_none(score_layout(layout, step=FINE_GRID_STEP)),
    }


def write_model_report(
    out_dir: str | Path, params: SystemParams | None = None, *, progress: bool = False
) -> dict[str, Any]:
    """Fit the three-mass model, compare with the paper's, write figures and a summary.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created).
    params : SystemParams, optional
        The layout in ``params.layout`` is reported as "configured" (default: the paper's).
    progress : bool
        Show the fit's progress bar.

    Returns
    -------
    dict
        The summary written to ``model_summary.json``.
    """
    params = params if params is not None else SystemParams()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paper = LumpedLayout()
    fitted = fit_layout(3, progress=progress)
    configured = params.layout
    beam = LumpedBeam(configured)
    lc_ref = np.asarray(REFERENCE_CONTACTS)
    exact_ref = exact_frequencies(lc_ref, modes=1)[:, 0]
    rows = [
        {
            "contact_nd": float(lc),
            "exact_w1": float(w_exact),
            "model_w1": float(beam.contact(float(lc)).frequencies_nd[0])
            if beam.contact(float(lc)).order
            else None,
        }
        for lc, w_exact in zip(lc_ref, exact_ref, strict=True)
    ]
    curves4 = frequency_curves(
        [paper, fitted.layout],
        labels=[
            f"paper's 3-mass model ({layout_label(paper)})",
            f"fitted ({layout_label(fitted.layout)})",
        ],
    )
    curves_a1 = frequency_curves([LumpedLayout((1.0,), (1.0,)), *PAPER_N2_LAYOUTS, paper])
    figures = save_figures(
        {
            "fig4_w1_vs_contact.png": plot_fig4(curves4),
            "figA1_frequencies.png": plot_fig_a1(curves_a1),
        },
        out,
        dpi=120,
    )
    scales = params.beam.scales
    summary: dict[str, Any] = {
        "time_scale_s": scales.time_s,
        "gravity_nd": params.gravity_nd,
        "configured_layout": _layout_summary(configured),
        "paper_layout": _layout_summary(paper),
        "fitted_layout": {
            **_layout_summary(fitted.layout),
            "method": fitted.method,
            "wall_time_s": fitted.wall_time_s,
        },
        "free": {
            "model": beam.free().frequencies_nd.tolist(),
            "exact": exact_frequencies(None).tolist(),
            "model_hz": (beam.free().frequencies_nd / (2 * math.pi * scales.time_s)).tolist(),
        },
        "contact_w1": rows,
        "figures": figures,
    }
    write_text(out / "model_summary.json", json.dumps(summary, indent=2) + "\n")
    return summary
