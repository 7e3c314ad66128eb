"""One complete three-stage experiment on the twin (``flexantenna run``).

The run is scored on the twin's ground truth (:mod:`.scoring`); the same metrics computed
the paper's way, from the measured signals, are reported alongside (``measured``).
"""

from __future__ import annotations

import dataclasses
import logging

from tqdm import tqdm

from ..backend import Sample
from ..control.approach import closest_stoppable_contact_nd
from ..control.loop import run_on_backend
from ..control.settings import ExperimentSettings, axis_index
from ..control.supervisor import Supervisor
from ..params import SystemParams
from ..twin import DigitalTwin, place_cylinder
from .detection_bound import impact_delay_bound_ms
from .kick import KickTest
from .prepare import collect_series, designed_and_calibrated, max_run_time_s
from .results import RunResult
from .scenario import Scenario
from .scoring import score_run

__all__ = ["run_scenario"]

logger = logging.getLogger(__name__)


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
    contact_s = truth.first_contact_s[axis_index(scenario.axis)]
    if contact_s is not None:
        bound = impact_delay_bound_ms(
            params, obj, scenario.axis, series, settings.false_alarm_rate_per_s, contact_s
        )
        metrics = dataclasses.replace(metrics, impact_delay_bound_ms=bound)
    logger.info("finished: %s", metrics.final_state)
    return RunResult(scenario, settings, params, series, truth, metrics, force_mean)
