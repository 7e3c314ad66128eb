"""Controller design (Sec. 6.1, 6.4): inner loop, PI force loop, robustness, tables."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from flexantenna.cli import main
from flexantenna.design import (
    DesignTables,
    compensate_dead_zone,
    design_force_pi,
    design_inner_loop,
    discrete_check,
    required_voltage,
    sample_robustness,
    smooth_ramp,
    smooth_ramp_at,
    symbolic_proof,
    torque_reference_nm,
    violating_example,
)
from flexantenna.design.force_pi import characteristic_polynomial, closed_torque_loop
from flexantenna.design.point import design_point
from flexantenna.linear.transfer import contact_transfer
from flexantenna.params import ControlParams, MotorParams, ParameterError, SystemParams
from flexantenna.reports.design import write_design_figures

RTOL_REFERENCE = 5e-3  # acceptance: within 0.5 % of PAPER-NOTES section 5
ATOL_SETTLING_S = 0.01  # acceptance: within 0.01 s of 0.135 s
MOTORS = {
    "azimuth": MotorParams(),
    "elevation": SystemParams().elevation,
    "other": MotorParams(inertia_kg_m2=2.2e-6, viscous_friction_nm_s=1e-5, gear_ratio=50.0),
}


# ----------------------------------------------------------------------- inner loop
@pytest.mark.parametrize("name", sorted(MOTORS))
@pytest.mark.parametrize("pole", [-60.0, -35.0])
def test_inner_loop_is_the_designed_second_order(name: str, pole: float) -> None:
    design = design_inner_loop(MOTORS[name], ControlParams(inner_pole_rad_s=pole))
    cl = design.closed_loop()
    # Four poles and two zeros at p_m (a quadruple root: numerically spread by ~1e-4 |p_m|).
    assert np.allclose(cl.poles(), pole, atol=2e-3 * abs(pole))
    assert np.allclose(cl.zeros(), pole, atol=2e-3 * abs(pole))
    eps = -1.0 / pole
    g_m = control.tf([1.0], [eps**2, 2 * eps, 1.0])
    for w in (0.0, 10.0, 60.0, 300.0):
        assert complex(cl(1j * w)) == pytest.approx(complex(g_m(1j * w)), rel=1e-6, abs=1e-9)
    # Integral action: a constant coupling torque leaves no steady error.
    assert control.dcgain(design.disturbance_response()) == pytest.approx(0.0, abs=1e-12)
    # The PID form and the polynomial form are the same controller.
    kp, ki, kd, tau = (
        design.kp_v_per_rad,
        design.ki_v_per_rad_s,
        design.kd_v_s_per_rad,
        design.tau_s,
    )
    pid = control.tf([kp], [1]) + control.tf([ki], [1, 0]) + control.tf([kd, 0], [tau, 1])
    for w in (1.0, 50.0):
        assert complex(pid(1j * w)) == pytest.approx(complex(design.feedback_controller()(1j * w)))


def test_inner_loop_refuses_a_pole_too_slow_for_the_motor() -> None:
    with pytest.raises(ValueError, match="too slow"):
        design_inner_loop(
            MotorParams(viscous_friction_nm_s=1e-3), ControlParams(inner_pole_rad_s=-1.0)
        )


def test_discrete_inner_loop_keeps_the_design() -> None:
    design = design_inner_loop(MotorParams(), ControlParams())
    check = discrete_check(design, 1e-3)
    assert check.method == "tustin"
    assert np.all(np.abs(check.poles_z) < 1.0)
    # The quadruple pole splits a little, around exp(p_m Ts).
    assert np.allclose(np.abs(check.poles_z), check.designed_pole_z, atol=0.02)
    assert check.max_step_error < 0.02
    coarse = discrete_check(design, 5e-3)
    assert coarse.max_step_error > check.max_step_error  # error grows with Ts


def test_dead_zone_compensation() -> None:
    v = np.array([-0.5, -0.02, -0.005, 0.0, 0.005, 0.3])
    out = compensate_dead_zone(v, 0.4, band_v=0.01)
    assert np.allclose(out, [-0.9, -0.42, -0.205, 0.0, 0.205, 0.7])


def test_voltage_check_for_the_paper_motions() -> None:
    p = SystemParams()
    t = np.arange(0.0, 1.5, 1e-4)
    for motor in (p.azimuth, p.elevation):
        design = design_inner_loop(motor, p.control)
        sweep = required_voltage(design, t, smooth_ramp(t, speed_rad_s=0.3, ramp_time_s=0.3))
        assert not sweep.saturates and sweep.peak_v < 0.6
        push = required_voltage(design, t, np.full_like(t, math.radians(0.5)))
        assert not push.saturates
    # A step larger than (v_sat - V_f) n Km eps^2 / J saturates the azimuth drive.
    design = design_inner_loop(p.azimuth, p.control)
    m = p.azimuth
    limit = (m.saturation_v - m.dead_zone_v) * m.torque_constant_output_nm_per_v
    limit *= p.control.inner_time_constant_s**2 / m.inertia_output_kg_m2
    assert required_voltage(design, t, np.full_like(t, 0.9 * limit)).peak_v < 1.2
    assert required_voltage(design, t, np.full_like(t, 1.2 * limit)).saturates


def test_smooth_ramp() -> None:
    t = np.linspace(0, 2, 20001)
    x = smooth_ramp(t, speed_rad_s=0.5, ramp_time_s=0.4)
    v = np.gradient(x, t)
    assert x[0] == 0 and v[-1] == pytest.approx(0.5, rel=1e-6)
    assert np.all(np.diff(v) >= -1e-9)
    # The sweep's scalar form gives the same reference, before, through and after the ramp.
    for speed, ramp in ((0.5, 0.4), (2.0, 0.05)):
        ref = smooth_ramp(t, speed_rad_s=speed, ramp_time_s=ramp)
        one = [smooth_ramp_at(float(s), speed_rad_s=speed, ramp_time_s=ramp) for s in t]
        assert one == pytest.approx(ref, rel=1e-12, abs=1e-15 * speed)
        assert smooth_ramp_at(-0.1, speed_rad_s=speed, ramp_time_s=ramp) == 0.0


# ------------------------------------------------------------------------ force PI
def test_force_pi_reference_values() -> None:
    point = design_point(SystemParams(), 0.5)
    assert point.pi.kc_rad_per_nm == pytest.approx(0.1487, rel=RTOL_REFERENCE)
    assert point.pi.ac_per_s == pytest.approx(53.30, rel=RTOL_REFERENCE)
    assert point.pi.ac_eps == pytest.approx(0.888, rel=RTOL_REFERENCE)
    assert point.pi.robust
    assert point.settling_time_s == pytest.approx(0.135, abs=ATOL_SETTLING_S)
    # The full plant settles slower (Sec. 7.2.3: measured 0.37 s).
    assert point.settling_time_full_s > 2 * point.settling_time_s
    # A lightly damped pair stays near +-j alpha.
    pair = point.closed_loop_poles[np.argmax(point.closed_loop_poles.imag)]
    assert abs(pair.imag) == pytest.approx(point.transfer.alpha_rad_s, rel=0.01)
    assert -1.0 < pair.real < 0


@pytest.mark.parametrize("lc", [0.3, 0.62, 0.9])
@pytest.mark.parametrize("pole", [-40.0, -25.0])
def test_double_root_is_placed(lc: float, pole: float) -> None:
    p = SystemParams(control=ControlParams(outer_pole_rad_s=pole))
    ct = contact_transfer(p, lc, theta_e_rad=0.4)
    eps = p.control.inner_time_constant_s
    pi = design_force_pi(
        ct.alpha_rad_s, ct.beta_rad_s, ct.ka_nm_per_rad, eps_s=eps, pole_rad_s=pole
    )
    q = characteristic_polynomial(
        ct.alpha_rad_s,
        ct.beta_squared_rad2_s2,
        ct.ka_nm_per_rad,
        pi.kc_rad_per_nm,
        pi.ac_per_s,
        eps,
    )
    assert abs(np.polyval(q, pole)) < 1e-9 * np.polyval(np.abs(q), abs(pole))
    assert abs(np.polyval(np.polyder(q), pole)) < 1e-9 * np.polyval(
        np.abs(np.polyder(q)), abs(pole)
    )
    # The python-control closed loop has the same poles as Q(s).
    cl = closed_torque_loop(pi, ct.G_a())
    assert np.allclose(
        np.sort_complex(cl.poles()), np.sort_complex(np.roots(q)), rtol=1e-5, atol=1e-5
    )


def test_static_truncation_design_is_robust_on_the_full_plant() -> None:
    point = design_point(SystemParams(), 0.5, truncation="static")
    assert point.pi.robust
    assert point.settling_time_full_s == pytest.approx(point.settling_time_s, abs=0.01)
    assert point.settling_time_full_s < 0.16


def test_torque_reference() -> None:
    assert np.allclose(torque_reference_nm([0.05, 0.15], 0.4275), [0.021375, 0.064125])
    with pytest.raises(ValueError, match="contact_m"):
        torque_reference_nm(0.1, 0.0)


# ---------------------------------------------------------------------- robustness
def test_symbolic_routh_proof() -> None:
    proof = symbolic_proof()
    assert len(proof.first_column) == 6
    assert proof.proven and all(proof.positive)


def test_sampled_robustness_small() -> None:
    report = sample_robustness(SystemParams(), 300, seed=4)
    assert report.n_condition > 100
    assert report.n_stable_given_condition == report.n_condition
    assert report.worst_real_part < 0
    assert report.n_unstable_outside > 0  # the check can fail


def test_violating_example_is_unstable() -> None:
    pi, worst = violating_example(SystemParams())
    assert pi.ac_eps == pytest.approx(3.0) and not pi.robust
    assert worst > 0


# -------------------------------------------------------------------------- tables
def test_tables_round_trip_without_recomputation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    params = SystemParams()
    tables = DesignTables.compute(params, contact_step=0.01, theta_step_deg=10.0)
    path = tmp_path / "tables.npz"
    tables.save(path)

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("recomputed")

    monkeypatch.setattr("flexantenna.design.tables.truncation_coefficients", forbidden)
    loaded = DesignTables.load(path, expected=params)
    assert loaded.params == params.robot  # the tables carry the robot, not the twin
    assert np.array_equal(loaded.kc_rad_per_nm, tables.kc_rad_per_nm)
    with pytest.raises(ParameterError, match="other parameters"):
        DesignTables.load(path, expected=SystemParams(gravity_m_s2=1.62))
    with pytest.raises(ParameterError, match="cannot read"):
        DesignTables.load(tmp_path / "missing.npz")


def test_table_gains_match_direct_design() -> None:
    """The vectorised tables against the PI designed at each point from its own transfer
    function (the route of :func:`design_point`, without its step responses)."""
    params = SystemParams()
    tables = DesignTables.compute(params)
    for lc, th in [(0.5, 0.0), (0.9, 0.0), (0.4, math.radians(30))]:
        plant = contact_transfer(params, lc, theta_e_rad=th)
        direct = design_force_pi(
            plant.alpha_rad_s,
            plant.beta_rad_s,
            plant.ka_nm_per_rad,
            eps_s=params.control.inner_time_constant_s,
            pole_rad_s=params.control.outer_pole_rad_s,
        )
        assert tables.gains(lc, th).kc_rad_per_nm == pytest.approx(direct.kc_rad_per_nm, rel=1e-6)
        assert tables.gains(lc, th).ac_per_s == pytest.approx(direct.ac_per_s, rel=1e-6)
    between = tables.gains(0.5005, 0.0).kc_rad_per_nm  # interpolated between grid points
    assert min(tables.gains(0.5, 0).kc_rad_per_nm, tables.gains(0.501, 0).kc_rad_per_nm) <= between
    assert np.all(tables.ac_per_s * params.control.inner_time_constant_s < 2.0)


def test_two_branches_of_the_frequency_table() -> None:
    tables = DesignTables.compute(SystemParams(), theta_step_deg=90.0)
    peak = tables.contact_nd[tables.peak_index]
    assert 0.75 < peak < 0.82  # w1(lc) peaks near lc = 0.78 (PAPER-NOTES section 3)
    w = tables.w1_rad_s[np.searchsorted(tables.contact_nd, 0.9)]
    cand = tables.contact_candidates(float(w))
    assert cand.falling_nd == pytest.approx(0.9, abs=1e-3)
    assert cand.rising_nd is not None and cand.rising_nd < peak
    low = tables.contact_candidates(float(tables.w1_rad_s[100]))  # below the tip's w1: one branch
    assert low.falling_nd is None and low.rising_nd == pytest.approx(
        tables.contact_nd[100], abs=1e-3
    )
    assert tables.contact_candidates(1e6) == type(cand)(None, None)


@pytest.mark.parametrize("length_m", [0.475, 0.3])
def test_the_frequency_table_of_a_rod_with_a_tip_mass_and_a_clamp_is_the_twins(
    length_m: float,
) -> None:
    """A tip mass and a clamp declared in the model: the exact table against the twin's
    own rod (Hermite elements, the clamp a DOF, the contact a stiff spring), on two beams;
    and it differs from the uniform rod's."""
    from flexantenna.params import BeamParams
    from flexantenna.twin.modes import twin_frequencies_nd

    plain = BeamParams(length_m=length_m)
    k = 60.0 * plain.flexural_rigidity_nm2 / length_m  # k L / EI = 60
    beam = dataclasses.replace(plain, tip_mass_kg=0.1 * plain.mass_kg, clamp_stiffness_nm_per_rad=k)
    params = dataclasses.replace(SystemParams(), beam=beam)
    tables = DesignTables.compute(params, theta_step_deg=90.0)
    uniform = DesignTables.compute(dataclasses.replace(params, beam=plain), theta_step_deg=90.0)
    rod = dataclasses.replace(params.twin.rod, n_elements=40)
    fine = dataclasses.replace(params, twin=dataclasses.replace(params.twin, rod=rod))
    for lc in (0.2, 0.5, 0.78, 0.95):
        i = int(np.argmin(abs(tables.contact_nd - lc)))
        twin = float(twin_frequencies_nd(fine, float(tables.contact_nd[i]), modes=1)[0])
        exact = float(beam.scales.to_nd(tables.w1_exact_rad_s[i], "frequency"))
        # The twin's contact is a stiff spring, not a pin: the uniform rod's table and
        # twin differ by as much (up to 6e-4, at lc 0.2 on the shorter beam).
        assert exact == pytest.approx(twin, rel=1e-3)
        assert tables.w1_exact_rad_s[i] < uniform.w1_exact_rad_s[i] * (1 - 5e-3)


