"""Calibrate the impact threshold the paper's way (Sec. 7.1): the largest ``|d|r|/dt|``
seen over free-motion sweeps, times a safety margin."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from ..backend import Backend
from ..params import SystemParams
from .supervisor import ExperimentSettings, Supervisor, run_on_backend

__all__ = ["Calibration", "calibrate_threshold"]


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate_threshold`.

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
    params: SystemParams,
    backend_for_sweep: Callable[[int], Backend],
    settings: ExperimentSettings,
    *,
    sweeps: int = 4,
    sweep_time_s: float = 1.5,
    margin: float = 1.3,
) -> Calibration:
    """Run ``sweeps`` free sweeps (no object) and return the threshold.

    Parameters
    ----------
    params : SystemParams
        The robot.
    backend_for_sweep : callable
        ``i -> Backend`` with nothing to touch (sweep ``i``; a twin with seed ``i``, or the
        hardware with the object removed).
    settings : ExperimentSettings
        The sweep (axis, speed, direction) to calibrate for.
    sweeps : int
        How many sweeps, each ``sweep_time_s`` long.
    sweep_time_s : float
        Length of each sweep (s).
    margin : float
        Safety factor on the largest free-motion rate, > 1.
    """
    if margin <= 1:
        raise ValueError(f"{margin=} must be > 1")
    worst = 0.0
    settings = dataclasses.replace(settings, sweep_timeout_s=sweep_time_s)
    for i in range(sweeps):
        sup = Supervisor(params, settings)
        sup.detector.threshold = float("inf")
        run_on_backend(backend_for_sweep(i), sup, max_time_s=settings.tare_s + sweep_time_s)
        rates = sup.log.arrays()
        in_sweep = rates["stage"] == 1.0
        if in_sweep.any():
            worst = max(worst, float(abs(rates["residual_rate_nm_s"][in_sweep]).max()))
    return Calibration(margin * worst, worst, margin, sweeps)
