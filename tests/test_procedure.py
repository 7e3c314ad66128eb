"""Procedures built from stages: ones the paper's experiment does not have, run on the twin
by the unchanged supervisor; the procedure's routing and its checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexantenna.control import (
    END,
    STAGES,
    ExperimentSettings,
    Hold,
    Outcome,
    Procedure,
    Retract,
    RunContext,
    SettingsError,
    Step,
    Supervisor,
    Sweep,
    SweepSettings,
    Tare,
    paper_procedure,
    run_on_backend,
    sweep_procedure,
)
from flexantenna.control.measure import Measure
from flexantenna.experiments import calibrated_params, controller_config
from flexantenna.params import SystemParams
from flexantenna.twin import DigitalTwin, place_cylinder

CONTACT_ND = 0.6
SAME_ANGLE_RAD = 2e-3
"""Two sweeps into the same standing object detect it within 2 mrad of each other: the
detection delay (1-3 ms at 1 rad/s) and the encoder's quantum (16 urad) are far below."""
SAME_CONTACT_M = 5e-3
"""Two holds on the same contact estimate it within 5 mm of each other and of the truth
(about 1 % of L; the estimator's error away from the peak of w1(lc) is below 1 mm)."""


@pytest.fixture(scope="module")
def params() -> SystemParams:
    """The prototype with its impact threshold calibrated (the paper's procedure)."""
    p, _ = calibrated_params(SystemParams(), ExperimentSettings())
    return p


def _stage_runs(stage_column: np.ndarray) -> list[str]:
    """The stages in the order the run went through them (repeats collapsed)."""
    names = [STAGES[int(i)] for i in stage_column]
    return [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]


def test_sweep_hold_retract_and_sweep_again_on_the_twin(params: SystemParams) -> None:
    settings = ExperimentSettings()
    procedure = Procedure(
        [
            Tare(settings.tare_s),
            Sweep(settings.sweep),
            Hold(settings.hold),
            Retract(settings.retract),
            # The rod rings after its release, and the impact detector's model starts from a
            # rod at rest: a second tare lets the ring decay (the rod's damping ratio is
            # about 0.015: a time constant of about 0.5 s) and zeroes the sensor again.
            Tare(1.0),
            Sweep(dataclasses.replace(settings.sweep, sweep_speed_rad_s=0.5)),
            Hold(settings.hold),
        ],
        name="touch twice",
    )
    assert [s.label for s in procedure.steps] == [
        "tare", "sweep", "hold", "retract", "tare_2", "sweep_2", "hold_2",
    ]  # fmt: skip
    obj = place_cylinder(params, "azimuth", CONTACT_ND, theta_e_rad=0.08)
    twin = DigitalTwin(params, [obj], seed=3)
    sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=procedure)
    impacts: list[tuple[float, float]] = []
    estimates: list[float] = []

    def record(_: object) -> None:
        if sup.impact_time_s is not None and (not impacts or impacts[-1][0] != sup.impact_time_s):
            assert sup.ctx.contact_angle_rad is not None
            impacts.append((sup.impact_time_s, sup.ctx.contact_angle_rad))
        est = sup.estimate
        if est is not None and (not estimates or estimates[-1] != est.contact_m):
            estimates.append(est.contact_m)

    run_on_backend(twin, sup, max_time_s=8.0, on_tick=record)
    assert sup.final_state == "completed" and sup.trip is None
    log = sup.log.arrays()
    assert _stage_runs(log["stage"]) == [
        "tare", "sweep", "hold", "retract", "tare", "sweep", "hold", "done",
    ]  # fmt: skip
    # Two impacts on the same object, at the same angle; two estimates of the same point.
    assert len(impacts) == 2 and impacts[1][0] > impacts[0][0]
    assert impacts[1][1] == pytest.approx(impacts[0][1], abs=SAME_ANGLE_RAD)
    true_lc = obj.contact_point_m(params.beam.diameter_m / 2)
    assert len(estimates) == 2
    assert estimates[0] == pytest.approx(true_lc, abs=SAME_CONTACT_M)
    assert estimates[1] == pytest.approx(true_lc, abs=SAME_CONTACT_M)
    # The twin's truth: in contact over each hold's second half (the rod may rebound off the
    # object for a tenth of a second after the impact), out of contact when the retract
    # ended.
    truth = twin.ground_truth()
    n = min(truth.time_s.size, log["time_s"].size)
    stage, touching = log["stage"][:n], truth.in_contact[:n, 0]
    retract = np.flatnonzero(stage == STAGES.index("retract"))
    assert not touching[retract[-1]]
    for start, stop in ((impacts[0][0], retract[0]), (impacts[1][0], n - 1)):
        late = start + params.control.window_s / 2
        hold = (log["time_s"][:n] > late) & (np.arange(n) < stop)
        assert hold.any() and touching[hold].all()
    assert sup.retract_released is True


