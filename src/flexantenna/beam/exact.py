"""Exact natural frequencies of the uniform Euler-Bernoulli beam (the model of ref. [25]).

Clamped at ``chi = 0``, free at ``chi = 1``, optionally pinned (zero deflection, free
rotation) at ``lambda_c`` in (0, 1].  Nondimensional (``EI = rho = L = 1``): the frequency
``w = omega T``.

Root search: the Wittrick-Williams algorithm.  For a trial frequency ``w`` the number of
natural frequencies below ``w`` is ``J(w) = sum_members J0 + s{K(w)}``, where ``K(w)`` is the
exact dynamic stiffness matrix of the structure (assembled from two members, ``[0, lc]`` and
``[lc, 1]``), ``s{K}`` the number of its negative eigenvalues, and ``J0`` the number of
clamped-clamped frequencies of each member below ``w``.  ``J`` is an exact count, so
bisection on it brackets the k-th frequency without any risk of skipping a root (unlike a
sign-change scan of a determinant, which misses close or double roots).  Member stiffness
is built from the Krylov-Duncan functions, evaluated by series for small arguments so that
short members (contact near the clamp) stay accurate.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import UserError

__all__ = [
    "CANTILEVER_BETA",
    "count_below",
    "exact_frequencies",
    "exact_w1_table",
    "member_dynamic_stiffness",
]

FloatArray = NDArray[np.float64]

CANTILEVER_BETA = (1.875104068711961, 4.694091132974175, 7.854757438237613)
"""First roots of ``cos(b) cosh(b) = -1``; the clamped-free frequencies are ``b^2``."""

_BISECT_RTOL = 1e-14
_SERIES_BELOW = 1.0


def _krylov_duncan(z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``S, T, U, V`` = ``(cosh+cos)/2, (sinh+sin)/2, (cosh-cos)/2, (sinh-sin)/2`` at ``z``."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < _SERIES_BELOW
    zs = np.where(small, z, 0.0)
    # Series: S = sum z^4k/(4k)!, T = sum z^(4k+1)/(4k+1)!, U = z^(4k+2)/.., V = z^(4k+3)/..
    S = np.ones_like(zs)
    T = zs.copy()
    U = zs**2 / 2.0
    V = zs**3 / 6.0
    term = np.ones_like(zs)
    z4 = zs**4
    for k in range(1, 8):
        term = term * z4
        S = S + term / math.factorial(4 * k)
        T = T + term * zs / math.factorial(4 * k + 1)
        U = U + term * zs**2 / math.factorial(4 * k + 2)
        V = V + term * zs**3 / math.factorial(4 * k + 3)
    zl = np.where(small, 1.0, z)
    ch, sh, c, s = np.cosh(zl), np.sinh(zl), np.cos(zl), np.sin(zl)
    S = np.where(small, S, (ch + c) / 2.0)
    T = np.where(small, T, (sh + s) / 2.0)
    U = np.where(small, U, (ch - c) / 2.0)
    V = np.where(small, V, (sh - s) / 2.0)
    return S, T, U, V


def member_dynamic_stiffness(length: ArrayLike, w: ArrayLike) -> FloatArray:
    """Exact dynamic stiffness of a uniform member (nondimensional ``EI = rho = 1``).

    Parameters
    ----------
    length : array_like
        Member length(s) ``l``; broadcast with ``w``.
    w : array_like
        Frequency(ies) ``w`` >= 0.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        ``K`` relating end displacements ``(v1, theta1, v2, theta2)`` to the end loads
        ``(V1, M1, V2, M2)`` applied to the member; at ``w = 0`` it is the static stiffness.

    Notes
    -----
    For ``beta = k l >= 1`` the classical closed form (denominator
    ``1 - cos(beta) cosh(beta)``, every term divided by ``cosh(beta)`` so nothing
    overflows or cancels); below, the transfer matrix of the Krylov-Duncan functions
    (series), where the closed form would cancel.  The tests check that both agree.
    """
    ln, wn = np.broadcast_arrays(np.asarray(length, float), np.asarray(w, float))
    k = np.sqrt(np.maximum(wn, 1e-300))
    small = k * ln < _SERIES_BELOW
    K_series = _stiffness_transfer(np.where(small, ln, 1e-3), np.where(small, k, 1.0))
    K_closed = _stiffness_closed(np.where(small, 1.0, ln), np.where(small, 2.0, k))
    out: FloatArray = np.where(small[..., None, None], K_series, K_closed)
    return out


def _stiffness_closed(ln: FloatArray, k: FloatArray) -> FloatArray:
    b = np.minimum(k * ln, 700.0)
    c, s = np.cos(b), np.sin(b)
    th = np.tanh(b)
    sech = 1.0 / np.cosh(b)
    den = sech - c  # (1 - cos cosh) / cosh
    k11 = k**3 * (c * th + s) / den
    k12 = k**2 * (s * th) / den
    k13 = -(k**3) * (th + s * sech) / den
    k14 = k**2 * (1.0 - c * sech) / den
    k22 = k * (s - c * th) / den
    k24 = k * (th - s * sech) / den
    rows = [
        [k11, k12, k13, k14],
        [k12, k22, -k14, k24],
        [k13, -k14, k11, -k12],
        [k14, k24, -k12, k22],
    ]
    return np.stack([np.stack(r, -1) for r in rows], -2)


def _stiffness_transfer(ln: FloatArray, k: FloatArray) -> FloatArray:
    S, T, U, V = _krylov_duncan(k * ln)
    # State s = (y, y', y'', y''') propagates as s(l) = Tm s(0).
    Tm = np.stack(
        [
            np.stack([S, T / k, U / k**2, V / k**3], -1),
            np.stack([k * V, S, T / k, U / k**2], -1),
            np.stack([k**2 * U, k * V, S, T / k], -1),
            np.stack([k**3 * T, k**2 * U, k * V, S], -1),
        ],
        -2,
    )
    T11, T12 = Tm[..., :2, :2], Tm[..., :2, 2:]
    T21, T22 = Tm[..., 2:, :2], Tm[..., 2:, 2:]
    # f0 = (y''(0), y'''(0)) from the end displacements: f0 = T12^-1 (dl - T11 d0);
    # fl = (y''(l), y'''(l)) = T21 d0 + T22 f0.
    T12inv = np.linalg.inv(T12)
    F0 = np.concatenate([-T12inv @ T11, T12inv], -1)
    Fl = np.concatenate([T21, np.zeros_like(T21)], -1) + T22 @ F0
    K = np.empty((*ln.shape, 4, 4))
    K[..., 0, :] = F0[..., 1, :]  # V1 = y'''(0)
    K[..., 1, :] = -F0[..., 0, :]  # M1 = -y''(0)
    K[..., 2, :] = -Fl[..., 1, :]  # V2 = -y'''(l)
    K[..., 3, :] = Fl[..., 0, :]  # M2 = y''(l)
    return K


def _member_j0(length: FloatArray, w: FloatArray) -> NDArray[np.int64]:
    """Clamped-clamped frequencies of a member below ``w`` (Wittrick-Williams ``J0``)."""
    beta = length * np.sqrt(w)
    i = np.floor(beta / math.pi)
    sg = np.sign(1.0 - np.cos(beta) * np.cosh(np.minimum(beta, 700.0)))
    j0 = i - (1.0 - (-1.0) ** i * sg) / 2.0
    return np.where(beta < math.pi, 0, j0).astype(np.int64)


def count_below(
    w: ArrayLike,
    contact_nd: ArrayLike | None = None,
    *,
    tip_mass_nd: float = 0.0,
    clamp_stiffness_nd: float = math.inf,
) -> NDArray[np.int64]:
    """Number of natural frequencies strictly below ``w`` (Wittrick-Williams count).

    Parameters
    ----------
    w : array_like
        Trial frequencies, broadcast with ``contact_nd``.
    contact_nd : array_like or None
        Pin position ``lambda_c`` in (0, 1]; None for the free cantilever.
    tip_mass_nd : float
        A point mass at the tip, in units of the rod's mass (0: none).
    clamp_stiffness_nd : float
        The clamp's rotational stiffness ``k L / EI`` (``inf``: rigid).
    """
    _check_rod(tip_mass_nd, clamp_stiffness_nd)
    w_arr = np.asarray(w, dtype=float)
    if tip_mass_nd != 0.0 or math.isfinite(clamp_stiffness_nd):
        return _count_below_general(w_arr, contact_nd, tip_mass_nd, clamp_stiffness_nd)
    if contact_nd is None:
        K = member_dynamic_stiffness(1.0, w_arr)[..., 2:, 2:]  # tip (v, theta) free
        return _member_j0(np.ones_like(w_arr), w_arr) + _negatives(K)
    lc, w_b, tip, l1, l2, K1, K2 = _members(contact_nd, w_arr)
    # Free DOFs: theta_c, v_tip, theta_tip.  theta_c couples K1[3,3] and K2[1,1].
    Kg = np.zeros((*lc.shape, 3, 3))
    Kg[..., 0, 0] = K1[..., 3, 3] + K2[..., 1, 1]
    Kg[..., 0, 1:] = K2[..., 1, 2:]
    Kg[..., 1:, 0] = K2[..., 2:, 1]
    Kg[..., 1:, 1:] = K2[..., 2:, 2:]
    # Pinned at the tip: a single member with only theta at its end; the two other DOFs
    # are replaced by unit diagonal entries, which add no negative eigenvalue.
    tip_K = np.zeros((*lc.shape, 3, 3))
    tip_K[..., 0, 0] = K1[..., 3, 3]
    tip_K[..., 1, 1] = 1.0
    tip_K[..., 2, 2] = 1.0
    Kg = np.where(tip[..., None, None], tip_K, Kg)
    neg = _negatives(Kg)
    j0 = _member_j0(l1, w_b) + np.where(tip, 0, _member_j0(l2, w_b))
    out: NDArray[np.int64] = j0 + neg
    return out


def _members(
    contact_nd: ArrayLike, w: FloatArray
) -> tuple[
    FloatArray, FloatArray, NDArray[np.bool_], FloatArray, FloatArray, FloatArray, FloatArray
]:
    """The pinned rod's two members ``[0, lc]`` and ``[lc, 1]``: ``lc`` and ``w``
    broadcast, where the pin is at the tip, both lengths (a dummy second one there) and
    both members' dynamic stiffness."""
    lc, w_b = np.broadcast_arrays(np.asarray(contact_nd, dtype=float), w)
    tip = lc >= 1.0
    l1 = np.where(tip, 1.0, lc)
    l2 = np.where(tip, 0.5, 1.0 - lc)  # dummy length where there is no second member
    return (
        lc,
        w_b,
        tip,
        l1,
        l2,
        member_dynamic_stiffness(l1, w_b),
        member_dynamic_stiffness(l2, w_b),
    )


