"""``flexantenna identify``: the rod's EI and density from free sweeps (and, with presses on
rigid objects, its EI and clamp from their static compliance), written back as the
controller's ``[beam]``."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

from ..backend import Backend
from ..control.channels import StaticChannels
from ..control.identify import RodIdentification, StaticRodFit, fit_static_rod, identify_rod
from ..control.loop import run_on_backend
from ..control.settings import Axis, ExperimentSettings, SettingsError
from ..control.supervisor import Supervisor
from ..params import SystemParams
from ..twin import DigitalTwin, place_cylinder
from .prepare import CALIBRATION_SEED, controller_config, designed_and_calibrated, max_run_time_s

__all__ = [
    "PRESS_SETTINGS",
    "Press",
    "identified_params",
    "identify_on",
    "presses_from_runs",
    "presses_on_twin",
]

PRESS_SETTINGS = ExperimentSettings(force_n=0.1, probe_force_n=0.6, probe_average_s=0.3)
"""The presses' procedure: the static probe's (a 0.6 N press measured for 0.3 s)."""
PRESS_SEED = CALIBRATION_SEED + 1000
"""The presses' twins' seeds (one each, from this)."""
PRESS_TRIES = 3
"""Presses at one point before giving up: a press the detector ended early (a false
impact, on a rod the free model does not know) is pressed again, on a new twin seed."""


class PressLike(Protocol):
    """What a press on a rigid object says: its lever arm and its rotational compliance,
    each with its standard deviation (:class:`~flexantenna.control.channels.
    StaticChannels` has them, and so has :class:`Press`)."""

    @property
    def lever_m(self) -> float: ...
    @property
    def lever_std_m(self) -> float: ...
    @property
    def compliance_rad_per_nm(self) -> float: ...
    @property
    def compliance_std_rad_per_nm(self) -> float: ...


@dataclasses.dataclass(frozen=True)
class Press:
    """One press read back from a run's ``summary.json`` (:func:`presses_from_runs`).

    Attributes
    ----------
    lever_m, lever_std_m : float
        Its lever arm (m) and deviation.
    compliance_rad_per_nm, compliance_std_rad_per_nm : float
        Its rotational compliance (rad / N m) and deviation.
    source : str
        The file it came from.
    """

    lever_m: float
    lever_std_m: float
    compliance_rad_per_nm: float
    compliance_std_rad_per_nm: float
    source: str


def presses_from_runs(paths: Sequence[str | Path]) -> list[Press]:
    """The presses of earlier runs with the static probe on rigid objects (a rig's or the
    twin's: ``flexantenna run --probe``), from their ``summary.json``.  That the objects
    were rigid is the operator's to say: the run's own judgement came from the model being
    identified (a clamp it does not know reads as a compliant object).

    Parameters
    ----------
    paths : sequence of path
        Each a run's output directory or its ``summary.json``.
    """
    out = []
    for given in paths:
        path = Path(given)
        file = path / "summary.json" if path.is_dir() else path
        try:
            metrics = json.loads(file.read_text())
            if not isinstance(metrics, dict):
                raise TypeError("not a JSON object")
        except (OSError, ValueError, TypeError) as exc:
            raise SettingsError(
                f"identify: cannot read the run summary {str(file)!r}: {exc}"
            ) from exc
        values = [
            metrics.get(k)
            for k in (
                "contact_lever_mm",
                "contact_lever_uncertainty_mm",
                "probe_compliance_rad_per_nm",
                "probe_compliance_uncertainty_rad_per_nm",
            )
        ]
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise SettingsError(
                f"identify: {str(file)!r} has no press (run it with the static probe, "
                "--probe N, on a rigid object)"
            )
        lever, lever_sd, comp, comp_sd = (float(v) for v in values if v is not None)
        out.append(Press(lever * 1e-3, lever_sd * 1e-3, comp, comp_sd, str(file)))
    return out


def presses_on_twin(
    params: SystemParams,
    contacts_nd: Sequence[float],
    *,
    axis: Axis = "azimuth",
    settings: ExperimentSettings = PRESS_SETTINGS,
) -> list[StaticChannels]:
    """Press on a rigid object at each contact point of the twin, with the static probe.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    contacts_nd : sequence of float
        Where the objects stand (fractions of the rod's length), one press each.
    axis : {"azimuth", "elevation"}
        The axis that presses.
    settings : ExperimentSettings
        The procedure (it must have the probe: ``probe_force_n > 0``).
    """
    if settings.probe_force_n <= 0:
        raise SettingsError("identify: the presses need the static probe (probe_force_n > 0)")
    bad = [lc for lc in contacts_nd if not (isinstance(lc, int | float) and 0 < lc <= 1)]
    if bad:
        raise SettingsError(f"identify: press contact points {bad} must lie in (0, 1]")
    calibrated, config, _ = designed_and_calibrated(params, settings, axis)
    out = []
    for i, lc in enumerate(contacts_nd):
        obj = place_cylinder(calibrated, axis, float(lc), theta_e_rad=0.08)
        ends = []
        for attempt in range(PRESS_TRIES):
            twin = DigitalTwin(calibrated, [obj], seed=PRESS_SEED + 100 * attempt + i)
            sup = Supervisor(config, settings, axis=axis)
            run_on_backend(twin, sup, max_time_s=max_run_time_s(calibrated, settings))
            if sup.channels is not None and sup.final_state == "completed":
                out.append(sup.channels.static)
                break
            ends.append(sup.final_state)
        else:
            raise SettingsError(
                f"identify: the press at lc = {lc:g} ended {', '.join(ends)} in "
                f"{PRESS_TRIES} tries, without its static channels"
            )
    return out


def static_fit(params: SystemParams, presses: Sequence[PressLike]) -> StaticRodFit:
    """``EI`` and the clamp from the presses: the clamp fitted unless the model declares
    one, and then taken as rigid where it comes out within three of its deviations.

    Parameters
    ----------
    params : SystemParams
        The model (its clamp, if declared).
    presses : sequence
        The presses (:class:`~flexantenna.control.channels.StaticChannels` or
        :class:`Press`).
    """
    cols = [
        [p.lever_m for p in presses],
        [p.lever_std_m for p in presses],
        [p.compliance_rad_per_nm for p in presses],
        [p.compliance_std_rad_per_nm for p in presses],
    ]
    declared = params.beam.clamp_compliance_rad_per_nm
    if declared or len(presses) < 2:
        return fit_static_rod(*cols, clamp_compliance_rad_per_nm=declared)
    free = fit_static_rod(*cols)
    return free if free.clamp_resolved else fit_static_rod(*cols, clamp_compliance_rad_per_nm=0.0)


def identify_on(
    params: SystemParams,
    backend_for_sweep: Callable[[int], Backend] | None = None,
    *,
    axis: Axis = "azimuth",
    settings: ExperimentSettings | None = None,
    presses: Sequence[PressLike] = (),
) -> RodIdentification:
    """Identify the rod on a backend (free twins of ``params`` if none is given).

    Without presses, free sweeps give the rod's time scale, its damping and its density
    (and so ``EI``), around the declared tip mass and clamp.  With presses on rigid
    objects (:func:`presses_on_twin`), ``EI`` and the clamp come from their static
    compliance (:func:`static_fit`), which no tip mass enters; the sweeps, with that
    clamp, give the time scale, and the density is ``EI T^2 / L^4``.

    Parameters
    ----------
    params : SystemParams
        The robot (the controller's model is the starting point).
    backend_for_sweep : callable, optional
        ``i -> Backend`` with nothing to touch (a rig with the object removed).
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    settings : ExperimentSettings, optional
        The procedure (its sweep speed).
    presses : sequence
        Presses on rigid objects (:func:`presses_on_twin`, :func:`presses_from_runs`;
        none: the sweeps alone).
    """
    static = static_fit(params, presses) if presses else None
    make = backend_for_sweep or (lambda i: DigitalTwin(params, seed=CALIBRATION_SEED + i))
    return identify_rod(
        controller_config(params),
        make,
        settings or ExperimentSettings(),
        axis=axis,
        static=static,
    )


def identified_params(params: SystemParams, ident: RodIdentification) -> SystemParams:
    """``params`` with the controller's ``[beam]`` the identified rod (its EI and density).

    The twin's rod stays what it was: where ``[twin.rod]`` took its EI, density, tip mass
    or clamp from ``[beam]`` (absent), the old values are written into it, so that the
    same robot runs with a model that knows its rod.

    Parameters
    ----------
    params : SystemParams
        The parameters identified on.
    ident : RodIdentification
        What :func:`identify_on` found.
    """
    twin_beam = params.twin_beam
    rod = params.twin.rod

    def own(value: float | None, model: float) -> float:
        return model if value is None else value

    rod = dataclasses.replace(
        rod,
        flexural_rigidity_n_m2=own(rod.flexural_rigidity_n_m2, twin_beam.flexural_rigidity_nm2),
        linear_density_kg_m=own(rod.linear_density_kg_m, twin_beam.linear_density_kg_m),
        tip_mass_kg=own(rod.tip_mass_kg, twin_beam.tip_mass_kg),
        clamp_stiffness_nm_per_rad=own(
            rod.clamp_stiffness_nm_per_rad, twin_beam.clamp_stiffness_nm_per_rad
        ),
    )
    static = ident.static
    if static is None:
        # EI = rho L^4 / T^2: the density's deviation (which carries T's share of the
        # amplitude) and T's own, twice.
        ei_rel = math.hypot(
            ident.density_std_kg_m / ident.density_kg_m,
            2 * ident.time_scale_std_s / ident.time_scale_s,
        )
        clamp = params.beam.clamp_stiffness_nm_per_rad
    else:
        ei_rel = static.flexural_rigidity_std_n_m2 / static.flexural_rigidity_n_m2
        c = static.clamp_compliance_rad_per_nm
        clamp = 1.0 / c if c > 0 else math.inf
    beam = dataclasses.replace(
        params.beam,
        youngs_modulus_pa=ident.flexural_rigidity_n_m2 / params.beam.area_moment_m4,
        linear_density_kg_m=ident.density_kg_m,
        identified=True,
        flexural_rigidity_rel_std=ei_rel,
        clamp_stiffness_nm_per_rad=clamp,
    )
    return dataclasses.replace(params, beam=beam, twin=dataclasses.replace(params.twin, rod=rod))


def identification_json(ident: RodIdentification, params: SystemParams) -> dict[str, Any]:
    """The JSON ``identify`` prints: what was found, against the model it started from.

    Parameters
    ----------
    ident : RodIdentification
        The result.
    params : SystemParams
        The model identified against.
    """
    out = dataclasses.asdict(ident)
    out.update(
        rod_identified=True,
        model_time_scale_s=params.beam.scales.time_s,
        model_flexural_rigidity_n_m2=params.beam.flexural_rigidity_nm2,
        model_density_kg_m=params.beam.linear_density_kg_m,
    )
    return out
