"""The contact channels: the lever arm and the rotational compliance against a finite
element press (several beams, a rigid or a soft object, a compliant clamp), the levels
fitted through a ring, the fusion with the frequency, and the static probe on the twin."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from flexantenna.beam.fem import BeamMesh, element_matrices
from flexantenna.control.channels import (
    COMPLIANCE_FLOOR,
    LEVER_FLOOR,
    LoadLevel,
    StaticChannels,
    interpolated_level,
    levels_through_ring,
    load_level,
    static_channels,
)
from flexantenna.control.fusion import AGREE_SIGMAS, fuse_contact
from flexantenna.control.settings import STAGES, ExperimentSettings
from flexantenna.experiments.prepare import calibrated_params
from flexantenna.experiments.results import RunResult
from flexantenna.experiments.run import run_scenario
from flexantenna.experiments.scenario import Scenario
from flexantenna.params import BeamParams, SystemParams

RTOL_FEM = 1e-8
"""Hermite cubics are exact for a point load at a node: the press's reactions are the
closed form's to round-off (cond(K) ~ 1e8 at 12 elements)."""


def _press(
    beam: BeamParams,
    lc_m: float,
    k_obj: float,
    clamp: float,
    theta_rad: float,
    *,
    weight_n_per_m: float = 0.0,
    tip_weight_n: float = 0.0,
    touch_rad: float = 0.01,
) -> LoadLevel:
    """A finite element rod turned by ``theta_rad`` at the motor onto a spring ``k_obj``
    at ``lc_m`` (its surface where the undeformed rod is at ``touch_rad``), through a
    clamp of rotational compliance ``clamp``, its weight ``weight_n_per_m cos(theta)``
    across it (and a tip mass's ``tip_weight_n cos(theta)``): the clamp's moment and shear
    from the first element's stiffness, the free rod's weight taken out (as the controller
    does), the motor angle as given."""
    mesh = BeamMesh.build(beam, 12, extra_nodes_m=[lc_m])
    node = mesh.node_index(lc_m)
    dof = mesh.dof_v(node)
    z0 = touch_rad * lc_m
    weight = weight_n_per_m * math.cos(theta_rad) / beam.linear_density_kg_m

    def reactions(root_rad: float, k_spring: float = k_obj) -> tuple[float, float]:
        # The rod's root turned by root_rad; elastic DOFs q relative to that rigid turn.
        # Spring on the contact node: f = -k (root lc + q_c - z0) when pressing; the
        # weight pulls the other way.
        k = mesh.stiffness.copy()
        k[dof, dof] += k_spring
        load = -mesh.gravity_load_n(weight)
        load[mesh.dof_v(mesh.nodes_m.size - 1)] -= tip_weight_n * math.cos(theta_rad)
        load[dof] -= k_spring * (root_rad * lc_m - z0)
        q = np.linalg.solve(k, load)
        ke, _ = element_matrices(mesh.nodes_m[1], beam.flexural_rigidity_nm2, 1.0)
        # The rod's load on the clamp, as pressed, with the first element's own weight at
        # its root node (the clamp turns under the whole moment; in the levels it cancels
        # against the free rod's).
        translation = np.zeros(mesh.mass_full.shape[0])
        translation[0::2] = 1.0
        own = (mesh.mass_full @ translation)[0:2] * weight
        shear, moment = ke[0:2, 2:4] @ q[0:2] + own
        return float(shear), float(moment)

    free_shear, free_moment = reactions(0.0, 0.0)

    # The root's angle, with the clamp: root = theta - clamp * moment(root), linear in root.
    _, m0 = reactions(0.0)
    _, m1 = reactions(1.0)
    root = (theta_rad - clamp * m0) / (1.0 + clamp * (m1 - m0))
    shear, moment = reactions(root)
    return LoadLevel(moment - free_moment, 0.0, shear - free_shear, 0.0, theta_rad, 0.0, samples=1)


@pytest.mark.parametrize("lc_nd", [0.3, 0.8, 1.0])
@pytest.mark.parametrize("k_ratio", [math.inf, 0.2])
@pytest.mark.parametrize("clamp_ratio", [0.0, 0.05])
def test_the_channels_are_the_finite_element_press(
    beam: BeamParams, lc_nd: float, k_ratio: float, clamp_ratio: float
) -> None:
    """Lever arm, compliance and the object's stiffness from two presses of the same rod:
    a rigid object (a spring a million times stiffer than the rod at the contact) and one
    five times softer, a rigid and a compliant clamp."""
    L, ei = beam.length_m, beam.flexural_rigidity_nm2
    lc = lc_nd * L
    rod = 3 * ei / lc**3  # the rod's stiffness at the contact (N/m)
    k_obj = 1e6 * rod if math.isinf(k_ratio) else k_ratio * rod
    clamp = clamp_ratio * lc / (3 * ei)  # a share of the rod's rotational compliance
    a = _press(beam, lc, k_obj, clamp, 0.02)
    b = _press(beam, lc, k_obj, clamp, 0.03)
    assert b.force_n > a.force_n > 0 and b.torque_nm > a.torque_nm > 0
    ch = static_channels(a, b, ei, clamp_compliance_rad_per_nm=clamp)
    assert ch.lever_m == pytest.approx(lc, rel=RTOL_FEM)
    expected = lc / (3 * ei) + 1 / (k_obj * lc**2) + clamp
    assert ch.compliance_rad_per_nm == pytest.approx(expected, rel=RTOL_FEM)
    assert ch.object_compliance_m_per_n == pytest.approx(
        1 / k_obj, rel=1e-5, abs=RTOL_FEM * lc**3 / ei
    )
    if math.isinf(k_ratio):
        assert ch.contact_compliance_m == pytest.approx(lc, rel=1e-5)
    else:
        assert not ch.object_rigid
        assert ch.object_stiffness_n_per_m == pytest.approx(k_obj, rel=1e-5)


