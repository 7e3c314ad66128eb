"""``flexantenna identify``: the rod's EI and density from free sweeps, written back as the
controller's ``[beam]``."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

from ..backend import Backend
from ..control.identify import RodIdentification, identify_rod
from ..control.settings import Axis, ExperimentSettings
from ..params import SystemParams
from ..twin import DigitalTwin
from .prepare import CALIBRATION_SEED, controller_config

__all__ = ["identified_params", "identify_on"]


def identify_on(
    params: SystemParams,
    backend_for_sweep: Callable[[int], Backend] | None = None,
    *,
    axis: Axis = "azimuth",
    settings: ExperimentSettings | None = None,
) -> RodIdentification:
    """Identify the rod on a backend (free twins of ``params`` if none is given).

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
    """
    make = backend_for_sweep or (lambda i: DigitalTwin(params, seed=CALIBRATION_SEED + i))
    return identify_rod(
        controller_config(params), make, settings or ExperimentSettings(), axis=axis
    )


def identified_params(params: SystemParams, ident: RodIdentification) -> SystemParams:
    """``params`` with the controller's ``[beam]`` the identified rod (its EI and density).

    The twin's rod stays what it was: where ``[twin.rod]`` took its EI or density from
    ``[beam]`` (absent), the old values are written into it, so that the same robot runs
    with a model that knows its rod.

    Parameters
    ----------
    params : SystemParams
        The parameters identified on.
    ident : RodIdentification
        What :func:`identify_on` found.
    """
    twin_beam = params.twin_beam
    rod = params.twin.rod
    rod = dataclasses.replace(
        rod,
        flexural_rigidity_n_m2=rod.flexural_rigidity_n_m2 or twin_beam.flexural_rigidity_nm2,
        linear_density_kg_m=rod.linear_density_kg_m or twin_beam.linear_density_kg_m,
    )
    beam = dataclasses.replace(
        params.beam,
        youngs_modulus_pa=ident.flexural_rigidity_n_m2 / params.beam.area_moment_m4,
        linear_density_kg_m=ident.density_kg_m,
        identified=True,
        # EI = rho L^4 / T^2: the density's deviation (which carries T's share of the
        # amplitude) and T's own, twice.
        flexural_rigidity_rel_std=math.hypot(
            ident.density_std_kg_m / ident.density_kg_m,
            2 * ident.time_scale_std_s / ident.time_scale_s,
        ),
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
