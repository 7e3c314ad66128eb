"""The paper's matrix form of the lumped-mass model: ``H``, ``H_c1``, ``H_c2``, ``R``.

Written directly from eq. (27)-(30), (40)-(42), (45)-(49) and (53)-(61) of the paper (signs
restored as in ``PAPER-NOTES.md`` section 2), independently of :mod:`.lumped`, so that the
tests can check one formulation against the other.  It returns the same
:class:`~.lumped.LinearBeamModel` so both can be compared field by field.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .lumped import AT_MASS_TOL, LinearBeamModel

__all__ = ["h_column", "h_matrix", "h_row", "paper_contact_model", "paper_free_model"]

FloatArray = NDArray[np.float64]


def h_matrix(lam: FloatArray) -> FloatArray:
    """``H`` of eq. (28): ``h_jp = 2 l_j^3`` (p = j), ``l_p^3 (3 l_j - l_p) / l_j`` (p < j),
    ``l_j (3 l_p - l_j)`` ... times ``l_j`` (p > j); shape (n, n)."""
    n = lam.size
    H = np.empty((n, n))
    for j in range(n):
        lj = lam[j]
        for p in range(n):
            lp = lam[p]
            if p == j:
                H[j, p] = 2.0 * lj**3
            elif p < j:
                H[j, p] = lp**3 * (3.0 * lj - lp) / lj
            else:
                H[j, p] = lj * lp * (3.0 * lp - lj)
    return H


def h_column(lam: FloatArray, lc: float) -> FloatArray:
    """``H_c1`` of eq. (40): ``h_jN = lc^3 (3 l_j - lc) / l_j`` (lc < l_j), else
    ``l_j lc (3 lc - l_j)``; shape (n,).

    Parameters
    ----------
    lam : ndarray, shape (n,)
        Mass positions ``lambda_j``.
    lc : float
        The contact point.
    """
    return np.where(lc < lam, lc**3 * (3.0 * lam - lc) / lam, lam * lc * (3.0 * lc - lam))


def h_row(lam: FloatArray, lc: float) -> FloatArray:
    """``H_c2`` of eq. (41): ``h_Nj = l_j^3 (3 lc - l_j) / lc`` (l_j < lc), else
    ``lc l_j (3 l_j - lc)``; shape (n,).

    Parameters
    ----------
    lam : ndarray, shape (n,)
        Mass positions ``lambda_j``.
    lc : float
        The contact point.
    """
    return np.where(lam < lc, lam**3 * (3.0 * lc - lam) / lc, lc * lam * (3.0 * lam - lc))


def paper_free_model(mu: FloatArray, lam: FloatArray) -> LinearBeamModel:
    """Eq. (31)-(32): ``theta'' + 6 (H M)^-1 theta = 6 (H M)^-1 1 theta_m - Lambda_1 g cos``,
    ``Gamma = -6 Lambda_2 H^-1 (theta - 1 theta_m)``.

    Parameters
    ----------
    mu : ndarray, shape (n,)
        Nondimensional masses.
    lam : ndarray, shape (n,)
        Their positions.
    """
    H = h_matrix(lam)
    R: FloatArray = np.asarray(6.0 * np.linalg.inv(H @ np.diag(mu)), dtype=np.float64)
    ones = np.ones(lam.size)
    lam1 = 1.0 / lam
    lam2 = lam**2
    c_q = -6.0 * lam2 @ np.linalg.inv(H)
    return LinearBeamModel(
        kind="free",
        contact_nd=None,
        stiffness_nd=None,
        masses_nd=mu.copy(),
        positions_nd=lam.copy(),
        removed_mass=None,
        K=R,
        k_m=R @ ones,
        k_g=-lam1,
        c_q=c_q,
        c_m=float(-c_q @ ones),
        f_q=np.zeros(lam.size),
        f_m=0.0,
        f_g=0.0,
    )


def paper_contact_model(mu: FloatArray, lam: FloatArray, lc: float) -> LinearBeamModel:
    """Rigid contact: eq. (45)-(49) between masses, eq. (57)-(61) at a mass.

    ``R = 6 M^-1 (H - H_c1 H_c2 / (2 lc^3))^-1``;
    ``q'' + R q = R (1 - H_c1 / (2 lc^3)) u - Lambda_1 g cos``;
    ``Gamma = -(Lambda_2 - H_c2 / (2 lc)) M R (q - v u) + 6/(2 lc) u``;
    ``F_c = -(1 / (2 lc^2)) H_c2 M R (q - v u) - 6/(2 lc^2) u`` (+ ``mu_c g cos`` at a mass,
    the weight of the mass carried by the object), with ``v = 1 - H_c1 / (2 lc^3)``.

    Parameters
    ----------
    mu : ndarray, shape (n,)
        Nondimensional masses.
    lam : ndarray, shape (n,)
        Their positions.
    lc : float
        The rigid contact point, in (0, 1].
    """
    hits = np.flatnonzero(np.abs(lam - lc) <= AT_MASS_TOL)
    removed = int(hits[0]) if hits.size else None
    mu_c = 0.0
    if removed is not None:  # eq. (53): remove the rows and columns of the coincident mass
        keep = np.arange(lam.size) != removed
        mu_c = float(mu[removed])
        lc = float(lam[removed])
        mu, lam = mu[keep], lam[keep]
    H = h_matrix(lam)
    Hc1 = h_column(lam, lc)
    Hc2 = h_row(lam, lc)
    M = np.diag(mu)
    two_lc3 = 2.0 * lc**3
    if lam.size:
        R = 6.0 * np.linalg.inv(M) @ np.linalg.inv(H - np.outer(Hc1, Hc2) / two_lc3)
    else:
        R = np.zeros((0, 0))
    v = np.ones(lam.size) - Hc1 / two_lc3
    c_q = -(lam**2 - Hc2 / (2.0 * lc)) @ M @ R
    f_q = -(Hc2 @ M @ R) / (2.0 * lc**2)
    return LinearBeamModel(
        kind="between" if removed is None else "at_mass",
        contact_nd=lc,
        stiffness_nd=None,
        masses_nd=mu.copy(),
        positions_nd=lam.copy(),
        removed_mass=removed,
        K=R,
        k_m=R @ v,
        k_g=-1.0 / lam,
        c_q=c_q,
        c_m=float(-c_q @ v + 6.0 / (2.0 * lc)),
        f_q=f_q,
        f_m=float(-f_q @ v - 6.0 / (2.0 * lc**2)),
        f_g=mu_c,
    )
