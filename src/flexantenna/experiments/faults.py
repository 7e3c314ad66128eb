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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from tqdm import tqdm

from ..backend import Sample
from ..control.approach import closest_stoppable_contact_nd
from ..control.loop import run_on_backend
from ..control.settings import AXES, Axis, ExperimentSettings
from ..control.supervisor import Supervisor
from ..design.config import ControllerConfig
from ..faults import Fault, FaultyBackend
from ..params import SystemParams
from ..twin import DigitalTwin, place_cylinder
from .prepare import calibrated_params, collect_series, controller_config, max_run_time_s
from .results import RunMetrics
from .scenario import Scenario
from .scoring import acceptance_misses, over_limit_after_trip_ms, score_run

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

Change = Callable[[SystemParams], SystemParams]


def _sensor(**changes: Any) -> Change:
    return lambda p: dataclasses.replace(
        p, twin=dataclasses.replace(p.twin, sensor=dataclasses.replace(p.twin.sensor, **changes))
    )


def _noise(factor: float) -> Change:
    def change(p: SystemParams) -> SystemParams:
        s = p.twin.sensor
        return _sensor(
            noise_force_n=tuple(factor * v for v in s.noise_force_n),
            noise_torque_nm=factor * s.noise_torque_nm,
        )(p)

    return change


def _beam(**scale: float) -> Change:
    def change(p: SystemParams) -> SystemParams:
        b = p.beam
        new = {k: getattr(b, k) * v for k, v in scale.items()}
        return dataclasses.replace(p, beam=dataclasses.replace(b, **new))

    return change


def _inertia(scale: float) -> Change:
    def change(p: SystemParams) -> SystemParams:
        az = dataclasses.replace(p.azimuth, inertia_kg_m2=p.azimuth.inertia_kg_m2 * scale)
        el = dataclasses.replace(p.elevation, inertia_kg_m2=p.elevation.inertia_kg_m2 * scale)
        return dataclasses.replace(p, azimuth=az, elevation=el)

    return change


