"""Linear models: transfer functions of the antenna in contact and their truncation."""

from .curves import TruncationCurves, truncation_curves
from .margin import AlphaBetaMargin, alpha_beta_margin
from .transfer import (
    TRUNCATIONS,
    ContactTransfer,
    ModalExpansion,
    Truncation,
    TruncationKind,
    contact_transfer,
    truncation_coefficients,
)
from .truncated import alpha_rad_s, beta_squared_rad2_s2, ka_nm_per_rad

__all__ = [
    "TRUNCATIONS",
    "AlphaBetaMargin",
    "ContactTransfer",
    "ModalExpansion",
    "Truncation",
    "TruncationCurves",
    "TruncationKind",
    "alpha_beta_margin",
    "alpha_rad_s",
    "beta_squared_rad2_s2",
    "contact_transfer",
    "ka_nm_per_rad",
    "truncation_coefficients",
    "truncation_curves",
]
