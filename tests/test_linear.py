"""Transfer functions (Sec. 5): modal expansion, truncation, dimensional form, alpha > beta."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from flexantenna.linear.margin import alpha_beta_margin
from flexantenna.linear.transfer import contact_transfer, truncation_coefficients
from flexantenna.params import BeamParams, SystemParams

RTOL_REFERENCE = 5e-3  # acceptance: each within 0.5 % of PAPER-NOTES section 4
RTOL_IDENTITY = 1e-9  # two routes to the same rational function

# PAPER-NOTES section 4 (prototype, three-mass model, theta_e = 0).
REFERENCE = {0.5: (183.50, 175.43, 2.448), 0.9: (349.42, 276.69, 2.353)}


@pytest.mark.parametrize("lc", sorted(REFERENCE))
def test_reference_alpha_beta_ka(lc: float) -> None:
    ct = contact_transfer(SystemParams(), lc)
    alpha, beta, ka = REFERENCE[lc]
    assert ct.alpha_rad_s == pytest.approx(alpha, rel=RTOL_REFERENCE)
    assert ct.beta_rad_s == pytest.approx(beta, rel=RTOL_REFERENCE)
    assert ct.ka_nm_per_rad == pytest.approx(ka, rel=RTOL_REFERENCE)
    assert ct.truncation.b_nd < 0  # PAPER-NOTES: b < 0 for this beam


def test_d_matches_the_papers_appendix_c_fit() -> None:
    """App. C: d(lc) = 0.1865 lc^-2.022 + 12.64 (signs restored), RMSE 0.19."""
    lc = np.array([0.3, 0.45, 0.6, 0.85])
    _, _, _, d = truncation_coefficients(SystemParams(), lc)
    assert np.allclose(d, 0.1865 * lc**-2.022 + 12.64, atol=0.4)


@pytest.mark.parametrize("lc", [0.05, 0.26, 0.5, 0.7, 0.83, 1.0])
@pytest.mark.parametrize("theta_deg", [-60.0, 0.0, 35.0])
def test_modal_expansion_equals_state_space(lc: float, theta_deg: float) -> None:
    ct = contact_transfer(SystemParams(), lc, theta_e_rad=math.radians(theta_deg))
    md = ct.modal
    for s in (0.0, 1.7j, 13.0j, 2.5 + 40j):
        direct = complex(ct.G_nd()(s))
        modal = md.d_inf + np.sum((md.r_b + md.r_g * ct.gravity_gain_nd) / (s * s + md.a))
        assert direct == pytest.approx(modal, rel=RTOL_IDENTITY)
        gb, gg = complex(ct.G_b_nd()(s)), complex(ct.G_g_nd()(s))
        assert direct == pytest.approx(gb + gg * ct.gravity_gain_nd, rel=RTOL_IDENTITY)
    assert np.allclose(np.sqrt(md.a), ct.model.frequencies_nd, rtol=1e-10)


def test_high_frequency_gain_holds_the_3_over_lc_term() -> None:
    """d is G(infinity): pushing with a fast motor step meets only the massless beam."""
    for lc in (0.2, 0.5, 0.9):
        ct = contact_transfer(SystemParams(), lc)
        assert ct.truncation.d_nd == pytest.approx(float(ct.G_nd().D[0, 0]))
        assert ct.truncation.d_nd > 3.0 / lc


def test_static_gain_is_the_stiffness_of_the_pinned_beam() -> None:
    """DC: without gravity, G(0) = torque per rad of a massless beam pinned at lc = 3/lc."""
    params = SystemParams(gravity_m_s2=0.0)
    for lc in (0.3, 0.64, 0.9):
        ct = contact_transfer(params, lc)
        assert complex(ct.G_nd()(0.0)).real == pytest.approx(3.0 / lc, rel=1e-9)


def test_dimensional_form_at_several_beams(beam: BeamParams) -> None:
    params = SystemParams(beam=beam)
    ct = contact_transfer(params, 0.63, theta_e_rad=0.3)
    s = beam.scales
    T = s.time_s
    # G(s) in SI equals the nondimensional G at s T, times the torque unit.
    for w in (0.0, 5.0 / T, 17.0 / T):
        si = complex(ct.G()(1j * w))
        nd = complex(ct.G_nd()(1j * w * T)) * s.factor("torque")
        assert si == pytest.approx(nd, rel=RTOL_IDENTITY)
    t = ct.truncation
    assert ct.alpha_rad_s == pytest.approx(math.sqrt(t.a_nd) / T)
    assert ct.ka_nm_per_rad == pytest.approx(
        beam.linear_density_kg_m * beam.length_m**3 / T**2 * t.d_nd
    )
    beta2 = ct.alpha_rad_s**2 + (t.b_nd + t.c_nd * params.gravity_nd * math.sin(0.3)) / (
        T**2 * t.d_nd
    )
    assert ct.beta_rad_s == pytest.approx(math.sqrt(beta2))
    ga = ct.G_a()
    assert complex(ga(0)).real == pytest.approx(
        ct.ka_nm_per_rad * ct.beta_rad_s**2 / ct.alpha_rad_s**2
    )


def test_static_truncation_keeps_the_dc_gain_and_is_continuous_at_masses() -> None:
    params = SystemParams()
    for lc in (0.4, 0.8):
        ct = contact_transfer(params, lc, truncation="static")
        t = ct.truncation
        full_dc = complex(ct.G_nd()(0.0)).real
        assert t.d_nd + (t.b_nd + t.c_nd * ct.gravity_gain_nd) / t.a_nd == pytest.approx(
            full_dc, rel=1e-9
        )
    at = contact_transfer(params, 0.26, truncation="static").truncation.d_nd
    near = contact_transfer(params, 0.26 - 1e-6, truncation="static").truncation.d_nd
    assert at == pytest.approx(near, rel=1e-3)
    jump = (
        contact_transfer(params, 0.26).truncation.d_nd
        / contact_transfer(params, 0.26 - 1e-6).truncation.d_nd
    )
    assert abs(jump - 1) > 0.1  # the paper's high-frequency d jumps there


def test_alpha_greater_than_beta_everywhere() -> None:
    margin = alpha_beta_margin(SystemParams())
    assert margin.holds and margin.min_margin_rad_s > 0
    assert margin.gravity_nd < margin.critical_gravity_nd


def test_alpha_beta_for_other_beams(beam: BeamParams) -> None:
    margin = alpha_beta_margin(SystemParams(beam=beam), contact_step=0.01, theta_step_deg=5.0)
    assert margin.holds


def test_alpha_beta_fails_beyond_the_critical_gravity() -> None:
    """The property can fail: a (physically absurd) beam with g_nd above min |b|/|c|."""
    base = alpha_beta_margin(SystemParams(), contact_step=0.01, theta_step_deg=5.0)
    proto = BeamParams()
    # g_nd = g rho L^3 / EI: scale EI down to put g_nd at twice the critical value.
    ei_factor = base.gravity_nd / (2.0 * base.critical_gravity_nd)
    floppy = BeamParams(youngs_modulus_pa=proto.youngs_modulus_pa * ei_factor)
    margin = alpha_beta_margin(SystemParams(beam=floppy), contact_step=0.01, theta_step_deg=5.0)
    assert margin.gravity_nd == pytest.approx(2 * base.critical_gravity_nd)
    assert not margin.holds


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="theta_e_rad"):
        contact_transfer(SystemParams(), 0.5, theta_e_rad=2.0)
    with pytest.raises(ValueError, match="truncation"):
        contact_transfer(SystemParams(), 0.5, truncation="bogus")  # type: ignore[arg-type]
    from flexantenna.params import LumpedLayout

    with pytest.raises(ValueError, match="no vibration mode"):
        contact_transfer(SystemParams(layout=LumpedLayout((1.0,), (1.0,))), 1.0)
    assert isinstance(contact_transfer(SystemParams(), 0.5).G(), control.StateSpace)
