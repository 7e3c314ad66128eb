"""Shared fixtures: several beams (never only the prototype, never only L = 1); one BLAS
thread in each worker of a parallel run."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from flexantenna.params import BeamParams, SystemParams

BLAS_THREAD_VARIABLES = (
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "BLIS_NUM_THREADS",
)
_blas_limit: list[Any] = []


def pytest_configure(config: pytest.Config) -> None:
    """Each worker of a parallel run (pytest-xdist) computes on one BLAS thread: the
    workers already share the cores, and small products on threads that contend for them
    run several times slower.  A thread count set in the environment is kept (the suite
    is also run on two BLAS threads per process that way)."""
    if os.environ.get("PYTEST_XDIST_WORKER") and not any(
        v in os.environ for v in BLAS_THREAD_VARIABLES
    ):
        import scipy.linalg  # noqa: F401  (its own BLAS, loaded now so it is limited too)
        from threadpoolctl import threadpool_limits

        _blas_limit.append(threadpool_limits(limits=1, user_api="blas"))


@pytest.fixture
def machine_blas_threads() -> Iterator[None]:
    """The machine's default BLAS threads for one test, in a worker of a parallel run as
    in a serial one (a test of what happens whatever they are)."""
    if not _blas_limit:
        yield
        return
    from threadpoolctl import threadpool_limits

    original = _blas_limit[0].get_original_num_threads()["blas"]
    with threadpool_limits(limits=original, user_api="blas"):
        yield


BEAMS = {
    "prototype": BeamParams(),
    "long_steel": BeamParams(
        length_m=1.3,
        diameter_m=3e-3,
        youngs_modulus_pa=2.0e11,
        area_moment_m4=3.976e-12,
        linear_density_kg_m=0.0555,
    ),
    "short_stiff": BeamParams(
        length_m=0.21,
        diameter_m=1e-3,
        youngs_modulus_pa=7.0e10,
        area_moment_m4=4.9e-14,
        linear_density_kg_m=2.1e-3,
    ),
}


@pytest.fixture(params=sorted(BEAMS), ids=sorted(BEAMS))
def beam(request: pytest.FixtureRequest) -> BeamParams:
    """Each test using it runs at three different beams."""
    return BEAMS[request.param]


def _tip_mass_roots(mu: float, count: int) -> np.ndarray:
    """``beta L`` of a clamped-free beam with a tip mass ``mu rho L``: the roots of the
    classic frequency equation ``1 + cos cosh + mu b (cos sinh - sin cosh) = 0``."""
    from scipy.optimize import brentq

    def f(b: float) -> float:
        return float(
            1 + np.cos(b) * np.cosh(b) + mu * b * (np.cos(b) * np.sinh(b) - np.sin(b) * np.cosh(b))
        )

    grid = np.linspace(0.1, 20.0, 4000)
    vals = [f(b) for b in grid]
    roots = [
        brentq(f, grid[i], grid[i + 1]) for i in range(grid.size - 1) if vals[i] * vals[i + 1] < 0
    ]
    return np.asarray(roots[:count])


@pytest.fixture
def tip_mass_roots() -> Callable[[float, int], np.ndarray]:
    """The exact tip-mass cantilever's ``beta L`` (an independent route for the models)."""
    return _tip_mass_roots


TIP_MASS_AND_CLAMP = {
    "tip_mass_kg": 0.1 * BeamParams().mass_kg,
    "clamp_stiffness_nm_per_rad": 18.25,
}
"""A rod unlike the uniform one: a tip mass of 10 % of the rod's and a clamp of kL/EI = 100."""


def _declared_and_hidden(
    base: SystemParams, rod: dict[str, float] | None = None
) -> tuple[SystemParams, SystemParams]:
    rod = TIP_MASS_AND_CLAMP if rod is None else rod
    declared = dataclasses.replace(base, beam=dataclasses.replace(base.beam, **rod))
    twin_rod = dataclasses.replace(declared.twin.rod, **rod)
    hidden = dataclasses.replace(base, twin=dataclasses.replace(declared.twin, rod=twin_rod))
    assert declared.twin_beam == hidden.twin_beam  # the same physical rod
    return declared, hidden


@pytest.fixture
def declared_and_hidden() -> Callable[..., tuple[SystemParams, SystemParams]]:
    """``(base, rod=TIP_MASS_AND_CLAMP) -> (declared, hidden)``: the same twin's rod, with
    ``rod``'s tip mass or clamp declared in the controller's model, or known to the twin
    alone."""
    return _declared_and_hidden
