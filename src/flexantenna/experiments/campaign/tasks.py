"""The two kinds of task a campaign runs, on whatever process or worker calls them: a
threshold calibration and one experiment.  Each returns plain data (a dict)."""

from __future__ import annotations

import os
import socket
import time
from typing import Any

from ..._version import __version__
from ..prepare import calibrated_params
from ..run import run_scenario
from .definition import CalibrationTask, CampaignError, Experiment

__all__ = ["DEFINITION_COLUMNS", "PLACE_COLUMNS", "calibrate_task", "run_experiment"]

DEFINITION_COLUMNS = (
    "key",
    "campaign",
    "grid",
    "axis",
    "contact_nd",
    "force_n",
    "touch_angle_rad",
    "repetition",
    "seed",
)
"""The columns of a row that say what was run (the metrics follow, then the place)."""

PLACE_COLUMNS = ("wall_time_s", "worker")
"""Columns that depend on where and when an experiment ran (all others do not)."""


def calibrate_task(cal: CalibrationTask) -> dict[str, Any]:
    """Run a calibration; return its record (``calibrations.json``).

    Parameters
    ----------
    cal : CalibrationTask
        The robot, the sweep and the axis.
    """
    _, result = calibrated_params(cal.params(), cal.settings(), axis=cal.axis)
    return {
        "key": cal.key,
        "axis": cal.axis,
        "threshold_nm_s": result.threshold_nm_s,
        "model_error_nm": result.model_error_nm,
        "max_free_rate_nm_s": result.max_free_rate_nm_s,
        "margin": result.margin,
        "sweeps": result.sweeps,
    }


def run_experiment(
    exp: Experiment, threshold_nm_s: float | None, model_error_nm: float = 0.0
) -> dict[str, Any]:
    """Run one experiment and return its row of the results table.

    The row holds the definition (:data:`DEFINITION_COLUMNS`), every field of
    :class:`~flexantenna.experiments.scenario.RunMetrics` (``measured`` flattened to
    ``measured_*``), the software version, and :data:`PLACE_COLUMNS`.

    Parameters
    ----------
    exp : Experiment
        What to run.
    threshold_nm_s : float or None
        The calibrated impact threshold (N m / s); None when the parameters carry one.
    model_error_nm : float
        The calibrated free-model error (N m) that goes with it.
    """
    start = time.perf_counter()
    params = exp.params()
    if threshold_nm_s is not None:
        params = params.with_impact_threshold(threshold_nm_s, model_error_nm)
    elif not params.control.impact_threshold_calibrated:
        raise CampaignError(f"experiment {exp.key}: no calibrated impact threshold given")
    settings = exp.settings()
    result = run_scenario(params, exp.scenario, settings=settings)
    row: dict[str, Any] = {
        "key": exp.key,
        "campaign": exp.campaign,
        "grid": exp.grid,
        "axis": exp.scenario.axis,
        "contact_nd": exp.scenario.contact_nd,
        "force_n": settings.force_n,
        "touch_angle_rad": exp.scenario.theta_e_rad,
        "repetition": exp.repetition,
        "seed": exp.scenario.seed,
        **result.metrics.to_row(),
        "version": __version__,
        "wall_time_s": time.perf_counter() - start,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    return row
