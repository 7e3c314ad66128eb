"""``flexantenna run --hardware FILE`` and ``calibrate --hardware/--hil``: the experiment on a
real rig, which has no ground truth.

The run is the same supervisor on the rig's backend, in real time.  Its summary gives what
the controller measured, computed the paper's way (the force as the measured torque over
the estimated lever arm; settling on the measured torque), the safety trip if any, and the
loop's timing; it says that nothing was scored on a ground truth.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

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
from .contact_scoring import scored_estimate
from .prepare import controller_config, max_run_time_s
from .results import RAW_COLUMNS, RunMetrics
from .scoring import controller_metrics

__all__ = [
    "NO_TRUTH",
    "RigRun",
    "calibrate_on_rig",
    "rig_run_of",
    "run_on_rig",
    "write_rig_run",
]

FloatArray = NDArray[np.float64]

NO_TRUTH = "nothing: a real rig has no ground truth; these are the controller's own measurements"


def calibrate_on_rig(
    params: SystemParams,
    backend: Backend,
    axis: Axis,
    settings: ExperimentSettings,
    *,
    sweeps: int = 4,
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
    sweeps : int
        Free sweeps the threshold is taken over.
    priority : int, optional
        ``SCHED_FIFO`` priority to ask for (:func:`~flexantenna.rig.rtloop.realtime`).
    lock_memory : bool
        Ask for ``mlockall``.
    """
    config = controller_config(params)
    with realtime(priority=priority, lock_memory=lock_memory):
        cal = calibrate_threshold(config, lambda i: backend, settings, axis=axis, sweeps=sweeps)
    return params.with_impact_threshold(cal.threshold_nm_s, cal.model_error_nm), cal


@dataclass(frozen=True)
class RigRun:
    """A finished experiment on a rig: the controller's own measurements, typed as a twin
    run's (:class:`~.results.RunMetrics`, with NaN where only a ground truth tells).

    Attributes
    ----------
    axis : {"azimuth", "elevation"}
        The axis that swept.
    settings : ExperimentSettings
        The procedure.
    backend : str
        Which rig.
    metrics : RunMetrics
        The numbers (:func:`~.scoring.controller_metrics`).
    log : dict of str to ndarray, each shape (N,)
        The controller's record, one row per tick.
    loop : dict
        The loop's timing and the sensor's losses, when the backend reports them.
    scored_on : str
        Why nothing was scored on a ground truth.
    raw : list of tuple
        The backend's raw record (:data:`~.results.RAW_COLUMNS`), where it keeps one.
    """

    axis: Axis
    settings: ExperimentSettings
    backend: str
    metrics: RunMetrics
    log: dict[str, FloatArray]
    loop: dict[str, Any] = field(default_factory=dict)
    scored_on: str = NO_TRUTH
    raw: list[tuple[float, ...]] = field(default_factory=list)

    @property
    def summary(self) -> dict[str, Any]:
        """``summary.json``: what was run, the metrics, the loop."""
        return {
            "scored_on": self.scored_on,
            "backend": self.backend,
            "axis": self.axis,
            "force_target_n": self.settings.force_n,
            "estimator": self.settings.estimator,
            **self.metrics.to_json(),
            **self.loop,
        }


def run_on_rig(
    params: SystemParams,
    backend: Backend,
    axis: Axis,
    settings: ExperimentSettings,
    *,
    priority: int | None = None,
    lock_memory: bool = False,
) -> RigRun:
    """Run the experiment on a rig.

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
    return rig_run_of(params, settings, sup, backend, type(backend).__name__, False)


def rig_run_of(
    params: SystemParams,
    settings: ExperimentSettings,
    sup: Supervisor,
    backend: Backend,
    name: str,
    calibrated_here: bool,
    scored_on: str = NO_TRUTH,
) -> RigRun:
    """A finished run as the controller measured it (no ground truth).

    Parameters
    ----------
    params : SystemParams
        The robot, with the threshold used.
    settings : ExperimentSettings
        The procedure.
    sup : Supervisor
        The controller after the run.
    backend : Backend
        The robot it ran on (its timing and raw record, where it keeps them).
    name : str
        The backend's name for the summary.
    calibrated_here : bool
        Whether the threshold was calibrated for this run.
    scored_on : str
        Why nothing was scored on a ground truth.
    """
    metrics = controller_metrics(
        params, settings, sup, calibrated_here=calibrated_here, estimate=scored_estimate(sup)
    )
    timing = getattr(backend, "timing", None)
    loop = dict(timing()) if callable(timing) else {}
    if sup.link_lost is not None:
        loop["link_lost"] = sup.link_lost
    raw = list(getattr(backend, "raw", None) or [])
    return RigRun(sup.axis, settings, name, metrics, sup.log.arrays(), loop, scored_on, raw)


def write_rig_run(
    run: RigRun,
    raw: list[tuple[float, ...]] | None,
    out_dir: Path,
    params: SystemParams | None = None,
) -> list[str]:
    """``summary.json``, ``timeseries.parquet`` (the controller's log) and ``raw.parquet``.

    Parameters
    ----------
    run : RigRun
        From :func:`run_on_rig`.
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
        summary = run.summary
        write_text(stage / "summary.json", json.dumps(jsonable(summary), indent=2) + "\n")
        sink = pa.BufferOutputStream()
        pq.write_table(pa.table({k: pa.array(v) for k, v in run.log.items()}), sink)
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
