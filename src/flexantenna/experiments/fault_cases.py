"""The fault campaign's worlds (:class:`FaultCase`) and the campaign itself
(:func:`fault_cases`): every fault at three contact points on both axes."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..control.settings import AXES, Axis
from ..faults import Fault
from ..params import SystemParams

__all__ = ["FaultCase", "fault_cases"]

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
        ``sensor``, ``object``, ``model``, ``actuator``, ``wire`` or ``geometry``.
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
        Stage 3 uses the contact estimate times this (a wrong estimate, by design; injected
        into the procedure from outside,
        :func:`~flexantenna.control.injection.with_wrong_estimate`).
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
        case("link lost, stage 3", "wire", faults=(f("link_lost", 2.0),)),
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
            "link lost, stage 3",
            "contact near the clamp, lc = 0.05",
        }
        cases = [c for c in cases if c.name in keep]
    return cases
