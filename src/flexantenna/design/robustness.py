"""The robust stability condition of Sec. 6.4.1, checked two ways.

1. Symbolically (:func:`symbolic_proof`): the Routh table of ``Q(s)`` (eq. 90) computed with
   sympy, then the substitutions ``a_c = 2 t / ((1 + t) eps)`` (so ``t > 0`` is exactly
   ``0 < a_c eps < 2``) and ``alpha^2 = beta^2 + delta`` (``delta > 0`` is ``alpha > beta``).
   Every first-column entry becomes a ratio of polynomials whose coefficients are all
   positive in the positive symbols ``eps, K = K_a K_c, beta^2, delta, t``: positive for
   every admissible value, which proves the condition sufficient.
2. By sampling (:func:`sample_robustness`): random contact points, surface angles, beam and
   motor parameters perturbed by up to +-50 %, controllers tuned for a wrong contact point
   and gains scaled at random; every loop that satisfies the condition must be stable.
   :func:`violating_example` shows a loop outside the condition that is unstable, so the
   check can fail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError
from ..linear.transfer import ContactTransfer, contact_transfer
from ..params.robot import BeamParams, RobotParams
from .force_pi import ForcePI, characteristic_polynomial, design_force_pi

__all__ = [
    "RobustnessSample",
    "SymbolicProof",
    "routh_first_column",
    "sample_robustness",
    "symbolic_proof",
    "violating_example",
]

FloatArray = NDArray[np.float64]


def routh_first_column(coefficients: list[object]) -> list[object]:
    """First column of the Routh table of a polynomial (coefficients highest first).

    Works on sympy expressions or floats; assumes no zero appears in the first column.
    """
    import sympy as sp

    n = len(coefficients)
    rows: list[list[object]] = [list(coefficients[0::2]), list(coefficients[1::2])]
    while len(rows) < n:
        upper, lower = rows[-2], rows[-1]
        new = []
        for i in range(len(upper) - 1):
            nxt = lower[i + 1] if i + 1 < len(lower) else 0
            new.append(sp.simplify((lower[0] * upper[i + 1] - upper[0] * nxt) / lower[0]))  # type: ignore[operator]
        rows.append(new or [0])
    return [r[0] for r in rows]


@dataclass(frozen=True)
class SymbolicProof:
    """Result of the symbolic Routh analysis.

    Attributes
    ----------
    first_column : tuple of str
        The Routh first column of ``Q(s)`` in ``eps, K, alpha2, beta2, ac`` (K = K_a K_c).
    positive : tuple of bool
        For each entry: after the substitutions, every coefficient of numerator and
        denominator has one and the same sign, in positive symbols.
    proven : bool
        All entries positive: ``0 < a_c eps < 2`` and ``alpha > beta`` imply stability.
    """

    first_column: tuple[str, ...]
    positive: tuple[bool, ...]
    proven: bool


def symbolic_proof() -> SymbolicProof:
    """Prove the robust stability condition with sympy (see the module docstring)."""
    import sympy as sp

    eps, K, a2, b2, ac = sp.symbols("epsilon K alpha2 beta2 a_c", positive=True)
    delta, t = sp.symbols("delta t", positive=True)
    coeffs = [eps**2, 2 * eps, 1 + a2 * eps**2 + K, 2 * eps * a2 + K * ac, a2 + K * b2, K * ac * b2]
    column = routh_first_column(list(coeffs))
    positive = []
    for entry in column:
        substituted = sp.together(
            sp.expand(sp.sympify(entry).subs({a2: b2 + delta, ac: 2 * t / ((1 + t) * eps)}))
        )
        num, den = sp.fraction(substituted)
        signs = set()
        for part in (num, den):
            poly = sp.Poly(sp.expand(part), eps, K, b2, delta, t)
            signs |= {bool(c > 0) for c in poly.coeffs()}
        # One common sign for every coefficient of numerator and denominator: the ratio of
        # two polynomials that are both positive (or both negative) for positive symbols.
        positive.append(len(signs) == 1)
    return SymbolicProof(tuple(str(c) for c in column), tuple(positive), all(positive))


@dataclass(frozen=True)
class RobustnessSample:
    """Outcome of the sampled robustness check.

    Attributes
    ----------
    n_samples : int
        Closed loops drawn.
    n_condition : int
        Of those, how many satisfy ``0 < a_c eps < 2`` with ``K_c > 0`` and ``alpha > beta``.
    n_stable_given_condition : int
        Of those, how many are stable (must equal ``n_condition``).
    n_unstable_outside : int
        Loops outside the condition that are unstable (shows the check can fail).
    worst_real_part : float
        Largest real part of a closed-loop root among the loops in the condition (1/s).
    """

    n_samples: int
    n_condition: int
    n_stable_given_condition: int
    n_unstable_outside: int
    worst_real_part: float


def _largest_real_part(plant: ContactTransfer, pi: ForcePI, eps_s: float) -> float:
    """Largest real part of the roots of ``Q(s)`` (eq. 90) for this plant and PI (1/s)."""
    q = characteristic_polynomial(
        plant.alpha_rad_s,
        plant.beta_squared_rad2_s2,
        plant.ka_nm_per_rad,
        pi.kc_rad_per_nm,
        pi.ac_per_s,
        eps_s,
    )
    return float(np.max(np.roots(q).real))


def _perturbed_beam(beam: BeamParams, rng: np.random.Generator, spread: float) -> BeamParams:
    f = rng.uniform(1.0 - spread, 1.0 + spread, size=3)
    return BeamParams(
        length_m=beam.length_m * f[0],
        diameter_m=beam.diameter_m,
        youngs_modulus_pa=beam.youngs_modulus_pa * f[1],
        area_moment_m4=beam.area_moment_m4,
        linear_density_kg_m=beam.linear_density_kg_m * f[2],
    )


def sample_robustness(
    params: RobotParams, n_samples: int, *, seed: int = 0, spread: float = 0.5
) -> RobustnessSample:
    """Draw ``n_samples`` closed loops with a mistuned PI and a perturbed plant.

    For each sample: the controller is designed (eq. 97-98) for the nominal beam at a
    random design contact point and surface angle, with the nominal ``eps``; its gain is
    then scaled by a random factor in [0.2, 5] and its zero by one in [0.5, 2.5] (so some
    loops leave the robust region).  The plant is the truncated model of a beam whose
    ``L``, ``E`` and ``rho`` are each perturbed by up to ``+-spread``, at another random
    contact point and surface angle; the inner loop's actual ``eps`` is perturbed too.

    Parameters
    ----------
    params : RobotParams
        The nominal robot.
    n_samples : int
        How many random plants and controllers, >= 1.
    seed : int
        Seed of the draws.
    spread : float
        Relative spread of the perturbed rod and inner-loop parameters.
    """
    if n_samples < 1:
        raise UserError(f"{n_samples=} must be >= 1")
    rng = np.random.default_rng(seed)
    eps0 = params.control.inner_time_constant_s
    p_f = params.control.outer_pole_rad_s
    n_cond = n_stable = n_unstable_out = 0
    worst = -math.inf

    def random_contact() -> float:
        while True:
            lc = float(rng.uniform(0.02, 1.0))
            if all(abs(lc - x) > 1e-6 for x in params.layout.positions):
                return lc

    for _ in range(n_samples):
        design = contact_transfer(
            params, random_contact(), theta_e_rad=float(rng.uniform(-math.pi / 2, math.pi / 2))
        )
        pi = design_force_pi(
            design.alpha_rad_s, design.beta_rad_s, design.ka_nm_per_rad, eps_s=eps0, pole_rad_s=p_f
        )
        pi = ForcePI(
            pi.kc_rad_per_nm * float(rng.uniform(0.2, 5.0)),
            pi.ac_per_s * float(rng.uniform(0.5, 2.5)),
            eps0,
        )
        true_params = RobotParams(
            beam=_perturbed_beam(params.beam, rng, spread), layout=params.layout
        )
        plant = contact_transfer(
            true_params, random_contact(), theta_e_rad=float(rng.uniform(-math.pi / 2, math.pi / 2))
        )
        eps_true = eps0 * float(rng.uniform(1.0 - spread, 1.0 + spread))
        max_real = _largest_real_part(plant, pi, eps_true)
        in_condition = (
            pi.kc_rad_per_nm > 0
            and 0.0 < pi.ac_per_s * eps_true < 2.0
            and plant.alpha_rad_s**2 > plant.beta_squared_rad2_s2 > 0
        )
        if in_condition:
            n_cond += 1
            worst = max(worst, max_real)
            n_stable += int(max_real < 0)
        elif max_real >= 0:
            n_unstable_out += 1
    return RobustnessSample(n_samples, n_cond, n_stable, n_unstable_out, worst)


def violating_example(params: RobotParams, contact_nd: float = 0.5) -> tuple[ForcePI, float]:
    """A PI with ``a_c eps = 3`` and a large gain on the nominal plant: unstable.

    Returns the controller and the largest real part of its closed-loop roots (> 0).
    The Routh ``s^3`` entry ``2 + K_a K_c (2 - a_c eps)`` is negative once
    ``K_a K_c > 2 / (a_c eps - 2)``; this example uses ``K_a K_c = 5``.

    Parameters
    ----------
    params : RobotParams
        The robot.
    contact_nd : float
        The contact point of the example.
    """
    plant = contact_transfer(params, contact_nd)
    eps = params.control.inner_time_constant_s
    pi = ForcePI(5.0 / plant.ka_nm_per_rad, 3.0 / eps, eps)
    return pi, _largest_real_part(plant, pi, eps)
