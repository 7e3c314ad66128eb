"""Shared fixtures: several beams (never only the prototype, never only L = 1)."""

from __future__ import annotations

import pytest

from flexantenna.params import BeamParams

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
