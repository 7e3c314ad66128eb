"""``flexantenna run --hardware FILE`` and ``calibrate --hardware/--hil``: the experiment on a
real rig, which has no ground truth.

The run is the same supervisor on the rig's backend, in real time.  Its summary gives what
the controller measured, computed the paper's way (the force as the measured torque over
the estimated lever arm; settling on the measured torque), the safety trip if any, and the
loop's timing; it says that nothing was scored on a ground truth.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..backend import Backend
from ..control.calibrate import ThresholdCalibration, calibrate_threshold
from ..control.loop import run_on_backend
from ..control.settings import Axis, ExperimentSettings
from ..control.supervisor import Supervisor
from ..errors import UserError
from ..files import staging, write_atomic, write_text
from ..jsonutil import jsonable
from ..params import SystemParams
from ..rig.rtloop import realtime
from .prepare import controller_config, max_run_time_s
from .results import RAW_COLUMNS
from .scoring import FINAL_WINDOW_S, period_mean, scored_estimate, settling_time

__all__ = ["NO_TRUTH", "calibrate_on_rig", "run_on_rig", "write_rig_run"]

NO_TRUTH = "nothing: a real rig has no ground truth; these are the controller's own measurements"


def calibrate_on_rig(
    params: SystemParams,
    backend: Backend,
    axis: Axis,
    settings: ExperimentSettings,
    *,
    priority: int | None = None,
    lock_memory: bool = False,
) -> tuple[SystemParams, ThresholdCalibration]:
    """The impact threshold from free sweeps on the rig itself (the object removed).

    Parameters
    ----------
    params : SystemParams
        The robot.
    backend : Backend
        The rig (every sweep runs on it).
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    settings : ExperimentSettings
        The sweep to calibrate for.
    priority : int, optional
        ``SCHED_FIFO`` priority to ask for (:func:`~flexantenna.rig.rtloop.realtime`).
    lock_memory : bool
        Ask for ``mlockall``.
    """
    config = controller_config(params)
    with realtime(priority=priority, lock_memory=lock_memory):
        cal = calibrate_threshold(config, lambda i: backend, settings, axis=axis)
    return params.with_impact_threshold(cal.threshold_nm_s, cal.model_error_nm), cal


def run_on_rig(
    params: SystemParams,
    backend: Backend,
    axis: Axis,
    settings: ExperimentSettings,
    *,
    priority: int | None = None,
    lock_memory: bool = False,
) -> tuple[dict[str, Any], Supervisor]:
    """Run the experiment on a rig; return its summary and the supervisor.

    Parameters
    ----------
    params : SystemParams
        The robot, with an impact threshold calibrated on this rig.
    backend : Backend
        The rig.
    axis : {"azimuth", "elevation"}
        The axis that sweeps towards the object.
    settings : ExperimentSettings
        The procedure.
    priority : int, optional
        ``SCHED_FIFO`` priority to ask for (:func:`~flexantenna.rig.rtloop.realtime`).
    lock_memory : bool
        Ask for ``mlockall``.
    """
    if not params.control.impact_threshold_calibrated:
        raise UserError(
            "a rig's impact threshold must be calibrated on the rig: flexantenna calibrate "
            "--hardware FILE --out params.toml (with the object removed), then --params "
            "params.toml"
        )
    config = controller_config(params)
    sup = Supervisor(config, settings, axis=axis)
    with realtime(priority=priority, lock_memory=lock_memory):
        run_on_backend(backend, sup, max_time_s=max_run_time_s(params, settings))
    est = scored_estimate(sup)
    trip = sup.trip
    out: dict[str, Any] = {
        "scored_on": NO_TRUTH,
        "backend": type(backend).__name__,
        "axis": axis,
        "force_target_n": settings.force_n,
        "final_state": sup.final_state,
        "reaction": trip.reaction if trip else "none",
        "trip_time_s": trip.time_s if trip else math.nan,
        "trip_value": trip.value if trip else math.nan,
        "trip_limit": trip.limit if trip else math.nan,
        "impact_threshold_nm_s": params.control.impact_threshold_nm_s,
        "impact_time_s": sup.impact_time_s if sup.impact_time_s is not None else math.nan,
        "contact_estimate_mm": est.contact_m * 1e3 if est else math.nan,
        "contact_uncertainty_mm": est.uncertainty_m * 1e3 if est else math.nan,
        "frequency_hz": est.frequency_hz if est else math.nan,
        "estimate_source": sup.estimate_source,
    }
    log = sup.log.arrays()
    if est is not None and sup.force_start_s is not None and sup.final_state == "completed":
        t = log["time_s"]
        torque = log["torque_measured_nm"] * settings.direction
        force = torque / est.contact_m
        last = t > t[-1] - FINAL_WINDOW_S
        t_m, tq_m = period_mean(t, torque, 1.0 / est.frequency_hz)
        ts, settled = settling_time(t_m, tq_m, sup.force_start_s)
        out.update(
            measured_force_mean_n=float(np.mean(force[last])),
            measured_force_std_n=float(np.std(force[last])),
            measured_force_error_pct=100.0 * (1 - float(np.mean(force[last])) / settings.force_n),
            measured_settling_time_s=ts,
            measured_settled=settled,
        )
    timing = getattr(backend, "timing", None)
    if callable(timing):
        out.update(timing())
    return out, sup


def write_rig_run(
    summary: dict[str, Any],
    sup: Supervisor,
    raw: list[tuple[float, ...]] | None,
    out_dir: Path,
    params: SystemParams | None = None,
) -> list[str]:
    """``summary.json``, ``timeseries.parquet`` (the controller's log) and ``raw.parquet``.

    Parameters
    ----------
    summary : dict
        From :func:`run_on_rig`.
    sup : Supervisor
        The controller after the run.
    raw : list of tuple, optional
        The backend's raw record (:data:`~.scenario.RAW_COLUMNS`).
    out_dir : Path
        The directory.
    params : SystemParams, optional
        The parameters, written into ``raw.parquet``'s metadata as TOML.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .._version import __version__

    out_dir.mkdir(parents=True, exist_ok=True)
    names = ["summary.json", "timeseries.parquet"]
    with staging(out_dir) as stage:
        write_text(stage / "summary.json", json.dumps(jsonable(summary), indent=2) + "\n")
        sink = pa.BufferOutputStream()
        pq.write_table(pa.table({k: pa.array(v) for k, v in sup.log.arrays().items()}), sink)
        write_atomic(stage / "timeseries.parquet", sink.getvalue().to_pybytes())
        if raw:
            a = np.asarray(raw, dtype=float)
            table = pa.table({c: pa.array(a[:, i]) for i, c in enumerate(RAW_COLUMNS)})
            meta = {"flexantenna_version": __version__, "summary": json.dumps(jsonable(summary))}
            if params is not None:
                import tomli_w

                from ..params import params_to_dict

                meta["params_toml"] = tomli_w.dumps(params_to_dict(params))
            sink = pa.BufferOutputStream()
            pq.write_table(table.replace_schema_metadata(meta), sink)
            write_atomic(stage / "raw.parquet", sink.getvalue().to_pybytes())
            names.append("raw.parquet")
    return names