@pytest.mark.parametrize("lc_nd", [0.3, 0.8, 1.0])
def test_a_model_ei_known_only_to_a_percent_widens_the_compliance(
    beam: BeamParams, lc_nd: float
) -> None:
    """The finite element press of a rod whose EI is 1.5 % above the model's: with the
    model's EI taken as exact the compliance's contact is 1.5 % of lc short, several of its
    deviations; given the model's 1 % uncertainty, its deviation is lc times that and the
    error within two of it; the lever arm, blind to EI, is unchanged."""
    L, ei = beam.length_m, beam.flexural_rigidity_nm2
    lc = lc_nd * L
    stiffer = dataclasses.replace(beam, youngs_modulus_pa=1.015 * beam.youngs_modulus_pa)
    a = _press(stiffer, lc, 1e6 * 3 * ei / lc**3, 0.0, 0.02)
    b = _press(stiffer, lc, 1e6 * 3 * ei / lc**3, 0.0, 0.03)
    exact = static_channels(a, b, ei)
    known = static_channels(a, b, ei, flexural_rigidity_rel_std=0.01)
    assert exact.contact_compliance_m == pytest.approx(lc / 1.015, rel=1e-5)
    assert known.contact_compliance_m == exact.contact_compliance_m
    assert known.contact_compliance_std_m == pytest.approx(0.01 * lc / 1.015, rel=1e-3)
    assert abs(known.contact_compliance_m - lc) <= 2 * known.contact_compliance_std_m
    assert known.lever_m == exact.lever_m and known.lever_std_m == exact.lever_std_m
    assert known.object_compliance_std_m_per_n > exact.object_compliance_std_m_per_n


@pytest.mark.parametrize("lc_nd", [0.5, 1.0])
def test_the_rods_weight_is_given_back_to_the_compliance(beam: BeamParams, lc_nd: float) -> None:
    """Turned far against gravity (as the elevation is), the rod weighs less across it at
    the second load and sags less: the compliance reads short unless that is given back;
    the lever arm does not see it (the weight's share on the object acts at the contact)."""
    from flexantenna.control.channels import weight_shift_rad

    L, ei = beam.length_m, beam.flexural_rigidity_nm2
    lc = lc_nd * L
    k_obj = 1e6 * 3 * ei / lc**3
    w = 100 * beam.linear_density_kg_m * 9.81  # heavy, so the effect is plain
    a, b = (_press(beam, lc, k_obj, 0.0, th, weight_n_per_m=w, touch_rad=0.25) for th in (0.3, 0.6))
    plain = static_channels(a, b, ei)
    assert plain.lever_m == pytest.approx(lc, rel=RTOL_FEM)
    assert abs(plain.contact_compliance_m / lc - 1) > 1e-4
    shift = weight_shift_rad(lc, L, ei, w * math.cos(0.3), w * math.cos(0.6))
    given_back = static_channels(a, b, ei, weight_shift_rad=shift)
    assert given_back.contact_compliance_m == pytest.approx(lc, rel=1e-5)


@pytest.mark.parametrize("lc_nd", [0.3, 0.8])
def test_a_tip_mass_and_a_clamp_are_given_back_to_the_compliance(
    beam: BeamParams, lc_nd: float
) -> None:
    """A heavy tip mass's weight and a compliant clamp under the weight's moment: with
    both in the model, the compliance places the contact where it is; without them it
    does not."""
    from flexantenna.control.channels import weight_shift_rad

    L, ei = beam.length_m, beam.flexural_rigidity_nm2
    lc = lc_nd * L
    k_obj = 1e6 * 3 * ei / lc**3
    clamp = 0.02 * L / ei  # k L / EI = 50
    w = 30 * beam.linear_density_kg_m * 9.81
    p = 30 * 0.1 * beam.mass_kg * 9.81
    a, b = (
        _press(beam, lc, k_obj, clamp, th, weight_n_per_m=w, tip_weight_n=p, touch_rad=0.25)
        for th in (0.3, 0.6)
    )
    plain = static_channels(a, b, ei)
    assert abs(plain.contact_compliance_m / lc - 1) > 1e-3
    ca, cb = math.cos(0.3), math.cos(0.6)
    shift = weight_shift_rad(
        lc, L, ei, w * ca, w * cb,
        tip_weight_a_n=p * ca, tip_weight_b_n=p * cb, clamp_compliance_rad_per_nm=clamp,
    )  # fmt: skip
    given_back = static_channels(
        a, b, ei, weight_shift_rad=shift, clamp_compliance_rad_per_nm=clamp
    )
    assert given_back.contact_compliance_m == pytest.approx(lc, rel=1e-5)
    assert given_back.lever_m == pytest.approx(lc, rel=RTOL_FEM)


