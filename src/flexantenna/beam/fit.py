"""Fit of the lumped-mass layout to the exact first contact frequency (paper Sec. 4, eq. 66).

``MSE = mean over lc = 0.01, ..., 1.00 of (w1_exact(lc) - w1_model(lc))^2``, where
``w1_model`` is the lowest frequency of the rigid contact model (between masses, or at a
mass).  Two methods:

* ``grid``: the paper's exhaustive search over its stated ranges at step 0.01 (n <= 3).  Every
  grid point is decided exactly: the sum of squared errors over a subset of contact points
  is a lower bound of the full sum, so a candidate whose partial sum already exceeds the
  best full sum found is discarded without changing the result (branch and bound).  The
  lowest frequency comes from the characteristic polynomial of ``D' M``, whose coefficients
  are sums of principal minors of ``D'`` times mass monomials, solved by Newton from the
  trace (monotone for a real-rooted polynomial).
* ``optimize`` (default): seeded random multi-start Nelder-Mead on a smooth
  parametrisation (softmax masses and position gaps), so the constraints of eq. (65)
  (sum of masses 1, last mass at the tip, positions increasing) always hold.  The starts
  run on every 4th contact point; the two best are polished on the full grid.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray
from tqdm import tqdm

from ..errors import UserError
from ..params.robot import LumpedLayout
from .exact import exact_w1_table
from .flexibility import influence, influence_matrix

__all__ = [
    "FINE_GRID_STEP",
    "MAX_MASSES",
    "PAPER_GRID_STEP",
    "FitMethod",
    "FitResult",
    "fit_layout",
    "grid_candidate_count",
    "grid_search",
    "model_frequencies",
    "model_w1",
    "score_layout",
]

MAX_MASSES = 12
"""The fit takes at most 12 masses: its cost grows with n^2 starts of an n-dimensional
search (40 masses ran for hours), and beyond 5 the fit gains nothing (test_fit, make bench)."""

FloatArray = NDArray[np.float64]
FitMethod = Literal["optimize", "grid"]

PAPER_GRID_STEP = 0.01
"""Contact grid of eq. (66): lc = 0.01, ..., 1.00 (Np = 100)."""
FINE_GRID_STEP = 0.001
"""A finer contact grid, to check that a fit does not exploit the 0.01 sampling."""

_GRID_UNITS = 100  # the grid's step is 1/100
_NEWTON_RTOL = 1e-13
_PRUNE_STRIDE = 10  # stage 1 of the grid uses every 10th contact point


@dataclass(frozen=True)
class FitResult:
    """Outcome of a fit.

    Attributes
    ----------
    layout : LumpedLayout
        The fitted masses and positions.
    mse : float
        Eq. (66) on the paper's contact grid (step 0.01).
    mse_fine : float
        The same criterion on a contact grid of step 0.001.
    method : {"optimize", "grid"}
        How it was found.
    evaluations : int
        Number of layouts scored (grid: candidates on the grid).
    wall_time_s : float
        Wall time of the search (s).
    """

    layout: LumpedLayout
    mse: float
    mse_fine: float
    method: FitMethod
    evaluations: int
    wall_time_s: float


def _constrained_flexibility(positions: FloatArray, contact: FloatArray) -> FloatArray:
    """``D' = D - d_c d_c^T / delta_cc``; positions (..., n), contacts (C,) -> (..., C, n, n)."""
    D = influence_matrix(positions)[..., None, :, :]
    d = influence(positions[..., None, :], contact[:, None])  # (..., C, n)
    dcc = contact**3 / 3.0
    out: FloatArray = D - d[..., :, None] * d[..., None, :] / dcc[:, None, None]
    return out


