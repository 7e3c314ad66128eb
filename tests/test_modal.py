"""Damped modes fitted by variable projection, against synthetic rings at the Cramer-Rao
bound, and the bound against its closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexantenna.control.modal import damped_mode_crb, fit_damped_modes, mode_basis

TS = 1e-3


def _ring(
    n: int, modes: list[tuple[float, float, float, float]], offset: float = 0.0
) -> np.ndarray:
    """sum of A exp(-s t) cos(w t + phi) for (A, w, s, phi), plus ``offset``."""
    t = np.arange(n) * TS
    y = np.full(n, offset)
    for a, w, s, phi in modes:
        y += a * np.exp(-s * t) * np.cos(w * t + phi)
    return y


@pytest.mark.parametrize("n", [200, 800])
def test_crb_of_an_undamped_ring_is_the_closed_form(n: int) -> None:
    """Without decay, the bound on the frequency of A cos(w t + phi) + c with unknown A,
    phi and c is 24 sigma^2 / (A^2 Ts^2 N (N^2 - 1)) (Rife and Boorstyn 1974, for a real
    sinusoid)."""
    a, sigma = 2e-3, 5e-4
    closed = math.sqrt(24.0) * sigma / (a * TS * math.sqrt(n * (n * n - 1)))
    bound = damped_mode_crb(a, 2 * math.pi * 37.0, 0.0, sigma, n, TS)
    assert bound == pytest.approx(closed, rel=0.02)


def test_decay_raises_the_bound() -> None:
    a, w, sigma, n = 2e-3, 2 * math.pi * 60.0, 5e-4, 700
    slow = damped_mode_crb(a, w, 1.0, sigma, n, TS)
    fast = damped_mode_crb(a, w, 15.0, sigma, n, TS)
    assert fast > 2 * slow


@pytest.mark.parametrize(
    ("w_rad_s", "decay_1_s", "n"),
    [(2 * math.pi * 18.5, 2.3, 400), (2 * math.pi * 64.7, 8.1, 250)],  # lc 0.3 and 0.78
)
def test_fitted_frequency_reaches_the_bound_on_synthetic_rings(
    w_rad_s: float, decay_1_s: float, n: int
) -> None:
    """Monte Carlo: the spread of the fitted frequency is the Cramer-Rao bound (within the
    spread of a 200-sample estimate of a standard deviation), and so is the standard
    deviation the fit reports."""
    rng = np.random.default_rng(7)
    a, sigma = 3e-3, 5e-4
    clean = _ring(n, [(a, w_rad_s, decay_1_s, 0.4)], offset=0.012)
    bound = damped_mode_crb(a, w_rad_s, decay_1_s, sigma, n, TS)
    t = np.arange(n) / n
    g = np.column_stack([np.ones(n), t])
    fits, reported = [], []
    for _ in range(200):
        y = clean + rng.normal(0.0, sigma, n)
        fit = fit_damped_modes(y, TS, [w_rad_s * 1.01], regressors=g)
        fits.append(fit.frequencies_rad_s[0])
        reported.append(fit.frequency_std_rad_s[0])
    spread = float(np.std(fits))
    # A ramp in the model (which the bound does not have) costs a little information.
    assert bound <= spread * 1.25 and spread <= 1.35 * bound
    assert float(np.median(reported)) == pytest.approx(bound, rel=0.25)
    assert abs(float(np.mean(fits)) - w_rad_s) < 3 * spread / math.sqrt(len(fits)) + 1e-3


def test_two_modes_shared_by_two_channels_are_found() -> None:
    """Torque and force ring at the same two frequencies with their own amplitudes and
    phases; a joint fit finds both frequencies and each channel's amplitudes."""
    rng = np.random.default_rng(2)
    n = 500
    w1, w2 = 2 * math.pi * 40.0, 2 * math.pi * 113.0
    torque = _ring(n, [(4e-3, w1, 3.0, 0.2), (1.5e-3, w2, 9.0, 1.1)], offset=0.02)
    force = _ring(n, [(0.02, w1, 3.0, 2.0), (0.05, w2, 9.0, -0.5)], offset=0.1)
    y = np.vstack([torque + rng.normal(0, 5e-4, n), force + rng.normal(0, 0.015, n)])
    fit = fit_damped_modes(
        y, TS, [w1 * 0.99, w2 * 1.01], weights=[1 / 5e-4, 1 / 0.015], initial_damping_ratio=0.03
    )
    assert fit.frequencies_rad_s == pytest.approx([w1, w2], rel=2e-3)
    assert fit.decays_1_s == pytest.approx([3.0, 9.0], abs=2.0)
    assert fit.amplitudes[0] == pytest.approx([4e-3, 1.5e-3], rel=0.15)
    assert fit.amplitudes[1] == pytest.approx([0.02, 0.05], rel=0.25)
    assert fit.residual_std == pytest.approx([5e-4, 0.015], rel=0.1)


