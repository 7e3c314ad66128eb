"""One complete three-stage experiment on the twin (``flexantenna run``).

The run is scored on the twin's ground truth (:mod:`.scoring`); the same metrics computed
the paper's way, from the measured signals, are reported alongside (``measured``).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from ..backend import Sample
from ..control.approach import closest_stoppable_contact_nd
from ..control.calibrate import ThresholdCalibration, calibrate_threshold
from ..control.loop import run_on_backend
from ..control.settings import (
    Axis,
    ExperimentSettings,
    SettingsError,
    axis_index,
)
from ..control.supervisor import Supervisor
from ..design.config import ControllerConfig
from ..params import SystemParams
from ..params.toml_io import read_toml
from ..params.validate import build_dataclass
from ..twin import DigitalTwin, GroundTruth, place_cylinder
from .kick import KickTest
from .scenario import RunResult, Scenario
from .scoring import score_run

__all__ = [
    "CALIBRATION_SEED",
    "RUN_MARGIN_S",
    "calibrated_params",
    "collect_series",
    "controller_config",
    "designed_and_calibrated",
    "load_settings",
    "max_run_time_s",
    "run_scenario",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

CALIBRATION_SEED = 1000
"""The free twins of a threshold calibration have seeds 1000, 1001, ... (apart from the
experiments' own, which hash their definition)."""

RUN_MARGIN_S = 1.0
"""A run may last this much longer than its stages' longest total before it times out."""


def load_settings(path: str | Path) -> ExperimentSettings:
    """Read :class:`ExperimentSettings` from a TOML file (keys at the top or in ``[settings]``).

    Parameters
    ----------
    path : str or Path
        The file; unknown keys and values out of range are refused, naming the file and key.
    """
    data = read_toml(path, "settings")
    if set(data) == {"settings"}:
        data = data["settings"]
    try:
        return build_dataclass(ExperimentSettings, data, str(path))
    except SettingsError as exc:
        raise SettingsError(f"{path}: {exc}") from exc


def controller_config(params: SystemParams) -> ControllerConfig:
    """The controller of the twin's robot: designed from ``params``, with the twin's sensor
    range (what the DAQ configuration of the real rig would say).

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    """
    return ControllerConfig.design(params, sensor_range=params.twin.sensor.range_ft)


def _calibrate(
    params: SystemParams, config: ControllerConfig, settings: ExperimentSettings, axis: Axis
) -> tuple[SystemParams, ThresholdCalibration]:
    logger.info("calibrating the impact threshold on free sweeps of the %s axis", axis)
    cal = calibrate_threshold(
        config,
        lambda i: DigitalTwin(params, seed=CALIBRATION_SEED + i),
        settings,
        axis=axis,
    )
    logger.info(
        "impact threshold %.3f N m/s (%g x the largest free rate, %.3f N m/s)",
        cal.threshold_nm_s,
        cal.margin,
        cal.max_free_rate_nm_s,
    )
    return params.with_impact_threshold(cal.threshold_nm_s, cal.model_error_nm), cal


def designed_and_calibrated(
    params: SystemParams, settings: ExperimentSettings, axis: Axis
) -> tuple[SystemParams, ControllerConfig, bool]:
    """The controller of ``params``, its impact detector calibrated on free twins unless
    ``params`` carry a calibration; and whether it was calibrated here.  The controller is
    designed once, for the calibration and the run.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    settings : ExperimentSettings
        The sweep to calibrate for.
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    """
    config = controller_config(params)
    if params.control.impact_threshold_calibrated:
        return params, config, False
    params, _ = _calibrate(params, config, settings, axis)
    c = params.control
    return params, config.with_threshold(c.impact_threshold_nm_s, c.impact_model_error_nm), True


def calibrated_params(
    params: SystemParams,
    settings: ExperimentSettings | None = None,
    *,
    axis: Axis = "azimuth",
) -> tuple[SystemParams, ThresholdCalibration]:
    """Calibrate the impact threshold on free twins (seeds 1000, 1001, ...).

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    settings : ExperimentSettings, optional
        The sweep to calibrate for (default settings if not given).
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    """
    settings = settings if settings is not None else ExperimentSettings()
    return _calibrate(params, controller_config(params), settings, axis)


def collect_series(
    supervisor: Supervisor, truth: GroundTruth, axis: Axis
) -> dict[str, FloatArray]:
    """The run's time series: the supervisor's log and the twin's truth for ``axis``.

    Parameters
    ----------
    supervisor : Supervisor
        The controller after the run.
    truth : GroundTruth
        The twin's record.
    axis : {"azimuth", "elevation"}
        The axis that swept.
    """
    log = supervisor.log.arrays()
    n = min(truth.time_s.size, log["time_s"].size)
    k = axis_index(axis)
    series = {name: values[:n] for name, values in log.items()}
    series.update(
        true_in_contact=truth.in_contact[:n, k].astype(float),
        true_contact_force_n=truth.contact_force_n[:n, k],
        true_contact_force_1ms_n=truth.contact_force_mean_n[:n, k],
        true_coupling_torque_nm=truth.coupling_torque_nm[:n, k],
        true_motor_angle_rad=truth.motor_angle_rad[:n, k],
        true_tip_deflection_m=truth.tip_deflection_m[:n, k],
    )
    return series


def max_run_time_s(params: SystemParams, settings: ExperimentSettings) -> float:
    """The longest a run may take before it times out (s).

    Parameters
    ----------
    params : SystemParams
        The robot (its estimator window).
    settings : ExperimentSettings
        The procedure.
    """
    return (
        settings.tare_s
        + settings.sweep_timeout_s
        + params.control.window_s
        + settings.force_s
        + RUN_MARGIN_S
    )


def run_scenario(
    params: SystemParams,
    scenario: Scenario,
    *,
    settings: ExperimentSettings | None = None,
    progress: bool = False,
) -> RunResult:
    """Run ``scenario`` on the twin and score it on the ground truth.

    The impact threshold is calibrated first (on free twins) unless ``params`` carries a
    calibrated one.  The controller is designed once, for the calibration and the run.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    scenario : Scenario
        The world: the object, the axis, the seed.
    settings : ExperimentSettings, optional
        The procedure: the force target, speeds and limits (default settings if not given).
    progress : bool
        Show a progress bar of the samples.
    """
    settings = settings if settings is not None else ExperimentSettings()
    params, config, calibrated_here = designed_and_calibrated(params, settings, scenario.axis)
    obj = place_cylinder(
        params, scenario.axis, scenario.contact_nd, theta_e_rad=scenario.theta_e_rad
    )
    twin = DigitalTwin(params, [obj], seed=scenario.seed)
    logger.info(
        "running: %s, object at lc = %g, F* = %g N, seed %d",
        scenario.axis,
        scenario.contact_nd,
        settings.force_n,
        scenario.seed,
    )
    closest = closest_stoppable_contact_nd(params, scenario.axis, settings)
    if scenario.contact_nd < closest:
        logger.warning(
            "the object at lc = %g is closer to the clamp than a %g rad/s sweep can stop "
            "for (lc >= %.3f on the %s axis): its impact will exceed force_limit_n = %g N "
            "whatever the reaction (docs/safety.md)",
            scenario.contact_nd,
            settings.sweep_speed_rad_s,
            closest,
            scenario.axis,
            settings.force_limit_n,
        )
    supervisor = Supervisor(config, settings, axis=scenario.axis)
    max_time = max_run_time_s(params, settings)
    with tqdm(
        total=None, desc="experiment", unit="sample", disable=not progress, mininterval=0.2
    ) as bar:
        kick = KickTest(twin, supervisor, scenario)

        def tick(sample: Sample) -> None:
            kick.on_tick(sample)
            bar.update()

        run_on_backend(twin, supervisor, max_time_s=max_time, on_tick=tick)
    truth = twin.ground_truth()
    series = collect_series(supervisor, truth, scenario.axis)
    metrics, force_mean = score_run(
        params, scenario, settings, supervisor, truth, series, calibrated_here=calibrated_here
    )
    metrics = kick.metrics(params, metrics, series)
    logger.info("finished: %s", metrics.final_state)
    return RunResult(scenario, settings, params, series, truth, metrics, force_mean)
