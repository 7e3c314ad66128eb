"""What every run needs before and after it, on the twin, over the wire or on a rig: the
controller of a robot, its impact threshold calibrated, the run's time bound, its time
series, and the settings read from a file."""

from __future__ import annotations

import dataclasses
import functools
import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..control.calibrate import ThresholdCalibration, calibrate_threshold
from ..control.ramp import RAMP_PERIODS
from ..control.retract import MAX_RETRACT_RAMPS, RETRACT_SETTLE_S
from ..control.settings import Axis, ExperimentSettings, SettingsError, axis_index
from ..control.supervisor import Supervisor
from ..design.config import ControllerConfig
from ..design.tables import DesignTables
from ..params import RobotParams, SystemParams
from ..params.toml_io import read_toml
from ..params.validate import build_dataclass
from ..twin import DigitalTwin, GroundTruth

__all__ = [
    "CALIBRATION_SEED",
    "RUN_MARGIN_S",
    "calibrated_params",
    "collect_series",
    "controller_config",
    "design_tables",
    "designed_and_calibrated",
    "load_settings",
    "max_run_time_s",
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
    elif "settings" in data:
        others = ", ".join(repr(k) for k in sorted(data) if k != "settings")
        raise SettingsError(
            f"{path}: the keys go either at the top or all in [settings], not both "
            f"(found [settings] and {others})"
        )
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
    return ControllerConfig.design(
        params, sensor_range=params.twin.sensor.range_ft, tables=design_tables(params.robot)
    )


@functools.lru_cache(maxsize=8)
def design_tables(robot: RobotParams) -> DesignTables:
    """The design tables of ``robot``, computed once per process (a campaign's worker runs
    many experiments of one robot); their arrays are read-only, since they are shared.

    Parameters
    ----------
    robot : RobotParams
        The robot.
    """
    tables = DesignTables.compute(robot)
    for f in dataclasses.fields(tables):
        value = getattr(tables, f.name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return tables


def _calibrate(
    params: SystemParams,
    config: ControllerConfig,
    settings: ExperimentSettings,
    axis: Axis,
    sweeps: int = 4,
) -> tuple[SystemParams, ThresholdCalibration]:
    logger.info("calibrating the impact threshold on free sweeps of the %s axis", axis)
    cal = calibrate_threshold(
        config,
        lambda i: DigitalTwin(params, seed=CALIBRATION_SEED + i),
        settings,
        axis=axis,
        sweeps=sweeps,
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
    sweeps: int = 4,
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
    sweeps : int
        Free sweeps the threshold is taken over.
    """
    settings = settings if settings is not None else ExperimentSettings()
    return _calibrate(params, controller_config(params), settings, axis, sweeps)


def collect_series(supervisor: Supervisor, truth: GroundTruth, axis: Axis) -> dict[str, FloatArray]:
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
    probe = settings.probe
    probe_s = 0.0
    if probe is not None:  # two moves (each no faster than the sweep), two waits, the press
        move_s = max(probe.probe_move_s, 1.5 * settings.angle_limit_rad / probe.top_speed_rad_s)
        if probe.probe_ramp:  # a few periods of the ring (5 Hz: slower than any pinned one
            move_s = max(move_s, RAMP_PERIODS / 5.0)  # here, tip masses included)
        probe_s = 2 * (move_s + probe.probe_settle_s) + probe.probe_average_s
        probe_s += probe.probe_return_average_s
    release_s = 0.0
    if settings.release_at_end:  # every ramp the retract may take, then the second tare
        release_s = MAX_RETRACT_RAMPS * (settings.retract_s + RETRACT_SETTLE_S) + settings.tare_s
    return (
        settings.tare_s
        + settings.sweep_timeout_s
        + params.control.window_s
        + probe_s
        + settings.force_s
        + release_s
        + RUN_MARGIN_S
    )
