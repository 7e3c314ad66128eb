"""The fast force controller (issue J): shaping, the drive's limits, the full model's DC
gain, the law itself, and runs on the twin against the paper's PI."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.signal import lsim

from flexantenna.control import ExperimentSettings
from flexantenna.control.force import INTEGRATOR_DEAD_BAND, FastForce, PaperForce
from flexantenna.design.fast_force import (
    CROSSOVER_RAD_S,
    design_fast_force,
    drive_accelerations_rad_s2,
)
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
    t = np.arange(0.0, move.end_s + 0.01, 1e-4)
    q, v, a = (np.array(x) for x in zip(*(move.at(float(s)) for s in t), strict=True))
    assert q[0] == 0.0 and q[-1] == pytest.approx(distance, abs=1e-12)
    assert v[-1] == 0.0 and a[-1] == 0.0
    # The derivatives are those of the position (finite differences: a second route).
    assert np.allclose(np.gradient(q, t), v, atol=2e-3 * np.max(np.abs(v)))
    assert np.allclose(np.gradient(v, t), a, atol=2e-2 * np.max(np.abs(a)))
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
    law = FastForce(design, 1e-3)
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
    assert cmd.offset_rad > 0 and not cmd.hold
    assert cmd.track_rad == pytest.approx(design.move.distance)
    assert cmd.feedforward_v == 0.0 and cmd.friction_direction is None
    # ... and a torque within the dead band (over a period) holds the integrator.
    held = cmd.offset_rad
    for _ in range(200):
        cmd = law.update(0.035 * (1 - 0.5 * INTEGRATOR_DEAD_BAND), t)
        t += 1e-3
    assert cmd.hold and cmd.offset_rad == pytest.approx(held, rel=0.05)
    # The paper's law is the PI on the step: its first output is b0 times the error.
    paper = PaperForce(
        __import__("flexantenna.design.force_pi", fromlist=["ForcePI"]).ForcePI(0.1, 50.0, 0.01),
        1e-3,
        0.035,
    )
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
