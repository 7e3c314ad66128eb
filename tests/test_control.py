"""The runtime (issue D): its parts, end-to-end runs on the twin, and every safety limit."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

import flexantenna.control as control_pkg
from flexantenna.cli import main
from flexantenna.control import (
    ContactEstimate,
    DiscreteForcePI,
    DiscreteInnerLoop,
    ExperimentSettings,
    ImpactDetector,
    Supervisor,
    estimate_contact,
    is_consistent,
    peak_frequency_hz,
    run_on_backend,
)
from flexantenna.design import DesignTables, design_inner_loop
from flexantenna.design.force_pi import ForcePI
from flexantenna.experiments import (
    Scenario,
    calibrated_params,
    controller_config,
    period_mean,
    run_scenario,
    settling_time,
)
from flexantenna.params import SensorParams, SystemParams
from flexantenna.twin import DigitalTwin, place_cylinder

ACCEPT_DELAY_MS = 3.0  # issue D acceptance
ACCEPT_CONTACT_MM = 9.5  # 2 % of L
ACCEPT_FORCE_PCT = 5.0
ACCEPT_SETTLING_S = 0.5


@pytest.fixture(scope="module")
def params() -> SystemParams:
    """The prototype with its impact threshold calibrated once (the paper's procedure)."""
    p, _ = calibrated_params(SystemParams(), ExperimentSettings())
    return p


def test_the_runtime_never_imports_the_twin() -> None:
    for path in Path(control_pkg.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                assert "twin" not in (node.module or ""), f"{path.name} imports {node.module}"
            if isinstance(node, ast.Import):
                assert all("twin" not in a.name for a in node.names), path.name


def test_discrete_inner_loop_follows_the_design(params: SystemParams) -> None:
    """A reference step on the twin (ideal sensor): the motor follows 1/(1 + eps s)^2."""
    p = dataclasses.replace(
        params, gravity_m_s2=0.0, twin=dataclasses.replace(params.twin, sensor=SensorParams.ideal())
    )
    twin = DigitalTwin(p)
    loop = DiscreteInnerLoop(design_inner_loop(p.azimuth, p.control), p.control.sample_time_s)
    step = math.radians(0.5)
    s = twin.reset()
    angles = []
    for _ in range(300):
        angle = s.encoder_counts[0] * 2 * math.pi / twin.counts_per_rev
        angles.append(angle)
        s = twin.step(loop.update(step, angle), 0.0)
    eps = p.control.inner_time_constant_s
    t = np.arange(300) * 1e-3
    ideal = step * (1 - (1 + t / eps) * np.exp(-t / eps))
    # Stiction stops the motor a little off the target (0.6 % here); the linear loop alone
    # is checked exactly in tests/test_design.py.
    assert abs(angles[-1] - step) < 0.05 * step
    assert np.max(np.abs(np.asarray(angles) - ideal)) < 0.25 * step


@pytest.mark.parametrize("sample_time_s", [1e-3, 2e-4, 5e-3])
def test_the_runs_tustin_is_python_controls(params: SystemParams, sample_time_s: float) -> None:
    """The inner loop is sampled without python-control (a run does not load it); the
    sampled realisation is the one python-control gives, on both motors' controllers and on
    a random 3-state, 2-input system."""
    import control as ct

    from flexantenna.control.inner import tustin

    rng = np.random.default_rng(7)
    systems = [(-np.diag([3.0, 40.0, 900.0]) + rng.normal(size=(3, 3)), rng.normal(size=(3, 2)),
                rng.normal(size=3), rng.normal(size=2))]  # fmt: skip
    for motor in (params.azimuth, params.elevation):
        loop = DiscreteInnerLoop(design_inner_loop(motor, params.control), sample_time_s)
        systems.append(loop.continuous)
    for A, B, C, D in systems:
        ours = tustin(A, B, C, D, sample_time_s)
        theirs = ct.sample_system(ct.ss(A, B, C[None, :], D[None, :]), sample_time_s, "tustin")
        for a, b in zip(ours, (theirs.A, theirs.B, theirs.C[0], theirs.D[0]), strict=True):
            scale = max(1.0, float(np.max(np.abs(b))))
            assert np.allclose(a, b, rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("axis", ["azimuth", "elevation"])
def test_dead_zone_compensation_breaks_away_symmetrically_under_a_load(
    params: SystemParams, axis: str
) -> None:
    """With the rod's load fed forward, the motor breaks away at the same small demand
    either way: the drive's torque beyond the load exceeds the stiction for |v| >= band
    (inside the band it ramps), whatever the load.  (With the load inside the sign logic,
    a load of more than ``band`` volts left the motor stuck until the controller's own
    output had wound up by that load: the hunting of issue D.)"""
    motor = params.azimuth if axis == "azimuth" else params.elevation
    design = design_inner_loop(motor, params.control)
    loop = DiscreteInnerLoop(design, params.control.sample_time_s)
    gain = motor.torque_constant_output_nm_per_v
    stiction = gain * motor.dead_zone_v
    kp = loop._D[0]  # V per rad of reference at the first sample, state at rest
    for load_nm in (0.0, 0.0125, 0.07, -0.05):
        for sign in (1.0, -1.0):
            # A reference offset whose controller output is exactly +-band.
            loop.reset()
            v = loop.update(sign * loop.band_v / kp, 0.0, load_nm)
            beyond_load = gain * v - load_nm  # what is left to move the motor (N m)
            assert sign * beyond_load >= stiction * (1 - 1e-12)
            # Half the band: ramped compensation, below break-away in both directions.
            loop.reset()
            v = loop.update(sign * 0.5 * loop.band_v / kp, 0.0, load_nm)
            assert abs(gain * v - load_nm) < stiction


def test_force_pi_is_the_tustin_image_of_c() -> None:
    pi = ForcePI(0.15, 53.3, 1 / 60)
    d = DiscreteForcePI(pi, 1e-3)
    e = np.ones(2000)
    u = [d.update(float(v)) for v in e]
    # Step response of K_c (s + a_c)/s: K_c + K_c a_c t.
    t = np.arange(2000) * 1e-3
    assert np.allclose(u, 0.15 + 0.15 * 53.3 * t + 0.15 * 53.3 * 0.5e-3, rtol=1e-9)


def test_peak_frequency_resolves_below_a_bin() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(700) * 1e-3
    for f in (17.3, 55.45):
        y = 0.01 * np.sin(2 * np.pi * f * t) * np.exp(-0.5 * t) + 0.001 * rng.standard_normal(
            t.size
        )
        assert peak_frequency_hz(y, 1e-3, band_hz=(5, 100)) == pytest.approx(f, abs=0.1)
        plain = peak_frequency_hz(y, 1e-3, band_hz=(5, 100), interpolate=False)
        assert abs(plain - f) <= 1 / 0.7  # the paper's resolution, 1/dt


def test_estimator_chooses_the_branch_by_the_static_ratio() -> None:
    tables = DesignTables.compute(SystemParams(), theta_step_deg=90.0)
    L = tables.params.beam.length_m
    w = float(tables.w1_rad_s[np.searchsorted(tables.contact_nd, 0.9)])
    t = np.arange(700) * 1e-3
    ring = 0.002 * np.sin(w * t)
    for lc in (0.9, None):
        static = 0.9 * L if lc else 0.6 * L
        torque = 0.01 + ring
        force = np.full(t.size, 0.01 / static)
        est = estimate_contact(tables, torque, force, 1e-3)
        assert len(est.candidates_m) == 2
        expected = max(est.candidates_m) if lc else min(est.candidates_m)
        assert est.contact_m == expected


@pytest.mark.parametrize("length_m", [0.475, 1.3])
def test_estimates_far_from_the_lever_arm_are_inconsistent(length_m: float) -> None:
    est = ContactEstimate(0.4 * length_m, 20.0, (0.4 * length_m,), 0.8 * length_m)
    assert not is_consistent(est, length_m, 0.2)
    assert is_consistent(est, length_m, 0.5)
    near = dataclasses.replace(est, static_m=0.55 * length_m)
    assert is_consistent(near, length_m, 0.2)
    # Nothing to contradict: no frequency candidate, or no static estimate.
    assert is_consistent(dataclasses.replace(est, candidates_m=()), length_m, 0.2)
    assert is_consistent(dataclasses.replace(est, static_m=math.nan), length_m, 0.2)


BOUNCE_SEEDS = range(1, 13)
"""Seeds tried for a run whose rod bounces off the object (a rebound is chaotic: which seed
gives one depends on the last bits of the arithmetic, so the test looks for one)."""


def test_a_rod_that_bounces_off_is_placed_by_its_lever_arm(params: SystemParams) -> None:
    """Found by the paper's grid with three repetitions (docs/reproduction.md): at lc = 0.8
    and 0.05 N the push holds the rod on with only 0.03 N, the impact throws it off, and
    for part of the window it bounces. The torque then peaks far below the pinned
    frequency, and the table places the contact hundreds of mm off; the static ratio
    contradicts it. The paper's procedure pushes with half the force; the consistency
    check falls back to the lever arm.  A faster sweep and a shorter push make bounces
    common; the first seed that bounces is the case."""
    fast = {"sweep_speed_rad_s": 3.0, "push_rad": math.radians(0.5), "speed_limit_rad_s": 5.0}
    paper = ExperimentSettings(
        force_n=0.05, consistency_fraction=None, force_check_n=math.inf, **fast
    )
    for seed in BOUNCE_SEEDS:
        scenario = Scenario(axis="azimuth", contact_nd=0.8, seed=seed)
        s = run_scenario(params, scenario, settings=paper).summary
        if s["frequency_hz"] < 0.5 * s["mode_frequency_hz"]:
            break
    else:
        pytest.fail(f"no run of seeds {BOUNCE_SEEDS} bounced off the object")
    assert s["estimate_source"] == "frequency" and s["contact_error_mm"] < -150
    # On that lever arm the force is far off, or the torque misses its own target.
    assert s["final_state"] == "target_not_reached" or s["force_error_pct"] > 40
    # With the measured force checked at the end, the paper's estimate no longer completes.
    checked = dataclasses.replace(paper, force_check_n=0.01)
    s = run_scenario(params, scenario, settings=checked).summary
    assert s["final_state"] == "target_not_reached" and s["trip_value"] < 0.8 * 0.05
    s = run_scenario(params, scenario, settings=ExperimentSettings(force_n=0.05, **fast)).summary
    assert s["estimate_source"] == "static (frequency inconsistent)"
    assert abs(s["contact_error_mm"]) < 0.05 * 475
    # The force is then off by what the lever arm is, and by no more than the loop's 2 %.
    lever_pct = 100 * s["contact_error_mm"] / s["contact_true_mm"]
    assert abs(s["force_error_pct"] + lever_pct) < 2
    assert s["frequency_hz"] < 0.5 * s["mode_frequency_hz"]


def test_impact_detector_tracks_free_motion_and_fires_at_contact(params: SystemParams) -> None:
    p = dataclasses.replace(
        params, twin=dataclasses.replace(params.twin, sensor=SensorParams.ideal())
    )
    settings = ExperimentSettings(detector="paper")  # the paper's rate test, never firing
    sup = Supervisor(controller_config(p), settings, axis="azimuth")
    sup.detector.threshold_nm_s = math.inf
    twin = DigitalTwin(p, [place_cylinder(p, "azimuth", 0.6, theta_e_rad=0.08)])
    run_on_backend(twin, sup, max_time_s=1.0)
    log = sup.log.arrays()
    truth = twin.ground_truth()
    t_c = truth.first_contact_s[0]
    assert t_c is not None
    free = (log["stage"] == 1) & (log["time_s"] < t_c - 0.002)
    # The free three-mass model predicts the distributed rod's torque closely ...
    assert np.max(np.abs(log["residual_rate_nm_s"][free])) < 0.5
    # ... so the impact stands out by an order of magnitude.
    after = (log["time_s"] > t_c) & (log["time_s"] < t_c + 0.003)
    assert np.max(np.abs(log["residual_rate_nm_s"][after])) > 5 * np.max(
        np.abs(log["residual_rate_nm_s"][free])
    )


def test_gravity_residual_in_elevation(params: SystemParams) -> None:
    det = ImpactDetector(params, with_gravity=True)
    det.reset(0.3)
    m, g, L = params.beam.mass_kg, params.gravity_m_s2, params.beam.length_m
    det.update(0.3, 0.5 * m * g * L * math.cos(0.3), elevation_rad=0.3)
    assert det.residual_nm == pytest.approx(0.0, abs=1e-12)


def test_settling_time_definition() -> None:
    t = np.arange(3000) * 1e-3
    y = 1 - np.exp(-t / 0.1)
    ts, settled = settling_time(t, y, 0.0)
    assert settled and ts == pytest.approx(0.1 * math.log(1 / 0.05), abs=2e-3)


def test_period_mean_removes_the_ripple_and_keeps_the_response() -> None:
    """A first-order response plus a slowly decaying ring at f: the one-period mean
    settles with the response, the instantaneous value only when the ring has decayed."""
    t = np.arange(3000) * 1e-3
    f = 17.6
    response = 1 - np.exp(-t / 0.05)
    ring = 0.2 * np.exp(-0.5 * t) * np.sin(2 * np.pi * f * t)
    ta, mean = period_mean(t, response + ring, 1 / f)
    assert mean.size == t.size - 56 and ta[0] == t[28]  # 57 samples, centred
    # The ring averages out to a residue of the sampling (57 ms against 1/f = 56.8 ms).
    assert np.max(np.abs(mean - np.interp(ta, t, response))[ta > 0.3]) < 0.01
    ts_mean, settled = settling_time(ta, mean, 0.0)
    ts_inst, _ = settling_time(t, response + ring, 0.0)
    assert settled and ts_mean == pytest.approx(0.05 * math.log(20), abs=0.03)
    assert ts_inst > 2.0  # 0.2 e^(-0.5 t) stays above 5 % until t = 2.8 s
    with pytest.raises(ValueError, match="period_s"):
        period_mean(t, response, 0.0)
    with pytest.raises(ValueError, match="times for"):
        period_mean(t[:-1], response, 0.1)


# ------------------------------------------------------------------ end to end
def _check(summary: dict[str, object], *, settling: bool) -> None:
    assert summary["final_state"] == "completed"
    assert summary["false_impacts"] == 0
    assert 0 <= float(summary["impact_delay_ms"]) <= ACCEPT_DELAY_MS  # type: ignore[arg-type]
    assert abs(float(summary["contact_error_mm"])) <= ACCEPT_CONTACT_MM  # type: ignore[arg-type]
    assert abs(float(summary["force_error_pct"])) <= ACCEPT_FORCE_PCT  # type: ignore[arg-type]
    if settling:
        assert float(summary["settling_time_s"]) <= ACCEPT_SETTLING_S  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_default_experiment_meets_the_acceptance(params: SystemParams, seed: int) -> None:
    """Fig. 8's case (azimuth, lc = 0.9, F* = 0.15 N) with four seeds."""
    result = run_scenario(params, Scenario(seed=seed))
    _check(result.summary, settling=True)
    truth = result.truth
    # Stage by stage against the ground truth; released at the end.
    assert not truth.in_contact[-1, 0] and not truth.in_contact[:, 1].any()
    stage = result.series["stage"]
    t = result.series["time_s"]
    t_true = truth.first_contact_s[0]
    assert t_true is not None
    first_hold = t[np.argmax(stage == 2)]
    assert t_true <= first_hold <= t_true + ACCEPT_DELAY_MS / 1e3
    assert np.all(result.series["true_in_contact"][stage == 3] > 0.5)
    assert result.metrics.ended_out_of_contact and math.isfinite(result.metrics.bias_drift_n)


@pytest.mark.parametrize(
    ("axis", "lc", "force"),
    [
        ("elevation", 0.9, 0.15),
        ("elevation", 0.6, 0.10),
        ("azimuth", 0.5, 0.05),
        ("azimuth", 0.7, 0.10),
    ],
)
def test_experiments_at_other_contacts_forces_and_axes(
    params: SystemParams, axis: str, lc: float, force: float
) -> None:
    """Every stage is checked against the acceptance, settling included."""
    result = run_scenario(
        params,
        Scenario(axis=axis, contact_nd=lc, seed=1),  # type: ignore[arg-type]
        settings=ExperimentSettings(force_n=force),
    )
    _check(result.summary, settling=True)
    assert result.summary["contact_lost_pct"] == 0.0


SETTLED_SEEDS_OF_4 = 3
"""The hardest case settles within the acceptance on at least 3 of its 4 seeds: there the
drive's dead zone makes the force move in stick-slip steps (the 5 % band is 0.19 mrad of
motor travel), and a late step can take the period-mean force out of the band once more.
Whether it does on a given seed turns on round-off (under another BLAS kernel one seed of
eight settled in 0.79 s, the rest in 0.24-0.26 s; docs/force-control.md)."""


def test_second_acceptance_case(params: SystemParams) -> None:
    """elevation, lc = 0.3, F* = 0.05 N, four seeds: the hardest case (stiffest contact,
    smallest force, the 5 % band is 0.19 mrad of motor travel)."""
    settled = 0
    for seed in (0, 1, 2, 3):
        result = run_scenario(
            params,
            Scenario(axis="elevation", contact_nd=0.3, seed=seed),
            settings=ExperimentSettings(force_n=0.05),
        )
        s = result.summary
        _check(s, settling=False)
        settled += s["settling_time_s"] <= ACCEPT_SETTLING_S
        assert s["settled"] and s["contact_lost_pct"] == 0.0
        # The pinned mode still rings: the instantaneous force is outside the band for
        # longer, and its ripple is reported, not hidden.
        assert s["settling_time_instant_s"] > s["settling_time_s"]
        assert 0 < s["ripple_n"] < 0.5 * s["force_target_n"]
    assert settled >= SETTLED_SEEDS_OF_4


def test_near_the_clamp_a_lightly_damped_rod_bounces(params: SystemParams) -> None:
    """The physics behind the rod's damping (docs/reproduction.md): with 0.5 % the ring the
    impact leaves at lc = 0.3 outlasts stage 3 above 0.05 N, and the rod leaves the object
    every cycle; the torque loop cannot damp that mode (its pole and zero nearly cancel)."""
    rod = dataclasses.replace(params.twin.rod, damping_ratio=0.005)
    p = dataclasses.replace(params, twin=dataclasses.replace(params.twin, rod=rod))
    s = run_scenario(
        p,
        Scenario(axis="elevation", contact_nd=0.3, seed=0),
        settings=ExperimentSettings(force_n=0.05),
    ).summary
    assert s["final_state"] == "completed"
    assert s["contact_lost_pct"] > 1.0
    # A ripple of the order of the target itself (0.044 N here, against 0.006 N at 2 %).
    assert s["ripple_n"] > 0.5 * s["force_target_n"]


# ------------------------------------------------------------------ safety limits
def _run(
    params: SystemParams, settings: ExperimentSettings, objects: bool = True, **twin_kw: object
) -> tuple[Supervisor, DigitalTwin]:
    obj = [place_cylinder(params, "azimuth", 0.6, theta_e_rad=0.08)] if objects else []
    twin = DigitalTwin(params, obj, seed=0, **twin_kw)  # type: ignore[arg-type]
    sup = Supervisor(controller_config(params), settings, axis="azimuth")
    run_on_backend(twin, sup, max_time_s=8.0)
    return sup, twin


def _retracted(sup: Supervisor, twin: DigitalTwin) -> None:
    log = sup.log.arrays()
    assert sup.stage == "done"
    assert log["stage"][-1] == 5.0 and (log["stage"] == 4.0).any()
    retract = log["stage"] == 4.0
    ref = log["reference_rad"][retract]
    assert ref[-1] < ref[0]  # backed away from the object (positive sweep direction)


def test_force_limit_retracts(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(force_n=0.01, force_limit_n=0.02))
    assert sup.final_state == "force_limit"
    _retracted(sup, twin)


def test_motor_limit_retracts(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(angle_limit_rad=0.03))
    assert sup.final_state == "motor_limit"
    _retracted(sup, twin)
    assert not twin.ground_truth().in_contact[:, 0].any()


def test_a_saturated_sensor_retracts(params: SystemParams) -> None:
    tight = dataclasses.replace(params.twin.sensor, range_torque_nm=0.004)
    p = dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=tight))
    sup, twin = _run(p, ExperimentSettings())
    assert sup.final_state == "sensor_saturated"
    assert sup.trip is not None and sup.trip.reaction == "retract_then_off"
    assert sup.trip.limit == pytest.approx(0.004) and sup.trip.value >= sup.trip.limit
    _retracted(sup, twin)


def test_no_contact_retracts(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(sweep_timeout_s=0.3), objects=False)
    assert sup.final_state == "no_contact"
    _retracted(sup, twin)


def test_settings_are_validated() -> None:
    with pytest.raises(ValueError, match="axis"):
        Scenario(axis="roll")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sweep_speed_rad_s"):
        ExperimentSettings(sweep_speed_rad_s=0.0)
    with pytest.raises(ValueError, match="contact_nd"):
        Scenario(contact_nd=1.5)
    with pytest.raises(ValueError, match="consistency_fraction"):
        ExperimentSettings(consistency_fraction=0.0)
    with pytest.raises(ValueError, match="consistency_fraction"):
        ExperimentSettings(consistency_fraction=math.nan)
    ExperimentSettings(consistency_fraction=math.inf)  # the paper's procedure, from TOML


# ------------------------------------------------------------------ CLI and outputs
def test_run_cli_writes_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import pyarrow.parquet as pq

    assert main(["run", "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    keys = {
        "impact_delay_ms",
        "false_impacts",
        "contact_true_mm",
        "contact_estimate_mm",
        "contact_error_mm",
        "force_target_n",
        "force_mean_n",
        "force_error_pct",
        "settling_time_s",
        "settling_time_instant_s",
        "ripple_n",
        "contact_lost_pct",
        "mode_frequency_hz",
        "max_force_n",
        "final_state",
        "measured",
        "scored_on",
    }
    assert keys <= set(summary)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    table = pq.read_table(tmp_path / "timeseries.parquet")
    assert {
        "time_s",
        "stage",
        "reference_rad",
        "angle_rad",
        "torque_measured_nm",
        "torque_predicted_nm",
        "true_contact_force_n",
    } <= set(table.column_names)
    for name in (
        "fig8_complete.png",
        "fig10_stage1_free_motion.png",
        "fig12_stage2_post_impact.png",
        "fig14_stage3_force_control.png",
    ):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("argv", "final_state"),
    [
        # The sweep gives up before it reaches the object: no contact.
        (["--settings", "{short}"], "no_contact"),
        # At the clamp the 1 deg push on the stiff rod trips the force limit.
        (["--contact", "0.05"], "force_limit"),
    ],
)
def test_a_run_that_aborts_exits_3_and_still_writes_its_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], final_state: str
) -> None:
    short = tmp_path / "short.toml"
    short.write_text("[settings]\nsweep_timeout_s = 0.05\n")
    argv = [a.format(short=short) for a in argv]
    out = tmp_path / "out"
    assert main(["run", *argv, "--out", str(out), "--json"]) == 3
    printed = json.loads(capsys.readouterr().out)
    assert printed["final_state"] == final_state
    assert printed["reaction"] == "retract" and printed["trip_time_s"] > 0
    assert printed["ended_out_of_contact"] and printed["ended_at_rest"]
    if final_state == "force_limit":  # what tripped it, and for how long it was over
        assert printed["trip_value"] > printed["trip_limit"] == 1.5
        assert 0 < printed["peak_force_1ms_n"] <= printed["max_force_n"]
        assert printed["time_over_limit_ms"] >= 1.0
    assert json.loads((out / "summary.json").read_text()) == printed
    assert (out / "timeseries.parquet").is_file() and (out / "fig8_complete.png").is_file()