def test_a_soft_object_read_with_noise_is_resolved_or_bounded() -> None:
    """With the levels' errors, a compliance well above its deviation gives the stiffness;
    one within it, a lower bound that the true stiffness exceeds."""
    beam = BeamParams()
    ei, lc = beam.flexural_rigidity_nm2, 0.4 * beam.length_m
    for k_obj, resolved in ((30.0, True), (1e5, False)):
        a = _press(beam, lc, k_obj, 0.0, 0.02)
        b = _press(beam, lc, k_obj, 0.0, 0.03)
        noisy = [dataclasses.replace(x, force_std_n=1e-4, torque_std_nm=1e-5) for x in (a, b)]
        ch = static_channels(*noisy, ei)
        assert ch.object_rigid is not resolved
        assert ch.object_stiffness_min_n_per_m < k_obj
        if resolved:
            assert ch.object_stiffness_n_per_m == pytest.approx(k_obj, rel=0.05)


def test_levels_are_read_through_a_decaying_ring_and_a_creep() -> None:
    """The level at the window's middle, within its reported error: three signals sharing
    a ring (as the torque, the force and the angle of one window do), over 200 seeds; the
    reported error matches the spread of the errors."""
    ts, n, w = 1e-3, 300, 2 * math.pi * 64.0
    t = np.arange(n) * ts
    u = t - t[-1] / 2
    truth = np.array([0.05, 0.2, 0.3])
    z = []
    reported = []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        ring = np.exp(-6.0 * t) * np.cos(w * t + rng.uniform(0, 2 * np.pi))
        creep = 0.02 * u - 0.5 * u**2
        noise = np.array([5e-4, 15e-3, 1e-5])
        y = truth + np.outer(ring, [0.01, 0.03, 1e-4]) + np.outer(creep, [0.1, 0.3, 0.01])
        y = y + rng.standard_normal((n, 3)) * noise
        level, err = levels_through_ring(y, ts, w)
        z.append((level - truth) / err)
        reported.append(err / noise * math.sqrt(n))
    z_arr = np.asarray(z)
    assert np.mean(np.abs(z_arr) <= 2.0, axis=0) == pytest.approx(0.95, abs=0.05)
    assert np.std(z_arr, axis=0) == pytest.approx(1.0, abs=0.2)
    # A constant of white noise alone: the mean's error, near noise / sqrt(n) (the creep
    # and the ring's columns widen it a little).
    assert np.all(np.asarray(reported) > 0.9) and np.all(np.asarray(reported) < 3.0)


@pytest.mark.parametrize("lc_nd", [0.3, 0.8])
@pytest.mark.parametrize("weighs", [False, True])
def test_the_slopes_along_a_turn_are_the_finite_element_press(
    beam: BeamParams, lc_nd: float, weighs: bool
) -> None:
    """A quasi-static turn of the finite element rod onto a rigid object (0.02 to 0.05 rad
    on a smoothstep, 150 samples), a ring on the torque and the shear at another ratio than
    the lever arm's, its frequency somewhere in a band four times wide, the rod's weight
    across it or not: the slopes give the lever arm and the compliance's contact point to
    1e-4 of ``lc``, the object rigid."""
    from flexantenna.control.ramp import ramp_channels
    from flexantenna.control.retract import smoothstep

    L, ei = beam.length_m, beam.flexural_rigidity_nm2
    lc = lc_nd * L
    k_obj = 1e6 * 3 * ei / lc**3
    q = 9.81 * beam.linear_density_kg_m if weighs else 0.0
    n, dt = 150, 1e-3
    theta = np.array([0.02 + 0.03 * smoothstep(x) for x in np.linspace(0.0, 1.0, n)])
    levels = [_press(beam, lc, k_obj, 0.0, th, weight_n_per_m=q) for th in theta]
    torque = np.array([x.torque_nm for x in levels])
    force = np.array([x.force_n for x in levels])
    w = 2 * math.pi * 40.0
    ring = 0.05 * np.ptp(torque) * np.cos(w * np.arange(n) * dt + 0.3)
    torque, force = torque + ring, force + 0.7 * ring / lc
    static, start, end = ramp_channels(
        torque, force, theta, dt, (0.5 * w, 2.0 * w), ei, length_m=L, weight_n_per_m=q
    )
    assert static.lever_m == pytest.approx(lc, rel=1e-4)
    assert static.contact_compliance_m == pytest.approx(lc, rel=1e-4)
    assert static.object_rigid
    assert end.force_n > start.force_n  # (the heavy rod's weight may pull it off at first)


