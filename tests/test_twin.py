"""The digital twin: validation against exact solutions (issue C, item 7)."""

from __future__ import annotations

import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from flexantenna.backend import Backend, coupling_torques_nm
from flexantenna.beam.exact import exact_frequencies
from flexantenna.errors import UserError
from flexantenna.params import (
    BeamParams,
    MotorParams,
    RodParams,
    SensorParams,
    SystemParams,
    TwinParams,
)
from flexantenna.twin import Cylinder, DigitalTwin, place_cylinder, twin_frequencies_nd
from flexantenna.twin.plane import PlaneModel

RTOL_FREQ = 1e-3  # issue C: within 0.1 % of exact
RTOL_EIGH_LOWEST = 1e-7
"""Two eigen-solves of the rod's mesh (cond(K) ~ 6e9) compared: the lowest frequency
carries up to eps cond(K) / 2 ~ 7e-7 of round-off (first-order bound); across OpenBLAS
kernels the exact sqrt(EI / rho) scaling came out 1.7e-10 to 1.1e-9 off.  A wrong rod
(the controller's instead of the twin's) is 7 % off."""
PAPER_NOTES_W1 = {
    0.3: 5.9945,
    0.4: 7.5413,
    0.5: 9.8696,
    0.6: 13.5648,
    0.7: 19.1292,
    0.8: 21.9266,
    0.9: 18.8923,
}


def _ideal(params: SystemParams, **twin_changes: object) -> SystemParams:
    twin = dataclasses.replace(params.twin, sensor=SensorParams.ideal(), **twin_changes)
    return dataclasses.replace(params, twin=twin)


def test_free_rod_frequencies(beam: BeamParams) -> None:
    w = twin_frequencies_nd(SystemParams(beam=beam))
    assert np.allclose(w, exact_frequencies(None), rtol=RTOL_FREQ)
    assert np.allclose(w, [3.5160, 22.0345, 61.697], rtol=RTOL_FREQ)


@pytest.mark.parametrize("lc", sorted(PAPER_NOTES_W1))
def test_pinned_rod_first_frequency(beam: BeamParams, lc: float) -> None:
    w1 = twin_frequencies_nd(SystemParams(beam=beam), lc)[0]
    assert w1 == pytest.approx(PAPER_NOTES_W1[lc], rel=RTOL_FREQ)


def test_convergence_over_the_element_count() -> None:
    errors = []
    for n in (4, 8, 16):
        p = SystemParams(twin=TwinParams(rod=RodParams(n_elements=n)))
        errors.append(abs(twin_frequencies_nd(p)[2] / exact_frequencies(None)[2] - 1))
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] > 10  # h^4


def test_static_tip_load_and_gravity_sag(beam: BeamParams) -> None:
    plane = PlaneModel(beam, MotorParams(), RodParams())
    K = plane.mesh.stiffness
    P = 0.02
    tip = plane.mesh.shape_vector(beam.length_m)
    w = np.linalg.solve(K, P * tip)
    assert tip @ w == pytest.approx(
        P * beam.length_m**3 / (3 * beam.flexural_rigidity_nm2), rel=1e-9
    )
    g = 9.81
    sag = np.linalg.solve(K, g * plane.b_g[1:])
    L, EI, q = beam.length_m, beam.flexural_rigidity_nm2, beam.linear_density_kg_m * g
    x = plane.mesh.nodes_m[1:]
    assert np.allclose(sag[0::2], -q * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI), rtol=1e-9)


def test_energy_is_conserved_without_damping_or_friction(beam: BeamParams) -> None:
    """The exact (matrix-exponential) step conserves energy to round-off."""
    motor = MotorParams(viscous_friction_nm_s=0.0, dead_zone_v=0.0)
    params = dataclasses.replace(
        SystemParams(beam=beam, azimuth=motor, gravity_m_s2=0.0),
        twin=TwinParams(rod=RodParams(damping_ratio=0.0), sensor=SensorParams.ideal()),
    )
    twin = DigitalTwin(params)
    plane = twin.planes[0]
    x0 = np.zeros(plane.n_x)
    # Initial condition: the static shape of a tip load, plus a spin of the base.
    tip = plane.mesh.shape_vector(beam.length_m)
    x0[1 : plane.nq] = np.linalg.solve(plane.mesh.stiffness, 0.01 * tip)
    x0[plane.nq] = 0.2
    twin.set_state("azimuth", x0)
    e0 = twin.energy_j()[0]
    h0 = twin.angular_momentum_nms()[0]
    for _ in range(3000):
        twin.step(0.0, 0.0)
    assert twin.energy_j()[0] == pytest.approx(e0, rel=1e-9)
    # No torque acts about the motor axis: its angular momentum is conserved too, while
    # the base keeps turning and the rod keeps vibrating.
    assert twin.angular_momentum_nms()[0] == pytest.approx(h0, rel=1e-9)
    assert abs(h0) > 0 and twin.ground_truth().motor_angle_rad[-1, 0] > 0.1


