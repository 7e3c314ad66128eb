"""Calibrate the impact threshold the paper's way (Sec. 7.1): the largest ``|d|r|/dt|``
seen over free-motion sweeps, times a safety margin."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import Backend
from ..design.config import ControllerConfig
from .cusum import rest_spread_nm
from .impact import CusumTest, calibrate_model_error_nm
from .loop import run_on_backend
from .procedure import sweep_procedure
from .settings import STAGES, Axis, ExperimentSettings, SettingsError
from .stage_settings import SafetySettings, SweepSettings
from .supervisor import Supervisor

__all__ = [
    "CALIBRATION_SETTINGS",
    "ThresholdCalibration",
    "calibrate_threshold",
    "calibration_settings",
    "free_sweeps",
    "settings_for_calibration",
]

FloatArray = NDArray[np.float64]

CALIBRATION_SETTINGS = frozenset(
    {"tare_s", "detector", "false_alarm_rate_per_s"}
    | {f.name for f in dataclasses.fields(SweepSettings)} - {"sweep_timeout_s"}
    | {f.name for f in dataclasses.fields(SafetySettings)}
)
"""The settings a threshold calibration reads: the tare, the sweep (its timeout is the
calibration's own), the safety limits that watch it, and the detector.  The others act only
after an impact, which a free sweep never has, so experiments that differ only in them share
one calibration."""


def calibration_settings(settings: ExperimentSettings) -> dict[str, Any]:
    """The values of :data:`CALIBRATION_SETTINGS` in ``settings``.

    Parameters
    ----------
    settings : ExperimentSettings
        An experiment's settings.
    """
    return {name: getattr(settings, name) for name in sorted(CALIBRATION_SETTINGS)}


def settings_for_calibration(values: Mapping[str, Any]) -> ExperimentSettings:
    """Settings with these calibration settings and the defaults for the rest; a default
    force target or release torque that would not lie below the given limits is moved
    below them (neither is read by a free sweep).

    Parameters
    ----------
    values : mapping
        Names of :data:`CALIBRATION_SETTINGS` to values.
    """
    extra = set(values) - CALIBRATION_SETTINGS
    if extra:
        raise SettingsError(f"settings_for_calibration: not calibration settings: {sorted(extra)}")
    fields = dict(values)
    default = ExperimentSettings()
    if not default.force_n < fields.get("force_limit_n", default.force_limit_n):
        fields["force_n"] = 0.5 * fields["force_limit_n"]
    if not default.release_torque_nm < fields.get("torque_limit_nm", default.torque_limit_nm):
        fields["release_torque_nm"] = 0.5 * fields["torque_limit_nm"]
    return ExperimentSettings(**fields)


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
        Free sweeps the threshold and the CUSUM test's model error came from.
    model_error_nm : float
        The free model's error the CUSUM test must allow for (N m), margin included
        (:func:`~.impact.calibrate_model_error_nm`).
    """

    threshold_nm_s: float
    max_free_rate_nm_s: float
    margin: float
    sweeps: int
    model_error_nm: float = 0.0


def calibrate_threshold(
    config: ControllerConfig,
    backend_for_sweep: Callable[[int], Backend],
    settings: ExperimentSettings,
    *,
    axis: Axis,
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
        Safety factor on the largest free-motion rate, > 1 (and on how near the CUSUM
        test may come to firing).  The same sweeps measure the free model's error for the
        CUSUM test, certified on them and on synthetic sweeps made of their mean residual
        and fresh noise (:func:`~.cusum.calibrate_model_error_nm`).
    """
    if not margin > 1:
        raise SettingsError(f"calibrate_threshold: {margin=} must be > 1")
    worst = 0.0
    runs = free_sweeps(config, backend_for_sweep, settings, axis, sweeps, sweep_time_s)
    for rows in runs:
        if rows["time_s"].size:
            worst = max(worst, float(abs(rows["residual_rate_nm_s"]).max()))
    if not any(r["time_s"].size for r in runs):
        raise SettingsError(
            f"calibrating the impact detector: none of the {len(runs)} free sweeps ran"
        )
    if not (math.isfinite(worst) and worst > 0):
        raise SettingsError(
            f"calibrating the impact detector: the {len(runs)} free sweeps read no torque "
            f"rate at all (largest {worst!r} N m/s), so there is no noise to set a threshold "
            "above. The controller needs a sensor with noise (a real one has it; a noiseless "
            "one also reads as frozen to the stale-sample check); on the twin, give "
            "[twin.sensor] its noise"
        )
    test = CusumTest.for_rate(settings.false_alarm_rate_per_s, config.robot.control.sample_time_s)
    model_error = calibrate_model_error_nm(
        [r["residual_nm"] for r in runs if r["time_s"].size],
        [rest_spread_nm(r["tare_torque_nm"]) for r in runs if r["time_s"].size],
        test,
        margin=margin,
    )
    return ThresholdCalibration(margin * worst, worst, margin, sweeps, model_error)


def free_sweeps(
    config: ControllerConfig,
    backend_for_sweep: Callable[[int], Backend],
    settings: ExperimentSettings,
    axis: Axis,
    sweeps: int,
    sweep_time_s: float,
) -> list[dict[str, FloatArray]]:
    """Run ``sweeps`` free sweeps (the impact detector never fires) and return each one's
    log rows of the sweep stage (the threshold calibration's data, and the rod's
    identification's), and under ``tare_torque_nm`` the torque read during the tare.

    Parameters
    ----------
    config : ControllerConfig
        The controller.
    backend_for_sweep : callable
        ``i -> Backend`` with nothing to touch.
    settings : ExperimentSettings
        The sweep (its length is ``sweep_time_s``, whatever its ``sweep_timeout_s``).
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    sweeps : int
        How many.
    sweep_time_s : float
        Length of each (s).
    """
    # The paper's rate test with an infinite threshold: it records the rates and never
    # fires (the CUSUM test would stop an abrupt sweep as an impact).  The sweep ends by
    # itself after sweep_time_s / Ts samples: its timeout lies half a sample before the
    # next one, away from any sample.
    ts = config.robot.control.sample_time_s
    settings = dataclasses.replace(settings, detector="paper")
    sweep = dataclasses.replace(settings.sweep, sweep_timeout_s=sweep_time_s - ts / 2)
    procedure = sweep_procedure(settings, sweep=sweep)
    sweep_stage = float(STAGES.index("sweep"))
    out = []
    for i in range(sweeps):
        sup = Supervisor(config, settings, axis=axis, procedure=procedure)
        sup.detector.threshold_nm_s = math.inf  # record the rates; never fire
        run_on_backend(backend_for_sweep(i), sup, max_time_s=settings.tare_s + 2 * sweep_time_s)
        log = sup.log.arrays()
        keep = log["stage"] == sweep_stage
        rows = {name: values[keep] for name, values in log.items()}
        tare = log["stage"] == float(STAGES.index("tare"))
        rows["tare_torque_nm"] = log["torque_measured_nm"][tare]  # not a row: the tare
        out.append(rows)
    return out
