"""The exact Euler-Bernoulli reference, against PAPER-NOTES, closed forms and FEM."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from flexantenna.beam.exact import (
    CANTILEVER_BETA,
    count_below,
    exact_frequencies,
    exact_w1_table,
    member_dynamic_stiffness,
)
from flexantenna.beam.fem import BeamMesh
from flexantenna.errors import UserError
from flexantenna.params import BeamParams

# PAPER-NOTES section 3 (4 decimals).
PAPER_NOTES_W1 = {
    0.05: 3.7971,
    0.1: 4.1174,
    0.2: 4.9107,
    0.3: 5.9945,
    0.4: 7.5413,
    0.5: 9.8696,
    0.6: 13.5648,
    0.7: 19.1292,
    0.75: 21.5264,
    0.78: 22.0294,
    0.8: 21.9266,
    0.9: 18.8923,
    1.0: 15.4182,
}
ATOL_TABLE = 5e-5  # the table is rounded to 4 decimals
RTOL_ROOT = 1e-10  # bisection to 1e-14, compared with brentq roots
RTOL_FEM = 2e-4  # 60 Hermite elements vs exact, modes 1-3


def _roots(f: object, brackets: list[tuple[float, float]]) -> list[float]:
    return [scipy.optimize.brentq(f, a, b, xtol=1e-15) for a, b in brackets]  # type: ignore[arg-type]


def test_paper_notes_table() -> None:
    lc = np.array(sorted(PAPER_NOTES_W1))
    w1 = exact_frequencies(lc, modes=1)[:, 0]
    assert np.allclose(w1, [PAPER_NOTES_W1[x] for x in lc], atol=ATOL_TABLE, rtol=0)


def test_pinned_at_half_is_pi_squared() -> None:
    assert exact_frequencies(0.5, modes=1)[0] == pytest.approx(math.pi**2, abs=1e-9)


def test_free_cantilever_is_cos_cosh_minus_one() -> None:
    betas = _roots(lambda b: math.cos(b) * math.cosh(b) + 1, [(1.5, 2.5), (4.0, 5.0), (7.5, 8.2)])
    assert np.allclose(betas, CANTILEVER_BETA, rtol=RTOL_ROOT)
    assert np.allclose(exact_frequencies(None), np.square(betas), rtol=RTOL_ROOT)
    assert np.allclose(exact_frequencies(None), [3.5160, 22.0345, 61.697], atol=6e-4)


def test_clamped_pinned_limit_is_tan_equals_tanh() -> None:
    betas = _roots(lambda b: math.tan(b) - math.tanh(b), [(3.5, 4.5), (6.5, 7.5), (9.8, 10.5)])
    assert np.allclose(exact_frequencies(1.0), np.square(betas), rtol=RTOL_ROOT)
    # Continuity as the pin approaches the tip.
    assert np.allclose(exact_frequencies(1.0 - 1e-7), exact_frequencies(1.0), rtol=1e-5)


def test_pin_near_the_clamp_tends_to_the_cantilever() -> None:
    for lc, tol in [(1e-2, 3e-2), (1e-3, 3e-3), (1e-4, 3e-4)]:
        rel = exact_frequencies(lc) / exact_frequencies(None) - 1
        assert np.all(rel > 0) and np.all(rel < tol)


@pytest.mark.parametrize("lc", [0.013, 0.26, 0.5, 0.77, 0.999])
def test_exact_matches_converged_fem_at_several_beams(beam: BeamParams, lc: float) -> None:
    """Independent route: a dimensional FEM of each beam, converted with its Scales."""
    mesh = BeamMesh.build(beam, 60, extra_nodes_m=[lc * beam.length_m])
    w_fem = beam.scales.to_nd(mesh.frequencies_rad_s(pinned_at_m=lc * beam.length_m), "frequency")
    assert np.allclose(exact_frequencies(lc), w_fem, rtol=RTOL_FEM)


def test_count_is_exact_against_fem() -> None:
    """The Wittrick-Williams count equals the number of FEM eigenvalues below w."""
    beam = BeamParams()
    rng = np.random.default_rng(7)
    for lc in [0.1, 0.37, 0.78, 1.0]:
        mesh = BeamMesh.build(beam, 80, extra_nodes_m=[lc * beam.length_m])
        w_fem = beam.scales.to_nd(
            mesh.frequencies_rad_s(pinned_at_m=lc * beam.length_m, modes=6), "frequency"
        )
        for w in rng.uniform(1.0, 0.98 * w_fem[-1], size=25):
            if np.min(np.abs(w_fem - w)) < 1e-3 * w:
                continue  # too close to a root for the converged FEM to decide
            assert int(count_below(w, lc)) == int(np.sum(w_fem < w))


def test_close_roots_are_not_skipped() -> None:
    """Near lc = 0.78 and 0.8 the 2nd and 3rd modes move; modes stay strictly ordered."""
    lc = np.linspace(0.005, 1.0, 400)
    w = exact_frequencies(lc, modes=3)
    assert np.all(np.diff(w, axis=1) > 0)
    for k in range(3):
        assert np.all(count_below(w[:, k] * (1 - 1e-9), lc) == k)
        assert np.all(count_below(w[:, k] * (1 + 1e-9), lc) == k + 1)


def test_member_stiffness_static_limit_and_symmetry() -> None:
    for length in [0.01, 0.3, 1.0]:
        K = member_dynamic_stiffness(length, 1e-10)
        h = length
        K_static = (
            np.array(
                [
                    [12, 6 * h, -12, 6 * h],
                    [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                    [-12, -6 * h, 12, -6 * h],
                    [6 * h, 2 * h * h, -6 * h, 4 * h * h],
                ]
            )
            / h**3
        )
        assert np.allclose(K, K_static, rtol=1e-6)
        Kd = member_dynamic_stiffness(length, 300.0)
        assert np.allclose(Kd, Kd.T, rtol=1e-9, atol=1e-9 * np.abs(Kd).max())


def test_w1_table_and_bad_input() -> None:
    lc, w1 = exact_w1_table(0.01)
    assert lc.size == 100 and lc[0] == pytest.approx(0.01) and lc[-1] == 1.0
    assert w1[49] == pytest.approx(math.pi**2, abs=1e-9)
    with pytest.raises(ValueError, match=r"step=0\.3"):
        exact_w1_table(0.3)
    with pytest.raises(ValueError, match="must lie in"):
        exact_frequencies([0.5, 1.2])
    with pytest.raises(ValueError, match="modes=0"):
        exact_frequencies(0.5, modes=0)


def test_closed_form_and_transfer_stiffness_agree() -> None:
    from flexantenna.beam.exact import _stiffness_closed, _stiffness_transfer

    for length, w in [(0.5, 3.0), (0.2, 100.0), (1.0, 2.0), (0.9, 5.0)]:
        k = np.sqrt(w)
        a = _stiffness_closed(np.asarray(length), np.asarray(k))
        b = _stiffness_transfer(np.asarray(length), np.asarray(k))
        assert np.allclose(a, b, rtol=1e-8, atol=1e-8 * np.abs(a).max())


def _fem_rod(
    lc: float | None, mu: float, kappa: float, n_elements: int = 80, modes: int = 3
) -> np.ndarray:
    """An independent route for a rod with a tip mass and a clamp spring: Hermite
    elements (nondimensional, EI = rho = L = 1) assembled here, the spring on the base's
    rotation, the tip mass on the tip's deflection, the pin removing the node's deflection."""
    from flexantenna.beam.fem import element_matrices

    nodes = np.linspace(0.0, 1.0, n_elements + 1)
    if lc is not None:
        nodes = np.sort(np.append(nodes[np.abs(nodes - lc) > 1e-6], lc))
    ndof = 2 * nodes.size
    K, M = np.zeros((ndof, ndof)), np.zeros((ndof, ndof))
    for e, h in enumerate(np.diff(nodes)):
        ke, me = element_matrices(float(h), 1.0, 1.0)
        K[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += ke
        M[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += me
    M[-2, -2] += mu
    fixed = [0]  # the base's deflection
    if math.isinf(kappa):
        fixed.append(1)
    else:
        K[1, 1] += kappa
    if lc is not None:
        fixed.append(2 * int(np.argmin(np.abs(nodes - lc))))
    keep = np.setdiff1d(np.arange(ndof), fixed)
    w2 = scipy.linalg.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(w2[:modes])


@pytest.mark.parametrize(("mu", "kappa"), [(0.1, math.inf), (0.0, 30.0), (0.1, 100.0), (0.3, 10.0)])
@pytest.mark.parametrize("lc", [None, 0.2, 0.78, 0.95, 1.0])
def test_tip_mass_and_clamp_match_an_assembled_fem(
    lc: float | None, mu: float, kappa: float
) -> None:
    """A tip mass and a compliant clamp: the exact count against a FEM assembled
    independently (80 Hermite elements: within 2e-4 on modes 1-3)."""
    exact = exact_frequencies(lc, tip_mass_nd=mu, clamp_stiffness_nd=kappa)
    assert np.allclose(exact, _fem_rod(lc, mu, kappa), rtol=RTOL_FEM)


def test_tip_mass_matches_its_frequency_equation(
    tip_mass_roots: Callable[[float, int], np.ndarray],
) -> None:
    for mu in (0.05, 0.1, 0.5):
        b = tip_mass_roots(mu, 3)
        assert np.allclose(exact_frequencies(None, tip_mass_nd=mu), b**2, rtol=RTOL_ROOT)


def test_tip_mass_and_clamp_limits() -> None:
    """No tip mass and a rigid clamp are today's rod exactly; a very stiff clamp tends to
    it; a pin at the tip makes the tip mass rest on the object; bad values are refused."""
    lc = np.array([0.1, 0.5, 0.78, 1.0])
    plain = exact_frequencies(lc)
    assert np.array_equal(
        exact_frequencies(lc, tip_mass_nd=0.0, clamp_stiffness_nd=math.inf), plain
    )
    assert np.allclose(exact_frequencies(lc, clamp_stiffness_nd=1e9), plain, rtol=1e-7)
    assert np.allclose(exact_frequencies(1.0, tip_mass_nd=0.4), exact_frequencies(1.0), rtol=1e-12)
    # A softer clamp and a heavier tip both lower every frequency.
    assert np.all(exact_frequencies(lc, clamp_stiffness_nd=30.0) < plain)
    assert np.all(exact_frequencies(lc[:3], tip_mass_nd=0.1) < plain[:3])
    with pytest.raises(UserError, match="tip_mass_nd"):
        exact_frequencies(0.5, tip_mass_nd=-0.1)
    with pytest.raises(UserError, match="clamp_stiffness_nd"):
        count_below(3.0, 0.5, clamp_stiffness_nd=0.0)
