"""The fast force controller (issue J): shaping, the drive's limits, the full model's DC
gain, the law itself, and runs on the twin against the paper's PI."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.signal import lsim

from flexantenna.control import ExperimentSettings
from flexantenna.control.laws import INTEGRATOR_DEAD_BAND, FastForce, PaperForce
from flexantenna.control.profile import ForceProfile
from flexantenna.design.fast_force import (
    CROSSOVER_RAD_S,
    design_fast_force,
    drive_accelerations_rad_s2,
)
from flexantenna.design.force_pi import ForcePI
from flexantenna.design.shaping import ShapedMove, residual_vibration, shaper_impulses
from flexantenna.experiments import Scenario, calibrated_params, run_scenario
from flexantenna.linear.transfer import contact_transfer, static_gains_nm_per_rad
from flexantenna.params import BeamParams, MotorParams, RobotParams, SystemParams


def _ring_after(move: ShapedMove, w: float, zeta: float) -> float:
    """Residual ring of ``x'' + 2 zeta w x' + w^2 x = w^2 q(t)`` after the move, relative to
    the static deflection of the whole move (an independent route: a simulated oscillator)."""
    t = np.arange(0.0, move.end_s + 0.3, move.step_s)
    q = np.array([move.at(float(ti))[0] for ti in t])
    osc = ct.tf([w * w], [1.0, 2 * zeta * w, w * w])
    num, den = np.asarray(osc.num[0][0]), np.asarray(osc.den[0][0])
    _, x, _ = lsim((num, den), q, t)
    after = t > move.end_s + 0.05
    return float(np.max(np.abs(x[after] - move.distance))) / abs(move.distance)


@pytest.mark.parametrize("w", [90.0, 350.0])
def test_zv_and_zvd_leave_no_ring_at_their_frequency(w: float) -> None:
    unshaped = ShapedMove.plan(
        0.01, accel=40.0, decel=90.0, min_duration_s=0.005, impulses=((1.0, 0.0),), step_s=5e-5
    )
    base = _ring_after(unshaped, w, 0.005)
    for kind in ("zv", "zvd"):
        imp = shaper_impulses(kind, w)  # type: ignore[arg-type]
        assert sum(a for a, _ in imp) == pytest.approx(1.0)
        assert residual_vibration(imp, w) == pytest.approx(0.0, abs=1e-12)
        move = ShapedMove.plan(
            0.01, accel=40.0, decel=90.0, min_duration_s=0.005, impulses=imp, step_s=5e-5
        )
        # The simulated oscillator agrees: the shaped move's ring is a few % of the unshaped.
        assert _ring_after(move, w, 0.005) < 0.05 * base
    # ZVD tolerates a 10 % frequency error better than ZV (its derivative is zero too).
    for err in (0.9, 1.1):
        zv = residual_vibration(shaper_impulses("zv", w), err * w)
        zvd = residual_vibration(shaper_impulses("zvd", w), err * w)
        assert zvd < 0.5 * zv < 0.1
    # A damped shaper cancels a damped mode.
    imp = shaper_impulses("zv", w * math.sqrt(1 - 0.05**2), 0.05)
    assert residual_vibration(imp, w, 0.05) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("distance", "accel", "decel"), [(0.2, 30.0, 90.0), (-0.01, 120.0, 60.0)])
def test_the_move_is_rest_to_rest_within_its_limits(
    distance: float, accel: float, decel: float
) -> None:
    move = ShapedMove.plan(
        distance,
        accel=accel,
        decel=decel,
        min_duration_s=0.01,
        impulses=shaper_impulses("zv", 200.0),
        step_s=5e-5,
    )
    t = np.arange(0.0, move.end_s + 0.01, move.step_s / 2)
    q, v, a = (np.array(x) for x in zip(*(move.at(float(s)) for s in t), strict=True))
    assert q[0] == 0.0 and q[-1] == pytest.approx(distance, abs=1e-12)
    assert v[-1] == 0.0 and a[-1] == 0.0
    # The derivatives are those of the position (central differences at half the table's
    # step, away from the ends: a second route).
    inner = slice(2, -2)
    assert np.allclose(np.gradient(q, t)[inner], v[inner], atol=2e-3 * np.max(np.abs(v)))
    assert np.allclose(np.gradient(v, t)[inner], a[inner], atol=2e-2 * np.max(np.abs(a)))
    sign = math.copysign(1.0, distance)
    assert np.max(sign * a) <= accel * 1.001 and np.max(-sign * a) <= decel * 1.001
    # Fastest: the move uses its acceleration limits, so it is no longer than needed.
    assert np.max(sign * a) > 0.9 * accel or np.max(-sign * a) > 0.9 * decel
    # A speed limit stretches it.
    slow = ShapedMove.plan(
        distance,
        accel=accel,
        decel=decel,
        min_duration_s=0.01,
        impulses=((1.0, 0.0),),
        step_s=5e-5,
        max_speed=0.2 * np.max(np.abs(v)),
    )
    assert np.max(np.abs(slow.velocity)) <= 0.2 * np.max(np.abs(v)) * 1.001
    assert slow.end_s > move.end_s


def test_the_drive_has_less_to_push_with_than_to_brake_with() -> None:
    m = MotorParams()
    gain, j = m.torque_constant_output_nm_per_v, m.inertia_output_kg_m2
    accel, brake = drive_accelerations_rad_s2(m, 0.01, 0.1, 0.5)
    # By hand: the load at half the move is 0.055 N m; braking, the load at the end helps.
    assert accel == pytest.approx((gain * (m.saturation_v - m.dead_zone_v) - 0.055) / j)
    assert brake == pytest.approx((gain * (m.saturation_v + m.dead_zone_v) + 0.055) / j)
    # Mirrored direction, mirrored load: the same limits.
    assert drive_accelerations_rad_s2(m, -0.01, -0.1, 0.5) == pytest.approx((accel, brake))
    # Releasing the rod, its load helps the acceleration and costs the braking.
    acc_r, brake_r = drive_accelerations_rad_s2(m, 0.1, 0.01, 0.5)
    assert acc_r > accel and brake_r < brake


@pytest.mark.parametrize("beam", [BeamParams(), BeamParams(length_m=0.8, area_moment_m4=2e-12)])
def test_the_static_gain_is_the_clamped_pinned_beams_stiffness(beam: BeamParams) -> None:
    params = RobotParams(beam=beam)
    lc = np.array([0.2, 0.5, 0.9])
    bending, gravity = static_gains_nm_per_rad(params, lc)
    # The exact static solution of a beam clamped at the base, pinned at lc: 3 EI / lc.
    ei = beam.youngs_modulus_pa * beam.area_moment_m4
    assert bending == pytest.approx(3 * ei / (lc * beam.length_m), rel=1e-9)
    # And the state-space model's G(0), gravity included, at a surface angle.
    for i, x in enumerate(lc):
        tr = contact_transfer(params, float(x), theta_e_rad=0.4)
        g0 = float(np.real(ct.evalfr(tr.G(), 0.0)))
        assert bending[i] + gravity[i] * math.sin(0.4) == pytest.approx(g0, rel=1e-9)


def test_the_fast_law_waits_for_the_move_then_integrates_outside_its_dead_band() -> None:
    design = design_fast_force(
        1.1, MotorParams(), pinned_rad_s=180.0, hold_torque_nm=0.02, target_torque_nm=0.035
    )
    assert design.ki_rad_per_nm_s == pytest.approx(CROSSOVER_RAD_S / 1.1)
    law = FastForce(design, 1e-3, ForceProfile("step", 0.02, 0.035, 0.5))
    end = design.move.end_s
    # While the move runs the reference is not corrected, whatever the torque.
    cmd = law.update(0.0, 0.5 * end)
    assert cmd.offset_rad == 0.0 and cmd.friction_direction == 1.0 and not cmd.hold
    assert cmd.track_rad == pytest.approx(design.move.at(0.5 * end)[0])
    # After it, a torque short of the target is integrated ...
    t = end + 1e-3
    for _ in range(200):
        cmd = law.update(0.030, t)
        t += 1e-3
    # (the inner loop's integrator is held once the transition is over: the force loop
    # integrates)
    assert cmd.offset_rad > 0 and cmd.hold
    assert cmd.track_rad == pytest.approx(design.move.distance)
    assert cmd.feedforward_v == 0.0 and cmd.friction_direction is None
    # ... and a torque within the dead band (over a period) holds the integrator.
    held = cmd.offset_rad
    for _ in range(200):
        cmd = law.update(0.035 * (1 - 0.5 * INTEGRATOR_DEAD_BAND), t)
        t += 1e-3
    assert cmd.hold and cmd.offset_rad == pytest.approx(held, rel=0.05)
    # The paper's law is the PI on the step: its first output is b0 times the error.
    paper = PaperForce(ForcePI(0.1, 50.0, 0.01), 1e-3, ForceProfile("step", 0.02, 0.035, 0.5))
    assert paper.update(0.02, 0.0).offset_rad == pytest.approx(0.1 * (1 + 0.025) * 0.015)


@pytest.fixture(scope="module")
def params() -> SystemParams:
    p, _ = calibrated_params(SystemParams(), ExperimentSettings())
    return p


@pytest.mark.parametrize(("axis", "lc", "force"), [("azimuth", 0.7, 0.15), ("elevation", 0.5, 0.3)])
def test_the_fast_controller_settles_faster_than_the_paper(
    params: SystemParams, axis: str, lc: float, force: float
) -> None:
    runs = {
        c: run_scenario(
            params,
            Scenario(axis=axis, contact_nd=lc, seed=0),  # type: ignore[arg-type]
            settings=ExperimentSettings(force_n=force, controller=c),  # type: ignore[arg-type]
        ).summary
        for c in ("paper", "fast")
    }
    fast, paper = runs["fast"], runs["paper"]
    assert fast["final_state"] == paper["final_state"] == "completed"
    assert abs(float(fast["force_error_pct"])) < 2.0  # type: ignore[arg-type]
    assert float(fast["settling_time_s"]) < 0.5 * float(paper["settling_time_s"])  # type: ignore[arg-type]
    assert fast["contact_lost_pct"] == 0.0


def test_a_kick_changes_the_angular_momentum_by_its_moment() -> None:
    from flexantenna.twin import DigitalTwin, place_cylinder

    params = SystemParams()
    twin = DigitalTwin(params, [place_cylinder(params, "azimuth", 0.6)], seed=0)
    twin.reset()
    twin.planes  # noqa: B018 - the planes exist after reset
    plane = twin._planes[0]
    plane.stuck = False
    before = twin.angular_momentum_nms()[0]
    twin.kick("azimuth", 0.4, 1e-4)
    # A transverse impulse P at s adds s P of angular momentum about the motor axis.
    assert twin.angular_momentum_nms()[0] - before == pytest.approx(0.4 * 1e-4, rel=1e-9)
    with pytest.raises(ValueError, match="position_m"):
        twin.kick("azimuth", 2.0, 1e-4)


@pytest.mark.parametrize("lc", [0.4, 0.9])
def test_the_rods_own_pinned_mode_is_the_twins(lc: float) -> None:
    from flexantenna.twin import DigitalTwin, place_cylinder, twin_frequencies_nd

    params = SystemParams()
    twin = DigitalTwin(params, [place_cylinder(params, "azimuth", lc)], seed=0)
    twin.reset()
    w, zeta = twin.pinned_damping_ratio("azimuth")
    # The frequency is the twin's pinned frequency (computed by another route) ...
    contact = twin._planes[0].s_c / params.beam.length_m
    w1 = params.beam.scales.from_nd(
        float(twin_frequencies_nd(params, contact, modes=1)[0]), "frequency"
    )
    assert w == pytest.approx(w1, rel=0.01)
    # ... and its damping that of the rod's modal damping, give or take the contact's mix.
    assert 0.5 * params.twin.rod.damping_ratio < zeta < 1.2 * params.twin.rod.damping_ratio


@pytest.mark.parametrize("zeta", [0.01, 0.08])
def test_the_ring_fit_finds_a_known_damping(zeta: float) -> None:
    from flexantenna.experiments.kick import identified_damping_ratio

    ts, w = 1e-3, 300.0
    t = np.arange(0.0, 1.0, ts)
    kick = 0.5
    after = np.clip(t - kick, 0.0, None)
    wd = w * math.sqrt(1 - zeta**2)
    ring = np.where(t > kick, np.exp(-zeta * w * after) * np.sin(wd * after), 0.0)
    noise = np.random.default_rng(1).standard_normal(t.size) * 0.01
    stage = np.full(t.size, 3.0)
    est = identified_damping_ratio(t, 0.2 + ring + noise, stage, kick, 0.9 * w)
    assert est == pytest.approx(zeta, rel=0.1)


def test_the_damper_is_the_tustin_image_of_its_filter() -> None:
    from flexantenna.design.damping import damper_biquad

    c, w, ts = 0.8, 500.0, 1e-3
    b0, b1, b2, a1, a2 = damper_biquad(c, w, ts)
    ref = ct.sample_system(ct.tf([-c, 0.0], [1 / w**2, 2 / w, 1.0]), ts, method="tustin")
    num, den = np.asarray(ref.num[0][0]), np.asarray(ref.den[0][0])
    assert np.allclose([b0, b1, b2], num / den[0], atol=1e-12)
    assert np.allclose([1.0, a1, a2], den / den[0], atol=1e-12)


@pytest.mark.parametrize("beam", [BeamParams(), BeamParams(length_m=0.8, area_moment_m4=2e-12)])
def test_the_ideal_bound_is_the_root_locus_of_integral_force_feedback(beam: BeamParams) -> None:
    from flexantenna.design.damping import ideal_damping_bound

    params = RobotParams(beam=beam)
    for lc in (0.5, 0.9):
        G = contact_transfer(params, lc).G()
        alpha = float(np.min(np.abs(G.poles())))
        best = 0.0
        for g in np.geomspace(1e-2, 1e3, 400) / float(np.real(ct.evalfr(G, 1e9j))):
            poles = ct.feedback(ct.tf([g], [1, 0]) * G, 1).poles()
            near = poles[np.argmin(np.abs(np.abs(poles) - alpha) + 1e9 * (poles.imag <= 0))]
            best = max(best, -near.real / abs(near))
        bound = ideal_damping_bound(params, lc)
        # The formula is the small-separation limit of the root locus's largest damping.
        assert best == pytest.approx(bound, rel=0.25)


def test_the_damper_table_keeps_its_noise_budget() -> None:
    from flexantenna.design.damper_table import DamperTable

    params = RobotParams()
    table = DamperTable.compute(params, params.azimuth, np.array([0.5, 0.9]))
    quiet, noisy = table.choose(0.5, 2e-4), table.choose(0.5, 2e-3)
    assert quiet.voltage_rms_v <= 0.1 + 1e-12 and noisy.voltage_rms_v <= 0.1 + 1e-12
    # A noisier sensor leaves less to damp with; no budget at all, the most.
    assert noisy.added_damping <= quiet.added_damping <= quiet.added_damping_no_budget
    assert quiet.added_damping > 0 and table.choose(0.9, 1e9).gain_v_s_per_nm == 0.0


def test_the_kick_test_measures_the_rods_own_damping_and_the_dampers(params: SystemParams) -> None:
    out = {}
    for damp in (False, True):
        out[damp] = run_scenario(
            params,
            Scenario(axis="elevation", contact_nd=0.5, seed=0, kick_n_s=6e-5),
            settings=ExperimentSettings(force_n=0.3, controller="fast", active_damping=damp),
        ).summary
    off, on = out[False], out[True]
    # Without the damper the ring dies at the rod's own rate (the twin's truth) ...
    assert float(off["pinned_mode_damping_ratio"]) == pytest.approx(  # type: ignore[arg-type]
        float(off["rod_damping_ratio"]),
        abs=0.003,  # type: ignore[arg-type]
    )
    # ... with it, faster.
    assert float(on["pinned_mode_damping_ratio"]) > float(off["pinned_mode_damping_ratio"]) + 0.003  # type: ignore[arg-type]
    assert 0 < float(on["damping_bound_actuator"]) and 0 < float(on["damping_bound_ideal"])  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["ramp", "sine"])
def test_a_profiles_derivatives_are_its_own(kind: str) -> None:
    prof = ForceProfile(kind, 0.01, 0.03, 0.4, 0.004, 2 * math.pi * 2.0)
    t = np.arange(0.0, 1.5, 1e-4)
    ref, d1, d2 = (np.array(x) for x in zip(*(prof.at(float(s)) for s in t), strict=True))
    assert np.allclose(np.gradient(ref, t), d1, atol=1e-3 * np.max(np.abs(d1)) + 1e-9)
    # (The sine's acceleration steps where its amplitude starts and stops growing.)
    smooth = np.ones(t.size, dtype=bool)
    for corner in (0.0, 0.4, 0.9):
        smooth &= np.abs(t - corner) > 2e-3
    smooth[[0, -1]] = False
    assert np.allclose(np.gradient(d1, t)[smooth], d2[smooth], atol=2e-2 * np.max(np.abs(d2)))
    if kind == "ramp":
        assert ref[0] == 0.01 and ref[-1] == pytest.approx(0.03)
    else:  # the step, then a sine of the full amplitude once its first period is over
        assert ref[0] == 0.03 and np.max(ref[t > 0.9]) == pytest.approx(0.034, rel=1e-3)
    assert ForceProfile("step", 0.01, 0.03, 0.4).at(0.7) == (0.03, 0.0, 0.0)


@pytest.mark.parametrize(("kind", "hz"), [("sine", 2.0), ("ramp", 1.0)])
def test_the_fast_controller_tracks_a_sine_and_a_ramp(
    params: SystemParams, kind: str, hz: float
) -> None:
    settings = {
        c: ExperimentSettings(
            controller=c,  # type: ignore[arg-type]
            force_profile=kind,  # type: ignore[arg-type]
            profile_time_s=0.3,
            profile_amplitude_n=0.05,
            profile_frequency_hz=hz,
        )
        for c in ("paper", "fast")
    }
    runs = {
        c: run_scenario(params, Scenario(contact_nd=0.5), settings=s).summary
        for c, s in settings.items()
    }
    fast = runs["fast"]
    assert fast["final_state"] == "completed"
    assert float(fast["tracking_error_pct"]) < 3.0  # type: ignore[arg-type]
    # The paper's PI, designed for a step, lags: several times the fast controller's error.
    assert float(runs["paper"]["tracking_error_pct"]) > 3 * float(fast["tracking_error_pct"])  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="profile_amplitude_n"):
        ExperimentSettings(force_profile="sine", profile_amplitude_n=0.1)


def test_the_fast_loop_is_stable_on_the_twins_model_for_every_sampled_plant() -> None:
    """Item 4's sampled proof, a corner of it here (the whole sweep: docs/force-control.md):
    contact-point errors of +-20 %, a sponge (100 N/m) and a rigid contact, the rod damped
    to 0.005, both axes, the damper in and out."""
    from flexantenna.experiments.force_robustness import RIGID_N_M, sampled_robustness

    cases = sampled_robustness(
        SystemParams(),
        contacts=(0.3, 0.9),
        errors=(-0.2, 0.2),
        stiffnesses_n_m=(100.0, RIGID_N_M),
        rod_dampings=(0.005,),
        surface_angles_rad=(0.0, 1.0),
    )
    # The azimuth at one angle, the elevation at both (its gain carries the rod's weight).
    assert len(cases) == 2 * 2 * 2 * 2 * (1 + 2)
    assert all(c.stable for c in cases), [c for c in cases if not c.stable]
    # Not vacuous: a damper tuned on the lumped model alone (filters out to 6 alpha, no
    # robust models) destabilises the twin's second mode near the tip.
    import flexantenna.design.damper_table as damping

    damping.damper_table.cache_clear()
    saved = damping.FILTER_RATIOS, damping.ROBUST_MODELS
    try:
        damping.FILTER_RATIOS, damping.ROBUST_MODELS = (3.0, 6.0), ()
        naive = sampled_robustness(
            SystemParams(),
            axes=("elevation",),
            contacts=(1.0,),
            errors=(0.0,),
            stiffnesses_n_m=(1e6,),
            rod_dampings=(0.005,),
        )
        assert not all(c.stable for c in naive if c.damper)
    finally:
        damping.FILTER_RATIOS, damping.ROBUST_MODELS = saved
        damping.damper_table.cache_clear()


@pytest.mark.parametrize(
    "name",
    [
        "F/T NaN 1 sample, stage 3",
        "F/T dropout 5 samples, stage 3",
        "object removed, stage 3",
        "contact estimate +20 %",
        "rod EI -30 %",
    ],
)
def test_the_fast_controller_survives_the_faults_of_stage_3(
    params: SystemParams, name: str
) -> None:
    """Faults injected while the fast controller moves the motor by feed-forward: every run
    ends safely (completed within issue D's acceptance, or stopped out of contact and at
    rest, never over the force limit after a trip), as with the paper's PI."""
    from flexantenna.experiments.faults import fault_cases, run_fault_case
    from flexantenna.experiments.prepare import controller_config

    case = next(c for c in fault_cases() if c.name == name and c.axis == "azimuth")
    config = controller_config(params)
    settings = ExperimentSettings(controller="fast")
    outcome = run_fault_case(params, config, case, settings=settings)
    assert outcome.safe, (name, outcome.metrics.final_state)
    if outcome.metrics.final_state != "completed":
        assert outcome.metrics.ended_out_of_contact and outcome.metrics.ended_at_rest


def test_a_frozen_inner_loop_holds_its_integrator_and_runs_its_filter() -> None:
    from flexantenna.control import DiscreteInnerLoop
    from flexantenna.design import design_inner_loop
    from flexantenna.params import ControlParams

    loop = DiscreteInnerLoop(design_inner_loop(MotorParams(), ControlParams()), 1e-3)
    P = loop.integrator_projection
    assert np.allclose(P @ P, P)  # a projection, onto the integrator's mode
    loop.hold(0.1)
    held = P @ np.array(loop.x)
    before = np.array(loop.x)
    for _ in range(50):  # a position error the integrator would wind on
        loop.update(0.1, 0.099, frozen=True)
    assert np.allclose(P @ np.array(loop.x), held, atol=1e-12)
    assert not np.allclose(np.array(loop.x), before)  # the filter moved
    for _ in range(50):
        loop.update(0.1, 0.099)
    assert not np.allclose(P @ np.array(loop.x), held)  # unfrozen, it integrates