def test_a_routed_outcome_ends_the_procedure_without_a_retract(params: SystemParams) -> None:
    settings = ExperimentSettings(sweep_timeout_s=0.2)
    procedure = Procedure([Tare(0.05), Step(Sweep(settings.sweep), next={"no_contact": END})])
    sup = Supervisor(controller_config(params), settings, axis="elevation", procedure=procedure)
    run_on_backend(DigitalTwin(params, [], seed=1), sup, max_time_s=2.0)
    assert sup.final_state == "no_contact" and sup.trip is None
    assert "retract" not in _stage_runs(sup.log.arrays()["stage"])


def test_an_unrouted_failure_stops_with_the_retract(params: SystemParams) -> None:
    settings = ExperimentSettings(sweep_timeout_s=0.2)
    procedure = Procedure([Tare(0.05), Sweep(settings.sweep), Hold(settings.hold)])
    sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=procedure)
    run_on_backend(DigitalTwin(params, [], seed=1), sup, max_time_s=3.0)
    assert sup.final_state == "no_contact"
    assert sup.trip is not None and sup.trip.state == "no_contact"
    assert sup.trip.value > sup.trip.limit == 0.2
    # The retract released the rod: a second tare there measures the drift, the stop's
    # state stays the run's.
    runs = _stage_runs(sup.log.arrays()["stage"])
    assert runs == ["tare", "sweep", "retract", "tare", "done"]
    assert sup.ctx.bias_drift is not None and sup.final_state == "no_contact"


class _Wait:
    """A stage of the test's own: stand still for ``wait_s``, then end ``outcome``."""

    kind = "hold"
    guarded = True

    def __init__(self, wait_s: float, outcome: str) -> None:
        self.wait_s, self.outcome = wait_s, outcome

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        return None

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        return Outcome(self.outcome) if tau_s >= self.wait_s else None

    def exit(self, ctx: RunContext) -> None:
        pass


def test_a_stage_of_ones_own_is_routed_by_its_outcome_names(params: SystemParams) -> None:
    settings = ExperimentSettings()
    procedure = Procedure(
        [
            Tare(0.05),
            Step(_Wait(0.02, "left"), label="choose", next={"left": "second"}),
            Step(_Wait(0.02, "done"), label="skipped"),
            Step(_Wait(0.03, "done"), label="second"),
        ]
    )
    sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=procedure)
    run_on_backend(DigitalTwin(params, [], seed=1), sup, max_time_s=1.0)
    assert sup.final_state == "completed"
    t = sup.log.arrays()["time_s"]
    # tare 0.05 s, then 0.02 s and 0.03 s of waiting: "skipped" never ran.
    assert t[-1] == pytest.approx(0.10, abs=2.5 * params.control.sample_time_s)
    # An outcome that is neither routed nor a final state is a bug in the procedure.
    bad = Procedure([Tare(0.05), _Wait(0.01, "sideways")])
    sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=bad)
    with pytest.raises(RuntimeError, match="sideways"):
        run_on_backend(DigitalTwin(params, [], seed=1), sup, max_time_s=1.0)


def test_a_procedure_refuses_labels_that_repeat_or_lead_nowhere() -> None:
    settings = ExperimentSettings()
    with pytest.raises(SettingsError, match="no step"):
        Procedure([])
    with pytest.raises(SettingsError, match="repeat"):
        Procedure([Step(Tare(0.1), label="a"), Step(Tare(0.1), label="a")])
    with pytest.raises(SettingsError, match="'nowhere'"):
        Procedure([Step(Sweep(settings.sweep), next={"no_contact": "nowhere"})])
    with pytest.raises(SettingsError, match="sweep_speed_rad_s"):
        dataclasses.replace(settings.sweep, sweep_speed_rad_s=-1.0)
    with pytest.raises(SettingsError, match="direction"):
        SweepSettings(direction=0, sweep_speed_rad_s=1.0, sweep_ramp_s=0.1, sweep_timeout_s=1.0)


