"""Lumped-mass beam model: two formulations, limits, balances and convergence."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from flexantenna.beam.exact import exact_frequencies
from flexantenna.beam.fem import BeamMesh
from flexantenna.beam.flexibility import influence
from flexantenna.beam.lumped import LinearBeamModel, LumpedBeam
from flexantenna.beam.paper_form import paper_contact_model, paper_free_model
from flexantenna.errors import UserError
from flexantenna.params import BeamParams, LumpedLayout

RTOL_FORMS = 1e-9  # two algebraically equal formulations; round-off of 3x3..5x5 inverses
RTOL_BALANCE = 1e-9  # exact identities evaluated in floating point

LAYOUTS = {
    "one": LumpedLayout((1.0,), (1.0,)),
    "paper_n2": LumpedLayout((0.63, 0.37), (0.39, 1.0)),
    "paper_n3": LumpedLayout(),
    "n4": LumpedLayout((0.3, 0.3, 0.25, 0.15), (0.2, 0.45, 0.75, 1.0)),
    "n5": LumpedLayout((0.25, 0.2, 0.2, 0.2, 0.15), (0.12, 0.33, 0.55, 0.8, 1.0)),
}
# Between masses, on a mass, near 0, near 1, at the tip.
CONTACTS = [0.001, 0.05, 0.2, 0.26, 0.3, 0.5, 0.7, 0.75, 0.9, 0.999, 1.0]
FIELDS = ("K", "k_m", "k_g", "c_q", "c_m", "f_q", "f_m", "f_g")


def _assert_same(a: LinearBeamModel, b: LinearBeamModel) -> None:
    assert a.kind == b.kind and a.removed_mass == b.removed_mass
    for name in FIELDS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        scale = max(1.0, float(np.abs(x).max(initial=0.0)))
        assert np.allclose(x, y, rtol=RTOL_FORMS, atol=RTOL_FORMS * scale), name


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_free_model_both_forms_agree(name: str) -> None:
    beam = LumpedBeam(LAYOUTS[name])
    _assert_same(beam.free(), paper_free_model(beam.masses_nd, beam.positions_nd))


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@pytest.mark.parametrize("lc", CONTACTS)
def test_contact_model_both_forms_agree(name: str, lc: float) -> None:
    beam = LumpedBeam(LAYOUTS[name])
    model = beam.contact(lc)
    _assert_same(model, paper_contact_model(beam.masses_nd, beam.positions_nd, lc))
    on_mass = np.any(np.isclose(beam.positions_nd, lc))
    assert model.kind == ("at_mass" if on_mass else "between")
    # Remark after eq. (61): contact at a mass has one frequency fewer.
    assert model.order == LAYOUTS[name].n - (1 if on_mass else 0)


def test_paper_h_matrix_is_the_flexibility_matrix() -> None:
    from flexantenna.beam.paper_form import h_column, h_matrix, h_row

    lam = np.array([0.26, 0.7, 1.0])
    D = influence(lam[:, None], lam[None, :])
    assert np.allclose(h_matrix(lam), 6 * D * lam[None, :] / lam[:, None], rtol=1e-14)
    lc = 0.5
    d = influence(lam, lc)
    assert np.allclose(h_column(lam, lc), 6 * d * lc / lam, rtol=1e-14)
    assert np.allclose(h_row(lam, lc), 6 * d * lam / lc, rtol=1e-14)


@pytest.mark.parametrize("name", ["paper_n2", "paper_n3", "n5"])
@pytest.mark.parametrize("lc", [0.05, 0.5, 0.7, 0.9])
def test_compliant_tends_to_rigid(name: str, lc: float) -> None:
    beam = LumpedBeam(LAYOUTS[name])
    rigid = beam.contact(lc)
    # What matters is the object's stiffness relative to the beam's own at lc, 3 / lc^3.
    local = 3.0 / lc**3
    if rigid.kind == "at_mass":
        # The rigid model drops the mass; the compliant one keeps a mode that stiffens away.
        w_rigid = rigid.frequencies_nd
        for k, tol in [(1e6, 1e-3), (1e9, 1e-6)]:
            w = beam.contact(lc, stiffness_nd=k * local).frequencies_nd
            assert np.allclose(w[: rigid.order], w_rigid, rtol=tol)
            if rigid.order:
                assert w[-1] > 10 * w_rigid[-1]
        return
    errors = []
    for k in [1e5, 1e7, 1e9]:
        soft = beam.contact(lc, stiffness_nd=k * local)
        errors.append(np.abs(soft.frequencies_nd / rigid.frequencies_nd - 1))
        assert np.all(soft.frequencies_nd < rigid.frequencies_nd)  # softer support, lower w
    e = np.asarray(errors)
    # Error ~ C / (k delta_cc), mode by mode: a factor 100 in k takes 100 off every mode.
    assert np.allclose(e[0] / e[1], 100, rtol=0.05)
    assert np.allclose(e[1] / e[2], 100, rtol=0.05)
    assert np.all(e[-1] < 1e-6)
    stiff = beam.contact(lc, stiffness_nd=1e10 * local)
    for name_f in ("K", "k_m", "c_q", "c_m", "f_q", "f_m"):
        x, y = np.asarray(getattr(stiff, name_f)), np.asarray(getattr(rigid, name_f))
        assert np.allclose(x, y, rtol=1e-6, atol=1e-6 * np.abs(y).max()), name_f


def test_soft_contact_tends_to_free() -> None:
    beam = LumpedBeam()
    soft = beam.contact(0.5, stiffness_nd=1e-9)
    assert np.allclose(soft.frequencies_nd, beam.free().frequencies_nd, rtol=1e-8)


@pytest.mark.parametrize("name", ["paper_n2", "paper_n3", "n4"])
def test_contact_near_the_clamp_tends_to_free(name: str) -> None:
    beam = LumpedBeam(LAYOUTS[name])
    free = beam.free().frequencies_nd
    errs = [np.max(np.abs(beam.contact(lc).frequencies_nd / free - 1)) for lc in [1e-2, 1e-3]]
    assert errs[1] < errs[0] < 0.05
    assert errs[1] < 5e-3


@pytest.mark.parametrize("name", ["paper_n3", "n5"])
def test_contact_approaching_a_mass_loses_one_mode(name: str) -> None:
    beam = LumpedBeam(LAYOUTS[name])
    lam_k = float(beam.positions_nd[1])
    at_mass = beam.contact(lam_k).frequencies_nd
    for side in (-1, 1):
        near = beam.contact(lam_k + side * 1e-7).frequencies_nd
        assert np.allclose(near[:-1], at_mass, rtol=1e-5)
        assert near[-1] > 100 * at_mass[-1]  # the mode of the pinned mass goes to infinity


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@pytest.mark.parametrize("lc", [None, 0.2, 0.26, 0.7, 0.85, 1.0])
def test_static_torque_balance(name: str, lc: float | None) -> None:
    """At rest, the motor torque balances the contact force and the masses' weight."""
    beam = LumpedBeam(LAYOUTS[name])
    model = beam.free() if lc is None else beam.contact(lc)
    g_nd, theta_e = 0.37, 0.4
    for u in (0.0, 0.013):
        # q'' = 0: K q = k_m u + k_g g cos(theta_m)
        theta_m = theta_e + u if lc is not None else u
        q = (
            np.linalg.solve(model.K, model.k_m * u + model.k_g * g_nd * np.cos(theta_m))
            if model.order
            else np.zeros(0)
        )
        torque = model.coupling_torque(q, u)
        weight_moment = np.sum(beam.masses_nd * beam.positions_nd) * g_nd * np.cos(theta_m)
        force = model.contact_force(q, u, g_nd, theta_m)
        lc_eff = 0.0 if lc is None else model.contact_nd
        assert torque == pytest.approx(weight_moment - lc_eff * force, rel=RTOL_BALANCE, abs=1e-12)


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@pytest.mark.parametrize("lc", [None, 0.35, 0.7])
def test_coupling_torque_is_the_rate_of_angular_momentum(name: str, lc: float | None) -> None:
    """Gamma = sum mu lam (lam q'' + g cos) - lc F_c for any state: an exact identity that
    links the torque output (c_q, c_m) with the dynamics (K, k_m, k_g)."""
    beam = LumpedBeam(LAYOUTS[name])
    model = beam.free() if lc is None else beam.contact(lc)
    rng = np.random.default_rng(3)
    g_nd = 1.1
    mu, lam = model.masses_nd, model.positions_nd
    for _ in range(5):
        q = rng.normal(size=model.order) * 0.01
        u = float(rng.normal()) * 0.01
        theta_m = u + (0.2 if lc is not None else 0.0)
        qdd = -model.K @ q + model.k_m * u + model.k_g * g_nd * np.cos(theta_m)
        force = model.contact_force(q, u, g_nd, theta_m)
        lc_eff = 0.0 if lc is None else model.contact_nd
        # A mass resting on the object (at-mass contact) hands its weight to the object.
        resting = model.f_g * lc_eff * g_nd * np.cos(theta_m)
        expected = np.sum(mu * lam * (lam * qdd + g_nd * np.cos(theta_m))) - lc_eff * force
        expected += resting
        assert model.coupling_torque(q, u) == pytest.approx(expected, rel=RTOL_BALANCE, abs=1e-12)