def _push_and_hold(
    params: SystemParams, axis: str, lc: float, seconds: float = 2.0
) -> tuple[DigitalTwin, np.ndarray]:
    obj = place_cylinder(params, axis, lc, theta_e_rad=0.02)  # type: ignore[arg-type]
    twin = DigitalTwin(params, [obj])
    torques = []
    n_push = 600
    for k in range(n_push + int(seconds / params.control.sample_time_s)):
        # Push with a voltage beyond the dead zone, then drop below it: the motor sticks.
        v = 0.7 if k < n_push else 0.3
        voltages = (v, 0.0) if axis == "azimuth" else (0.0, v)
        s = twin.step(*voltages)
        if k >= n_push:
            torques.append(coupling_torques_nm(s.ft)[0 if axis == "azimuth" else 1])
    return twin, np.asarray(torques)


@pytest.mark.parametrize("lc", [0.4, 0.8])
@pytest.mark.parametrize("axis", ["azimuth", "elevation"])
def test_rod_pushed_into_a_rigid_object_rings_at_the_pinned_frequency(axis: str, lc: float) -> None:
    params = _ideal(SystemParams())
    twin, torque = _push_and_hold(params, axis, lc)
    truth = twin.ground_truth()
    plane = 0 if axis == "azimuth" else 1
    assert truth.first_contact_s[plane] is not None
    assert truth.in_contact[-1, plane] and truth.contact_force_n[-1, plane] > 0
    assert truth.contact_point_m[-1, plane] == pytest.approx(lc * params.beam.length_m, rel=1e-9)
    ts = params.control.sample_time_s
    y = torque - torque.mean()
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freqs = np.fft.rfftfreq(y.size, ts)
    k = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[k - 1 : k + 2])
    peak_hz = freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])
    expected_hz = exact_frequencies(lc)[0] / (2 * math.pi * params.beam.scales.time_s)
    assert peak_hz == pytest.approx(expected_hz, rel=0.01)


def test_other_beam_rings_at_its_pinned_frequency() -> None:
    beam = BeamParams(length_m=0.6, linear_density_kg_m=4e-3, youngs_modulus_pa=1.4e11)
    params = _ideal(SystemParams(beam=beam))
    _, torque = _push_and_hold(params, "azimuth", 0.6)
    y = torque - torque.mean()
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freqs = np.fft.rfftfreq(y.size, params.control.sample_time_s)
    expected_hz = exact_frequencies(0.6)[0] / (2 * math.pi * beam.scales.time_s)
    assert freqs[np.argmax(spectrum[1:]) + 1] == pytest.approx(expected_hz, rel=0.02)


def test_static_push_reads_force_times_contact_point() -> None:
    """At rest against the object, the coupling torque is F l_c (plus the rod's weight)."""
    params = _ideal(SystemParams(gravity_m_s2=0.0))
    twin, torque = _push_and_hold(params, "azimuth", 0.7, seconds=1.5)
    truth = twin.ground_truth()
    # Same window for both: the rod still rings a little (modal damping 0.5 %).
    f = truth.contact_force_n[-500:, 0].mean()
    assert torque[-500:].mean() == pytest.approx(f * 0.7 * params.beam.length_m, rel=2e-3)


def test_gravity_torque_at_rest_in_elevation() -> None:
    params = _ideal(SystemParams())
    for angle in (0.0, 0.5):
        twin = DigitalTwin(params, initial_angles_rad=(0.0, angle))
        for _ in range(1500):
            s = twin.step(0.0, 0.0)
        beam = params.beam
        expected = 0.5 * beam.mass_kg * 9.81 * beam.length_m * math.cos(angle)
        assert coupling_torques_nm(s.ft)[1] == pytest.approx(expected, rel=2e-3)
        assert s.ft[2] == pytest.approx(beam.mass_kg * 9.81 * math.sin(angle), rel=1e-6, abs=1e-12)


def test_stiction_and_saturation() -> None:
    params = _ideal(SystemParams(gravity_m_s2=0.0))
    twin = DigitalTwin(params)
    for _ in range(300):
        twin.step(0.35, 0.0)  # below the 0.40 V dead zone: the motor does not move
    assert twin.ground_truth().motor_angle_rad[-1, 0] == 0.0
    for _ in range(300):
        twin.step(0.6, 0.0)
    moved = twin.ground_truth().motor_angle_rad[-1, 0]
    assert moved > 0.01
    fast, saturated = DigitalTwin(params), DigitalTwin(params)
    for _ in range(200):
        fast.step(1.2, 0.0)
        saturated.step(5.0, 0.0)
    assert (
        fast.ground_truth().motor_angle_rad[-1, 0]
        == saturated.ground_truth().motor_angle_rad[-1, 0]
    )


def test_contact_instant_is_interpolated_within_the_sample() -> None:
    """The first-contact instant agrees with a twin sampled ten times faster to far less
    than a sample (the first touch may rebound within the sample, so the sampled contact
    flag alone cannot bound it)."""
    instants, angles = [], []
    for ts, n in ((1e-3, 80), (1e-4, 800)):
        base = _ideal(SystemParams(gravity_m_s2=0.0))
        params = dataclasses.replace(
            base, control=dataclasses.replace(base.control, sample_time_s=ts)
        )
        obj = place_cylinder(params, "azimuth", 0.5, theta_e_rad=0.01)
        twin = DigitalTwin(params, [obj])
        for _ in range(n):
            twin.step(0.8, 0.0)
        truth = twin.ground_truth()
        t_c = truth.first_contact_s[0]
        assert t_c is not None and truth.in_contact[:, 0].any()
        instants.append(t_c)
        angles.append(float(np.interp(t_c, truth.time_s, truth.motor_angle_rad[:, 0])))
    assert instants[0] == pytest.approx(instants[1], abs=1e-6)
    assert not float(instants[0] * 1e3).is_integer()
    # Accelerating forward, the rod bends back: the motor is past theta_e at the touch.
    assert all(0.01 <= a < 0.05 for a in angles)


