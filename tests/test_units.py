from __future__ import annotations

import math
import typing

import numpy as np
import pytest

from flexantenna.params import BeamParams
from flexantenna.units import DEG, MM, Quantity, Scales

RTOL_ROUND_TRIP = 1e-14  # pure floating-point round-off


def test_prototype_time_scale() -> None:
    # PAPER-NOTES section 1: T = 0.054180 s.
    assert BeamParams().scales.time_s == pytest.approx(0.054180, abs=5e-7)


@pytest.mark.parametrize("quantity", typing.get_args(Quantity))
def test_round_trip_every_quantity(beam: BeamParams, quantity: Quantity) -> None:
    s = beam.scales
    x = np.array([0.0, 1.7e-3, 42.0, -3.5])
    assert np.allclose(s.from_nd(s.to_nd(x, quantity), quantity), x, rtol=RTOL_ROUND_TRIP)
    assert s.from_nd(s.to_nd(2.5, quantity), quantity) == pytest.approx(2.5, rel=RTOL_ROUND_TRIP)


def test_scales_are_consistent_with_definitions(beam: BeamParams) -> None:
    s = beam.scales
    L, rho, EI = beam.length_m, beam.linear_density_kg_m, beam.flexural_rigidity_nm2
    T = math.sqrt(rho * L**4 / EI)
    assert s.to_nd(T, "time") == pytest.approx(1.0)
    assert s.to_nd(1.0 / T, "frequency") == pytest.approx(1.0)
    # force x length = torque; mass x acceleration = force; stiffness k L^3 / EI.
    assert s.factor("force") * s.factor("length") == pytest.approx(s.factor("torque"))
    assert s.factor("mass") * s.factor("acceleration") == pytest.approx(s.factor("force"))
    assert s.to_nd(EI / L**3, "stiffness") == pytest.approx(1.0)
    assert s.factor("stiffness") == pytest.approx(s.factor("force") / s.factor("length"))
    assert s.to_nd(9.81, "acceleration") == pytest.approx(9.81 * T**2 / L)


def test_scales_refuse_bad_values() -> None:
    with pytest.raises(ValueError, match="length_m=-1"):
        Scales(-1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="nan"):
        Scales(1.0, float("nan"), 1.0)
    with pytest.raises(ValueError, match="quantity='speed'"):
        Scales(1.0, 1.0, 1.0).factor("speed")  # type: ignore[arg-type]


def test_named_conversions() -> None:
    assert 475 * MM == pytest.approx(0.475)
    assert 180 * DEG == pytest.approx(math.pi)
