"""Eq. (66) and the two fitting methods."""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest

from flexantenna.beam.exact import exact_w1_table
from flexantenna.beam.fit import (
    FINE_GRID_STEP,
    _grid_masses,
    _grid_positions,
    _grid_sse,
    _subsets,
    fit_layout,
    grid_candidate_count,
    grid_search,
    model_frequencies,
    model_w1,
    score_layout,
)
from flexantenna.beam.lumped import LumpedBeam
from flexantenna.params import LumpedLayout

ATOL_PAPER_MSE = 5e-5  # acceptance: 0.00802 within 0.00005
RTOL_KERNELS = 1e-9  # eigvalsh vs characteristic polynomial + Newton
RTOL_GRID_MINIMUM = 1e-9
"""The grid's minimum MSE (its kernel: characteristic polynomials and Newton) against the
least of every candidate's by the explicit models (eigenvalues): the same sums of ~100
squared frequency errors, by two routes each within RTOL_KERNELS of the other."""


_fitted = functools.cache(fit_layout)
"""The fits several tests compare (each n fitted once per process; the module's tests
that use it share an xdist group, so once per run too)."""
FITS = pytest.mark.xdist_group("test_fit.fits")


def test_paper_model_scores_0_00802() -> None:
    assert score_layout(LumpedLayout()) == pytest.approx(0.00802, abs=ATOL_PAPER_MSE)


def test_vectorised_w1_equals_the_explicit_models_on_every_grid_point() -> None:
    """Including lc = 0.26, 0.70 and 1.00, where the contact is at a mass."""
    layout = LumpedLayout()
    beam = LumpedBeam(layout)
    lc, _ = exact_w1_table(0.01)
    fast = model_frequencies(layout.masses, layout.positions, lc)
    for i, x in enumerate(lc):
        model = beam.contact(float(x))
        w = model.frequencies_nd
        assert np.allclose(fast[i, : model.order], w, rtol=1e-9)
        assert np.all(np.isinf(fast[i, model.order :]))  # the mode lost at a mass
    assert np.sum(np.isinf(fast[:, -1])) == 3


def test_one_mass_has_no_mode_at_the_tip() -> None:
    w = model_w1((1.0,), (1.0,), [0.5, 0.99, 1.0])
    assert np.isfinite(w[:2]).all() and math.isinf(w[2])
    assert w[1] > w[0]  # tends to infinity towards the tip (App. B)
    result = fit_layout(1)
    assert result.layout == LumpedLayout((1.0,), (1.0,)) and math.isinf(result.mse)


def test_grid_kernel_matches_eigvalsh() -> None:
    rng = np.random.default_rng(11)
    masses = _grid_masses(3)[rng.choice(2401, 30, replace=False)]
    positions = _grid_positions(3)[rng.choice(4851, 12, replace=False)]
    lc, w1 = exact_w1_table(0.01)
    monomials = [np.stack([masses[:, list(s)].prod(axis=1) for s in subs]) for subs in _subsets(3)]
    sse = _grid_sse(positions, monomials, lc, w1)
    for p, q in itertools.product(range(12), range(30)):
        ref = np.sum((model_w1(masses[q], positions[p], lc) - w1) ** 2)
        assert sse[p, q] == pytest.approx(ref, rel=RTOL_KERNELS)


def test_branch_and_bound_equals_brute_force() -> None:
    """On a sub-grid, the pruned search returns the brute-force minimum."""
    rng = np.random.default_rng(5)
    masses = _grid_masses(3)[rng.choice(2401, 150, replace=False)]
    positions = _grid_positions(3)[rng.choice(4851, 60, replace=False)]
    best, count = grid_search(masses, positions)
    assert count == 150 * 60
    lc, w1 = exact_w1_table(0.01)
    mse = np.array([[np.mean((model_w1(m, p, lc) - w1) ** 2) for m in masses] for p in positions])
    p, q = np.unravel_index(np.argmin(mse), mse.shape)
    assert best == LumpedLayout(tuple(masses[q]), tuple(positions[p]))


def test_grid_ranges_are_the_papers() -> None:
    m3, p3 = _grid_masses(3), _grid_positions(3)
    assert np.all(m3[:, 1] < m3[:, 0]) and np.all(m3 > 0) and np.allclose(m3.sum(1), 1)
    assert np.all(np.diff(p3, axis=1) > 0) and np.all(p3[:, -1] == 1.0)
    assert any(np.allclose(r, (0.49, 0.41, 0.10)) for r in m3)  # the paper's model is in it
    assert grid_candidate_count(2) == 99 * 99
    with pytest.raises(ValueError, match="n <= 3"):
        fit_layout(4, method="grid")


@FITS
def test_optimizer_beats_grid_for_two_masses() -> None:
    """The grid's answer is what defines it, the least MSE of all its 99 x 99 layouts
    (computed here by the explicit models), and the optimizer does at least as well."""
    grid = _fitted(2, method="grid")
    opt = _fitted(2)
    assert opt.mse <= grid.mse
    masses, positions = _grid_masses(2), _grid_positions(2)
    lc, w1 = exact_w1_table(0.01)
    every = np.mean((model_w1(masses[None], positions[:, None], lc) - w1) ** 2, axis=-1)
    assert grid.mse == pytest.approx(every.min(), rel=RTOL_GRID_MINIMUM)
    assert grid.layout.masses in {tuple(m) for m in masses}
    assert grid.layout.positions in {tuple(p) for p in positions}


@FITS
def test_three_masses_optimizer_vs_grid_vs_paper() -> None:
    """fit <= grid <= paper on the paper's own criterion, the grid here a ninth of the
    paper's that holds the paper's layout (``make bench`` compares the whole grid, 11.6
    million layouts, with the fit)."""
    paper = LumpedLayout()
    masses, positions = _grid_masses(3), _grid_positions(3)
    masses = masses[_every_third_or(masses, paper.masses)]
    positions = positions[_every_third_or(positions, paper.positions)]
    layout, evaluations = grid_search(masses, positions)
    assert evaluations == len(masses) * len(positions) < grid_candidate_count(3) / 8
    grid_mse = score_layout(layout)
    opt = _fitted(3)
    assert opt.mse <= grid_mse <= score_layout(paper)
    # Not an artefact of the 0.01 contact sampling: on the fine grid the fit still beats
    # the paper's layout.
    assert opt.mse_fine <= score_layout(paper, step=FINE_GRID_STEP)


def _every_third_or(rows: np.ndarray, keep: tuple[float, ...]) -> np.ndarray:
    """The rows of a grid (in units of 0.01) whose every entry is a multiple of 0.03, and
    the row ``keep``."""
    units = np.rint(rows * 100).astype(int)
    return np.all(units % 3 == 0, axis=1) | np.all(np.isclose(rows, keep), axis=1)


@FITS
def test_more_masses_fit_better() -> None:
    """Four masses fit better than three (``make bench`` fits five against four)."""
    lower = _fitted(3)
    result = _fitted(4)
    assert result.mse < lower.mse
    assert result.layout.n == 4 and math.isclose(sum(result.layout.masses), 1.0)


def test_fit_is_reproducible_and_rejects_bad_input() -> None:
    assert fit_layout(2, seed=3).layout == fit_layout(2, seed=3).layout
    with pytest.raises(ValueError, match="n=0"):
        fit_layout(0)
    with pytest.raises(ValueError, match="method='bogus'"):
        fit_layout(2, method="bogus")  # type: ignore[arg-type]