def model_frequencies(masses: ArrayLike, positions: ArrayLike, contact_nd: ArrayLike) -> FloatArray:
    """All rigid-contact frequencies of one or many layouts at many contact points.

    Parameters
    ----------
    masses, positions : array_like, shape (..., n)
        Layout(s) (nondimensional).
    contact_nd : array_like, shape (C,)
        Contact points ``lambda_c`` in (0, 1].

    Returns
    -------
    ndarray, shape (..., C, n)
        Frequencies ``w``, ascending.  Contact at a mass needs no special case: ``D'`` then
        has a zero row and column for that mass, and the lost mode shows as ``inf`` (the
        paper's "frequency tends to infinity", App. B).
    """
    mu = np.asarray(masses, dtype=float)
    lam = np.asarray(positions, dtype=float)
    lc = np.atleast_1d(np.asarray(contact_nd, dtype=float))
    Dp = _constrained_flexibility(lam, lc)
    s = np.sqrt(mu)[..., None, :]
    sym = s[..., :, None] * Dp * s[..., None, :]
    nu = np.linalg.eigvalsh(sym)[..., ::-1]  # 1/w^2, descending
    # Eigenvalues at round-off level belong to a mass that rests on the object.
    tiny = 1e-12 * nu[..., :1]
    with np.errstate(divide="ignore"):
        out: FloatArray = 1.0 / np.sqrt(np.where(nu > tiny, nu, 0.0))
    return out


def model_w1(masses: ArrayLike, positions: ArrayLike, contact_nd: ArrayLike) -> FloatArray:
    """Lowest rigid-contact frequency, shape (..., C); see :func:`model_frequencies`.

    ``inf`` where no vibration DOF is left (one mass, contact at it).

    Parameters
    ----------
    masses, positions : array_like, shape (..., n)
        Layouts: nondimensional masses and positions.
    contact_nd : array_like, shape (C,)
        Contact points.
    """
    return model_frequencies(masses, positions, contact_nd)[..., 0]


def _mse(w1_model: FloatArray, w1_exact: FloatArray) -> FloatArray:
    out: FloatArray = np.mean((w1_exact - w1_model) ** 2, axis=-1)
    return out


def score_layout(layout: LumpedLayout, *, step: float = PAPER_GRID_STEP) -> float:
    """Eq. (66) for ``layout`` on the contact grid ``step, 2 step, ..., 1``.

    Parameters
    ----------
    layout : LumpedLayout
        The model.
    step : float
        Spacing of the contact grid (the paper's 0.01).
    """
    lc, w1 = exact_w1_table(step)
    return float(_mse(model_w1(layout.masses, layout.positions, lc), w1))


# --------------------------------------------------------------------------------- grid
def _grid_masses(n: int) -> FloatArray:
    """Mass grid of the paper (Sec. 4, App. B), integers in units of 0.01; shape (Q, n)."""
    u = _GRID_UNITS
    if n == 1:
        rows = [[u]]
    elif n == 2:  # mu_1 in (0, 1)
        rows = [[a, u - a] for a in range(1, u)]
    elif n == 3:  # mu_1 in (0, 0.99), mu_2 in (0, mu_1), mu_3 = 1 - mu_1 - mu_2 > 0
        rows = [[a, b, u - a - b] for a in range(1, u - 1) for b in range(1, a) if a + b < u]
    else:
        raise UserError(f"grid search is defined for n <= 3 masses, got n={n}")
    return np.asarray(rows, dtype=float) / u


def _grid_positions(n: int) -> FloatArray:
    """Position grid: lambda_n = 1 and 0 < lambda_1 < ... < lambda_{n-1} < 1 at step 0.01."""
    u = _GRID_UNITS
    if n > 3:
        raise UserError(f"grid search is defined for n <= 3 masses, got n={n}")
    combos = itertools.combinations(range(1, u), n - 1)
    rows = [[*c, u] for c in combos]
    return np.asarray(rows, dtype=float) / u


def grid_candidate_count(n: int) -> int:
    """Number of layouts the ``grid`` method scores for ``n`` masses."""
    return int(_grid_masses(n).shape[0] * _grid_positions(n).shape[0])


def _subsets(n: int) -> list[list[tuple[int, ...]]]:
    return [list(itertools.combinations(range(n), k)) for k in range(1, n + 1)]


