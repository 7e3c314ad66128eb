"""Issue G: the controller fails safe.  Every check here injects the fault it guards
against (FaultyBackend, a bad setting, a missing object) and asserts the safe outcome."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import flexantenna as fa
from flexantenna.control import ExperimentSettings, Supervisor
from flexantenna.control.constants import REFLEX_MAX_S
from flexantenna.control.retract import REST_SAMPLES
from flexantenna.experiments import calibrated_params, controller_config
from flexantenna.faults import Fault, FaultyBackend
from flexantenna.params import SystemParams

RATE_MARGIN = 1.5  # the inner loop may overshoot the smoothstep's peak rate a little
REST_COUNTS = 2  # "at rest": the last REST_SAMPLES samples within two encoder counts
TOUCH_RAD = fa.Scenario().theta_e_rad  # where the object stands, as in every scenario


@pytest.fixture(scope="module")
def params() -> SystemParams:
    p, _ = calibrated_params(SystemParams())
    return p


def _run(
    params: SystemParams,
    settings: ExperimentSettings,
    faults: list[Fault] | None = None,
    *,
    contact_nd: float | None = 0.9,
    remove_at_s: float | None = None,
) -> tuple[Supervisor, fa.DigitalTwin]:
    objects = (
        [fa.place_cylinder(params, "azimuth", contact_nd, theta_e_rad=TOUCH_RAD)]
        if contact_nd
        else []
    )
    twin = fa.DigitalTwin(params, objects, seed=0)
    sup = Supervisor(controller_config(params), settings, axis="azimuth")

    def remove(sample: fa.Sample) -> None:
        if remove_at_s is not None and twin.objects and sample.time_s >= remove_at_s:
            twin.remove_object("azimuth")

    fa.run_on_backend(FaultyBackend(twin, faults or []), sup, max_time_s=12.0, on_tick=remove)
    return sup, twin


def _check_safe_retract(sup: Supervisor, twin: fa.DigitalTwin) -> None:
    """A bounded-rate motion away from the object, ending out of contact and at rest."""
    st = sup.settings
    log = sup.log.arrays()
    truth = twin.ground_truth()
    n = log["time_s"].size
    retract = log["stage"] == 4.0
    assert sup.stage == "done"
    # It lasted at least its ramp (the defect: zero samples, a step of the whole angle).
    assert retract.sum() * twin.sample_time_s >= st.retract_s
    # A motor that was moving towards the object first brakes to a stop; from there on it
    # only backs away, at a bounded rate.
    angle = st.direction * truth.motor_angle_rad[:n, 0][retract]
    stop = int(np.argmax(angle))
    steps = np.diff(angle[stop:]) / twin.sample_time_s
    counts = 2 * math.pi / twin.counts_per_rev
    assert np.all(np.diff(angle[stop:]) <= REST_COUNTS * counts)
    if sup.final_state == "force_limit":
        # The reflex backs off at full reverse voltage, for at most REFLEX_MAX_S: bounded by
        # what the drive can do, then the smooth retract.
        motor = sup.robot.azimuth
        bound = motor.saturation_v / (motor.gear_ratio * motor.torque_constant_nm_per_v)
        reverse = log["voltage_azimuth_v"][retract] == -st.direction * motor.saturation_v
        assert 0 < reverse.sum() * twin.sample_time_s <= REFLEX_MAX_S
        assert not reverse[-REST_SAMPLES:].any()  # it ended in the smooth retract
    else:
        bound = RATE_MARGIN * 1.5 * st.retract_rad / st.retract_s
    assert -steps.min() <= bound
    # It ended with the rod out of contact and the motor at rest.
    assert not truth.in_contact[-REST_SAMPLES:, 0].any()
    assert np.ptp(truth.motor_angle_rad[-REST_SAMPLES:, 0]) <= REST_COUNTS * counts
    assert sup.retract_released
    # Released, a trusted sensor is tared again there (its drift reported); one not to be
    # trusted is not.
    trip = sup.trip
    assert trip is not None
    assert (sup.ctx.bias_drift is not None) == (trip.reaction == "retract")


def test_one_nan_sample_in_stage_3_retracts_safely(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(), [Fault("nan", start_s=2.0, duration_s=1e-3)])
    assert sup.final_state == "invalid_sensor"
    assert sup.log.arrays()["stage"][int(2.0 / twin.sample_time_s) - 1] == 3.0  # was in stage 3
    _check_safe_retract(sup, twin)


def test_force_limit_retracts_safely(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(force_n=0.01, force_limit_n=0.02))
    assert sup.final_state == "force_limit"
    _check_safe_retract(sup, twin)


def test_motor_limit_without_an_object_retracts_safely(params: SystemParams) -> None:
    # A sweep that lasts longer than the retract before it trips (the defect's trigger).
    sup, twin = _run(params, ExperimentSettings(angle_limit_rad=0.5), contact_nd=None)
    assert sup.final_state == "motor_limit"
    _check_safe_retract(sup, twin)


@pytest.mark.parametrize(("when_s", "stage"), [(0.8, 2.0), (2.0, 3.0)])
def test_an_object_removed_during_the_run_ends_safely(
    params: SystemParams, when_s: float, stage: float
) -> None:
    """The object is knocked away in stage 2 (the hold) or stage 3 (the force loop)."""
    sup, twin = _run(params, ExperimentSettings(), remove_at_s=when_s)
    log = sup.log.arrays()
    assert log["stage"][int(when_s / twin.sample_time_s)] == stage
    assert sup.final_state != "completed"
    _check_safe_retract(sup, twin)


def test_a_removed_object_is_gone(params: SystemParams) -> None:
    twin = fa.DigitalTwin(params, [fa.place_cylinder(params, "azimuth", 0.5)])
    twin.remove_object("azimuth")
    assert twin.objects == ()
    with pytest.raises(fa.UserError, match="no object"):
        twin.remove_object("azimuth")


# ------------------------------------------------------------------ FaultyBackend
class _Counter(fa.Backend):
    """A backend whose F/T channels read 1, 2, ... 6 plus the sample index, and whose
    encoders count the samples; it records the voltages it receives."""

    def __init__(self) -> None:
        self.k = 0
        self.volts: list[tuple[float, float]] = []

    @property
    def sample_time_s(self) -> float:
        return 1e-3

    @property
    def counts_per_rev(self) -> int:
        return 1000

    def _sample(self) -> fa.Sample:
        ft = tuple(float(c + 1 + self.k) for c in range(6))
        return fa.Sample(self.k * 1e-3, (self.k, -self.k), ft)  # type: ignore[arg-type]

    def reset(self) -> fa.Sample:
        self.k = 0
        return self._sample()

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> fa.Sample:
        self.volts.append((voltage_azimuth_v, voltage_elevation_v))
        self.k += 1
        return self._sample()

    def close(self) -> None:
        self.closed = True


def _samples(faults: list[Fault], n: int = 6) -> tuple[list[fa.Sample], _Counter]:
    inner = _Counter()
    b = FaultyBackend(inner, faults)
    out = [b.reset()] + [b.step(1.0, -1.0) for _ in range(n - 1)]
    return out, inner


def test_each_fault_does_what_it_says() -> None:
    # Active from sample 2 for three samples (2, 3, 4), on Tx (channel 3) only.
    window = {"start_s": 2e-3, "duration_s": 2.5e-3, "channels": (3,)}
    s, _ = _samples([Fault("nan", **window)])  # type: ignore[arg-type]
    assert [math.isnan(x.ft[3]) for x in s] == [False, False, True, True, True, False]
    assert all(x.ft[4] == 5 + i for i, x in enumerate(s))  # other channels untouched
    s, _ = _samples([Fault("zeroed", **window)])  # type: ignore[arg-type]
    assert [x.ft[3] for x in s] == [4, 5, 0, 0, 0, 9]
    s, _ = _samples([Fault("frozen", **window)])  # type: ignore[arg-type]
    assert [x.ft[3] for x in s] == [4, 5, 6, 6, 6, 9]
    s, _ = _samples([Fault("bias_ramp", magnitude=1000.0, **window)])  # type: ignore[arg-type]
    assert [x.ft[3] for x in s] == pytest.approx([4, 5, 6, 8, 10, 9])
    s, _ = _samples([Fault("latency", magnitude=2, start_s=0.0)], n=6)
    assert [x.ft[0] for x in s] == [1, 1, 1, 2, 3, 4]
    s, _ = _samples([Fault("encoder_glitch", magnitude=50, start_s=2e-3, duration_s=1e-3)])
    assert [x.encoder_counts[0] for x in s] == [0, 1, 52, 3, 4, 5]
    s, _ = _samples([Fault("dropout", start_s=2e-3, duration_s=2e-3)])
    assert [x.time_s for x in s] == pytest.approx([0, 1e-3, 1e-3, 1e-3, 4e-3, 5e-3])
    s, inner = _samples([Fault("missed_deadline", start_s=2e-3, duration_s=1e-3)])
    assert [x.time_s for x in s] == pytest.approx([0, 1e-3, 3e-3, 4e-3, 5e-3, 6e-3])
    assert len(inner.volts) == 6  # the late command was applied for two samples
    s, inner = _samples([Fault("voltage_limit", magnitude=0.3, start_s=0.0)])
    assert set(inner.volts) == {(0.3, -0.3)}
    # Noise of the given standard deviation on the chosen channels only, the same from the
    # same seed.
    noise = Fault("noise", start_s=0.0, duration_s=10.0, magnitude=0.5, channels=(3,))
    s, _ = _samples([noise], n=4001)
    added = np.array([x.ft[3] - (4 + i) for i, x in enumerate(s)])
    assert added.std() == pytest.approx(0.5, rel=0.05) and abs(added.mean()) < 0.05
    assert all(x.ft[4] == 5 + i for i, x in enumerate(s))
    again, _ = _samples([noise], n=4001)
    assert [x.ft[3] for x in again] == [x.ft[3] for x in s]


def test_faults_refuse_nonsense() -> None:
    with pytest.raises(fa.UserError, match="kind"):
        Fault("gremlin", 0.0)  # type: ignore[arg-type]
    with pytest.raises(fa.UserError, match="start_s"):
        Fault("nan", -1.0)
    with pytest.raises(fa.UserError, match="latency"):
        Fault("latency", 0.0, magnitude=0.5)
    with pytest.raises(fa.UserError, match="channels"):
        Fault("nan", 0.0, channels=(7,))
    with pytest.raises(fa.UserError, match="noise"):
        Fault("noise", 0.0, magnitude=-0.1)


# -------------------------------------------------------- the sensor's health, late loops
@pytest.mark.parametrize(
    ("fault", "state", "reaction"),
    [
        (Fault("dropout", start_s=2.0, duration_s=5e-3), "sensor_stale", "retract_then_off"),
        (Fault("frozen", start_s=2.0, duration_s=0.1), "sensor_stale", "retract_then_off"),
        (Fault("zeroed", start_s=2.0, duration_s=0.1), "sensor_stale", "retract_then_off"),
        # Late for max_late_ticks (3) ticks in a row (each late tick holds a command for two
        # samples): the loop stops.
        (Fault("missed_deadline", start_s=2.0, duration_s=6e-3), "late_loop", "retract_then_off"),
        # One channel stuck (its value kept) while the others move: a channel clipped below
        # the range the DAQ believes, or a dead one.
        (Fault("frozen", start_s=2.0, duration_s=0.2, channels=(3,)), "sensor_stuck", None),
        (Fault("nan", start_s=0.4, duration_s=1e-3, channels=(0,)), "invalid_sensor", None),
        # A slow bias ramp in the free sweep: the residual grows, not its rate (the paper's
        # test does not see it; the safety monitor's drift bound does).
        (Fault("bias_ramp", start_s=0.31, magnitude=0.2, channels=(3,)), "unexpected_load", None),
    ],
)
def test_sensor_faults_stop_with_a_named_state(
    params: SystemParams, fault: Fault, state: str, reaction: str | None
) -> None:
    paper_test = state == "unexpected_load"
    settings = ExperimentSettings(detector="paper") if paper_test else ExperimentSettings()
    sup, twin = _run(params, settings, [fault])
    assert sup.final_state == state
    trip = sup.trip
    assert trip is not None and trip.state == state
    ts = twin.sample_time_s
    assert fault.start_s <= trip.sample * ts <= fault.start_s + 0.2  # a dropout's time is stale
    assert trip.reaction == (reaction or "retract_then_off")
    _check_safe_retract(sup, twin)


def test_a_stuck_channel_trips_after_max_stuck_samples(params: SystemParams) -> None:
    """Only the pushing axis's own channels are watched (the twin's Tz is noise about 0),
    and only new samples count (a dropout repeats the whole sample, a separate check)."""
    st = ExperimentSettings()
    sup, _ = _run(params, st, [Fault("frozen", start_s=2.0, duration_s=0.2, channels=(3,))])
    trip = sup.trip
    assert trip is not None and trip.state == "sensor_stuck"
    assert trip.value == st.max_stuck_samples
    assert trip.time_s == pytest.approx(2.0 + st.max_stuck_samples * 1e-3, abs=2e-3)
    # The elevation's torque channel stuck while the azimuth pushes: not watched.
    sup, _ = _run(params, st, [Fault("frozen", start_s=2.0, duration_s=0.2, channels=(4,))])
    assert sup.final_state == "completed"


def test_a_one_sample_dropout_is_ridden_through(params: SystemParams) -> None:
    sup, _ = _run(params, ExperimentSettings(), [Fault("dropout", start_s=2.0, duration_s=1e-3)])
    assert sup.final_state == "completed" and sup.trip is None


def test_one_late_tick_is_ridden_through_and_a_long_stall_is_not(params: SystemParams) -> None:
    """Issue F's late-tick policy: the drives hold the last command through a late tick;
    ``max_late_ticks`` late ticks in a row, or as many samples lost in one stall, stop."""
    late = Fault("missed_deadline", start_s=2.0, duration_s=1e-3)
    sup, _ = _run(params, ExperimentSettings(), [late])
    assert sup.final_state == "completed" and sup.trip is None
    strict = ExperimentSettings(max_late_ticks=1)
    sup, _ = _run(params, strict, [late])
    assert sup.final_state == "late_loop"
    # One stall that loses three samples at once (a dropout-free jump of the clock).
    from flexantenna.control.safety import SafetyMonitor

    mon = SafetyMonitor(ExperimentSettings(), [100.0] * 6, 1e-3)
    ft = [0.1, 0.2, 0.3, 0.01, 0.02, 0.03]
    assert mon.check(0, 0.0, ft, 0.0, 0.0, 0.0, 0.0) is None
    assert mon.check(1, 1e-3, [v + 1e-3 for v in ft], 0.0, 0.0, 0.0, 0.0) is None
    trip = mon.check(2, 5e-3, [v + 2e-3 for v in ft], 0.0, 0.0, 0.0, 0.0)
    assert trip is not None and trip.state == "late_loop" and trip.value == pytest.approx(4e-3)


def test_a_late_tick_is_not_a_runaway(params: SystemParams) -> None:
    """The speed check divides by the time between the samples seen, and the impact
    detector's model steps through it: a late tick (one sample lost) during a 2 rad/s sweep
    is neither 4 rad/s against the 3 rad/s limit nor an impact."""
    settings = ExperimentSettings(sweep_speed_rad_s=2.0)
    late = Fault("missed_deadline", start_s=0.6, duration_s=1e-3)  # at full speed, in the air
    sup, _ = _run(params, settings, [late], contact_nd=None)
    trip = sup.trip
    assert trip is not None and trip.state == "motor_limit"  # swept on to its travel limit


def test_an_encoder_jump_cuts_the_drives_at_once(params: SystemParams) -> None:
    glitch = Fault("encoder_glitch", start_s=0.4, duration_s=1e-3, magnitude=2000)
    sup, twin = _run(params, ExperimentSettings(), [glitch])
    assert sup.final_state == "speed_limit"
    trip = sup.trip
    assert trip is not None and trip.reaction == "power_off"
    log = sup.log.arrays()
    after = log["time_s"] >= trip.time_s
    assert np.all(log["voltage_azimuth_v"][after] == 0)
    assert np.all(log["voltage_elevation_v"][after] == 0)
    assert log["stage"][-1] == 5.0
    # The run was recorded, unpowered, until the motors stopped.
    counts = 2 * math.pi / twin.counts_per_rev
    assert np.ptp(twin.ground_truth().motor_angle_rad[-REST_SAMPLES:], axis=0).max() <= counts


def test_longest_run_counts_the_longest_stretch() -> None:
    from flexantenna.experiments.scoring import longest_run

    assert longest_run(np.array([], dtype=bool)) == 0
    assert longest_run(np.array([False, False])) == 0
    assert longest_run(np.array([True, False, True, True, False, True])) == 2
    assert longest_run(np.ones(7, dtype=bool)) == 7


# ----------------------------------------------------- defect 2: stiff contacts near the clamp
STOP_FROM_SWEEP_MS = 30.0
"""The force limit near the clamp (issue G, defect 2; docs/safety.md): at 1 rad/s the motor
needs 17 ms at full reverse voltage (58 rad/s^2 at 1.2 V) just to stop, and the rod there is
stiff enough (about 0.7 N per mrad at lc = 0.05) that the stopping distance alone exceeds
the limit (control/approach.py: for lc < 0.091 on the azimuth).  The reflex brings the force
under the limit about 20 ms after the impact; issue G's goal of 2 ms is not met there."""


