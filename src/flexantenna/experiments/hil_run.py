"""``flexantenna run --hil HOST``: the same experiment against a served twin, over the wire.

The controller runs here, in real time (the collector frozen), against a
:class:`~flexantenna.rig.hil.HilBackend`; the plant is ``flexantenna twin serve`` in another
process.  The impact threshold is calibrated, as for an in-process run, on free twins of
the same parameters (on a rig: free sweeps with the object removed).  At the end the served
twin hands over its ground truth, and the run is scored exactly as an in-process one: each
controller row is matched to the twin's sample it saw (by the sample's time).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from ..control.loop import run_on_backend
from ..control.settings import ExperimentSettings
from ..control.supervisor import Supervisor
from ..errors import UserError
from ..params import SystemParams
from ..rig.hil import HilBackend
from ..rig.rtloop import realtime
from ..twin import GroundTruth
from .prepare import collect_series, designed_and_calibrated, max_run_time_s
from .results import RunResult
from .rig_run import RigRun, rig_run_of
from .scenario import Scenario
from .scoring import score_run
from .serve import truth_from_arrays

__all__ = ["run_hil"]

logger = logging.getLogger(__name__)


def _rows_seen(truth: GroundTruth, times_s: np.ndarray, ts: float) -> GroundTruth:
    """The twin's rows at the samples the controller saw, in its order."""
    k = np.rint(times_s / ts).astype(int)
    if k.size and (k.min() < 0 or k.max() >= truth.time_s.size):
        raise UserError("the served twin's ground truth does not cover the run")
    pick = {
        name: getattr(truth, name)[k]
        for name in (
            "time_s",
            "motor_angle_rad",
            "in_contact",
            "contact_force_n",
            "contact_force_mean_n",
            "contact_point_m",
            "tip_deflection_m",
            "coupling_torque_nm",
        )
    }
    return GroundTruth(**pick, first_contact_s=truth.first_contact_s)


def run_hil(
    params: SystemParams,
    host: str,
    *,
    motor_port: int,
    rdt_port: int,
    http_port: int,
    settings: ExperimentSettings | None = None,
    stall: tuple[float, float] | None = None,
    priority: int | None = None,
    lock_memory: bool = False,
) -> RunResult | RigRun:
    """Run the experiment on the plant at ``host`` and score it on its ground truth.

    A run whose link to the plant was lost (``link_lost``, the plant's link) is not scored:
    the plant may be gone with its ground truth.  It is returned as a rig's run, the
    controller's own measurements (:class:`~.rig_run.RigRun`), at once.

    Parameters
    ----------
    params : SystemParams
        The robot the controller is designed for (and the twins it calibrates on).
    host : str
        The served twin.
    motor_port, rdt_port, http_port : int
        Its ports (the first line ``twin serve`` prints).
    settings : ExperimentSettings, optional
        The procedure.
    stall : tuple of float, optional
        Fault injection (:class:`~flexantenna.rig.hil.HilBackend`): the controller stalls.
    priority : int, optional
        ``SCHED_FIFO`` priority to ask for (:func:`~flexantenna.rig.rtloop.realtime`).
    lock_memory : bool
        Ask for ``mlockall``.
    """
    settings = settings if settings is not None else ExperimentSettings()
    backend = HilBackend(
        host,
        motor_port=motor_port,
        rdt_port=rdt_port,
        http_port=http_port,
        stall=stall,
        max_sensor_silent_ticks=settings.max_late_ticks,
    )
    info = backend.query()
    sc = info.get("scenario")
    if not isinstance(sc, dict):
        raise UserError(
            f"the plant at {host} has no object (twin serve --no-object): nothing to run"
        )
    scenario = Scenario(
        axis=sc["axis"], contact_nd=sc["contact_nd"], theta_e_rad=sc["theta_e_rad"], seed=sc["seed"]
    )
    ts = params.control.sample_time_s
    if not math.isclose(float(info["sample_time_s"]), ts):
        raise UserError(
            f"the plant samples at {info['sample_time_s']} s, the controller's params at {ts} s"
        )
    params, config, calibrated_here = designed_and_calibrated(params, settings, scenario.axis)
    supervisor = Supervisor(config, settings, axis=scenario.axis)
    logger.info("running on the plant at %s: %s, lc = %g", host, scenario.axis, scenario.contact_nd)
    with realtime(priority=priority, lock_memory=lock_memory) as notes:
        for note in notes:
            logger.info("real time: %s", note)
        run_on_backend(backend, supervisor, max_time_s=max_run_time_s(params, settings))
    lost = supervisor.link_lost
    if lost is not None and lost["link"] == "plant":  # (a lost sensor leaves the plant up)
        why = "nothing: the link to the plant was lost, and its ground truth with it"
        return rig_run_of(
            params, settings, supervisor, backend, f"hil {host}", calibrated_here, why
        )
    truth_all = truth_from_arrays(backend.fetch_truth())
    times = np.asarray(supervisor.log.columns.get("time_s", []), dtype=float)
    truth = _rows_seen(truth_all, times, ts)
    series = collect_series(supervisor, truth, scenario.axis)
    metrics, force_mean = score_run(
        params, scenario, settings, supervisor, truth, series, calibrated_here=calibrated_here
    )
    result = RunResult(scenario, settings, params, series, truth, metrics, force_mean)
    loop: dict[str, object] = dict(backend.timing())
    loop["backend"] = f"hil {host}"
    loop["samples_missed"] = int(truth_all.time_s.size - 1 - times.size)
    if lost is not None:
        loop["link_lost"] = lost
    return replace(result, loop=loop, raw=np.asarray(backend.raw, dtype=float))