def _grid_sse(
    positions: FloatArray, monomials: list[FloatArray], lc: FloatArray, w1: FloatArray
) -> FloatArray:
    """Sum of squared errors for every (position row, mass row) pair; shape (P, Q).

    ``monomials[k-1]`` has shape (subsets of size k, Q): the products of the masses.
    """
    n = positions.shape[-1]
    Dp = _constrained_flexibility(positions, lc)  # (P, C, n, n)
    coeffs = []
    for k, subs in enumerate(_subsets(n), start=1):
        idx = np.asarray(subs)
        sub = Dp[..., idx[:, :, None], idx[:, None, :]]  # (P, C, S_k, k, k)
        minors = np.linalg.det(sub) if k > 1 else sub[..., 0, 0]
        coeffs.append(minors @ monomials[k - 1])  # (P, C, Q): E_k
    # Largest root of nu^n - E1 nu^(n-1) + E2 nu^(n-2) - ... by Newton from the trace E1.
    nu = coeffs[0].copy()
    signs = [(-1.0) ** k for k in range(1, n + 1)]
    for _ in range(100):
        p = np.ones_like(nu)
        dp = np.zeros_like(nu)
        for sgn, e in zip(signs, coeffs, strict=True):
            dp = dp * nu + p
            p = p * nu + sgn * e
        step = np.divide(p, dp, out=np.zeros_like(p), where=dp != 0)
        nu -= step
        if np.all(np.abs(step) <= _NEWTON_RTOL * np.abs(nu)):
            break
    err = (w1[None, :, None] - 1.0 / np.sqrt(nu)) ** 2
    out: FloatArray = err.sum(axis=1)
    return out


def grid_search(
    masses: FloatArray, positions: FloatArray, *, progress: bool = False
) -> tuple[LumpedLayout, int]:
    """Exact minimum of eq. (66) over all pairs of mass rows and position rows.

    Parameters
    ----------
    masses : ndarray, shape (Q, n)
        Candidate masses (rows sum to 1).
    positions : ndarray, shape (P, n)
        Candidate positions (rows increasing, last 1).
    progress : bool
        Show progress bars on stderr.

    Returns
    -------
    layout : LumpedLayout
        The best pair.
    count : int
        ``P Q``, the number of candidates decided.
    """
    n = masses.shape[1]
    monomials = [np.stack([masses[:, list(s)].prod(axis=1) for s in subs]) for subs in _subsets(n)]
    lc_all, w1_all = exact_w1_table(PAPER_GRID_STEP)
    n_c = lc_all.size
    total = masses.shape[0] * positions.shape[0]
    # Stage 1: lower bounds from every 10th contact point, for every candidate.
    sel = np.arange(_PRUNE_STRIDE // 2 - 1, n_c, _PRUNE_STRIDE)
    chunk = max(1, 2_000_000 // (masses.shape[0] * sel.size))
    partial = np.empty((positions.shape[0], masses.shape[0]))
    starts = range(0, positions.shape[0], chunk)
    for i in tqdm(starts, desc=f"grid n={n} bounds", disable=not progress, unit="chunk"):
        partial[i : i + chunk] = _grid_sse(
            positions[i : i + chunk], monomials, lc_all[sel], w1_all[sel]
        )
    # Stage 2: exact sums for the most promising candidates give an upper bound ...
    flat = partial.ravel()
    n_top = min(256, flat.size)
    top = np.argpartition(flat, n_top - 1)[:n_top]

    def full_sse(flat_idx: NDArray[np.intp]) -> FloatArray:
        pi, qi = np.divmod(flat_idx, masses.shape[0])
        out = np.empty(flat_idx.size)
        for j, (p, q) in enumerate(zip(pi, qi, strict=True)):
            mono = [m[:, q : q + 1] for m in monomials]
            out[j] = _grid_sse(positions[p : p + 1], mono, lc_all, w1_all)[0, 0]
        return out

    top_sse = full_sse(top)
    best_sse = float(top_sse.min())
    best_idx = int(top[np.argmin(top_sse)])
    # ... and every candidate whose lower bound is below it is scored exactly.
    survivors = np.setdiff1d(np.flatnonzero(flat < best_sse), top)
    by_position = np.divmod(survivors, masses.shape[0])
    order = np.unique(by_position[0])
    for p in tqdm(order, desc=f"grid n={n} exact", disable=not progress, unit="pos"):
        qs = by_position[1][by_position[0] == p]
        mono = [m[:, qs] for m in monomials]
        sse = _grid_sse(positions[p : p + 1], mono, lc_all, w1_all)[0]
        j = int(np.argmin(sse))
        if sse[j] < best_sse:
            best_sse = float(sse[j])
            best_idx = int(p * masses.shape[0] + qs[j])
    p, q = divmod(best_idx, masses.shape[0])
    layout = LumpedLayout(tuple(masses[q].tolist()), tuple(positions[p].tolist()))
    return layout, total


# ----------------------------------------------------------------------------- optimize
def _decode(x: FloatArray, n: int) -> tuple[FloatArray, FloatArray]:
    """Unconstrained parameters (2 n - 2,) -> masses (sum 1) and positions (last 1)."""
    zm = np.concatenate([x[: n - 1], [0.0]])
    zg = np.concatenate([x[n - 1 :], [0.0]])
    mu = np.exp(zm - zm.max())
    gaps = np.exp(zg - zg.max())
    mu /= mu.sum()
    lam = np.cumsum(gaps / gaps.sum())
    lam[-1] = 1.0
    return mu, lam


def _encode(mu: FloatArray, lam: FloatArray) -> FloatArray:
    gaps = np.diff(np.concatenate([[0.0], lam]))
    return np.concatenate([np.log(mu[:-1] / mu[-1]), np.log(gaps[:-1] / gaps[-1])])


def _nelder_mead(
    objective: Callable[[FloatArray], float], x0: FloatArray, n: int
) -> scipy.optimize.OptimizeResult:
    return scipy.optimize.minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"xatol": 1e-7, "fatol": 1e-12, "maxfev": 800 * n, "adaptive": n > 2},
    )