def _check_rod(tip_mass_nd: float, clamp_stiffness_nd: float) -> None:
    if not (math.isfinite(tip_mass_nd) and tip_mass_nd >= 0):
        raise UserError(f"{tip_mass_nd=} must be >= 0 (in units of the rod's mass)")
    if not clamp_stiffness_nd > 0:  # (inf: rigid)
        raise UserError(f"{clamp_stiffness_nd=} must be > 0 (k L / EI; inf: rigid)")


def _count_below_general(
    w: FloatArray, contact_nd: ArrayLike | None, tip_mass_nd: float, clamp_nd: float
) -> NDArray[np.int64]:
    """:func:`count_below` for a rod with a tip mass or a compliant clamp.

    The free DOFs are the clamp's rotation ``theta_0`` (its spring ``k L / EI`` to the
    motor), the pin's rotation ``theta_c`` and the tip's ``(v, theta)``; the tip mass adds
    ``-mu w^2`` to the tip's deflection (it rests on the object where the pin is at the
    tip).  A DOF that does not exist (a rigid clamp; the tip beyond a pin at the tip) is
    replaced by a unit diagonal entry, uncoupled, which adds no negative eigenvalue.
    Neither the spring nor the point mass has clamped-clamped frequencies of its own, so
    ``J0`` is the members'.
    """
    rigid = not math.isfinite(clamp_nd)
    if contact_nd is None:
        K = member_dynamic_stiffness(1.0, w)
        Kg = np.zeros((*w.shape, 3, 3))  # theta_0, v_tip, theta_tip
        idx = [1, 2, 3]
        Kg[...] = K[..., idx, :][..., :, idx]
        Kg[..., 1, 1] -= tip_mass_nd * w * w
        if rigid:
            Kg[..., 0, :] = 0.0
            Kg[..., :, 0] = 0.0
            Kg[..., 0, 0] = 1.0
        else:
            Kg[..., 0, 0] += clamp_nd
        return _member_j0(np.ones_like(w), w) + _negatives(Kg)
    lc, w_b, tip, l1, l2, K1, K2 = _members(contact_nd, w)
    # DOFs: theta_0, theta_c, v_tip, theta_tip.
    Kg = np.zeros((*lc.shape, 4, 4))
    Kg[..., 0, 0] = K1[..., 1, 1] + (0.0 if rigid else clamp_nd)
    Kg[..., 0, 1] = K1[..., 1, 3]
    Kg[..., 1, 0] = K1[..., 3, 1]
    Kg[..., 1, 1] = K1[..., 3, 3] + np.where(tip, 0.0, K2[..., 1, 1])
    beyond = ~tip[..., None]
    Kg[..., 1, 2:] = np.where(beyond, K2[..., 1, 2:], 0.0)
    Kg[..., 2:, 1] = np.where(beyond, K2[..., 2:, 1], 0.0)
    Kg[..., 2:, 2:] = np.where(beyond[..., None], K2[..., 2:, 2:], np.eye(2))
    Kg[..., 2, 2] -= np.where(tip, 0.0, tip_mass_nd * w_b * w_b)
    if rigid:
        Kg[..., 0, :] = 0.0
        Kg[..., :, 0] = 0.0
        Kg[..., 0, 0] = 1.0
    j0 = _member_j0(l1, w_b) + np.where(tip, 0, _member_j0(l2, w_b))
    out: NDArray[np.int64] = j0 + _negatives(Kg)
    return out


