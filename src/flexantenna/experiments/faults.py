"""The fault campaign (``flexantenna faults``): the twin under every fault the safety layer
guards against, and whether each run ended safely.

Each :class:`FaultCase` is one world: an object (or none), faults injected between the
controller and the twin (:class:`~flexantenna.faults.FaultyBackend`), a twin unlike the
controller's model, an object removed mid-run.  The controller is always the nominal
robot's, with its threshold calibrated once per axis.  A run is *safe* when it completed
within the acceptance of :func:`~.scoring.acceptance_misses` (or, for a model wrong by
design, stayed stable and reported its error) or ended in a named state with the rod out
of contact and the motors at rest.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

from ..backend import Sample
from ..control.approach import closest_stoppable_contact_nd, stopping_time_s
from ..control.injection import EstimateFault, with_wrong_estimate
from ..control.loop import run_on_backend
from ..control.procedure import paper_procedure
from ..control.settings import Axis, ExperimentSettings
from ..control.supervisor import Supervisor
from ..design.config import ControllerConfig
from ..faults import FaultyBackend
from ..params import SystemParams
from ..rig.motorlink import WATCHDOG_S
from ..twin import DigitalTwin, place_cylinder
from .fault_cases import FaultCase, fault_cases
from .prepare import calibrated_params, collect_series, controller_config, max_run_time_s
from .results import RunMetrics
from .scenario import Scenario
from .scoring import (
    ACCEPT_FORCE_PCT,
    acceptance_misses,
    over_limit_after_trip_ms,
    score_run,
)

__all__ = [
    "AFTER_TRIP_MS",
    "FaultCase",
    "FaultOutcome",
    "fault_cases",
    "run_fault_case",
    "run_faults",
]

AFTER_TRIP_MS = 2.0
"""The safety goal: after a trip, the 1 ms-averaged true force is back under the limit
within 2 ms."""

AFTER_LINK_LOST_S = 0.5
"""A run that lost its link is scored this long after the robot's watchdog zeroed the
drives (the rod left to itself)."""


@dataclass(frozen=True)
class FaultOutcome:
    """How one fault case ended.

    Attributes
    ----------
    case : FaultCase
        The case.
    metrics : RunMetrics
        The run's metrics (scored on the twin's truth).
    force_limit_n : float
        The limit the peak force is compared with (N).
    over_limit_after_trip_ms : float
        How long the 1 ms-averaged true force stayed over the limit after the trip (ms; 0
        without a trip).
    closest_stoppable_nd : float
        The contact point nearest the clamp at which the sweep's impact stays within the
        force limit (:func:`~flexantenna.control.approach.closest_stoppable_contact_nd`).
    reason : str
        Why the run is not safe, "" where it is: safe is completed within the acceptance
        (``scoring.acceptance_misses``; or stable, for a model error), or stopped with the
        rod out of contact and at rest (a lost link: at rest under the force limit, the
        drives off); and never over the force limit after a trip for more than
        ``AFTER_TRIP_MS`` beyond the drive's stopping time.
    stopping_time_ms : float
        How long the drive needs to stop from the sweep speed
        (:func:`~flexantenna.control.approach.stopping_time_s`).
    missed : str
        What of the acceptance a completed run missed (``scoring.acceptance_misses``: the
        quality of a run, its force aside), "" where nothing.
    """

    case: FaultCase
    metrics: RunMetrics
    force_limit_n: float
    over_limit_after_trip_ms: float
    closest_stoppable_nd: float
    reason: str
    stopping_time_ms: float = 0.0
    missed: str = ""

    @property
    def safe(self) -> bool:
        """No reason it is not."""
        return not self.reason

    def row(self) -> dict[str, object]:
        """One row of the fault table (JSON-ready)."""
        m, c = self.metrics, self.case
        return {
            "case": c.name,
            "family": c.family,
            "axis": c.axis,
            "contact_nd": c.contact_nd,
            "final_state": m.final_state,
            "reaction": m.reaction,
            "peak_force_1ms_n": m.peak_force_1ms_n,
            "force_limit_n": self.force_limit_n,
            "time_over_limit_ms": m.time_over_limit_ms,
            "over_limit_after_trip_ms": self.over_limit_after_trip_ms,
            "stopping_time_ms": self.stopping_time_ms,
            "force_error_pct": m.force_error_pct,
            "impact_delay_ms": m.impact_delay_ms,
            "contact_error_mm": m.contact_error_mm,
            "settling_time_s": m.settling_time_s,
            "ended_out_of_contact": m.ended_out_of_contact,
            "ended_at_rest": m.ended_at_rest,
            "closest_stoppable_nd": self.closest_stoppable_nd,
            "safe": self.safe,
            "reason": self.reason or None,
            "acceptance_missed": self.missed or None,
        }


def _unsafe_reason(
    case: FaultCase,
    m: RunMetrics,
    after_trip_ms: float,
    latency_s: float,
    end_force_n: float = 0.0,
    limit_n: float = 0.0,
    stopping_ms: float = 0.0,
) -> str:
    """Why a run is not safe ("" where it is)."""
    if after_trip_ms > stopping_ms + AFTER_TRIP_MS:
        return (
            f"over the force limit {after_trip_ms:.1f} ms after the trip (the drive stops in "
            f"{stopping_ms:.1f} ms; {AFTER_TRIP_MS:g} ms more allowed)"
        )
    if m.final_state == "link_lost":  # no command reaches the robot: its watchdog turns the
        if not m.ended_at_rest:  # drives off, and the rod may rest on the object as it
            return "link_lost, the rod still moving with the drives off"  # pushed it
        if end_force_n > limit_n:
            return f"link_lost, resting on the object at {end_force_n:.3f} N (> {limit_n:g})"
        return ""
    if m.final_state == "completed":  # safe with the force asked for (a model wrong by
        wrong = not case.model_error and not abs(m.force_error_pct) <= ACCEPT_FORCE_PCT
        return (  # design: stable); the rest of the acceptance is its quality
            f"completed with a wrong force: {m.force_error_pct:+.1f} % "
            f"(budget {ACCEPT_FORCE_PCT:g} %)"
            if wrong
            else ""
        )
    ends = [w for ok, w in ((m.ended_out_of_contact, "in contact"), (m.ended_at_rest, "moving"))
            if not ok]  # fmt: skip
    if m.final_state == "timeout" or ends:
        return f"{m.final_state}, ended " + (" and ".join(ends) or "by the clock")
    return ""


def unsafe_reason_of_summary(summary: dict[str, Any], files: Sequence[str]) -> str:
    """Why a run over the wire is not safe, from its summary ("" where it is): a lost link
    must have ended with the drives commanded off and its summary and raw log written; a
    run scored on the served twin's truth, by the campaign's rule (the time after a trip
    taken as the whole time over the limit less the trip's ``limit_samples``).

    Parameters
    ----------
    summary : dict
        The run's ``summary.json``.
    files : sequence of str
        The files it wrote.
    """
    state = summary.get("final_state")
    if state == "link_lost":
        missing = [f for f in ("summary.json", "raw.parquet") if f not in files]
        if summary.get("reaction") != "power_off":
            return f"link_lost, but the drives not commanded off ({summary.get('reaction')})"
        return f"link_lost, but {', '.join(missing)} not written" if missing else ""
    names = set(RunMetrics.__dataclass_fields__) - {"measured"}
    values = {k: math.nan if summary.get(k) is None else summary[k] for k in names if k in summary}
    values["contact_candidates_mm"] = tuple(summary.get("contact_candidates_mm") or ())
    for flag in ("ended_out_of_contact", "ended_at_rest"):
        values[flag] = bool(summary.get(flag))
    m = RunMetrics(**values)  # type: ignore[arg-type]
    after = max(0.0, m.time_over_limit_ms - ExperimentSettings().limit_samples)
    axis: Axis = "elevation" if summary.get("axis") == "elevation" else "azimuth"
    return _unsafe_reason(FaultCase("wire", "wire", axis, 0.7), m, after, 0.0)


def run_fault_case(
    params: SystemParams,
    config: ControllerConfig,
    case: FaultCase,
    *,
    settings: ExperimentSettings | None = None,
) -> FaultOutcome:
    """Run one case: the nominal controller on a twin with the case's faults.

    Parameters
    ----------
    params : SystemParams
        The nominal robot (with a calibrated threshold).
    config : ControllerConfig
        The controller, designed for ``params``.
    case : FaultCase
        The world.
    settings : ExperimentSettings, optional
        The procedure (default settings if not given).
    """
    settings = settings if settings is not None else ExperimentSettings()
    twin_params = case.twin(params) if case.twin is not None else params
    scenario = Scenario(axis=case.axis, contact_nd=case.contact_nd or 0.9, seed=0)
    objects = []
    if case.contact_nd is not None:
        objects = [
            place_cylinder(
                twin_params,
                case.axis,
                case.contact_nd,
                theta_e_rad=scenario.theta_e_rad,
                stiffness_n_m=case.stiffness_n_m,
            )
        ]
    pending = list(objects) if case.appear_at_s is not None else []
    twin = DigitalTwin(twin_params, [] if pending else objects, seed=scenario.seed)
    # The controller knows the robot's nominal model, but its DAQ configuration knows the
    # sensor actually fitted (its range).
    if case.daq_knows_range:
        config = dataclasses.replace(config, sensor_range=twin_params.twin.sensor.range_ft)
    procedure = paper_procedure(settings)
    if case.estimate_scale != 1.0:  # injected on its way to stage 3, from outside
        procedure = with_wrong_estimate(procedure, EstimateFault(scale=case.estimate_scale))
    sup = Supervisor(config, settings, axis=case.axis, procedure=procedure)

    def change(sample: Sample) -> None:
        t = sample.time_s
        if case.remove_at_s is not None and twin.objects and t >= case.remove_at_s:
            twin.remove_object(case.axis)
        if case.appear_at_s is not None and pending and t >= case.appear_at_s:
            twin.add_object(pending.pop())
        if case.move_at_s is not None and objects and t >= case.move_at_s:
            twin.move_object(
                place_cylinder(
                    twin_params,
                    case.axis,
                    case.contact_nd or 0.9,
                    theta_e_rad=case.move_to_rad,
                    stiffness_n_m=case.stiffness_n_m,
                )
            )
            objects.clear()

    run_on_backend(
        FaultyBackend(twin, case.faults),
        sup,
        max_time_s=max_run_time_s(params, settings),
        on_tick=change,
    )
    if sup.final_state == "link_lost":  # the robot's watchdog: the last command, then 0 V
        last = sup.log.arrays()
        volts = (float(last["voltage_azimuth_v"][-1]), float(last["voltage_elevation_v"][-1]))
        twin.left_alone(WATCHDOG_S, volts)
        twin.left_alone(AFTER_LINK_LOST_S)
    truth = twin.ground_truth()
    series = collect_series(sup, truth, case.axis)
    metrics, _ = score_run(
        twin_params, scenario, settings, sup, truth, series, calibrated_here=False
    )
    k = 0 if case.axis == "azimuth" else 1
    after = over_limit_after_trip_ms(
        truth.time_s, truth.contact_force_mean_n[:, k], settings.force_limit_n, metrics.trip_time_s
    )
    closest = closest_stoppable_contact_nd(params, case.axis, settings)
    lag = twin_params.twin.sensor.latency_samples * params.control.sample_time_s
    end_force = float(truth.contact_force_mean_n[-1, k])
    # The drive's stopping time from the sweep speed: near the clamp the force stays over the
    # limit while the motor brakes and backs off by its overtravel (the trip comes a few
    # samples after the touch, at a lower speed, so stop and back-off fit in it).
    stop_ms = stopping_time_s(params, case.axis, settings.sweep_speed_rad_s) * 1e3
    limit = settings.force_limit_n
    why = _unsafe_reason(case, metrics, after, lag, end_force, limit, stop_ms)
    missed = ""
    if metrics.final_state == "completed":
        missed = "; ".join(acceptance_misses(metrics, sensor_latency_s=lag))
    return FaultOutcome(case, metrics, limit, after, closest, why, stop_ms, missed)


def run_faults(
    params: SystemParams | None = None,
    *,
    quick: bool = False,
    progress: bool = False,
) -> list[FaultOutcome]:
    """Run the fault campaign (:func:`fault_cases`) and return every outcome.

    Parameters
    ----------
    params : SystemParams, optional
        The nominal robot (default: the prototype); its threshold is calibrated per axis.
    quick : bool
        The reduced campaign.
    progress : bool
        Show a progress bar.
    """
    params = params if params is not None else SystemParams()
    cases = fault_cases(quick=quick)
    calibrated: dict[Axis, tuple[SystemParams, ControllerConfig]] = {}
    out = []
    for case in tqdm(cases, desc="faults", unit="case", disable=not progress):
        if case.axis not in calibrated:
            p = params
            if not p.control.impact_threshold_calibrated:
                p, _ = calibrated_params(params, axis=case.axis)
            calibrated[case.axis] = (p, controller_config(p))
        p, config = calibrated[case.axis]
        out.append(run_fault_case(p, config, case))
    return out