def test_rebound_and_separation_are_possible() -> None:
    """A fast hit with the motor then backing away: contact is unilateral."""
    params = _ideal(SystemParams(gravity_m_s2=0.0))
    twin = DigitalTwin(params, [place_cylinder(params, "azimuth", 0.8, theta_e_rad=0.01)])
    for _ in range(600):
        twin.step(1.0, 0.0)
    for _ in range(800):
        twin.step(-1.0, 0.0)
    truth = twin.ground_truth()
    assert truth.in_contact[:, 0].any() and not truth.in_contact[-1, 0]
    assert truth.contact_force_n[-1, 0] == 0.0


def test_sensor_imperfections() -> None:
    params = SystemParams(gravity_m_s2=0.0)
    twin = DigitalTwin(params, seed=3)
    ft = np.array([twin.step(0.0, 0.0).ft for _ in range(4000)])
    sensor = params.twin.sensor
    std = ft.std(axis=0)
    assert std[0] == pytest.approx(sensor.noise_force_n[0], rel=0.1)
    assert std[2] == pytest.approx(sensor.noise_force_n[2], rel=0.1)
    assert std[4] == pytest.approx(sensor.noise_torque_nm, rel=0.15)
    # Quantised to the resolution.
    assert np.allclose(
        ft[:, 0] / sensor.resolution_force_n[0], np.round(ft[:, 0] / sensor.resolution_force_n[0])
    )
    # The same seed gives the same noise; another seed does not.
    again = DigitalTwin(params, seed=3)
    assert again.step(0.0, 0.0).ft == DigitalTwin(params, seed=3).step(0.0, 0.0).ft
    assert DigitalTwin(params, seed=4).step(0.0, 0.0).ft != again.step(0.0, 0.0).ft


def test_sensor_latency_and_range() -> None:
    base = SystemParams(gravity_m_s2=0.0)
    late = dataclasses.replace(
        base, twin=TwinParams(sensor=dataclasses.replace(SensorParams.ideal(), latency_samples=3))
    )
    now = dataclasses.replace(base, twin=TwinParams(sensor=SensorParams.ideal()))
    obj = place_cylinder(base, "azimuth", 0.5, theta_e_rad=0.005)
    a, b = DigitalTwin(now, [obj]), DigitalTwin(late, [obj])
    ya = [a.step(0.9, 0.0).ft[3] for _ in range(200)]
    yb = [b.step(0.9, 0.0).ft[3] for _ in range(200)]
    assert np.allclose(yb[3:], ya[:-3])
    tight = dataclasses.replace(
        base,
        twin=TwinParams(sensor=dataclasses.replace(SensorParams.ideal(), range_torque_nm=0.01)),
    )
    c = DigitalTwin(tight, [obj])
    assert max(abs(c.step(0.9, 0.0).ft[3]) for _ in range(300)) == pytest.approx(0.01)


def test_encoder_resolution() -> None:
    params = _ideal(SystemParams(gravity_m_s2=0.0))
    twin = DigitalTwin(params)
    for _ in range(300):
        s = twin.step(0.6, 0.0)
    angle = twin.ground_truth().motor_angle_rad[-1, 0]
    assert s.encoder_counts[0] == math.floor(angle / (2 * math.pi) * 400_000)


def test_backend_protocol_and_objects() -> None:
    params = SystemParams()
    twin = DigitalTwin(params)
    assert isinstance(twin, Backend)
    assert twin.sample_time_s == 1e-3 and twin.counts_per_rev == 400_000
    cyl = place_cylinder(params, "elevation", 0.6, theta_e_rad=-0.2, radius_m=0.02, side=-1)
    assert cyl.contact_point_m(params.beam.diameter_m / 2) == pytest.approx(0.6 * 0.475)
    assert cyl.touch_angle_rad(params.beam.diameter_m / 2) == pytest.approx(-0.2)
    with pytest.raises(ValueError, match="one object per plane"):
        DigitalTwin(params, [cyl, cyl])
    with pytest.raises(ValueError, match="beyond the rod"):
        DigitalTwin(params, [Cylinder("azimuth", (0.6, 0.1), 0.01)])
    with pytest.raises(ValueError, match="axis="):
        Cylinder("roll", (0.3, 0.0), 0.01)  # type: ignore[arg-type]


