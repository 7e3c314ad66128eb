"""The model report: fit, score and compare the lumped-mass model with the exact beam.

``flexantenna report`` (and, until the three-stage experiment exists, ``make demo``) runs
:func:`write_model_report`, which writes ``fig4_w1_vs_contact.png``,
``figA1_frequencies.png`` and ``model_summary.json``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..beam.exact import exact_frequencies
from ..beam.fit import FINE_GRID_STEP, fit_layout, model_frequencies, score_layout
from ..beam.lumped import LumpedBeam
from ..params import LumpedLayout, SystemParams

__all__ = [
    "PAPER_N2_LAYOUTS",
    "FrequencyCurves",
    "ModelCurve",
    "frequency_curves",
    "write_model_report",
]

FloatArray = NDArray[np.float64]

PAPER_N2_LAYOUTS = (
    LumpedLayout((0.63, 0.37), (0.39, 1.0)),
    LumpedLayout((0.63, 0.37), (0.72, 1.0)),
)
"""The two-mass models of the paper's Appendix B (its global and its local minimum)."""

_REFERENCE_CONTACTS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.9, 1.0)


@dataclass(frozen=True)
class ModelCurve:
    """Frequencies of one lumped model along the contact grid.

    Attributes
    ----------
    label : str
        Legend text.
    layout : LumpedLayout
        The model.
    frequencies : ndarray, shape (C, n)
        Nondimensional frequencies, ascending; ``inf`` for a mode lost at a mass.
    """

    label: str
    layout: LumpedLayout
    frequencies: FloatArray


@dataclass(frozen=True)
class FrequencyCurves:
    """Exact and model frequencies along a contact grid.

    Attributes
    ----------
    contact_nd : ndarray, shape (C,)
        Contact points.
    exact : ndarray, shape (C, 3)
        First three exact frequencies.
    models : tuple of ModelCurve
        The lumped models.
    """

    contact_nd: FloatArray
    exact: FloatArray
    models: tuple[ModelCurve, ...]


def _label(layout: LumpedLayout) -> str:
    mu = ", ".join(f"{m:.3g}" for m in layout.masses)
    lam = ", ".join(f"{p:.3g}" for p in layout.positions)
    return f"n={layout.n}: mu=({mu}), lambda=({lam})"


def frequency_curves(
    layouts: Sequence[LumpedLayout],
    *,
    labels: Sequence[str] | None = None,
    step: float = 0.002,
) -> FrequencyCurves:
    """Exact and lumped-model frequencies on the contact grid ``step, 2 step, ..., 1``."""
    n_points = round(1.0 / step)
    lc = np.arange(1, n_points + 1) / n_points
    names = list(labels) if labels is not None else [_label(lay) for lay in layouts]
    models = tuple(
        ModelCurve(name, lay, model_frequencies(lay.masses, lay.positions, lc))
        for lay, name in zip(layouts, names, strict=True)
    )
    return FrequencyCurves(lc, exact_frequencies(lc, modes=3), models)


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
    from ..plots.model import plot_fig4, plot_fig_a1

    params = params if params is not None else SystemParams()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paper = LumpedLayout()
    fitted = fit_layout(3, progress=progress)
    configured = params.layout
    beam = LumpedBeam(configured)
    lc_ref = np.asarray(_REFERENCE_CONTACTS)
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
        labels=[f"paper's 3-mass model ({_label(paper)})", f"fitted ({_label(fitted.layout)})"],
    )
    fig4 = plot_fig4(curves4)
    fig4_path = out / "fig4_w1_vs_contact.png"
    fig4.savefig(fig4_path, dpi=120)
    curves_a1 = frequency_curves([LumpedLayout((1.0,), (1.0,)), *PAPER_N2_LAYOUTS, paper])
    fig_a1 = plot_fig_a1(curves_a1)
    fig_a1_path = out / "figA1_frequencies.png"
    fig_a1.savefig(fig_a1_path, dpi=120)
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
        "figures": [fig4_path.name, fig_a1_path.name],
    }
    (out / "model_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