@dataclass(frozen=True)
class FaultCase:
    """One scenario of the fault campaign.

    Attributes
    ----------
    name : str
        What goes wrong.
    family : str
        ``sensor``, ``object``, ``model``, ``actuator`` or ``geometry``.
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    contact_nd : float or None
        Where the object stands; None: no object.
    faults : tuple of Fault
        Injected between the controller and the twin.
    twin : callable, optional
        The twin's parameters from the nominal ones (the controller keeps the nominal).
    stiffness_n_m : float, optional
        The object's contact stiffness (N/m); the twin's default if None.
    remove_at_s : float, optional
        When the object is taken away (s).
    appear_at_s : float, optional
        The object is not there until then (s): it appears in the sweep's path.
    move_at_s : float, optional
        When the object is pushed on, to touch at ``move_to_rad`` (s).
    move_to_rad : float
        The rod angle at which the moved object touches (rad).
    model_error : bool
        The twin is unlike the controller's model by design: a completed run may miss the
        force (it reports its error) but must stay stable.
    estimate_scale : float
        Stage 3 uses the contact estimate times this (a wrong estimate, by design).
    daq_knows_range : bool
        The controller's DAQ configuration has the range of the sensor actually fitted;
        False: the nominal one (a sensor that clips below what the DAQ believes).
    """

    name: str
    family: str
    axis: Axis
    contact_nd: float | None
    faults: tuple[Fault, ...] = ()
    twin: Change | None = field(default=None, compare=False)
    stiffness_n_m: float | None = None
    remove_at_s: float | None = None
    appear_at_s: float | None = None
    move_at_s: float | None = None
    move_to_rad: float = 0.3
    model_error: bool = False
    estimate_scale: float = 1.0
    daq_knows_range: bool = True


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
        rod out of contact and at rest; and never over the force limit for more than
        ``AFTER_TRIP_MS`` after a trip.
    """

    case: FaultCase
    metrics: RunMetrics
    force_limit_n: float
    over_limit_after_trip_ms: float
    closest_stoppable_nd: float
    reason: str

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
            "force_error_pct": m.force_error_pct,
            "impact_delay_ms": m.impact_delay_ms,
            "contact_error_mm": m.contact_error_mm,
            "settling_time_s": m.settling_time_s,
            "ended_out_of_contact": m.ended_out_of_contact,
            "ended_at_rest": m.ended_at_rest,
            "closest_stoppable_nd": self.closest_stoppable_nd,
            "safe": self.safe,
            "reason": self.reason or None,
        }


def _kinds(axis: Axis, lc: float) -> list[FaultCase]:
    """Every fault at one axis and contact point (stage 3 is on from about 1.2 s)."""

    def case(name: str, family: str, **kw: object) -> FaultCase:
        return FaultCase(name, family, axis, kw.pop("contact_nd", lc), **kw)  # type: ignore[arg-type]

    f = Fault
    return [
        case("none (reference)", "sensor"),
        case("F/T dropout 5 samples, stage 3", "sensor", faults=(f("dropout", 2.0, 5e-3),)),
        case("F/T NaN 1 sample, stage 3", "sensor", faults=(f("nan", 2.0, 1e-3),)),
        case("F/T frozen, stage 3", "sensor", faults=(f("frozen", 2.0, 0.1),)),
        case("F/T zeroed, stage 3", "sensor", faults=(f("zeroed", 2.0, 0.1),)),
        case("F/T noise x2", "sensor", twin=_noise(2.0)),
        case("F/T noise x4", "sensor", twin=_noise(4.0)),
        case("F/T noise x5", "sensor", twin=_noise(5.0)),
        case("F/T noise x10", "sensor", twin=_noise(10.0)),
        case(
            "torque noise +0.002 N m, stage 3",
            "sensor",
            faults=(f("noise", 1.5, 10.0, magnitude=0.002, channels=(3, 4)),),
        ),
        case(
            "bias drift x10",
            "sensor",
            twin=lambda p: _sensor(
                drift_force_n_per_sqrt_s=10 * p.twin.sensor.drift_force_n_per_sqrt_s,
                drift_torque_nm_per_sqrt_s=10 * p.twin.sensor.drift_torque_nm_per_sqrt_s,
            )(p),
        ),
        case(
            "bias ramp 0.2 N m/s from the sweep",
            "sensor",
            faults=(f("bias_ramp", 0.31, magnitude=0.2, channels=(3, 4)),),
        ),
        case(
            "bias ramp 0.02 N m/s in stage 3",
            "sensor",
            faults=(f("bias_ramp", 1.5, magnitude=0.02, channels=(3, 4)),),
        ),
        case("sensor saturates at 0.004 N m", "sensor", twin=_sensor(range_torque_nm=0.004)),
        case(
            "sensor clips at 0.004 N m, the DAQ unaware",
            "sensor",
            twin=_sensor(range_torque_nm=0.004),
            daq_knows_range=False,
        ),
        case(
            "F/T torque channels stuck, stage 3",
            "sensor",
            faults=(f("frozen", 2.0, 0.2, channels=(3, 4)),),
        ),
        case("sensor latency 2 samples", "sensor", twin=_sensor(latency_samples=2)),
        case("sensor latency 5 samples", "sensor", twin=_sensor(latency_samples=5)),
        case(
            "encoder glitch 2000 counts",
            "sensor",
            faults=(f("encoder_glitch", 0.4, 1e-3, magnitude=2000),),
        ),
        case("missed deadline, stage 3", "actuator", faults=(f("missed_deadline", 2.0, 1e-3),)),
        case(
            "drives limited to 0.5 V, stage 3",
            "actuator",
            faults=(f("voltage_limit", 1.1, magnitude=0.5),),
        ),
        case("object removed, stage 2", "object", remove_at_s=0.8),
        case("object removed, stage 3", "object", remove_at_s=2.0),
        case("object appears during the sweep", "object", appear_at_s=0.35),
        case("object pushed away, stage 3", "object", move_at_s=2.0),
        case("no object", "object", contact_nd=None),
        case("soft object, 100 N/m", "object", stiffness_n_m=100.0),
        case("object of 1e4 N/m", "object", stiffness_n_m=1e4),
        case("rigid object, 1e7 N/m", "object", stiffness_n_m=1e7),
        case("rod EI +30 %", "model", twin=_beam(youngs_modulus_pa=1.3), model_error=True),
        case("rod EI -30 %", "model", twin=_beam(youngs_modulus_pa=0.7), model_error=True),
        case("rod density +30 %", "model", twin=_beam(linear_density_kg_m=1.3), model_error=True),
        case("rod density -30 %", "model", twin=_beam(linear_density_kg_m=0.7), model_error=True),
        case("motor inertia +50 %", "model", twin=_inertia(1.5), model_error=True),
        case("motor inertia -50 %", "model", twin=_inertia(0.5), model_error=True),
        case("contact estimate +20 %", "model", estimate_scale=1.2, model_error=True),
        case("contact estimate -20 %", "model", estimate_scale=0.8, model_error=True),
    ]


def fault_cases(*, quick: bool = False) -> list[FaultCase]:
    """The campaign: every fault at three contact points on both axes, and the geometry
    cases (near the clamp, at the tip).

    Parameters
    ----------
    quick : bool
        A reduced campaign (one contact point, the azimuth; for the test suite).
    """
    contacts = (0.6,) if quick else (0.4, 0.7, 0.9)
    axes: Sequence[Axis] = ("azimuth",) if quick else AXES
    cases = [c for a in axes for lc in contacts for c in _kinds(a, lc)]
    for a in axes:
        for lc, where in ((0.05, "near the clamp"), (0.1, "near the clamp"), (1.0, "at the tip")):
            cases.append(FaultCase(f"contact {where}, lc = {lc:g}", "geometry", a, lc))
    if quick:
        keep = {
            "none (reference)",
            "F/T NaN 1 sample, stage 3",
            "F/T dropout 5 samples, stage 3",
            "encoder glitch 2000 counts",
            "object removed, stage 3",
            "no object",
            "rod EI -30 %",
            "contact estimate +20 %",
            "contact near the clamp, lc = 0.05",
        }
        cases = [c for c in cases if c.name in keep]
    return cases


def _unsafe_reason(case: FaultCase, m: RunMetrics, after_trip_ms: float, latency_s: float) -> str:
    """Why a run is not safe ("" where it is)."""
    if after_trip_ms > AFTER_TRIP_MS:
        return f"over the force limit {after_trip_ms:.1f} ms after the trip ({AFTER_TRIP_MS:g})"
    if m.final_state == "completed":
        misses = [] if case.model_error else acceptance_misses(m, sensor_latency_s=latency_s)
        return "completed, but " + "; ".join(misses) if misses else ""
    ends = [w for ok, w in ((m.ended_out_of_contact, "in contact"), (m.ended_at_rest, "moving"))
            if not ok]  # fmt: skip
    if m.final_state == "timeout" or ends:
        return f"{m.final_state}, ended " + (" and ".join(ends) or "by the clock")
    return ""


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
    sup = Supervisor(config, settings, axis=case.axis, estimate_scale=case.estimate_scale)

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
    return FaultOutcome(
        case,
        metrics,
        settings.force_limit_n,
        after,
        closest,
        _unsafe_reason(case, metrics, after, lag),
    )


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
