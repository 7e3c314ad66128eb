"""Linear models: transfer functions of the antenna in contact and their truncation."""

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

__all__ = [
    "TRUNCATIONS",
    "AlphaBetaMargin",
    "ContactTransfer",
    "ModalExpansion",
    "Truncation",
    "TruncationKind",
    "alpha_beta_margin",
    "contact_transfer",
    "truncation_coefficients",
]