def _uniform_layout(n: int) -> LumpedLayout:
    positions = tuple((np.arange(1, n + 1) / n).tolist())
    return LumpedLayout(tuple([1.0 / n] * n), positions)


@pytest.mark.parametrize("lc", [None, 0.3, 0.55, 0.8])
def test_many_masses_converge_to_the_exact_beam(lc: float | None) -> None:
    """Convergence study: n equal masses at j/n approach the continuous beam.

    This lumping puts each mass at the outer end of its segment, so the error is first
    order in 1/n; Richardson extrapolation 2 w(2n) - w(n) removes that term.  The contact
    points are multiples of 1/20, so for every n the contact sits at a mass (the at-mass
    model) and keeps the same place in the mesh, which the extrapolation needs.
    """
    w = []
    for n in [20, 40, 80, 160]:
        beam = LumpedBeam(_uniform_layout(n))
        model = beam.free() if lc is None else beam.contact(lc)
        assert model.kind == ("free" if lc is None else "at_mass")
        w.append(model.frequencies_nd[:2])
    exact = exact_frequencies(lc, modes=2)
    err = np.abs(np.asarray(w) / exact - 1)
    assert np.all(err[1:] < err[:-1])
    ratio = err[-2] / err[-1]
    assert np.all((ratio > 1.8) & (ratio < 2.2))  # first order
    richardson = 2 * w[-1] - w[-2]
    assert np.allclose(richardson, exact, rtol=1e-3)