def _optimize(n: int, *, seed: int, progress: bool) -> tuple[LumpedLayout, int]:
    """Seeded multi-start Nelder-Mead: starts on every 4th contact point, polish on all."""
    lc, w1 = exact_w1_table(PAPER_GRID_STEP)
    if n == 1:
        return LumpedLayout((1.0,), (1.0,)), 1
    rng = np.random.default_rng(seed)
    n_samples = 200 * n
    mu0 = rng.dirichlet(np.ones(n), size=n_samples)
    gaps0 = rng.dirichlet(np.ones(n), size=n_samples)
    lam0 = np.cumsum(gaps0, axis=1)
    lam0[:, -1] = 1.0
    coarse = slice(1, None, 4)
    mse0 = _mse(model_w1(mu0, lam0, lc[coarse]), w1[coarse])
    evaluations = n_samples

    def objective_on(sel: slice) -> Callable[[FloatArray], float]:
        def objective(x: FloatArray) -> float:
            mu, lam = _decode(x, n)
            return float(_mse(model_w1(mu, lam, lc[sel]), w1[sel]))

        return objective

    coarse_objective = objective_on(coarse)
    full_objective = objective_on(slice(None))
    candidates = []
    for i in tqdm(np.argsort(mse0)[: 2 + 2 * n], desc=f"fit n={n}", disable=not progress):
        res = _nelder_mead(coarse_objective, _encode(mu0[i], lam0[i]), n)
        evaluations += int(res.nfev)
        candidates.append(res.x)
    candidates.sort(key=full_objective)
    best_x, best_f = candidates[0], full_objective(candidates[0])
    for x0 in candidates[:2]:
        res = _nelder_mead(full_objective, x0, n)
        evaluations += int(res.nfev)
        if res.fun < best_f:
            best_x, best_f = res.x, float(res.fun)
    mu, lam = _decode(best_x, n)
    return LumpedLayout(tuple(mu.tolist()), tuple(lam.tolist())), evaluations


def fit_layout(
    n: int, *, method: FitMethod = "optimize", seed: int = 0, progress: bool = False
) -> FitResult:
    """Fit ``n`` masses and positions to the exact ``w1(lc)`` (eq. 66).

    Parameters
    ----------
    n : int
        Number of masses, >= 1 (``grid``: 1 to 3).
    method : {"optimize", "grid"}
        Search method (see module docstring).
    seed : int
        Seed of the optimiser's random starts.
    progress : bool
        Show a progress bar on stderr.
    """
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= MAX_MASSES:
        raise UserError(f"number of masses {n=} must be an integer in [1, {MAX_MASSES}]")
    t0 = time.perf_counter()
    if method == "grid":
        layout, evaluations = grid_search(_grid_masses(n), _grid_positions(n), progress=progress)
    elif method == "optimize":
        layout, evaluations = _optimize(n, seed=seed, progress=progress)
    else:
        raise UserError(f"{method=} must be 'optimize' or 'grid'")
    wall = time.perf_counter() - t0
    return FitResult(
        layout=layout,
        mse=score_layout(layout),
        mse_fine=score_layout(layout, step=FINE_GRID_STEP),
        method=method,
        evaluations=evaluations,
        wall_time_s=wall,
    )