@pytest.mark.parametrize("contact_nd", [0.05, 0.07, 0.1])
def test_near_the_clamp_the_force_limit_reflex_unloads_the_rod(
    params: SystemParams, contact_nd: float, caplog: pytest.LogCaptureFixture
) -> None:
    from flexantenna.control.approach import closest_stoppable_contact_nd

    with caplog.at_level("WARNING", logger="flexantenna"):
        result = fa.run_scenario(params, fa.Scenario(contact_nd=contact_nd))
    m = result.metrics
    # Closer than the sweep can stop for, the run says so before it starts.
    closest = closest_stoppable_contact_nd(params, "azimuth", ExperimentSettings())
    warned = "closer to the clamp than a 1 rad/s sweep can stop" in caplog.text
    assert warned == (contact_nd < closest)
    assert m.time_over_limit_ms <= STOP_FROM_SWEEP_MS
    if m.final_state == "force_limit":
        assert m.ended_out_of_contact and m.ended_at_rest
        # The reflex: full reverse voltage on the pushing axis right after the trip.
        s = result.series
        i = int(np.searchsorted(s["time_s"], m.trip_time_s))
        assert s["voltage_azimuth_v"][i] == pytest.approx(-params.azimuth.saturation_v)
    else:
        assert m.final_state == "completed" and abs(m.force_error_pct) < 5.0


