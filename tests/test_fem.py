"""Hermite FEM: static closed forms and convergence, at several beams."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from flexantenna.beam.exact import exact_frequencies
from flexantenna.beam.fem import BeamMesh
from flexantenna.params import BeamParams

RTOL_STATIC = 1e-10  # Hermite cubics are exact for point loads at nodes
RTOL_SAG = 1e-10  # and for a uniform load with consistent nodal forces
EIG_ROUNDOFF = 1e-7
"""Round-off of a mesh's lowest frequencies (relative): cond(K) reaches 3e10 at 32 elements,
and across OpenBLAS kernels the error of the first pinned frequency at 32 elements (its
discretisation part: 3.7e-8) came out anywhere from 0.9e-8 to 6.4e-8.  Below this, an
error is round-off, not the discretisation's."""


def test_tip_load(beam: BeamParams) -> None:
    mesh = BeamMesh.build(beam, 7)
    load = np.zeros(mesh.stiffness.shape[0])
    P = 0.01
    load[mesh.dof_v(len(mesh.nodes_m) - 1)] = P
    x = mesh.static_deflection_m(load)
    expected = P * beam.length_m**3 / (3 * beam.flexural_rigidity_nm2)
    assert x[mesh.dof_v(len(mesh.nodes_m) - 1)] == pytest.approx(expected, rel=RTOL_STATIC)


def test_gravity_sag(beam: BeamParams) -> None:
    mesh = BeamMesh.build(beam, 9)
    g = 9.81
    x = mesh.static_deflection_m(-mesh.gravity_load_n(g))
    q = beam.linear_density_kg_m * g
    L, EI = beam.length_m, beam.flexural_rigidity_nm2
    xs = mesh.nodes_m[1:]
    expected = -q * xs**2 * (6 * L**2 - 4 * L * xs + xs**2) / (24 * EI)
    assert np.allclose(x[0::2], expected, rtol=RTOL_SAG)


def test_convergence_is_monotone_from_above(beam: BeamParams) -> None:
    exact = exact_frequencies(0.4)
    errors = []
    for n in [4, 8, 16, 32]:
        mesh = BeamMesh.build(beam, n, extra_nodes_m=[0.4 * beam.length_m])
        w = beam.scales.to_nd(mesh.frequencies_rad_s(pinned_at_m=0.4 * beam.length_m), "frequency")
        errors.append(w / exact - 1)
    errors_arr = np.asarray(errors)
    assert np.all(errors_arr > -EIG_ROUNDOFF)  # consistent mass FEM is an upper bound
    assert np.all(np.diff(errors_arr[:, 0]) < 0)
    # h^4 convergence of frequencies: halving h divides the error by about 16.  Measured
    # from 8 to 16 elements, where the error (6e-7 at 16) is well above the round-off: at
    # 32 it is at the round-off floor, and the ratio 16 -> 32 came out 9-64.
    assert errors_arr[-3, 0] / errors_arr[-2, 0] > 10


def test_bad_mesh() -> None:
    with pytest.raises(ValueError, match="n_elements=0"):
        BeamMesh.build(BeamParams(), 0)
    with pytest.raises(ValueError, match="extra_nodes_m"):
        BeamMesh.build(BeamParams(), 4, extra_nodes_m=[2.0])
    with pytest.raises(ValueError, match="not a mesh node"):
        BeamMesh.build(BeamParams(), 4).node_index(0.1)


@pytest.mark.parametrize("length_m", [0.475, 0.3])
@pytest.mark.parametrize("mass_ratio", [0.1, 0.5])
def test_a_tip_mass_gives_the_exact_frequencies(
    length_m: float, mass_ratio: float, tip_mass_roots: Callable[[float, int], np.ndarray]
) -> None:
    from flexantenna.beam.fem import BeamMesh
    from flexantenna.params import BeamParams

    beam = BeamParams(length_m=length_m)
    mesh = BeamMesh.build(beam, 40, tip_mass_kg=mass_ratio * beam.mass_kg)
    got = mesh.frequencies_rad_s(modes=3)
    b = tip_mass_roots(mass_ratio, 3)
    want = b**2 * np.sqrt(beam.flexural_rigidity_nm2 / (beam.linear_density_kg_m * length_m**4))
    assert got == pytest.approx(want, rel=1e-6)
    plain = BeamMesh.build(beam, 40).frequencies_rad_s(modes=1)[0]
    assert got[0] < plain  # a heavier tip, a lower first mode
