"""Exact and lumped-model frequencies along the contact grid (the data of Fig. 4 and A1)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..params.robot import LumpedLayout
from .exact import exact_frequencies
from .fit import model_frequencies
from .grids import contact_grid

__all__ = ["PAPER_N2_LAYOUTS", "FrequencyCurves", "ModelCurve", "frequency_curves", "layout_label"]

FloatArray = NDArray[np.float64]

PAPER_N2_LAYOUTS = (
    LumpedLayout((0.63, 0.37), (0.39, 1.0)),
    LumpedLayout((0.63, 0.37), (0.72, 1.0)),
)
"""The two-mass models of the paper's Appendix B (its global and its local minimum)."""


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


def layout_label(layout: LumpedLayout) -> str:
    """A legend text: ``n=3: mu=(...), lambda=(...)``.

    Parameters
    ----------
    layout : LumpedLayout
        The model.
    """
    mu = ", ".join(f"{m:.3g}" for m in layout.masses)
    lam = ", ".join(f"{p:.3g}" for p in layout.positions)
    return f"n={layout.n}: mu=({mu}), lambda=({lam})"


def frequency_curves(
    layouts: Sequence[LumpedLayout],
    *,
    labels: Sequence[str] | None = None,
    step: float = 0.002,
) -> FrequencyCurves:
    """Exact and lumped-model frequencies on the contact grid ``step, 2 step, ..., 1``.

    Parameters
    ----------
    layouts : sequence of LumpedLayout
        The lumped models.
    labels : sequence of str, optional
        Their legend texts (default: :func:`layout_label`).
    step : float
        The grid's spacing.
    """
    lc = contact_grid(step)
    names = list(labels) if labels is not None else [layout_label(lay) for lay in layouts]
    models = tuple(
        ModelCurve(name, lay, model_frequencies(lay.masses, lay.positions, lc))
        for lay, name in zip(layouts, names, strict=True)
    )
    return FrequencyCurves(lc, exact_frequencies(lc, modes=3), models)
