"""Calibrate the impact threshold the paper's way (Sec. 7.1): the largest ``|d|r|/dt|``
seen over free-motion sweeps, times a safety margin."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

from ..backend import Backend
from ..design.config import ControllerConfig
from .loop import run_on_backend
from .settings import STAGES, AxisName, ExperimentSettings, SettingsError
from .supervisor import Supervisor

__all__ = ["ThresholdCalibration", "calibrate_threshold"]


@dataclass(frozen=True)
class ThresholdCalibration:
    """What :func:`calibrate_threshold` found.

    Attributes
    ----------
    threshold_nm_s : float
        The calibrated threshold (N m / s).
    max_free_rate_nm_s : float
        The largest ``|d|r|/dt|`` seen in free motion (N m / s).
    margin : float
        The factor applied.
    sweeps : int
        Free sweeps run.
    """

    threshold_nm_s: float
    max_free_rate_nm_s: float
    margin: float
    sweeps: int


def calibrate_threshold(
    config: ControllerConfig,
    backend_for_sweep: Callable[[int], Backend],
    settings: ExperimentSettings,
    *,
    axis: AxisName,
    sweeps: int = 4,
    sweep_time_s: float = 1.5,
    margin: float = 1.3,
) -> ThresholdCalibration:
    """Run ``sweeps`` free sweeps (no object) and return the threshold.

    Parameters
    ----------
    config : ControllerConfig
        The controller (its own threshold is not used).
    backend_for_sweep : callable
        ``i -> Backend`` with nothing to touch (sweep ``i``; a twin with seed ``i``, or the
        hardware with the object removed).
    settings : ExperimentSettings
        The sweep (speed, direction) to calibrate for.
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    sweeps : int
        How many sweeps, each ``sweep_time_s`` long.
    sweep_time_s : float
        Length of each sweep (s).
    margin : float
        Safety factor on the largest free-motion rate, > 1.
    """
    if not margin > 1:
        raise SettingsError(f"calibrate_threshold: {margin=} must be > 1")
    worst = 0.0
    settings = dataclasses.replace(settings, sweep_timeout_s=sweep_time_s)
    sweep_stage = float(STAGES.index("sweep"))
    for i in range(sweeps):
        sup = Supervisor(config, settings, axis=axis)
        sup.detector.threshold_nm_s = math.inf  # record the rates; never fire
        run_on_backend(backend_for_sweep(i), sup, max_time_s=settings.tare_s + sweep_time_s)
        rates = sup.log.arrays()
        in_sweep = rates["stage"] == sweep_stage
        if in_sweep.any():
            worst = max(worst, float(abs(rates["residual_rate_nm_s"][in_sweep]).max()))
    return ThresholdCalibration(margin * worst, worst, margin, sweeps)
