"""Beam models: lumped masses (free, contact), the exact Euler-Bernoulli reference, the fit."""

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
from .lumped import AT_MASS_TOL, LinearBeamModel, LumpedBeam, MotorBeamModel
from .paper_form import paper_contact_model, paper_free_model

__all__ = [
    "AT_MASS_TOL",
    "FINE_GRID_STEP",
    "PAPER_GRID_STEP",
    "BeamMesh",
    "FitResult",
    "LinearBeamModel",
    "LumpedBeam",
    "MotorBeamModel",
    "count_below",
    "exact_frequencies",
    "exact_w1_table",
    "fit_layout",
    "grid_search",
    "influence",
    "influence_matrix",
    "model_frequencies",
    "model_w1",
    "paper_contact_model",
    "paper_free_model",
    "score_layout",
]