def test_bounds_keep_a_mode_in_its_band() -> None:
    """A weak ring under a strong one: bounded to its band, the weak mode's search does
    not wander onto the strong one."""
    rng = np.random.default_rng(4)
    n = 400
    y = _ring(n, [(5e-3, 300.0, 2.0, 0.0), (5e-4, 900.0, 5.0, 0.3)]) + rng.normal(0, 2e-4, n)
    fit = fit_damped_modes(y, TS, [305.0, 880.0], bounds_rad_s=[(250.0, 350.0), (800.0, 1000.0)])
    assert 800.0 <= fit.frequencies_rad_s[1] <= 1000.0
    assert fit.frequencies_rad_s[1] == pytest.approx(900.0, rel=0.01)


def test_basis_columns_are_the_damped_cosine_and_sine() -> None:
    t = np.arange(5) * TS
    b = mode_basis(t, np.array([100.0]), np.array([3.0]))
    assert b[:, 0] == pytest.approx(np.exp(-3.0 * t) * np.cos(100.0 * t))
    assert b[:, 1] == pytest.approx(np.exp(-3.0 * t) * np.sin(100.0 * t))


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="weights"):
        fit_damped_modes(np.zeros((2, 100)), TS, [100.0], weights=[1.0])
    with pytest.raises(ValueError, match="cannot fit"):
        fit_damped_modes(np.zeros(6), TS, [100.0])
    with pytest.raises(ValueError, match="regressors"):
        fit_damped_modes(np.zeros(100), TS, [100.0], regressors=np.ones((50, 1)))


# ------------------------------------------------ the contact estimate's own uncertainty
@pytest.fixture(scope="module", params=["prototype", "long_steel"])
def tables(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    """Design tables at two beams (the surface-angle grid coarse: unused here)."""
    from conftest import BEAMS

    from flexantenna.design.tables import DesignTables
    from flexantenna.params import SystemParams

    params = SystemParams(beam=BEAMS[request.param])
    return DesignTables.compute(params, theta_step_deg=90.0)


def _window(tables, lc_nd: float, noise: float, seed: int):  # type: ignore[no-untyped-def]
    """A hold window pinned at ``lc_nd``: the exact w1 ringing and decaying on a static
    load, force = torque / lever arm, white noise on both."""
    rng = np.random.default_rng(seed)
    L = tables.params.beam.length_m
    w = float(np.interp(lc_nd, tables.contact_nd, tables.w1_exact_rad_s))
    n = 700
    t = np.arange(n) * TS
    torque = 0.01 + 0.004 * np.exp(-0.02 * w * t) * np.cos(w * t + 0.3)
    force = 0.01 / (lc_nd * L) + 0.0 * t
    return torque + rng.normal(0, noise, n), force + rng.normal(0, 30 * noise, n)


def test_ring_frequency_std_is_the_bound_of_the_fitted_ring() -> None:
    from flexantenna.control.estimator import FREQUENCY_FLOOR, ring_frequency_std_rad_s

    rng = np.random.default_rng(5)
    n, w, s, a, sigma = 700, 2 * math.pi * 30.0, 3.0, 4e-3, 5e-4
    y = 0.01 + _ring(n, [(a, w, s, 0.7)]) + rng.normal(0, sigma, n)
    got = ring_frequency_std_rad_s(y, TS, w)
    bound = damped_mode_crb(a, w, s, sigma, n, TS)
    assert got == pytest.approx(math.hypot(bound, FREQUENCY_FLOOR * w), rel=0.2)
    assert got >= FREQUENCY_FLOOR * w


def test_uncertainty_covers_the_truth_and_grows_at_the_peak_of_w1(tables) -> None:  # type: ignore[no-untyped-def]
    """The uncertainty holds the true point about two times in three or more everywhere
    (24 noise seeds per point):
    at lc 0.4 (on the long steel rod, under two periods of its 2.7 Hz ring in the window:
    the FFT peak's bias widens it), at lc 0.6 (a fraction of a millimetre per metre of
    rod) and at the peak of w1(lc), where dw1/dlc vanishes and it is several times
    wider."""
    from flexantenna.control.estimator import estimate_contact

    L = tables.params.beam.length_m
    peak_nd = float(tables.contact_nd[int(np.argmax(tables.w1_exact_rad_s))])
    widths = {}
    for lc_nd in (0.4, 0.6, peak_nd):
        ests = [estimate_contact(tables, *_window(tables, lc_nd, 5e-4, s), TS) for s in range(24)]
        covered = [abs(e.contact_m - lc_nd * L) <= e.uncertainty_m for e in ests]
        # One standard deviation of the frequency: two in three expected (more where the
        # floor dominates); fewer than half would be an uncertainty that lies.
        assert sum(covered) >= 12
        widths[lc_nd] = float(np.median([e.uncertainty_m for e in ests]))
    assert widths[0.6] < 0.01 * L
    assert widths[peak_nd] > 3 * widths[0.6]


def test_a_static_estimate_carries_the_static_ratios_error() -> None:
    from flexantenna.control.estimator import (
        STATIC_RELATIVE_ERROR,
        ContactEstimate,
        choose_estimate,
    )

    est = ContactEstimate(0.1, 20.0, (0.1,), 0.3, uncertainty_m=1e-4)
    chosen, source = choose_estimate(est, 0.475, 0.2)
    assert source == "static (frequency inconsistent)"
    assert chosen.uncertainty_m == pytest.approx(STATIC_RELATIVE_ERROR * 0.3)
