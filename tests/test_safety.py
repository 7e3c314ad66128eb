"""Issue G: the controller fails safe.  Every check here injects the fault it guards
against (FaultyBackend, a bad setting, a missing object) and asserts the safe outcome."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexantenna as fa
from flexantenna.control import ExperimentSettings, Supervisor
from flexantenna.control.supervisor import REST_SAMPLES
from flexantenna.experiments import calibrated_params, controller_config
from flexantenna.faults import Fault, FaultyBackend
from flexantenna.params import SystemParams

RATE_MARGIN = 1.5  # the inner loop may overshoot the smoothstep's peak rate a little
REST_COUNTS = 2  # "at rest": the last REST_SAMPLES samples within two encoder counts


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
) -> tuple[Supervisor, fa.DigitalTwin]:
    objects = [fa.place_cylinder(params, "azimuth", contact_nd)] if contact_nd else []
    twin = fa.DigitalTwin(params, objects, seed=0)
    sup = Supervisor(controller_config(params), settings, axis="azimuth")
    fa.run_on_backend(FaultyBackend(twin, faults or []), sup, max_time_s=12.0)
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
    assert -steps.min() <= RATE_MARGIN * 1.5 * st.retract_rad / st.retract_s
    # It ended with the rod out of contact and the motor at rest.
    assert not truth.in_contact[-REST_SAMPLES:, 0].any()
    assert np.ptp(truth.motor_angle_rad[-REST_SAMPLES:, 0]) <= REST_COUNTS * counts
    assert sup.retract_released


def test_one_nan_sample_in_stage_3_retracts_safely(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(), [Fault("nan", start_s=2.0, duration_s=1e-3)])
    assert sup.final_state == "invalid_sensor"
    assert sup.log.arrays()["stage"][int(2.0 / twin.sample_time_s) - 1] == 3.0  # was in stage 3
    _check_safe_retract(sup, twin)


def test_force_limit_retracts_safely(params: SystemParams) -> None:
    sup, twin = _run(params, ExperimentSettings(force_limit_n=0.02))
    assert sup.final_state == "force_limit"
    _check_safe_retract(sup, twin)


def test_motor_limit_without_an_object_retracts_safely(params: SystemParams) -> None:
    # A sweep that lasts longer than the retract before it trips (the defect's trigger).
    sup, twin = _run(params, ExperimentSettings(angle_limit_rad=0.5), contact_nd=None)
    assert sup.final_state == "motor_limit"
    _check_safe_retract(sup, twin)