def test_run_settings_file_errors_name_the_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("sweep_speed = 2.0\n")
    assert main(["run", "--settings", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "'sweep_speed'" in err and err.count("\n") == 1


def test_calibrate_cli(tmp_path: Path) -> None:
    from flexantenna.params import load_params

    out = tmp_path / "cal.toml"
    assert main(["calibrate", "--out", str(out)]) == 0
    p = load_params(out)
    assert p.control.impact_threshold_calibrated and 0 < p.control.impact_threshold_nm_s < 10


@pytest.mark.parametrize("with_gravity", [False, True])
def test_detector_steps_through_a_late_tick_as_through_its_samples(
    params: SystemParams, with_gravity: bool
) -> None:
    """Two samples at once (``steps=2``, the angle interpolated) leave the free model where
    the two samples one by one would have, when the angle moved linearly between them."""
    one, two = (ImpactDetector(params, with_gravity=with_gravity) for _ in range(2))
    angles = 0.002 * np.arange(40) ** 1.5
    for a in angles[:20]:
        one.update(float(a), 0.0, 0.3)
        two.update(float(a), 0.0, 0.3)
    last, slope = angles[19], angles[20] - angles[19]
    one.update(float(last + slope), 0.0, 0.3)
    one.update(float(last + 2 * slope), 0.0, 0.3)
    two.update(float(last + 2 * slope), 0.0, 0.3, steps=2)
    assert two.x == pytest.approx(one.x, rel=1e-12, abs=1e-15)
    assert two.predicted_nm == pytest.approx(one.predicted_nm, rel=1e-12)


def test_the_exact_table_removes_the_lumped_models_error(params: SystemParams) -> None:
    """At lc 0.55 the paper's lumped table is 1.6-1.8 mm off on the nominal rod (its
    model error); the exact beam's table leaves the frequency measurement's 0.1-0.2 mm."""
    errors = {}
    for est in ("exact", "paper"):
        settings = ExperimentSettings(force_n=0.1, estimator=est)  # type: ignore[arg-type]
        r = run_scenario(params, Scenario(contact_nd=0.55, seed=1), settings=settings)
        assert r.metrics.final_state == "completed"
        errors[est] = abs(r.metrics.contact_error_mm)
    assert errors["exact"] < 0.5 < 1.0 < errors["paper"]
    with pytest.raises(ValueError, match="estimator='lumped' must be 'exact' or 'paper'"):
        ExperimentSettings(estimator="lumped")  # type: ignore[arg-type]
