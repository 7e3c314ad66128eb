"""The contact grids every table and curve is sampled on: ``lc = 1/n, 2/n, ..., 1``."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError

__all__ = ["contact_grid"]

STEP_TOL = 1e-9
"""How far ``round(1/step) * step`` may be from 1 (decimal round-off of the step)."""


def contact_grid(step: float) -> NDArray[np.float64]:
    """The contact points ``1/n, 2/n, ..., 1`` with ``n = round(1 / step)``, shape (n,).

    Each point is computed as ``i / n`` (not ``i * step``), so the last is exactly 1 and a
    grid of step 0.01 holds exactly the decimal values 0.01, ..., 1 that a user types.

    Parameters
    ----------
    step : float
        The spacing, dividing 1 into a whole number of steps.
    """
    n = round(1.0 / step) if step > 0 else 0
    if n < 1 or abs(n * step - 1.0) > STEP_TOL:
        raise UserError(f"contact_grid: {step=} must divide 1 into a whole number of steps")
    return np.arange(1, n + 1, dtype=np.float64) / n