@pytest.mark.parametrize("lc_m", [0.15, 0.42])
@pytest.mark.parametrize("times_s", [(0.0, 0.8, 2.0), (-0.15, 1.1, 1.6)])
def test_the_hold_measured_again_cancels_a_linear_drift(
    lc_m: float, times_s: tuple[float, float, float]
) -> None:
    """Two loads on a contact at ``lc_m`` read by a sensor whose biases drift linearly in
    time: the lever arm between the hold's load and the press is off by the drift, and
    exact (to round-off) once the hold, measured before and after the press, is
    interpolated to the press's instant; the interpolated level's deviation is the
    weighted sum of the two's."""
    t_a, t_b, t_again = times_s
    rate_n_s, rate_nm_s = 2e-3, -2e-4

    def read(force_n: float, t_s: float, std_n: float) -> LoadLevel:
        return LoadLevel(
            force_n * lc_m + rate_nm_s * t_s, 1e-2 * std_n, force_n + rate_n_s * t_s, std_n,
            force_n / 20.0, 1e-5, samples=300, torque_force_corr=0.3, torque_angle_corr=-0.2,
        )  # fmt: skip

    hold, press, again = read(0.15, t_a, 2e-3), read(0.6, t_b, 2e-3), read(0.15, t_again, 1e-3)
    ei = 0.0377
    drifted = static_channels(hold, press, ei)
    assert abs(drifted.lever_m / lc_m - 1.0) > 2e-3  # several times the lever's noise
    fraction = (t_b - t_a) / (t_again - t_a)
    level = interpolated_level(hold, again, fraction)
    fixed = static_channels(level, press, ei)
    assert fixed.lever_m == pytest.approx(lc_m, rel=1e-12)
    assert level.samples == 600
    expected = math.hypot((1 - fraction) * 2e-3, fraction * 1e-3)
    assert level.force_std_n == pytest.approx(expected, rel=1e-12)
    assert interpolated_level(hold, again, 0.0) == dataclasses.replace(hold, samples=600)
    with pytest.raises(ValueError, match="fraction"):
        interpolated_level(hold, again, 1.5)