def test_twin_modes_cli(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from flexantenna.cli import main

    assert main(["twin", "modes", "--contact", "0.7", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["twin"], out["exact"], rtol=RTOL_FREQ)
    assert main(["twin", "modes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["twin"][0] == pytest.approx(3.5160, rel=RTOL_FREQ)


def test_twin_modes_of_a_rod_unlike_the_model_show_both_exact_systems(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A twin rod with a tip mass and a compliant clamp the model does not have: the
    model's exact frequencies are labelled as the model's, and the twin rod's own exact
    ones (Wittrick-Williams with the tip mass and the clamp, on the model's time scale)
    match the twin's mesh; once the model's alone were printed beside the twin's."""
    import json

    from flexantenna.cli import main

    params = tmp_path / "rod.toml"
    params.write_text("[twin.rod]\nclamp_stiffness_nm_per_rad = 18.25\ntip_mass_kg = 0.00024\n")
    assert main(["twin", "modes", "--contact", "0.78", "--params", str(params), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["twin"], out["exact_twin_rod"], rtol=1e-3)
    assert out["exact"][0] > 1.1 * out["twin"][0]  # the model's rod: another system
    assert main(["twin", "modes", "--contact", "0.78", "--params", str(params)]) == 0
    assert "the twin's own rod" in capsys.readouterr().out


# ------------------------------------------------ issue G, defect 4: tip and stiff contacts
@pytest.mark.parametrize(
    "beam",
    [BeamParams(), BeamParams(length_m=0.6, linear_density_kg_m=4e-3, youngs_modulus_pa=1.4e11)],
)
@pytest.mark.parametrize("lc", [0.99, 0.999, 0.9999])
def test_a_contact_by_the_tip_is_right(beam: BeamParams, lc: float) -> None:
    """lc = 0.999 made a 1e-3 L element, 1e9 times stiffer than the rest: the twin read 31 N
    of contact force against 0.02 N m of torque.  Now the rod beyond such a contact is a
    rigid overhang: its frequencies are the exact ones and its torque is F lc."""
    params = _ideal(SystemParams(beam=beam, gravity_m_s2=0.0))
    w = twin_frequencies_nd(params, lc, modes=3)
    assert w == pytest.approx(exact_frequencies(lc)[:3], rel=RTOL_FREQ)
    twin, torque = _push_and_hold(params, "azimuth", lc, seconds=1.5)
    f = twin.ground_truth().contact_force_mean_n[-500:, 0].mean()
    assert f > 0.01
    assert torque[-500:].mean() == pytest.approx(f * lc * beam.length_m, rel=1e-4)


def test_the_overhang_keeps_the_rods_mass_and_inertia() -> None:
    """A second route: the mesh with a rigid overhang has the rod's exact mass, first and
    second moments (the rigid rotation ``r`` through the full mass matrix)."""
    from flexantenna.beam.fem import MIN_ELEMENT_FRACTION, BeamMesh

    beam = BeamParams()
    L, rho = beam.length_m, beam.linear_density_kg_m
    for lc in (0.999, 0.9999, 0.5, 0.05):
        mesh = BeamMesh.build(beam, 16, extra_nodes_m=[lc * L])
        assert np.diff(mesh.nodes_m).min() >= MIN_ELEMENT_FRACTION * L / 16 - 1e-12
        assert mesh.nodes_m[-1] + mesh.overhang_m == pytest.approx(L, rel=1e-12)
        assert (mesh.overhang_m > 0) == (lc > 1 - MIN_ELEMENT_FRACTION / 16)
        n = mesh.nodes_m.size
        t = np.zeros(2 * n)
        t[0::2] = 1.0
        r = np.zeros(2 * n)
        r[0::2], r[1::2] = mesh.nodes_m, 1.0
        Mf = mesh.mass_full
        assert t @ Mf @ t == pytest.approx(rho * L, rel=1e-12)
        assert t @ Mf @ r == pytest.approx(rho * L**2 / 2, rel=1e-12)
        assert r @ Mf @ r == pytest.approx(rho * L**3 / 3, rel=1e-12)
        # On the overhang the displacement is the last node's plus its slope times the arm.
        q = np.linalg.solve(mesh.stiffness, mesh.shape_vector(L))  # a unit tip load
        tip = mesh.shape_vector(L) @ q
        # (the overhang's own bending, (e / L)^3 of it, is what a rigid overhang leaves out)
        exact = L**3 / (3 * beam.flexural_rigidity_nm2)
        assert tip == pytest.approx(exact, rel=1e-10 + 3 * (mesh.overhang_m / L) ** 3)


@pytest.mark.parametrize("stiffness", [1e6, 1e8, 1e12])
def test_any_contact_stiffness_is_stable(stiffness: float) -> None:
    """With a 1e8 N/m object the twin diverged (2.8e237 N): a spring stiffer than the
    substep resolves is stepped at the stiffest it does (MAX_OMEGA_STEP), which the rod,
    far softer, does not notice: the same static load, no energy gained at the touch."""
    from flexantenna.twin.stepper import stepped_stiffness_n_m

    params = _ideal(SystemParams(gravity_m_s2=0.0))
    assert stepped_stiffness_n_m(params, 1e6) == 1e6  # the default object is stepped as it is
    assert 1e6 < stepped_stiffness_n_m(params, stiffness * 10) < 1e7
    loads = []
    for lc in (0.05, 0.7):
        obj = place_cylinder(params, "azimuth", lc, theta_e_rad=0.02, stiffness_n_m=stiffness)
        twin = DigitalTwin(params, [obj])
        for k in range(1500):
            twin.step(0.7 if k < 600 else 0.3, 0.0)
        truth = twin.ground_truth()
        f = truth.contact_force_mean_n[:, 0]
        assert np.all(np.isfinite(f)) and truth.in_contact[-1, 0]
        # Hit at up to 0.5 rad/s, the rod's 1 ms-mean force stays that of a gentle push.
        assert f.max() < 20.0
        loads.append(f[-300:].mean())
    reference = []
    for lc in (0.05, 0.7):
        obj = place_cylinder(params, "azimuth", lc, theta_e_rad=0.02, stiffness_n_m=1e6)
        twin = DigitalTwin(params, [obj])
        for k in range(1500):
            twin.step(0.7 if k < 600 else 0.3, 0.0)
        reference.append(twin.ground_truth().contact_force_mean_n[-300:, 0].mean())
    assert loads == pytest.approx(reference, rel=0.01)


def test_the_mean_contact_force_of_a_step_is_its_integral() -> None:
    """The twin's 1 ms mean force against a second route, a convergence study: the
    trapezoid of the instantaneous force over N sub-steps of the same mode converges to it
    as 1/N^2 (the trapezoid of a sample's two ends, used before, read 3.7 N for a 0.4 N
    mean after the default impact)."""
    from flexantenna.twin.plane import ContactSpring

    params = _ideal(SystemParams())
    L, ts = params.beam.length_m, params.control.sample_time_s
    for lc in (0.3, 0.9):
        model = PlaneModel(params.beam, params.azimuth, params.twin.rod, (lc * L,))
        spring = ContactSpring(lc * L, 1e6, 24.0)
        x = np.zeros(model.n_x)
        x[model.nq] = 0.5  # the motor turning into the object, the rod touching it
        u = np.array([0.1, 0.0, 0.0])
        exact = model.mode(spring, False, ts).force_mean @ np.concatenate([x, u])
        errors = []
        for n in (250, 1000):
            fine = model.mode(spring, False, ts / n)
            xu = np.concatenate([x, u])
            total = 0.0
            for _ in range(n):
                f0 = fine.out[2] @ xu
                xu = np.concatenate([fine.G @ xu, u])
                total += 0.5 * (f0 + fine.out[2] @ xu)
            errors.append(abs(total / n - exact))
        assert abs(exact) > 0.01
        assert errors[1] < 5e-3 * abs(exact) and errors[0] / errors[1] > 10


# ----------------------------------------- issue G: objects added and moved during a run
def test_the_rods_state_carries_to_a_new_mesh() -> None:
    """A second route for the transfer: a mesh refined by an extra node represents the old
    cubic field exactly, so the energy and the tip deflection carry over to round-off, and
    back again; to an unrelated mesh they carry over to the discretisation's accuracy."""
    from flexantenna.beam.fem import BeamMesh

    for beam in (BeamParams(), BeamParams(length_m=0.6, youngs_modulus_pa=1.4e11)):
        L = beam.length_m
        coarse = BeamMesh.build(beam, 16)
        fine = BeamMesh.build(beam, 16, extra_nodes_m=[0.43 * L])
        other = BeamMesh.build(beam, 16, extra_nodes_m=[0.71 * L])
        w = coarse.static_deflection_m(coarse.gravity_load_n(9.81))  # a smooth field
        to_fine = coarse.transfer_to(fine) @ w
        energy = 0.5 * w @ coarse.stiffness @ w
        assert 0.5 * to_fine @ fine.stiffness @ to_fine == pytest.approx(energy, rel=1e-12)
        assert fine.shape_vector(L) @ to_fine == pytest.approx(coarse.shape_vector(L) @ w)
        assert fine.transfer_to(coarse) @ to_fine == pytest.approx(w, rel=1e-12, abs=1e-15)
        to_other = fine.transfer_to(other) @ to_fine
        assert 0.5 * to_other @ other.stiffness @ to_other == pytest.approx(energy, rel=1e-3)
        for x in (0.1 * L, 0.43 * L, L):  # the slope row is the derivative of the shape row
            d = 1e-6 * L
            numeric = (fine.shape_vector(x) - fine.shape_vector(x - d)) / d
            assert fine.slope_vector(x) @ to_fine == pytest.approx(numeric @ to_fine, rel=1e-4)


def test_an_object_added_in_the_sweep_is_found_and_pushed_on() -> None:
    """An object that appears in the sweep's path (DigitalTwin.add_object): the run finds
    it, estimates where it touches and pushes with the target force."""
    from flexantenna.control import ExperimentSettings, Supervisor
    from flexantenna.experiments import calibrated_params, controller_config

    params, _ = calibrated_params(SystemParams())
    twin = DigitalTwin(params, [])
    settings = ExperimentSettings(release_at_end=False)  # it ends pushing, as the paper's
    sup = Supervisor(controller_config(params), settings, axis="azimuth")
    obj = place_cylinder(params, "azimuth", 0.6, theta_e_rad=0.12)

    def appear(sample: object) -> None:
        if getattr(sample, "time_s", 0.0) >= 0.35 and not twin.objects:
            twin.add_object(obj)

    from flexantenna.control.loop import run_on_backend

    run_on_backend(twin, sup, max_time_s=12.0, on_tick=appear)
    truth = twin.ground_truth()
    assert sup.final_state == "completed" and twin.objects == (obj,)
    assert sup.estimate is not None
    assert sup.estimate.contact_m == pytest.approx(0.6 * params.beam.length_m, abs=9.5e-3)
    assert truth.contact_force_mean_n[-300:, 0].mean() == pytest.approx(0.15, rel=0.05)
    assert np.isnan(truth.contact_point_m[:300, 0]).all()  # no object, no contact point
    with pytest.raises(UserError, match="has an object already"):
        twin.add_object(obj)


def test_an_object_moved_into_the_rod_is_refused_and_nothing_changes() -> None:
    params = _ideal(SystemParams(gravity_m_s2=0.0))
    twin, _ = _push_and_hold(params, "azimuth", 0.5, seconds=0.3)
    before = twin.ground_truth().contact_force_mean_n[-1, 0]
    plane = twin.planes[0]
    inside = place_cylinder(params, "azimuth", 0.7, theta_e_rad=-0.1)
    with pytest.raises(UserError, match="inside the rod"):
        twin.move_object(inside)
    assert twin.planes[0] is plane and twin.objects[0].center_m != inside.center_m
    beyond = Cylinder("azimuth", (1.0, 0.3), 0.01)  # out of the rod's reach
    with pytest.raises(UserError, match="beyond the rod's reach"):
        twin.move_object(beyond)
    assert twin.planes[0] is plane and twin.objects[0].center_m != beyond.center_m
    twin.step(0.3, 0.0)
    assert twin.ground_truth().contact_force_mean_n[-1, 0] == pytest.approx(before, rel=0.05)
    # Moved away, the rod springs free.
    twin.move_object(place_cylinder(params, "azimuth", 0.5, theta_e_rad=0.5))
    for _ in range(50):
        twin.step(0.0, 0.0)
    assert not twin.ground_truth().in_contact[-1, 0]
    with pytest.raises(UserError, match="no object"):
        DigitalTwin(params, []).move_object(inside)


def test_the_twins_own_rod_differs_from_the_controllers_by_its_rod_section() -> None:
    """``[twin.rod]`` EI and density scale the twin's frequencies as sqrt(EI / rho), on the
    controller's nondimensional scale; a tip mass lowers them; the controller's beam and
    the parameter file's round trip are untouched."""
    from flexantenna.params import load_params, save_params

    base = SystemParams()
    for lc in (None, 0.5, 0.9):
        w0 = twin_frequencies_nd(base, lc, modes=2)
        stiff = dataclasses.replace(
            base,
            twin=dataclasses.replace(
                base.twin,
                rod=dataclasses.replace(
                    base.twin.rod,
                    flexural_rigidity_n_m2=1.15 * base.beam.flexural_rigidity_nm2,
                    linear_density_kg_m=0.85 * base.beam.linear_density_kg_m,
                ),
            ),
        )
        w1 = twin_frequencies_nd(stiff, lc, modes=2)
        if lc is None:
            assert w1 == pytest.approx(w0 * np.sqrt(1.15 / 0.85), rel=RTOL_EIGH_LOWEST)
        else:  # the contact spring is the same, so pinned modes scale only nearly
            assert w1 == pytest.approx(w0 * np.sqrt(1.15 / 0.85), rel=2e-3)
        assert stiff.beam == base.beam
    heavy = dataclasses.replace(
        base,
        twin=dataclasses.replace(
            base.twin, rod=dataclasses.replace(base.twin.rod, tip_mass_kg=2e-4)
        ),
    )
    assert (
        twin_frequencies_nd(heavy, None, modes=1)[0] < twin_frequencies_nd(base, None, modes=1)[0]
    )
    path = Path(tempfile.mkdtemp()) / "p.toml"
    save_params(stiff, path)
    assert "flexural_rigidity_n_m2" in path.read_text()
    assert load_params(path) == stiff
    save_params(base, path)
    assert "flexural_rigidity_n_m2" not in path.read_text()  # absent: the [beam]'s
    assert load_params(path) == base


# --------------------------------------------- a compliant clamp (issue I, item 1)
def _spring_clamped_roots(kappa: float, count: int) -> np.ndarray:
    """``beta L`` of a cantilever on a rotational spring ``kappa = k L / EI`` at its base:
    the zeros of the determinant of the classic boundary conditions
    w(0) = 0, EI w''(0) = k w'(0), w''(L) = w'''(L) = 0 (an independent route: the
    frequency equation, not the finite elements)."""
    from scipy.optimize import brentq

    def det(b: float) -> float:
        c, s, ch, sh = np.cos(b), np.sin(b), np.cosh(b), np.sinh(b)
        # w = A cos + B sin + C cosh + D sinh (in x/L); w(0)=0 gives C = -A.
        # EI w''(0) = k w'(0):  (b^2)(-A + C) = kappa b (B + D)  ->  -2 A b = kappa (B + D)
        # w''(1) = 0 and w'''(1) = 0:
        m = np.array(
            [
                [-2 * b, -kappa, -kappa],  # unknowns A, B, D
                [-c - ch, -s, sh],
                [s - sh, -c, ch],
            ]
        )
        return float(np.linalg.det(m))

    grid = np.linspace(0.3, 4 * count + 4, 4000)
    vals = [det(b) for b in grid]
    pairs = zip(grid, grid[1:], vals, vals[1:], strict=False)
    roots = [brentq(det, a, b) for a, b, fa, fb in pairs if fa * fb < 0]
    return np.array(roots[:count])


@pytest.mark.parametrize("kappa", [5.0, 50.0])
def test_a_compliant_clamp_gives_the_spring_supported_cantilevers_frequencies(
    beam: BeamParams, kappa: float
) -> None:
    rigidity = beam.flexural_rigidity_nm2
    k = kappa * rigidity / beam.length_m
    rod = dataclasses.replace(RodParams(), clamp_stiffness_nm_per_rad=k, n_elements=24)
    p = SystemParams(beam=beam, twin=dataclasses.replace(TwinParams(), rod=rod))
    w = twin_frequencies_nd(p, None, modes=3)
    exact = _spring_clamped_roots(kappa, 3) ** 2
    assert w == pytest.approx(exact, rel=2e-4)
    # Softer than the rigid clamp, and it tends to it as the spring stiffens.
    rigid = twin_frequencies_nd(SystemParams(beam=beam), None, modes=3)
    assert np.all(w < rigid)
    stiff = dataclasses.replace(rod, clamp_stiffness_nm_per_rad=1e5 * rigidity / beam.length_m)
    stiff_p = SystemParams(beam=beam, twin=dataclasses.replace(TwinParams(), rod=stiff))
    same_mesh = dataclasses.replace(rod, clamp_stiffness_nm_per_rad=math.inf)
    rigid_p = SystemParams(beam=beam, twin=dataclasses.replace(TwinParams(), rod=same_mesh))
    assert twin_frequencies_nd(stiff_p, None, modes=3) == pytest.approx(
        twin_frequencies_nd(rigid_p, None, modes=3), rel=1e-4
    )


def test_an_experiment_on_a_rod_in_a_compliant_clamp_completes_balanced() -> None:
    """The whole experiment on a rod in a clamp of 20 N m/rad (kL/EI = 110) the controller
    does not know: it completes, and over the last 0.1 s of stage 3 the twin's sensor
    torque is the contact force times its lever arm, the clamp's rotation included in the
    dynamics."""
    import flexantenna as fa

    rod = dataclasses.replace(RodParams(), clamp_stiffness_nm_per_rad=20.0)
    p = SystemParams(twin=dataclasses.replace(TwinParams(), rod=rod))
    result = fa.run_scenario(p, fa.Scenario(contact_nd=0.5))
    assert result.metrics.final_state == "completed"
    stage3 = np.flatnonzero(result.series["stage"] == 3.0)
    last = slice(stage3[-1] - 100, stage3[-1])
    truth = result.truth
    torque = np.mean(np.abs(truth.coupling_torque_nm[last, 0]))
    moment = np.mean(np.abs(truth.contact_force_n[last, 0]) * truth.contact_point_m[last, 0])
    assert torque == pytest.approx(moment, rel=1e-2)


# ------------------------------------------- precomputed modes (the served twin's speed)
def _drive(twin: DigitalTwin, steps: int, params: SystemParams) -> None:
    """Into an azimuth object and back out, the elevation oscillating (stick and slip),
    the object moved once: touches, releases, stops and break-aways."""
    for k in range(steps):
        if k == steps // 2:
            twin.move_object(place_cylinder(params, "azimuth", 0.6, theta_e_rad=0.09))
        va = 0.6 if k % 700 < 450 else -0.6
        twin.step(va, 0.5 * math.sin(2 * math.pi * k / 600))


def test_precomputed_modes_are_the_modes_computed_when_entered() -> None:
    """Each precomputed mode (free or in contact, moving or stuck, a full sample or an
    event substep) equals the one a fresh model of the same plane computes, after the
    object has moved too; and a run enters no mode that was not precomputed."""
    from flexantenna.twin.plane import Mode

    params = SystemParams()
    twin = DigitalTwin(
        params,
        [place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.1)],
        precompute_modes=True,
    )

    def check() -> None:
        for plane in twin._planes:
            fresh = PlaneModel(params.twin_beam, plane.model.motor, params.twin.rod,
                               (plane.s_c,) if plane.spring is not None else ())  # fmt: skip
            contact = (False, True) if plane.spring is not None else (False,)
            for table, step_s in ((plane._coarse, plane.ts), (plane._fine, plane.h)):
                for c in contact:
                    for stuck in (False, True):
                        mode = table[c][stuck]
                        assert isinstance(mode, Mode)
                        want = fresh.mode(plane.spring if c else None, stuck, step_s)
                        scale = np.abs(want.fused).max()
                        np.testing.assert_allclose(mode.fused, want.fused, rtol=1e-9,
                                                   atol=1e-12 * scale)  # fmt: skip
                        np.testing.assert_array_equal(mode.fused_out, mode.fused[plane.nx :])

    check()
    built = [len(p.model._cache) for p in twin._planes]
    twin.reset()
    for k in range(900):
        twin.step(0.6 if k % 700 < 450 else -0.6, 0.5 * math.sin(2 * math.pi * k / 600))
    assert any(twin.ground_truth().in_contact[:, 0]) and not twin.ground_truth().in_contact[-1, 0]
    assert [len(p.model._cache) for p in twin._planes] == built  # nothing built in the run
    twin.move_object(place_cylinder(params, "azimuth", 0.6, theta_e_rad=0.09))
    check()


def test_a_run_with_precomputed_modes_equals_one_without() -> None:
    """The same run on a twin that computes its modes when it enters them and on one that
    computed them all at the start: the same ground truth and samples (to round-off)."""
    params = SystemParams()
    runs = []
    for precompute in (False, True):
        twin = DigitalTwin(
            params,
            [place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.1)],
            seed=3,
            initial_angles_rad=(0.0, 0.2),
            precompute_modes=precompute,
        )
        _drive(twin, 1400, params)
        runs.append(twin.ground_truth())
    lazy, pre = runs
    assert lazy.first_contact_s[0] is not None and pre.first_contact_s[0] is not None
    assert pre.first_contact_s[0] == pytest.approx(lazy.first_contact_s[0], abs=1e-12)
    np.testing.assert_array_equal(pre.in_contact, lazy.in_contact)
    for name in ("motor_angle_rad", "contact_force_n", "contact_force_mean_n",
                 "tip_deflection_m", "coupling_torque_nm"):  # fmt: skip
        a, b = getattr(pre, name), getattr(lazy, name)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(), err_msg=name)


def test_a_substeps_fused_outputs_are_its_outputs_after_the_step() -> None:
    """``Mode.fused_out`` (what an event substep reads) against the direct route: the
    outputs of the stepped state and the step's mean contact force."""
    from flexantenna.twin.plane import ContactSpring

    params = SystemParams()
    L, h = params.beam.length_m, params.control.sample_time_s / params.twin.event_substeps
    model = PlaneModel(params.twin_beam, params.azimuth, params.twin.rod, (0.7 * L,))
    rng = np.random.default_rng(0)
    for spring in (None, ContactSpring(0.7 * L, 1e6, 24.0)):
        for stuck in (False, True):
            mode = model.mode(spring, stuck, h)
            xu = rng.standard_normal(model.n_x + 3) * 1e-3
            direct = np.concatenate(
                [mode.out @ np.concatenate([mode.G @ xu, xu[model.n_x :]]), [mode.force_mean @ xu]]
            )
            scale = np.abs(mode.fused_out).max() * np.abs(xu).max()
            np.testing.assert_allclose(mode.fused_out @ xu, direct, rtol=0, atol=1e-12 * scale)


def test_the_sensors_noise_drawn_in_pieces_is_the_noise_drawn_in_blocks() -> None:
    """The sensor draws each next block of noise and drift in pieces during the present
    one; its readings over three blocks are those of drawing each block in one go."""
    from flexantenna.twin.sensor import FTSensor

    p = dataclasses.replace(SensorParams(), resolution_force_n=(0.0, 0.0, 0.0),
                            resolution_torque_nm=0.0)  # fmt: skip
    ts, n, block = 1e-3, 6000, 2048
    sensor = FTSensor(p, ts, np.random.default_rng(11))
    got = np.array([sensor.read((0.0,) * 6) for _ in range(n)])
    rng = np.random.default_rng(11)
    sigma = np.array([*p.noise_force_n, *([p.noise_torque_nm] * 3)])
    drift = np.array([p.drift_force_n_per_sqrt_s] * 3 + [p.drift_torque_nm_per_sqrt_s] * 3)
    bias = rng.standard_normal(6) * np.array([p.bias_force_n] * 3 + [p.bias_torque_nm] * 3)
    blocks = []
    for _ in range(math.ceil(n / block)):
        noise = rng.standard_normal((block, 6)) * sigma
        walk = np.cumsum(rng.standard_normal((block, 6)) * drift * math.sqrt(ts), axis=0)
        blocks.append(noise + walk + bias)
        bias = bias + walk[-1]
    want = np.concatenate(blocks)[:n]
    assert np.abs(want).max() < min(p.range_torque_nm, *p.range_force_n)  # no clipping
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("quantised", [True, False])
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_diverged_load_reads_as_no_reading(quantised: bool, bad: float) -> None:
    """A load that is no number (a simulation that diverged) reads as NaN on every channel,
    which the safety layer stops on, instead of raising from the quantiser (it once did:
    an infinity does not round); the next finite load reads as before."""
    from flexantenna.twin.sensor import FTSensor

    p = SensorParams()
    if not quantised:
        p = dataclasses.replace(p, resolution_force_n=(0.0, 0.0, 0.0), resolution_torque_nm=0.0)
    sensor = FTSensor(p, 1e-3, np.random.default_rng(3))
    reading = sensor.read((0.1, bad, 0.0, 0.0, 0.0, 0.01))
    assert all(math.isnan(v) for v in reading)
    after = sensor.read((0.1, 0.0, 0.0, 0.0, 0.0, 0.01))
    assert all(math.isfinite(v) for v in after) and abs(after[0] - 0.1) < 0.2
