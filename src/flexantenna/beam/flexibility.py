"""Influence (flexibility) functions of the massless clamped-free Euler-Bernoulli beam.

Nondimensional (``EI = 1``, ``L = 1``): the deflection at ``chi = a`` caused by a unit
transverse force at ``chi = b`` is ``delta(a, b) = a^2 (3 b - a) / 6`` for ``a <= b``, and
symmetric (Maxwell reciprocity).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["influence", "influence_matrix"]


def influence(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Deflection at ``a`` due to a unit force at ``b`` (broadcasting, nondimensional).

    Parameters
    ----------
    a, b : array_like
        Positions ``chi`` in [0, 1] (any broadcastable shapes).

    Returns
    -------
    ndarray
        ``min(a, b)^2 (3 max(a, b) - min(a, b)) / 6``, broadcast shape.
    """
    a_arr = np.asarray(a, dtype=float)
    b_arr = np.asarray(b, dtype=float)
    lo = np.minimum(a_arr, b_arr)
    hi = np.maximum(a_arr, b_arr)
    out: NDArray[np.float64] = lo * lo * (3.0 * hi - lo) / 6.0
    return out


def influence_matrix(positions: ArrayLike) -> NDArray[np.float64]:
    """Flexibility matrix ``D_ij = delta(lambda_i, lambda_j)``; shape (..., n, n)."""
    p = np.asarray(positions, dtype=float)
    return influence(p[..., :, None], p[..., None, :])