def test_the_default_procedure_is_the_papers_and_a_procedure_serves_many_runs(
    params: SystemParams,
) -> None:
    settings = ExperimentSettings(force_s=0.3)
    procedure = paper_procedure(settings)
    kinds = [s.stage.kind for s in procedure.steps]
    assert kinds == ["tare", "sweep", "hold", "force", "retract", "tare"]
    assert [s.label for s in procedure.steps][4:] == ["release", "retare"]
    paper = paper_procedure(dataclasses.replace(settings, release_at_end=False))
    assert [s.stage.kind for s in paper.steps] == ["tare", "sweep", "hold", "force"]
    obj = place_cylinder(params, "azimuth", CONTACT_ND, theta_e_rad=0.08)
    runs = []
    for given in (None, procedure, procedure):
        sup = Supervisor(controller_config(params), settings, axis="azimuth", procedure=given)
        run_on_backend(DigitalTwin(params, [obj], seed=5), sup, max_time_s=6.0)
        runs.append(sup.log.arrays())
    for other in runs[1:]:
        assert other.keys() == runs[0].keys()
        for name, values in runs[0].items():
            np.testing.assert_array_equal(other[name], values, err_msg=name)
    assert math.isfinite(runs[0]["torque_reference_nm"][-1])


def test_the_first_sweep_sample_is_tared_however_large_the_sensors_bias(
    params: SystemParams,
) -> None:
    """The sample that ends the tare is handed to the sweep measured with the new tare: with
    the bias of a real sensor before its tare (tens of mN m), an untared first residual
    would make the second sample's rate read as an impact."""
    sensor = dataclasses.replace(params.twin.sensor, bias_torque_nm=0.05, bias_force_n=1.0)
    biased = dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=sensor))
    settings = ExperimentSettings(sweep_timeout_s=0.3)
    for axis, seed in (("azimuth", 2), ("elevation", 3)):
        twin = DigitalTwin(biased, [], seed=seed)
        procedure = sweep_procedure(settings)
        sup = Supervisor(controller_config(biased), settings, axis=axis, procedure=procedure)
        run_on_backend(twin, sup, max_time_s=2.0)
        assert max(abs(b) for b in sup.ctx.offset[3:5]) > 0.01  # the bias was large
        assert sup.final_state == "no_contact" and sup.impact_time_s is None
        sweep = sup.log.arrays()["stage"] == STAGES.index("sweep")
        residual = sup.log.arrays()["residual_nm"][sweep]
        assert np.max(np.abs(residual)) < settings.drift_limit_nm / 2


def test_work_beside_the_loop_is_taken_a_fixed_number_of_ticks_later() -> None:
    """The result is due on the same tick however fast the job was, and a job's error
    reaches the loop's thread at the pick-up (not lost on the worker)."""
    from flexantenna.control.background import BACKGROUND_SAMPLES, BackgroundJob

    job = BackgroundJob(lambda: 42)
    job.result()  # finished long before it is due
    assert [job.due() for _ in range(BACKGROUND_SAMPLES)] == [False] * (BACKGROUND_SAMPLES - 1) + [
        True
    ]
    assert job.result() == 42

    def fails() -> int:
        raise ValueError("the estimate failed")

    bad = BackgroundJob(fails)
    with pytest.raises(ValueError, match="the estimate failed"):
        bad.result()


@pytest.mark.parametrize("maxlen", [1, 7, 150])
def test_the_recent_window_mean_is_numpys_mean_of_its_values(maxlen: int) -> None:
    """Over thousands of values (the window turns over many times), with NaN and
    infinities entering and leaving: the running mean against numpy's of the same values,
    within round-off scaled to the values' size."""
    from flexantenna.control.force import RecentWindow

    rng = np.random.default_rng(maxlen)
    values = 0.1 + 1e-3 * rng.standard_normal(3000)
    for start, bad in ((500, math.nan), (1200, math.inf), (1900, -math.inf), (2500, math.inf)):
        values[start : start + 3] = bad
    values[2501] = -math.inf  # both infinities at once: NaN
    window = RecentWindow(maxlen)
    kinds = set()
    for k, v in enumerate(values):
        window.append(float(v))
        with np.errstate(invalid="ignore"):  # inf - inf
            expected = float(np.mean(values[max(0, k + 1 - maxlen) : k + 1]))
        got = window.mean()
        assert window.full == (k + 1 >= maxlen) and len(window) == min(k + 1, maxlen)
        if math.isfinite(expected):
            assert got == pytest.approx(expected, rel=1e-12, abs=1e-15)
        else:
            assert (math.isnan(got) and math.isnan(expected)) or got == expected
            kinds.add("nan" if math.isnan(expected) else expected)
    assert kinds == {"nan", math.inf, -math.inf}
    assert math.isnan(RecentWindow(3).mean())
    with pytest.raises(ValueError, match="maxlen"):
        RecentWindow(0)