@pytest.mark.parametrize(("compliance", "lever_m"), [(0.3, 0.12), (4.0, 0.4)])
def test_a_load_that_fluctuates_along_the_compliance_is_weighed_by_its_covariance(
    compliance: float, lever_m: float
) -> None:
    """Two windows in which the load fluctuates (a common white term moving the torque,
    the force and the angle along the compliance and the lever arm) over small
    independent noise: the ratios' reported deviations, which take in the levels'
    covariance, match their spread over 300 realisations; taken apart (the correlations
    dropped) they would be several times too wide."""
    rng = np.random.default_rng(11)
    n, dt, w = 300, 1e-3, 2 * math.pi * 30.0

    def window(torque_nm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        common = 1e-3 * rng.standard_normal(n)
        torque = torque_nm + common + 1e-4 * rng.standard_normal(n)
        force = (torque_nm + common) / lever_m + 1e-4 * rng.standard_normal(n)
        angle = compliance * (torque_nm + common) + compliance * 1e-4 * rng.standard_normal(n)
        return torque, force, angle

    got, apart = [], []
    for _ in range(300):
        a, b = load_level(*window(0.05), dt, w), load_level(*window(0.08), dt, w)
        got.append(static_channels(a, b, 1.0))
        a0, b0 = (
            dataclasses.replace(x, torque_force_corr=0.0, torque_angle_corr=0.0) for x in (a, b)
        )
        apart.append(static_channels(a0, b0, 1.0))
    # The lever arm's deviation carries a floor for what the fits do not see; taken off.
    floors = {"compliance_rad_per_nm": COMPLIANCE_FLOOR, "lever_m": LEVER_FLOOR}
    for value, std in (
        ("compliance_rad_per_nm", "compliance_std_rad_per_nm"),
        ("lever_m", "lever_std_m"),
    ):
        values = np.array([getattr(c, value) for c in got])
        spread = float(np.std(values))

        def reported(chans: list[StaticChannels], value: str = value, std: str = std) -> float:
            s = np.array([getattr(c, std) for c in chans])
            v = np.array([getattr(c, value) for c in chans])
            return float(np.mean(np.sqrt(np.maximum(s**2 - (floors[value] * v) ** 2, 0.0))))

        assert reported(got) == pytest.approx(spread, rel=0.15)
        assert reported(apart) > 2.5 * spread
    mean = float(np.mean([c.compliance_rad_per_nm for c in got]))
    assert mean == pytest.approx(compliance, rel=1e-3)


def _peaked_table() -> tuple[np.ndarray, np.ndarray]:
    """A ``w1(lc)`` like the rod's: rising, a flat peak at 0.8, falling (rad/s)."""
    lc = np.linspace(0.01, 0.475, 1000)
    return lc, 400.0 - 2.0e4 * (lc - 0.38) ** 2


def test_the_static_channels_choose_the_branch_and_carry_the_peak() -> None:
    lc, w1 = _peaked_table()
    w_meas = float(np.interp(0.3, lc, w1))  # branches at 0.30 and 0.46
    for lever, expected in ((0.30, 0.30), (0.46, 0.46)):
        f = fuse_contact(
            lc, w1, frequency_rad_s=w_meas, frequency_std_rad_s=0.4,
            lever_m=lever + 0.002, lever_std_m=0.005,
        )  # fmt: skip
        assert f.contact_m == pytest.approx(expected, abs=1e-3)
        assert f.agree and f.channels == ("frequency", "lever")
    # At the peak the frequency says little: the lever arm and the compliance carry it,
    # with their combined deviation.
    f = fuse_contact(
        lc, w1, frequency_rad_s=400.0, frequency_std_rad_s=0.4,
        lever_m=0.381, lever_std_m=0.003, compliance_m=0.379, compliance_std_m=0.001,
    )  # fmt: skip
    combined = 1 / math.sqrt(1 / 0.003**2 + 1 / 0.001**2)
    weighted = (0.381 / 0.003**2 + 0.379 / 0.001**2) * combined**2
    assert f.contact_m == pytest.approx(weighted, abs=2e-4)
    assert f.uncertainty_m == pytest.approx(combined, rel=0.3)
    assert f.uncertainty_m <= 0.001
    # Two channels far apart: the fusion says they disagree.
    f = fuse_contact(lc, w1, lever_m=0.30, lever_std_m=0.001, compliance_m=0.32,
                     compliance_std_m=0.001)  # fmt: skip
    assert not f.agree and max(map(abs, f.normalized_residuals)) > AGREE_SIGMAS
    # No channel, no estimate; a bad table is refused.
    assert math.isnan(fuse_contact(lc, w1).contact_m)
    with pytest.raises(ValueError, match="increase"):
        fuse_contact(lc[::-1], w1, lever_m=0.3, lever_std_m=0.01)


@pytest.mark.parametrize("softness_m3", [2e-5, 2e-4])
def test_a_compliance_that_may_hold_a_soft_object_is_integrated_over_it(
    softness_m3: float,
) -> None:
    """With an allowance for an unresolved object's compliance, the compliance's
    likelihood is the Gaussian integrated over the offsets ``[0, softness / lc^2]``: the
    estimate from the lever arm and the compliance against a quadrature of that integral
    on a fine grid (a second route), and its spread at least the offsets' own; without
    the allowance the Gaussian's estimate is unchanged."""
    lc, w1 = _peaked_table()
    lever, lever_std, comp, comp_std = 0.400, 0.002, 0.404, 0.0003
    f = fuse_contact(
        lc, w1, lever_m=lever, lever_std_m=lever_std, compliance_m=comp,
        compliance_std_m=comp_std, compliance_softness_m3=softness_m3,
    )  # fmt: skip
    x = np.linspace(0.38, 0.42, 4001)
    offsets = np.linspace(0.0, 1.0, 2001)[None, :] * (softness_m3 / x**2)[:, None]
    gauss = np.exp(-0.5 * ((comp - x[:, None] - offsets) / comp_std) ** 2).mean(axis=1)
    post = gauss * np.exp(-0.5 * ((x - lever) / lever_std) ** 2)
    assert f.contact_m == pytest.approx(float(x[np.argmax(post)]), abs=2e-5)
    assert f.uncertainty_m >= softness_m3 / f.contact_m**2 / math.sqrt(12) * 0.5
    assert f.agree
    plain = fuse_contact(lc, w1, lever_m=lever, lever_std_m=lever_std, compliance_m=comp,
                         compliance_std_m=comp_std)  # fmt: skip
    assert plain.contact_m == pytest.approx(comp, abs=1e-4)  # the compliance dominates
    assert abs(f.contact_m - comp) > abs(plain.contact_m - comp)


PROBE = ExperimentSettings(
    force_n=0.1, probe_force_n=0.6, probe_average_s=0.3, release_at_end=False
)  # (the probe's tests read the contact the run ends on)


@pytest.fixture(scope="module")
def calibrated() -> SystemParams:
    params, _ = calibrated_params(SystemParams())
    return params


_PROBE_RUNS: dict[tuple[SystemParams, str, float], RunResult] = {}


def _probe_run(params: SystemParams, axis: str, lc: float) -> RunResult:
    """The probe's run of one scenario (seed 2), once per process (two tests read it)."""
    key = (params, axis, lc)
    if key not in _PROBE_RUNS:
        scenario = Scenario(axis=axis, contact_nd=lc, seed=2)  # type: ignore[arg-type]
        _PROBE_RUNS[key] = run_scenario(params, scenario, settings=PROBE)
    return _PROBE_RUNS[key]


@pytest.mark.parametrize(("axis", "lc"), [("azimuth", 0.8), ("elevation", 0.3)])
def test_the_probe_places_the_contact_beside_the_peak_and_near_the_clamp(
    calibrated: SystemParams, axis: str, lc: float
) -> None:
    """On the twin: the fused estimate within a millimetre and within three of its
    deviations, the three channels fused and in agreement, the object rigid, the force
    held at its target; at lc 0.8 the frequency alone is off by several millimetres."""
    r = _probe_run(calibrated, axis, lc)
    m = r.metrics
    assert m.final_state == "completed" and m.estimate_source == "fused"
    assert m.fused_channels == "frequency;lever;compliance" and m.channels_agree
    assert abs(m.contact_error_mm) <= min(1.0, 3 * m.contact_uncertainty_mm)
    assert m.object_rigid and math.isnan(m.object_stiffness_n_per_m)
    assert abs(m.force_error_pct) < 2.0
    assert 0.7 < m.estimate_ready_s < 3.0  # the hold's window, then the press
    stage = r.series["stage"]
    assert np.any(stage == STAGES.index("probe")) and STAGES.index("probe") == len(STAGES) - 1


def test_near_the_clamp_the_probe_unloads_instead(calibrated: SystemParams) -> None:
    """At lc 0.15 the hold's push already presses near its cap (the rod is stiff there),
    so the probe's second load is a lighter one: the press unloads to well below the
    hold's load, the contact stays, the channels agree, and the contact comes within a
    millimetre and three of its deviations."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.probe import UNLOAD_FLOOR
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin, place_cylinder

    settings = dataclasses.replace(PROBE, force_n=0.05)
    obj = place_cylinder(calibrated, "elevation", 0.15, theta_e_rad=0.08)
    twin = DigitalTwin(calibrated, [obj], seed=3)
    sup = Supervisor(controller_config(calibrated), settings, axis="elevation")
    run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, settings))
    # (Only the probe is checked: stage 3 at 0.05 N this near the clamp may end
    # `target_not_reached` on its stick-slip, a decision on its band's edge.)
    ch = sup.channels
    assert ch is not None and sup.final_state in ("completed", "target_not_reached")
    hold, press = abs(ch.hold.force_n), abs(ch.press.force_n)
    assert UNLOAD_FLOOR * hold * 0.9 < press < 0.8 * hold
    assert ch.fusion.agree and ch.static.object_rigid
    truth = 0.15 * calibrated.beam.length_m
    error = ch.fusion.contact_m - truth
    assert abs(error) <= min(1e-3, 3 * ch.fusion.uncertainty_m)


def test_a_tip_mass_and_a_clamp_in_the_model_bring_back_the_frequency_and_the_compliance(
    declared_and_hidden: Callable[..., tuple[SystemParams, SystemParams]],
) -> None:
    """A rod with a tip mass of 10 % of its own and a clamp of kL/EI = 100 at lc 0.78:
    with both in the controller's model (and so in the twin), the three channels agree and
    the contact comes within a millimetre and three of its deviations, the frequency
    within a few; with the nominal model the clamp's compliance reads as the object's, and
    the lever arm alone places the contact."""
    declared, nominal = declared_and_hidden(SystemParams())
    scenario = Scenario(axis="azimuth", contact_nd=0.78, seed=2)
    m = run_scenario(declared, scenario, settings=PROBE).metrics
    assert m.final_state == "completed" and m.estimate_source == "fused"
    assert m.fused_channels == "frequency;lever;compliance" and m.channels_agree
    assert abs(m.contact_error_mm) <= min(1.0, 3 * m.contact_uncertainty_mm)
    assert abs(m.contact_frequency_mm - m.contact_true_mm) < 5.0
    off = run_scenario(nominal, scenario, settings=PROBE).metrics
    assert off.final_state == "completed"
    assert off.estimate_source == "lever arm (compliant object)"
    assert off.contact_compliance_mm - off.contact_true_mm > 5.0
    assert abs(off.contact_error_mm) <= 3 * off.contact_uncertainty_mm


def test_the_probe_reads_a_soft_objects_stiffness(calibrated: SystemParams) -> None:
    """A 300 N/m object at lc 0.4: its stiffness within 15 %, the contact from the lever
    arm alone (the ring's frequency and the compliance both hold the object's)."""
    from flexantenna.twin import place_cylinder

    obj = place_cylinder(calibrated, "azimuth", 0.4, theta_e_rad=0.08)
    soft = dataclasses.replace(obj, stiffness_n_m=300.0)
    assert soft.stiffness_n_m == 300.0
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin

    twin = DigitalTwin(calibrated, [soft], seed=3)
    sup = Supervisor(controller_config(calibrated), PROBE, axis="azimuth")
    run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, PROBE))
    ch = sup.channels
    assert ch is not None and sup.final_state == "completed"
    assert not ch.static.object_rigid
    assert ch.static.object_stiffness_n_per_m == pytest.approx(300.0, rel=0.15)
    assert ch.fusion.channels == ("lever",)
    assert sup.estimate_source == "lever arm (compliant object)"
    L = calibrated.beam.length_m
    assert abs(ch.fusion.contact_m - 0.4 * L) <= 3 * ch.fusion.uncertainty_m


def test_a_soft_object_read_as_rigid_is_allowed_for_when_declared(calibrated: SystemParams) -> None:
    """A 1000 N/m object at lc 0.95, where its compliance is 0.3 % of the rod's: the probe
    reads it as rigid, and the compliance places it beyond.  With
    ``probe_softest_object_n_per_m = 100`` the same press (the same data: the fusion comes
    after it) is fused allowing for an object that soft: a wider deviation, the estimate
    drawn back towards the lever arm, and the contact within three of its deviations
    (the lever arm's precision, 2 mm here, is then what places it)."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin, place_cylinder

    obj = dataclasses.replace(
        place_cylinder(calibrated, "azimuth", 0.95, theta_e_rad=0.08), stiffness_n_m=1000.0
    )
    fused = {}
    for softest in (math.inf, 100.0):
        settings = dataclasses.replace(PROBE, probe_softest_object_n_per_m=softest)
        twin = DigitalTwin(calibrated, [obj], seed=3)
        sup = Supervisor(controller_config(calibrated), settings, axis="azimuth")
        run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, settings))
        assert sup.channels is not None and sup.final_state == "completed"
        assert sup.channels.static.object_rigid
        fused[softest] = sup.channels
        true_m = float(np.median(twin.ground_truth().contact_point_m[-500:, 0]))
    rigid, allowed = fused[math.inf], fused[100.0]
    assert allowed.static == rigid.static
    assert allowed.fusion.uncertainty_m > rigid.fusion.uncertainty_m
    error = allowed.fusion.contact_m - true_m
    assert abs(error) <= 3 * allowed.fusion.uncertainty_m
    assert allowed.fusion.contact_m < rigid.fusion.contact_m  # drawn back from beyond