@pytest.mark.parametrize("lc", [0.31, 0.57, 0.83])
def test_many_masses_between_masses_converge(lc: float) -> None:
    errors = []
    for n in [20, 40, 80, 160]:
        model = LumpedBeam(_uniform_layout(n)).contact(lc)
        assert model.kind == "between"
        errors.append(np.abs(model.frequencies_nd[:2] / exact_frequencies(lc, modes=2) - 1))
    e = np.asarray(errors)
    assert np.all(e[1:] < e[:-1])
    assert np.all(e[-1] < 0.02)


def test_dimensional_frequencies_at_several_beams(beam: BeamParams) -> None:
    """Lumped model in SI vs a dimensional FEM of the same beam (free), extrapolated."""
    w40 = LumpedBeam(_uniform_layout(40)).free().frequencies_nd[:2]
    w80 = LumpedBeam(_uniform_layout(80)).free().frequencies_nd[:2]
    w_si = beam.scales.from_nd(2 * w80 - w40, "frequency")
    mesh = BeamMesh.build(beam, 40)
    assert np.allclose(w_si, mesh.frequencies_rad_s(modes=2), rtol=1e-3)
    L, rho, EI = beam.length_m, beam.linear_density_kg_m, beam.flexural_rigidity_nm2
    assert w_si[0] == pytest.approx((2 * w80[0] - w40[0]) / np.sqrt(rho * L**4 / EI))