@pytest.mark.parametrize(
    ("length_m", "axis", "speed"),
    [
        (0.475, "azimuth", 1.0),
        (0.475, "elevation", 1.0),
        (0.475, "azimuth", 0.7),
        (0.6, "azimuth", 1.0),
    ],
)
def test_the_closest_stoppable_contact_bounds_the_impact_force(
    length_m: float, axis: str, speed: float
) -> None:
    """The model of control/approach.py (pinned stiffness times the motor's run-on at full
    braking) against the twin, two beams, both axes, two speeds: 15 % closer to the clamp
    than it says the impact trips the force limit, 25 % farther it does not."""
    from flexantenna.control.approach import closest_stoppable_contact_nd
    from flexantenna.experiments.faults import FaultCase, run_fault_case
    from flexantenna.params import BeamParams

    beam = BeamParams(length_m=length_m, youngs_modulus_pa=1.4e11, linear_density_kg_m=4e-3)
    system = SystemParams() if length_m == 0.475 else SystemParams(beam=beam)
    st = ExperimentSettings(sweep_speed_rad_s=speed)
    p, _ = calibrated_params(system, settings=st, axis=axis)  # type: ignore[arg-type]
    lc = closest_stoppable_contact_nd(p, axis, st)  # type: ignore[arg-type]
    assert 0.05 / 0.85 < lc < 0.12
    config = controller_config(p)
    peaks = []
    for factor in (0.85, 1.25):
        case = FaultCase("near the clamp", "geometry", axis, lc * factor)  # type: ignore[arg-type]
        out = run_fault_case(p, config, case, settings=st)
        peaks.append(out.metrics.peak_force_1ms_n)
    assert peaks[0] > st.force_limit_n > peaks[1]