@pytest.mark.parametrize("length_m", [0.475, 0.3])
def test_exact_frequency_table_matches_the_finite_element_rod(length_m: float) -> None:
    """The exact table (Wittrick-Williams) against a second route, a Hermite finite-element
    beam pinned rigidly on a clamped base (it converges from above), on two beams; and it
    inverts on both branches."""
    from flexantenna.beam.fem import BeamMesh
    from flexantenna.params import BeamParams

    params = dataclasses.replace(SystemParams(), beam=BeamParams(length_m=length_m))
    tables = DesignTables.compute(params, theta_step_deg=90.0)
    for lc in (0.2, 0.5, 0.78, 0.9, 1.0):
        i = int(np.argmin(abs(tables.contact_nd - lc)))
        x = float(tables.contact_nd[i]) * length_m
        mesh = BeamMesh.build(params.beam, 60, extra_nodes_m=(x,))
        fem = float(mesh.frequencies_rad_s(pinned_at_m=x, modes=1)[0])
        # From above, to the eigensolver's accuracy (the mesh's K has a condition number
        # near 1e10, so its lowest eigenvalue carries ~1e-8 of round-off).
        assert fem >= tables.w1_exact_rad_s[i] * (1 - 1e-7)
        assert tables.w1_exact_rad_s[i] == pytest.approx(fem, rel=1e-5)
    k = int(np.argmax(tables.w1_exact_rad_s))
    for lc in (0.3, 0.6, 0.85, 0.95):
        i = int(np.argmin(abs(tables.contact_nd - lc)))
        cand = tables.contact_candidates(float(tables.w1_exact_rad_s[i]), table="exact")
        branch = cand.rising_nd if i <= k else cand.falling_nd
        assert branch == pytest.approx(lc, abs=1e-9)
    # Up to 1 % above the peak is the peak on both branches; beyond, nothing.
    peak = float(tables.w1_exact_rad_s[k])
    top = tables.contact_candidates(peak * 1.005, table="exact")
    assert top.rising_nd == pytest.approx(tables.contact_nd[k]) == top.falling_nd
    assert tables.contact_candidates(peak * 1.02, table="exact") == type(top)(None, None)
    tip = tables.contact_candidates(float(tables.w1_exact_rad_s[-1]) * 0.995, table="exact")
    assert tip.falling_nd == pytest.approx(1.0)
    assert tables.contact_candidates(peak * 1.005).rising_nd is None  # the paper's: no margin