def test_measuring_the_hold_again_narrows_the_lever_arm_later(calibrated: SystemParams) -> None:
    """The same soft object, the same noise, the hold's load measured again for 0.3 s once
    back at it: the hold's level holds both measurements, its force deviation and the
    lever arm's shrink, the estimate is ready later by at least that measurement, and
    the contact lies within three of its deviations."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin, place_cylinder

    obj = dataclasses.replace(
        place_cylinder(calibrated, "azimuth", 0.5, theta_e_rad=0.08), stiffness_n_m=300.0
    )
    channels = {}
    for again_s in (0.0, 0.3):
        settings = dataclasses.replace(PROBE, probe_return_average_s=again_s)
        twin = DigitalTwin(calibrated, [obj], seed=4)
        sup = Supervisor(controller_config(calibrated), settings, axis="azimuth")
        run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, settings))
        assert sup.channels is not None and sup.final_state == "completed"
        channels[again_s] = sup.channels
        true_m = float(np.median(twin.ground_truth().contact_point_m[-500:, 0]))
    once, twice = channels[0.0], channels[0.3]
    assert twice.hold.samples >= once.hold.samples + round(0.3 / calibrated.control.sample_time_s)
    assert twice.hold.force_std_n < 0.8 * once.hold.force_std_n
    assert twice.static.lever_std_m < once.static.lever_std_m
    assert twice.ready_s >= once.ready_s + 0.3
    assert not twice.static.object_rigid and twice.fusion.channels == ("lever",)
    assert abs(twice.fusion.contact_m - true_m) <= 3 * twice.fusion.uncertainty_m


def test_the_probe_along_its_turn_is_ready_sooner(calibrated: SystemParams) -> None:
    """The same press at lc 0.78 (the peak of ``w1``), measured along its turn rather than
    at two settled loads: the contact within a millimetre and three of its deviations,
    the object rigid, the channels agreeing, and the estimate ready sooner than the two
    loads'."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin, place_cylinder

    obj = place_cylinder(calibrated, "azimuth", 0.78, theta_e_rad=0.08)
    ready = {}
    for ramp in (False, True):
        settings = dataclasses.replace(PROBE, probe_ramp=ramp)
        twin = DigitalTwin(calibrated, [obj], seed=2)
        sup = Supervisor(controller_config(calibrated), settings, axis="azimuth")
        run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, settings))
        ch = sup.channels
        assert ch is not None and sup.final_state == "completed"
        ready[ramp] = ch.ready_s
        true_m = float(np.median(twin.ground_truth().contact_point_m[-500:, 0]))
    assert ch.static.object_rigid and ch.fusion.agree
    assert abs(ch.fusion.contact_m - true_m) <= min(1e-3, 3 * ch.fusion.uncertainty_m)
    assert ready[True] < ready[False] - 0.2