def test_motor_coupling() -> None:
    beam = LumpedBeam()
    free = beam.free()
    heavy = beam.coupled(free, inertia_ratio=1e9).frequencies_nd
    assert heavy[0] == pytest.approx(0.0, abs=1e-3)  # rigid-body mode of the free antenna
    assert np.allclose(heavy[1:], free.frequencies_nd, rtol=1e-6)  # motor held: clamped
    light = beam.coupled(free, inertia_ratio=1e-3).frequencies_nd
    assert light[1] > free.frequencies_nd[0] * 3  # a free hinge: pinned-free beam, stiffer w1
    contact = beam.contact(0.5)
    coupled = beam.coupled(contact, inertia_ratio=34.6)
    assert coupled.frequencies_nd.size == contact.order + 1
    x = np.zeros(2 * contact.order + 2)
    dx = coupled.derivatives(x, torque_motor_nd=0.5, g_nd=0.0)
    assert dx[2 * contact.order + 1] == pytest.approx(3 * 0.5 / 34.6)
    with pytest.raises(ValueError, match="inertia_ratio"):
        beam.coupled(contact, inertia_ratio=0.0)


def test_bad_contact_points() -> None:
    beam = LumpedBeam()
    for lc in (0.0, -0.1, 1.2, float("nan")):
        with pytest.raises(ValueError, match="contact point"):
            beam.contact(lc)
    with pytest.raises(ValueError, match="stiffness_nd"):
        beam.contact(0.5, stiffness_nd=-1.0)


@pytest.mark.parametrize("tip", [0.0, 0.1])
def test_the_fine_uniform_model_converges_to_the_exact_free_rod(
    tip: float, tip_mass_roots: Callable[[float, int], np.ndarray]
) -> None:
    """Trapezoidal lumping converges as 1/n^2 to the exact cantilever (with a tip mass, the
    classic frequency equation), a second route to the Wittrick-Williams/FEM ones."""
    from flexantenna.beam.lumped import uniform_free_model

    exact = tip_mass_roots(tip, 2) ** 2
    errors = []
    for n in (30, 60):
        w = uniform_free_model(n, tip_mass_nd=tip).frequencies_nd[:2]
        errors.append(abs(w / exact - 1))
        assert w == pytest.approx(exact, rel=5e-3 if n == 30 else 1.5e-3)
    assert np.all(errors[1] < errors[0] / 3)  # second order: halving the spacing quarters it


@pytest.mark.parametrize(("tip", "kappa"), [(0.0, 30.0), (0.1, 100.0), (0.3, 10.0)])
def test_the_fine_uniform_model_with_a_clamp_converges_to_the_exact_rod(
    tip: float, kappa: float
) -> None:
    """A compliant clamp in flexibility form (``c lambda lambda^T`` added) against the
    exact Wittrick-Williams count with the spring as a DOF: second-order convergence."""
    from flexantenna.beam.lumped import uniform_free_model

    exact = exact_frequencies(None, modes=3, tip_mass_nd=tip, clamp_stiffness_nd=kappa)
    errors = []
    for n in (30, 60):
        w = uniform_free_model(n, tip_mass_nd=tip, clamp_compliance_nd=1.0 / kappa)
        errors.append(abs(w.frequencies_nd[:3] / exact - 1))
    assert np.all(errors[1] < 1.5e-3)
    assert np.all(errors[1] < errors[0] / 3)
    with pytest.raises(UserError, match="clamp_compliance_nd"):
        uniform_free_model(10, clamp_compliance_nd=-1.0)