# ----------------------------------------------------------------- CLI and figures
def test_design_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["design", "--contact", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    keys = {
        "a_nd",
        "b_nd",
        "c_nd",
        "d_nd",
        "alpha_rad_s",
        "beta_rad_s",
        "Ka_nm_per_rad",
        "Kc_rad_per_nm",
        "ac_per_s",
        "ac_eps",
        "robust",
        "settling_time_s",
        "settling_time_full_s",
        "closed_loop_poles",
        "closed_loop_poles_full",
    }
    assert keys <= set(out)
    assert out["robust"] is True and len(out["closed_loop_poles"]) == 5
    assert main(["design", "--contact", "0.9", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["alpha_rad_s"] == pytest.approx(349.42, rel=RTOL_REFERENCE)
    assert out["beta_rad_s"] == pytest.approx(276.69, rel=RTOL_REFERENCE)
    assert out["Ka_nm_per_rad"] == pytest.approx(2.353, rel=RTOL_REFERENCE)


def test_design_cli_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["design", "--contact", "0.5", "--theta-e-deg", "120"]) == 2
    assert "[-90, 90]" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # refused by the parser, before any design
        main(["design", "--contact", "1.5"])
    assert exc.value.code == 2 and "not a contact point" in capsys.readouterr().err
    assert main(["tables", "--out", str(tmp_path / "t.npz")]) == 0
    assert (tmp_path / "t.npz").stat().st_size > 10_000


def test_design_figures(tmp_path: Path) -> None:
    names = write_design_figures(tmp_path)
    assert len(names) == 4
    for name in names:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