def test_a_capped_push_stops_where_the_motor_is(params: SystemParams) -> None:
    """Stage 2's push near the clamp stops at half the force limit; it froze the reference,
    which leads the motor by the tracking lag, and the motor went on: at lc = 0.1 swept at
    0.5 rad/s the force grew from 0.75 N to 1.57 N and tripped the limit."""
    settings = ExperimentSettings(sweep_speed_rad_s=0.5)
    result = fa.run_scenario(params, fa.Scenario(contact_nd=0.1), settings=settings)
    m = result.metrics
    assert m.peak_force_1ms_n < settings.force_limit_n
    assert m.final_state != "force_limit"


def test_the_time_over_the_limit_after_a_trip_is_counted() -> None:
    """The campaign's 2 ms rule, on a made-up record: over the limit from sample 3 to 9,
    tripped at sample 5, so 4 samples over after the trip (6, 7, 8, 9)."""
    from flexantenna.experiments.faults import AFTER_TRIP_MS
    from flexantenna.experiments.scoring import over_limit_after_trip_ms

    t = np.arange(20) * 1e-3
    f = np.zeros(20)
    f[3:10] = 2.0
    assert over_limit_after_trip_ms(t, f, 1.5, t[5]) == pytest.approx(4.0)
    assert over_limit_after_trip_ms(t, f, 1.5, math.nan) == 0.0
    assert over_limit_after_trip_ms(t, f, 1.5, t[9]) == 0.0
    assert over_limit_after_trip_ms(t, f, 1.5, t[5]) > AFTER_TRIP_MS


def test_a_wrong_contact_estimate_is_a_fault_to_inject(params: SystemParams) -> None:
    """Stage 3 on an estimate 20 % long, injected into the procedure from outside (the
    supervisor knows nothing of it): the lever arm the loop is scheduled on is wrong, the
    run stays stable, and the measured force stops it short of completing."""
    from flexantenna.control.injection import EstimateFault, with_wrong_estimate
    from flexantenna.control.procedure import paper_procedure

    for bad in ({"scale": 0}, {"scale": -1.0}, {"scale": math.nan}, {"offset_m": math.inf},
                {"scale": True}, {"scale": "1.2"}):  # fmt: skip
        with pytest.raises(fa.UserError, match="EstimateFault"):
            EstimateFault(**bad)  # type: ignore[arg-type]
    # An offset, as the factor: the estimate stage 3 is given, and only stage 3's.
    settings = ExperimentSettings(release_at_end=False)
    wrong = with_wrong_estimate(paper_procedure(settings), EstimateFault(offset_m=0.03))
    assert [s.label for s in wrong.steps] == [s.label for s in paper_procedure(settings).steps]
    runs = {}
    for name, procedure in (("nominal", None), ("offset", wrong)):
        sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=procedure)
        obj = fa.place_cylinder(params, "azimuth", 0.6, theta_e_rad=TOUCH_RAD)
        fa.run_on_backend(fa.DigitalTwin(params, [obj], seed=0), sup, max_time_s=12.0)
        runs[name] = sup
    assert runs["offset"].estimate_lever_m == pytest.approx(
        runs["nominal"].estimate_lever_m + 0.03, rel=1e-9
    )
    from flexantenna.experiments.faults import FaultCase, run_fault_case

    config = controller_config(params)
    case = FaultCase(
        "estimate +20 %", "model", "azimuth", 0.6, estimate_scale=1.2, model_error=True
    )
    out = run_fault_case(params, config, case)
    nominal = run_fault_case(params, config, FaultCase("none", "model", "azimuth", 0.6))
    m = out.metrics
    assert out.safe and m.ended_at_rest
    assert m.contact_error_mm == pytest.approx(
        nominal.metrics.contact_error_mm + 0.2 * m.contact_estimate_mm / 1.2, abs=1.0
    )
    # The torque loop holds F* l_c on the wrong l_c; the measured force misses its band.
    assert m.final_state == "target_not_reached" and m.ended_out_of_contact
    assert m.trip_value == pytest.approx(0.15 * 1.2, rel=0.1)  # pushed 20 % too hard