def _negatives(K: FloatArray) -> NDArray[np.int64]:
    """Number of negative eigenvalues of each symmetric matrix in the stack."""
    Ks = 0.5 * (K + np.swapaxes(K, -1, -2))
    out: NDArray[np.int64] = np.sum(np.linalg.eigvalsh(Ks) < 0.0, axis=-1)
    return out


def exact_frequencies(
    contact_nd: ArrayLike | None = None,
    *,
    modes: int = 3,
    tip_mass_nd: float = 0.0,
    clamp_stiffness_nd: float = math.inf,
) -> FloatArray:
    """First ``modes`` exact natural frequencies ``w`` (nondimensional).

    Parameters
    ----------
    contact_nd : array_like or None
        Pin position(s) ``lambda_c`` in (0, 1], any shape; None for the free cantilever.
    modes : int
        Number of frequencies, >= 1.
    tip_mass_nd : float
        A point mass at the tip, in units of the rod's mass (0: none).
    clamp_stiffness_nd : float
        The clamp's rotational stiffness ``k L / EI`` (``inf``: rigid).

    Returns
    -------
    ndarray, shape (*contact_nd.shape, modes)
    """
    if modes < 1:
        raise UserError(f"{modes=} must be >= 1")
    _check_rod(tip_mass_nd, clamp_stiffness_nd)
    rod = {"tip_mass_nd": tip_mass_nd, "clamp_stiffness_nd": clamp_stiffness_nd}
    if contact_nd is None:
        lc = None
        shape: tuple[int, ...] = ()
    else:
        lc_arr = np.asarray(contact_nd, dtype=float)
        if np.any(~np.isfinite(lc_arr)) or np.any(lc_arr <= 0) or np.any(lc_arr > 1):
            raise UserError(f"contact_nd={contact_nd!r} must lie in (0, 1]")
        lc = lc_arr
        shape = lc_arr.shape
    out = np.empty((*shape, modes))
    for k in range(modes):
        hi = np.full(shape, 10.0)
        while True:  # grow the bracket until it holds k + 1 frequencies
            short = count_below(hi, lc, **rod) < k + 1
            if not np.any(short):
                break
            hi = np.where(short, 2.0 * hi, hi)
        lo = np.zeros(shape)
        while np.any(hi - lo > _BISECT_RTOL * hi):
            mid = 0.5 * (lo + hi)
            above = count_below(mid, lc, **rod) >= k + 1
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        out[..., k] = 0.5 * (lo + hi)
    return out


@lru_cache(maxsize=16)
def _w1_table_cached(step: float, n_points: int) -> tuple[float, ...]:
    lc = np.arange(1, n_points + 1) * step
    return tuple(exact_frequencies(lc, modes=1)[:, 0].tolist())


def exact_w1_table(step: float = 0.01) -> tuple[FloatArray, FloatArray]:
    """Exact ``w1`` on the contact grid ``lc = step, 2 step, ..., 1`` (cached).

    Returns
    -------
    contact_nd, w1 : ndarray, shape (round(1/step),)
    """
    n_points = round(1.0 / step)
    if n_points < 1 or abs(n_points * step - 1.0) > 1e-9:
        raise UserError(f"{step=} must divide 1 into a whole number of steps")
    lc: FloatArray = np.arange(1, n_points + 1, dtype=np.float64) / n_points
    w1: FloatArray = np.asarray(_w1_table_cached(1.0 / n_points, n_points), dtype=np.float64)
    return lc, w1
