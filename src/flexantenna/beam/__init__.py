"""Beam models: lumped masses (free, contact), the exact Euler-Bernoulli reference, the fit."""

from .curves import PAPER_N2_LAYOUTS, FrequencyCurves, ModelCurve, frequency_curves
from .exact import count_below, exact_frequencies, exact_w1_table
from .fem import BeamMesh
from .fit import (
    FINE_GRID_STEP,
    PAPER_GRID_STEP,
    FitResult,
    fit_layout,
    grid_search,
    model_frequencies,
    model_w1,
    score_layout,
)
from .flexibility import influence, influence_matrix
from .grids import contact_grid
from .lumped import AT_MASS_TOL, LinearBeamModel, LumpedBeam, MotorBeamModel
from .paper_form import paper_contact_model, paper_free_model

__all__ = [
    "AT_MASS_TOL",
    "FINE_GRID_STEP",
    "PAPER_GRID_STEP",
    "PAPER_N2_LAYOUTS",
    "BeamMesh",
    "FitResult",
    "FrequencyCurves",
    "LinearBeamModel",
    "LumpedBeam",
    "ModelCurve",
    "MotorBeamModel",
    "contact_grid",
    "count_below",
    "exact_frequencies",
    "exact_w1_table",
    "fit_layout",
    "frequency_curves",
    "grid_search",
    "influence",
    "influence_matrix",
    "model_frequencies",
    "model_w1",
    "paper_contact_model",
    "paper_free_model",
    "score_layout",
]