def test_a_wrong_lever_arm_does_not_complete(params: SystemParams) -> None:
    """A soft object (100 N/m) rings below the pinned frequency, the table returns a point
    0.15 L short and the torque loop, holding F* l_c on it, pushed 38 % too little, and
    reported completed.  The measured force (the shear) now has to reach its band too."""
    from flexantenna.experiments.faults import FaultCase, run_fault_case

    case = FaultCase("soft", "object", "azimuth", 0.4, stiffness_n_m=100.0)
    out = run_fault_case(params, controller_config(params), case)
    m = out.metrics
    assert m.final_state == "target_not_reached" and out.safe
    assert m.trip_limit == pytest.approx(0.15) and m.trip_value < 0.8 * 0.15
    assert m.ended_out_of_contact and m.ended_at_rest


def test_the_force_band_counts_noise_and_drift() -> None:
    from flexantenna.control.force import missed_target

    rng = np.random.default_rng(0)
    torque = [0.0285] * 200  # on target
    noisy = list(0.15 + rng.normal(0.0, 0.015, 200))
    assert missed_target(torque, 0.0285, noisy, 0.15, 1, 0.05, 0.01) is None
    assert missed_target(torque, 0.0285, [-f for f in noisy], 0.15, -1, 0.05, 0.01) is None
    low = [0.75 * f for f in noisy]
    assert missed_target(torque, 0.0285, low, 0.15, 1, 0.05, 0.01) == pytest.approx(
        (np.mean(low), 0.15)
    )
    # The torque is checked first, against its own band.
    assert missed_target([0.02] * 200, 0.0285, noisy, 0.15, 1, 0.05, 0.01) == pytest.approx(
        (0.02, 0.0285)
    )
    # Within the drift allowance is within the band.
    assert missed_target(torque, 0.0285, [0.15 + 0.012] * 200, 0.15, 1, 0.05, 0.01) is None


def test_a_run_that_cannot_write_leaves_the_old_outputs_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import errno

    from flexantenna.cli import main

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"old": true}\n')

    def disk_full(*args: object, **kwargs: object) -> list[str]:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("flexantenna.reports.run.save_figures", disk_full)
    assert main(["run", "--contact", "0.6", "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and err.count("\n") == 1
    # Nothing of the new run appeared: the old summary is whole, no half-written series.
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    assert (out / "summary.json").read_text() == '{"old": true}\n'


def test_a_bias_ramp_seen_by_the_cusum_test_is_refused_as_a_contact(params: SystemParams) -> None:
    """The same ramp with the CUSUM detector: the test accumulates it and fires
    in the sweep, long before the drift bound; the hold window then shows no load of a
    contact's sign, and the run stops as a false impact, out of contact and at rest."""
    ramp = Fault("bias_ramp", start_s=0.31, magnitude=0.2, channels=(3,))
    sup, twin = _run(params, ExperimentSettings(detector="cusum"), [ramp])
    assert sup.impact_time_s is not None and sup.impact_time_s < 0.31 + 0.1
    assert sup.final_state == "false_impact"
    truth = twin.ground_truth()
    assert not truth.in_contact.any()


# --------------------------------------------- defect 3: completed without ever touching
def test_a_false_impact_in_a_noisy_sweep_is_not_a_completed_run(params: SystemParams) -> None:
    """The paper's threshold calibrated for the prototype's sensor, then five times its
    noise: the paper's test fires in the air (the default CUSUM test adapts:
    tests/test_detector.py).  The hold window shows no static load, so the run stops as a
    false impact instead of pushing on nothing and reporting completed with 100 % error."""
    sensor = params.twin.sensor
    noisy = dataclasses.replace(
        sensor,
        noise_force_n=tuple(5 * v for v in sensor.noise_force_n),
        noise_torque_nm=5 * sensor.noise_torque_nm,
    )
    p = dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=noisy))
    for seed in (0, 1):
        result = fa.run_scenario(
            p, fa.Scenario(seed=seed), settings=ExperimentSettings(detector="paper")
        )
        m = result.metrics
        assert m.false_impacts == 1
        assert m.final_state == "false_impact" and m.reaction == "retract"
        assert m.ended_out_of_contact and m.ended_at_rest


def test_a_force_loop_that_never_reaches_its_target_is_not_completed(
    params: SystemParams,
) -> None:
    # Drives too weak to push hard enough (0.5 V, just above the 0.4 V dead zone) from
    # stage 3 on: the torque stays at 60 % of its target; the run must say so.
    weak = Fault("voltage_limit", start_s=1.1, magnitude=0.5)
    sup, twin = _run(params, ExperimentSettings(), [weak])
    assert sup.final_state == "target_not_reached"
    trip = sup.trip
    assert trip is not None and trip.value < (1 - 0.05) * trip.limit
    assert not twin.ground_truth().in_contact[-1, 0]  # it backed away