def test_a_press_designed_from_a_hold_still_bouncing_stays_bounded() -> None:
    """A hold of 0.12 s ends while the rod still bounces at lc 0.95: its force per radian
    says nothing and its estimate lies beyond the rod.  The press's turn stays within what
    the rigid rod at its tip needs (once it was 7 rad, which the drive stopped following
    short of the force cap, until the run timed out); the run completes and the estimate
    is ready within half a second of the impact, within 2 mm."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.twin import DigitalTwin, place_cylinder

    base = SystemParams()
    base = dataclasses.replace(base, control=dataclasses.replace(base.control, window_s=0.12))
    settings = dataclasses.replace(
        PROBE, probe_ramp=True, probe_speed_rad_s=2.5, probe_settle_s=0.03, probe_move_s=0.03
    )
    params, _ = calibrated_params(base, settings)
    twin = DigitalTwin(params, [place_cylinder(params, "azimuth", 0.95, theta_e_rad=0.08)], seed=1)
    sup = Supervisor(controller_config(params), settings, axis="azimuth")
    run_on_backend(twin, sup, max_time_s=max_run_time_s(params, settings))
    assert sup.final_state == "completed" and sup.channels is not None
    log = sup.log.arrays()
    probe = log["stage"] == STAGES.index("probe")
    hold = log["stage"] == STAGES.index("hold")
    ei, L = params.beam.flexural_rigidity_nm2, params.beam.length_m
    rigid_turn = settings.probe_force_n * L**2 / (3 * ei)  # the rigid rod at its tip
    turn = np.ptp(log["reference_rad"][probe])
    assert turn <= 1.5 * rigid_turn
    assert sup.channels.ready_s - log["time_s"][hold][0] < 0.5
    true_m = float(np.median(twin.ground_truth().contact_point_m[-500:, 0]))
    assert abs(sup.channels.fusion.contact_m - true_m) < 2e-3


def test_a_probe_window_too_short_to_fit_leaves_the_holds_estimate(
    calibrated: SystemParams,
) -> None:
    """The hold's load measured again for a millisecond (one sample): the probe's job has
    nothing to fit, and the run goes on with the hold's estimate, instead of raising in
    the loop (it once did)."""
    settings = dataclasses.replace(PROBE, probe_return_average_s=0.001)
    r = run_scenario(
        calibrated, Scenario(axis="azimuth", contact_nd=0.5, seed=2), settings=settings
    )
    assert r.metrics.final_state == "completed"
    assert r.metrics.estimate_source not in ("fused", "lever arm (compliant object)")


@pytest.mark.parametrize("kind", ["nan", "frozen", "missed_deadline"])
def test_a_fault_during_the_probe_ends_the_run_safely(calibrated: SystemParams, kind: str) -> None:
    """The probe is guarded as every stage after the tare is: a sensor that reads NaN or
    freezes, or a stalled loop, in the middle of the press stops the run through the
    retract, the rod out of contact and at rest, with no estimate from the probe."""
    from flexantenna.control.loop import run_on_backend
    from flexantenna.control.supervisor import Supervisor
    from flexantenna.experiments.prepare import controller_config, max_run_time_s
    from flexantenna.faults import Fault, FaultyBackend
    from flexantenna.twin import DigitalTwin, place_cylinder

    obj = place_cylinder(calibrated, "azimuth", 0.8, theta_e_rad=0.08)
    config = controller_config(calibrated)

    def run(faults: list[Fault]) -> tuple[Supervisor, DigitalTwin]:
        twin = DigitalTwin(calibrated, [obj], seed=2)
        sup = Supervisor(config, PROBE, axis="azimuth")
        limit = max_run_time_s(calibrated, PROBE)
        run_on_backend(FaultyBackend(twin, faults), sup, max_time_s=limit)
        return sup, twin

    clean = _probe_run(calibrated, "azimuth", 0.8).series  # the same run without a fault
    t_probe = clean["time_s"][clean["stage"] == STAGES.index("probe")]
    middle = float(0.5 * (t_probe[0] + t_probe[-1]))
    duration_s = 0.005 if kind == "nan" else 0.2
    sup, twin = run([Fault(kind, middle, duration_s)])  # type: ignore[arg-type]
    assert sup.final_state != "completed" and sup.trip is not None
    assert sup.trip.time_s == pytest.approx(middle, abs=0.1)
    assert sup.channels is None  # the probe did not end: no estimate from it
    truth = twin.ground_truth()
    assert not truth.in_contact[-1].any()
    assert np.ptp(truth.motor_angle_rad[-20:], axis=0).max() < 1e-4
    after = truth.time_s > sup.trip.time_s
    assert float(np.max(truth.contact_force_n[after])) < PROBE.force_limit_n


def test_run_probe_option_prints_the_channels(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``flexantenna run --probe N``: the channels in the printout and the summary, the
    probe's figure; a press beyond the force limit is refused in one line."""
    from flexantenna.cli import main

    argv = ["run", "--contact", "0.6", "--force", "0.1", "--probe", "0.5", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "lever arm" in out and "compliance" in out and "object          rigid" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["fused_channels"] == "frequency;lever;compliance"
    assert summary["estimate_source"] == "fused" and summary["object_rigid"] is True
    assert abs(summary["contact_error_mm"]) <= 1.0
    assert (tmp_path / "probe_static_press.png").read_bytes()[:4] == b"\x89PNG"
    bad = ["run", "--probe", "2", "--out", str(tmp_path / "bad")]
    assert main(bad) != 0
    err = capsys.readouterr().err
    assert "probe_force_n=2.0" in err and "force_limit_n" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("elevation_rad", [0.0, 0.4])
def test_the_measured_load_takes_off_a_declared_tip_masss_weight(elevation_rad: float) -> None:
    """A rod at rest on the elevation with a tip mass as heavy as itself (declared, so the
    twin has it): the shear and the coupling torque, less the weight the controller
    knows, read zero to the sensor's resolution; the tip's weight alone would be more than
    twice that."""
    from flexantenna.control.measure import measure
    from flexantenna.twin import DigitalTwin

    beam = SystemParams().beam
    tip = beam.mass_kg
    p = SystemParams(beam=dataclasses.replace(beam, tip_mass_kg=tip))
    quiet = dataclasses.replace(
        p.twin.sensor, noise_force_n=(0.0, 0.0, 0.0), noise_torque_nm=0.0, bias_force_n=0.0,
        bias_torque_nm=0.0, drift_force_n_per_sqrt_s=0.0, drift_torque_nm_per_sqrt_s=0.0,
    )  # fmt: skip
    p = dataclasses.replace(p, twin=dataclasses.replace(p.twin, sensor=quiet))
    sample = DigitalTwin(p, [], seed=1, initial_angles_rad=(0.0, elevation_rad)).reset()
    m = measure(sample, (0.0, elevation_rad), (0.0,) * 6, 1, p)
    force_step, torque_step = max(quiet.resolution_force_n), quiet.resolution_torque_nm
    tip_weight = tip * p.gravity_m_s2 * math.cos(elevation_rad)
    assert abs(m.force_c) <= force_step < 0.5 * tip_weight
    assert abs(m.torque_c) <= torque_step < 0.5 * tip_weight * beam.length_m