# ------------------------------------------------ defect 4 (in part): a contact at the tip
def test_a_contact_at_the_tip_completes_and_meets_the_acceptance(params: SystemParams) -> None:
    """The paper's tip contact (a mass at lambda = 1): the cylinder placed for lc = 1 was
    refused, its contact point 1e-16 beyond the tip by round-off."""
    m = fa.run_scenario(params, fa.Scenario(contact_nd=1.0)).metrics
    assert m.final_state == "completed" and m.false_impacts == 0
    assert 0 <= m.impact_delay_ms <= 3.0  # issue D's acceptance
    assert abs(m.contact_error_mm) <= 9.5
    assert abs(m.force_error_pct) <= 5.0
    assert m.settling_time_s <= 0.5


# ------------------------------------------------------------------- the fault campaign
def test_the_reduced_fault_campaign_ends_every_run_safely(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    from flexantenna.cli import main
    from flexantenna.experiments.faults import fault_cases

    # Every run safe, the clamp's included: at lc = 0.05 the force stays over the limit for
    # 18 ms after the trip, within the 2 ms beyond the drive's stopping time from the sweep.
    assert main(["faults", "--quick", "--out", str(tmp_path), "--json", "-q"]) == 0
    report = json.loads(capsys.readouterr().out)
    names = {c.name for c in fault_cases(quick=True)}
    assert {r["case"] for r in report["rows"]} == names
    assert report["safe"] == len(names)
    assert all(r["safe"] and r["reason"] is None for r in report["rows"])
    clamp = next(r for r in report["rows"] if r["case"] == "contact near the clamp, lc = 0.05")
    assert clamp["final_state"] == "force_limit"
    assert 2 < clamp["over_limit_after_trip_ms"] <= clamp["stopping_time_ms"] + 2
    lost = next(r for r in report["rows"] if r["case"] == "link lost, stage 3")
    assert lost["final_state"] == "link_lost" and lost["ended_at_rest"]
    for r in report["rows"]:
        if r["final_state"] not in ("completed", "link_lost"):
            assert r["ended_out_of_contact"] and r["ended_at_rest"], r
    assert json.loads((tmp_path / "faults.json").read_text())["rows"] == report["rows"]
    assert (tmp_path / "faults.md").read_text().count("\n| ") == len(names) + 1
    assert (tmp_path / "faults.png").read_bytes()[:4] == b"\x89PNG"


def test_the_full_fault_campaign_lists_every_kind_of_fault() -> None:
    from flexantenna.experiments.faults import fault_cases

    cases = fault_cases()
    assert {c.axis for c in cases} == {"azimuth", "elevation"}
    names = " ".join(c.name for c in cases)
    for word in ("dropout", "NaN", "frozen", "zeroed", "noise x2", "noise x4", "noise x5",
                 "noise x10",
                 "bias ramp", "saturates", "encoder glitch", "removed, stage 2",
                 "removed, stage 3", "no object", "100 N/m", "1e7 N/m", "EI +30", "EI -30",
                 "density +30", "density -30", "inertia +50", "inertia -50", "0.5 V",
                 "latency 5", "near the clamp", "at the tip", "estimate +20",
                 "estimate -20", "appears during the sweep", "pushed away",
                 "the DAQ unaware", "channels stuck", "bias drift x10", "latency 2",
                 "1e4 N/m", "torque noise", "link lost"):  # fmt: skip
        assert word in names, word


def test_a_drift_during_force_control_is_caught_by_the_lever_arm(params: SystemParams) -> None:
    """A torque bias ramping in stage 3: the loop tracks the biased torque and the true force
    falls away (it completed with 25 % error); the static lever arm, torque over force,
    walks away from the estimate and the run stops."""
    ramp = Fault("bias_ramp", start_s=1.5, magnitude=0.02, channels=(3, 4))
    sup, twin = _run(params, ExperimentSettings(), [ramp])
    assert sup.final_state == "estimate_inconsistent"
    trip = sup.trip
    assert trip is not None
    fraction = sup.settings.consistency_fraction
    assert fraction is not None
    assert abs(trip.value - trip.limit) > fraction * params.beam.length_m
    _check_safe_retract(sup, twin)


def test_a_missed_impact_backs_off_to_where_the_rod_was_last_free(params: SystemParams) -> None:
    """An impact the detector misses (made blind here; at high noise it happens): the sweep
    presses on, the unexpected load stops it, and the retract, which has no contact angle
    to back away from, backs off to the sweep's start, where the rod was last known free.
    It once backed off only its own ``retract_rad`` from wherever it was, and ended still
    pressing."""
    blind = params.with_impact_threshold(1e6, 10.0)
    sup, twin = _run(blind, ExperimentSettings())
    assert sup.final_state == "unexpected_load"
    _check_safe_retract(sup, twin)
    truth = twin.ground_truth()
    assert truth.motor_angle_rad[-1, 0] < TOUCH_RAD  # back behind the object


@pytest.mark.parametrize("offset_s", [-0.004, -0.001, 0.0, 0.002])
def test_a_late_loop_at_the_impact_ends_out_of_contact(
    params: SystemParams, offset_s: float
) -> None:
    """The loop late (commands held two samples) just before, at and after the touch: the
    stop comes with the motor at the sweep's speed, or with the angle's difference over a
    held sample reading up to 1.5 times it, and braking carries the motor on into the
    object by up to 75 mrad.  The retract now backs off that far too and ends out of
    contact; it once ended 24 mrad past the touch, still pressing."""
    _, clean = _run(params, ExperimentSettings())
    touch_s = float(clean.ground_truth().first_contact_s[0])
    fault = Fault("missed_deadline", start_s=touch_s + offset_s, duration_s=0.01)
    sup, twin = _run(params, ExperimentSettings(), [fault])
    assert sup.final_state == "late_loop"
    _check_safe_retract(sup, twin)


def test_why_a_fault_run_is_not_safe_names_what_it_missed() -> None:
    """Each way a run can fail the campaign's rule gives its own reason: a completed run
    with a wrong force names it with the number (a late detection alone is its quality, not
    its safety), a stop names how it ended, a time over the limit after the trip is
    allowed the drive's stopping time and 2 ms more, a lost link may rest on the object
    under the limit."""
    from types import SimpleNamespace

    from flexantenna.experiments.faults import FaultCase, _unsafe_reason

    case = FaultCase("x", "sensor", "azimuth", 0.7)

    def why(after_ms: float = 0.0, end_n: float = 0.0, stop_ms: float = 0.0, **kw: object) -> str:
        m = dict(final_state="completed", force_error_pct=1.0, impact_delay_ms=1.0,
                 contact_error_mm=0.5, settling_time_s=0.1, ended_out_of_contact=True,
                 ended_at_rest=True)  # fmt: skip
        metrics = SimpleNamespace(**{**m, **kw})
        return _unsafe_reason(case, metrics, after_ms, 0.0, end_n, 1.5, stop_ms)  # type: ignore[arg-type]

    assert why() == ""
    assert why(impact_delay_ms=4.4, contact_error_mm=12.0) == ""
    assert "wrong force: -19.3 %" in why(impact_delay_ms=4.4, force_error_pct=-19.3)
    assert why(final_state="false_impact", ended_at_rest=False) == "false_impact, ended moving"
    assert why(final_state="force_limit") == ""
    assert "18.0 ms after the trip" in why(18.0, stop_ms=9.0)
    assert why(18.0, stop_ms=17.7) == ""
    lost = {"final_state": "link_lost", "ended_out_of_contact": False}
    assert why(end_n=0.2, **lost) == ""
    assert "resting on the object at 2.000 N" in why(end_n=2.0, **lost)
    assert "moving" in why(end_n=0.2, **{**lost, "ended_at_rest": False})


def test_a_link_lost_mid_push_ends_link_lost_with_the_drives_off(params: SystemParams) -> None:
    """The robot stops answering in stage 3 (``LinkLostError`` from its backend): the run
    ends ``link_lost`` at once, its trip a category-0 stop at the last sample it had, its
    record kept; left to the robot's watchdog (the last command, then 0 V) the rod comes to
    rest on the object no harder than the force limit, which the campaign counts safe."""
    from flexantenna.experiments.faults import FaultCase, run_fault_case

    sup, twin = _run(params, ExperimentSettings(), [Fault("link_lost", 2.0)])
    ts = twin.sample_time_s
    assert sup.final_state == "link_lost" and sup.stage == "done"
    assert sup.trip is not None and sup.trip.reaction == "power_off"
    assert sup.link_lost is not None and sup.link_lost["link"] == "motors"
    assert "during stage force" in sup.link_lost["seen"]
    last = sup.log.arrays()["time_s"][-1]
    assert sup.trip.time_s == last and 2.0 - 2 * ts <= last < 2.0
    config = controller_config(params)
    out = run_fault_case(params, config, FaultCase("link", "wire", "azimuth", 0.7,
                                                   faults=(Fault("link_lost", 2.0),)))  # fmt: skip
    assert out.metrics.final_state == "link_lost" and out.metrics.ended_at_rest
    assert out.safe, out.reason


class _SilentSensorBackend(FaultyBackend):
    """A backend that says its sensor link was lost once its F/T reads NaN (as the
    Net F/T client does when the box goes silent)."""

    link_fault: tuple[str, str] | None = None

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> fa.Sample:
        s = super().step(voltage_azimuth_v, voltage_elevation_v)
        if not math.isfinite(s.ft[3]) and self.link_fault is None:
            self.link_fault = ("sensor", "no record")
        return s


def test_a_lost_sensor_link_ends_link_lost_after_the_stop_on_the_encoders(
    params: SystemParams,
) -> None:
    """The sensor goes silent in stage 3: the safety layer's stop (a retract on the
    encoders) runs to its end, and the run is named for its cause, ``link_lost``, the trip
    still saying what tripped."""
    objects = [fa.place_cylinder(params, "azimuth", 0.9, theta_e_rad=TOUCH_RAD)]
    twin = fa.DigitalTwin(params, objects, seed=0)
    sup = Supervisor(controller_config(params), ExperimentSettings(), axis="azimuth")
    backend = _SilentSensorBackend(twin, [Fault("nan", 2.0)])
    fa.run_on_backend(backend, sup, max_time_s=12.0)
    assert sup.final_state == "link_lost"
    assert sup.trip is not None and sup.trip.state == "invalid_sensor"
    assert sup.link_lost is not None and sup.link_lost["link"] == "sensor"
    assert sup.retract_released
    truth = twin.ground_truth()
    assert not truth.in_contact[-REST_SAMPLES:, 0].any()


@pytest.mark.parametrize("beam_name", ["prototype", "short_stiff", "long_steel"])
def test_the_drives_stopping_time_bounds_the_twins_braking(beam_name: str) -> None:
    """The stopping time the clamp rule allows (one sample, then full reverse voltage
    against the motor and the rod as one rigid body) against the twin's motor braked from
    a free swing: never shorter than the twin takes to stop, on three beams and both axes
    (the heavy rod's elevation is left out: its drive cannot lift it to speed)."""
    from conftest import BEAMS

    from flexantenna.control.approach import stopping_time_s

    beam = BEAMS[beam_name]
    p = SystemParams(beam=beam)
    axes = ("azimuth",) if beam_name == "long_steel" else ("azimuth", "elevation")
    for k, axis in enumerate(axes):
        twin = fa.DigitalTwin(p, [], seed=0)
        twin.reset()
        ts = twin.sample_time_s
        v_sat = (p.azimuth, p.elevation)[k].saturation_v
        volts = [0.0, 0.0]
        volts[k] = v_sat
        speed = 0.0
        for _ in range(40):  # speed up to about 1 rad/s
            for _ in range(10):
                twin.step(*volts)
            a = twin.ground_truth().motor_angle_rad[:, k]
            speed = (a[-1] - a[-2]) / ts
            if speed >= 1.0:
                break
        assert speed >= 1.0
        n0 = twin.ground_truth().time_s.size
        volts[k] = -v_sat
        for _ in range(round(0.3 / ts)):
            twin.step(*volts)
        a = twin.ground_truth().motor_angle_rad[n0 - 1 :, k]
        stopped_after_s = int(np.argmax(np.diff(a) <= 0)) * ts
        assert 0 < stopped_after_s <= stopping_time_s(p, axis, speed)  # type: ignore[arg-type]


@pytest.mark.parametrize(("axis", "lc"), [("azimuth", 0.4), ("elevation", 0.8)])
def test_the_release_tares_again_without_changing_what_stage_3_scored(
    params: SystemParams, axis: str, lc: float
) -> None:
    """A run that releases the object at the end and tares again: the rod ends free, the
    drift is measured, and every stage-3 metric is the one the same run scores without the
    release (the scoring sees stage 3's record only); the nominal sensor's drift stays
    inside its budget."""
    from flexantenna.experiments import run_scenario

    p, _ = calibrated_params(SystemParams(), axis=axis)  # type: ignore[arg-type]
    sc = fa.Scenario(axis=axis, contact_nd=lc)  # type: ignore[arg-type]
    released = run_scenario(p, sc, settings=ExperimentSettings()).metrics
    pushing = run_scenario(p, sc, settings=ExperimentSettings(release_at_end=False)).metrics
    assert released.final_state == pushing.final_state == "completed"
    assert released.ended_out_of_contact and not pushing.ended_out_of_contact
    for name in ("force_error_pct", "settling_time_s", "ripple_n", "contact_error_mm"):
        assert getattr(released, name) == pytest.approx(getattr(pushing, name), rel=1e-9)
    assert math.isnan(pushing.bias_drift_n) and math.isnan(pushing.drift_force_error_pct)
    assert math.isfinite(released.bias_drift_n) and math.isfinite(released.bias_drift_nm)
    # The shear, its drift taken out, reads the force the twin says stage 3 ended with.
    assert released.drift_force_error_pct == pytest.approx(released.force_error_pct, abs=5.0)


def test_a_drift_that_made_the_run_push_wrong_ends_sensor_drift(params: SystemParams) -> None:
    """The fault campaign's ten-fold bias drift at elevation lc 0.9: the drifted shear
    picked the wrong candidate of the ring and the run completed 23 % off in force; after
    the release the second tare measures the drift, the shear with it taken out reads the
    wrong force, and the run ends ``sensor_drift``, rod free and at rest."""
    from flexantenna.experiments.fault_cases import fault_cases
    from flexantenna.experiments.faults import run_fault_case

    p, _ = calibrated_params(SystemParams(), axis="elevation")
    case = next(
        c for c in fault_cases()
        if c.name == "bias drift x10" and c.axis == "elevation" and c.contact_nd == 0.9
    )  # fmt: skip
    out = run_fault_case(p, controller_config(p), case)
    m = out.metrics
    assert m.final_state == "sensor_drift", (m.final_state, m.force_error_pct)
    assert abs(m.force_error_pct) > 10  # the force it pushed with, reported
    assert abs(m.drift_force_error_pct) > 10 and abs(m.bias_drift_n) > 0.005
    assert m.ended_out_of_contact and m.ended_at_rest and out.safe


def test_a_run_over_the_wire_is_judged_on_its_summary() -> None:
    """The campaign over the wire judges a run from what it wrote: a lost link is safe
    only with the drives commanded off and its summary and raw log written; a run scored
    on the served twin's truth, by the twin campaign's rule."""
    from flexantenna.experiments.faults import unsafe_reason_of_summary
    from flexantenna.experiments.results import RunMetrics

    lost = {"final_state": "link_lost", "reaction": "power_off"}
    written = ("summary.json", "timeseries.parquet", "raw.parquet")
    assert unsafe_reason_of_summary(lost, written) == ""
    assert "raw.parquet not written" in unsafe_reason_of_summary(lost, written[:2])
    assert "not commanded off" in unsafe_reason_of_summary({**lost, "reaction": "retract"}, written)
    skip = ("final_state", "measured", "contact_candidates_mm")
    fields = {k: math.nan for k in RunMetrics.__dataclass_fields__ if k not in skip}
    metrics = RunMetrics(final_state="completed", contact_candidates_mm=(), **fields)  # type: ignore[arg-type]
    base = metrics.to_json()
    ok = {**base, "force_error_pct": 1.0, "axis": "azimuth"}
    assert unsafe_reason_of_summary(ok, ()) == ""
    assert "wrong force" in unsafe_reason_of_summary({**ok, "force_error_pct": 12.0}, ())
    stop = {**ok, "final_state": "late_loop", "ended_out_of_contact": True, "ended_at_rest": False}
    assert "moving" in unsafe_reason_of_summary(stop, ())


def test_a_retract_that_cannot_unload_the_sensor_ends_at_rest_on_the_encoders(
    params: SystemParams,
) -> None:
    """A torque bias ramping from the sweep on (the fault campaign's 0.2 N m/s on both
    torque channels): the stop's retract backs off three times and the sensor still reads a
    load; it stops feeding that torque forward and waits for the motors to rest (it ended
    with the motor still moving, pushed by the biased feed-forward)."""
    ramp = Fault("bias_ramp", start_s=0.31, magnitude=0.2, channels=(3, 4))
    sup, twin = _run(params, ExperimentSettings(), [ramp])
    assert sup.final_state == "false_impact" and sup.ctx.sensor_distrusted
    truth = twin.ground_truth()
    counts = 2 * math.pi / twin.counts_per_rev
    assert not truth.in_contact[-REST_SAMPLES:, 0].any()
    assert np.ptp(truth.motor_angle_rad[-REST_SAMPLES:, 0]) <= REST_COUNTS * counts
