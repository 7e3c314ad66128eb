"""Running a campaign: skip what is stored, calibrate, run the rest on an executor, and
store each row the moment it finishes."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from .definition import Campaign, Experiment
from .executors import Executor, make_executor
from .store import ResultStore
from .tasks import calibrate_task, run_experiment

__all__ = ["CampaignReport", "run_campaign"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CampaignReport:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    campaign : Campaign
    out_dir : Path
    total : int
        Experiments in the campaign.
    done_before : int
        Found finished in ``out_dir`` and skipped.
    ran : int
        Finished in this call.
    failed : dict of str to str
        Key -> error message of the experiments (or calibrations) that raised.
    wall_time_s : float
    executor : str
        Where it ran ("in this process", "local process pool, 2 workers",
        "dask tcp://...").
    """

    campaign: Campaign
    out_dir: Path
    total: int
    done_before: int
    ran: int
    failed: dict[str, str]
    wall_time_s: float
    executor: str

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary."""
        return {
            "campaign": self.campaign.name,
            "out_dir": str(self.out_dir),
            "total": self.total,
            "done_before": self.done_before,
            "ran": self.ran,
            "failed": self.failed,
            "wall_time_s": self.wall_time_s,
            "executor": self.executor,
        }


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    on_result: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignReport:
    """Run every experiment of ``campaign`` not yet in ``out_dir``.

    Parameters
    ----------
    campaign : Campaign
        The campaign.
    out_dir : str or Path
        The results directory (:class:`~.store.ResultStore`).  Each experiment's row is
        written there the moment it finishes; a second call skips what is there.
    workers : int, optional
        Local processes (default: the machine's cores; 1 runs in this process).
        Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``).
    progress : bool
        Show a progress bar.
    on_result : callable, optional
        Called with each new row (after it is stored).

    Raises
    ------
    CampaignError
        If the scheduler cannot be reached or its workers cannot run flexantenna.
    """
    start = time.perf_counter()
    store = ResultStore(out_dir)
    executor = make_executor(workers=workers, scheduler=scheduler)
    with store.locked():
        done_before, ran, failed = _run(campaign, store, executor, progress, on_result)
    return CampaignReport(
        campaign=campaign,
        out_dir=store.root,
        total=len(campaign.experiments()),
        done_before=done_before,
        ran=ran,
        failed=failed,
        wall_time_s=time.perf_counter() - start,
        executor=executor.description,
    )


def _run(
    campaign: Campaign,
    store: ResultStore,
    executor: Executor,
    progress: bool,
    on_result: Callable[[dict[str, Any]], None] | None,
) -> tuple[int, int, dict[str, str]]:
    store.write_definition(campaign)
    experiments = campaign.experiments()
    done = store.keys()
    todo = [e for e in experiments if e.key not in done]
    failed: dict[str, str] = {}
    ran = 0
    calibrations = {c.key: c for e in todo if (c := e.calibration()) is not None}
    thresholds = store.calibrations()
    pending_cal = [c for k, c in calibrations.items() if k not in thresholds]
    logger.info(
        "%s: %d experiments, %d stored, %d to run, %d calibrations",
        campaign.name,
        len(experiments),
        len(experiments) - len(todo),
        len(todo),
        len(pending_cal),
    )
    if not todo:
        executor.description = "nothing to run"
    try:
        if todo:
            executor.start()
        with tqdm(
            total=len(experiments),
            initial=len(experiments) - len(todo),
            desc=campaign.name,
            unit="exp",
            disable=not progress,
            mininterval=0.5,
        ) as bar:
            if pending_cal:
                bar.set_postfix_str(f"calibrating {len(pending_cal)}")
                for (cal,), res, err in executor.map(calibrate_task, [(c,) for c in pending_cal]):
                    if err is not None:
                        failed[cal.key] = f"calibration ({cal.axis}): {err}"
                        bar.write(f"calibration {cal.key} ({cal.axis}) failed: {err}")
                        continue
                    store.add_calibration(res)
                    thresholds[res["key"]] = res
                bar.set_postfix_str("")
            runnable: list[tuple[Experiment, float | None, float]] = []
            for e in todo:
                c = e.calibration()
                if c is None:
                    runnable.append((e, None, 0.0))
                elif c.key in thresholds:
                    cal = thresholds[c.key]
                    # A calibration stored before the CUSUM test's model error: none.
                    error = float(cal.get("model_error_nm", 0.0))
                    runnable.append((e, float(cal["threshold_nm_s"]), error))
                else:
                    failed[e.key] = f"no impact threshold: calibration {c.key} failed"
            for args, row, err in executor.map(run_experiment, runnable):
                exp = args[0]
                if err is not None:
                    failed[exp.key] = err
                    store.add_failure(exp, err)
                    bar.write(f"experiment {exp.key} ({_label(exp)}) failed: {err}")
                    continue
                store.append(row)
                ran += 1
                bar.update()
                if on_result is not None:
                    on_result(row)
    finally:
        executor.close()
    return len(experiments) - len(todo), ran, failed


def _label(exp: Experiment) -> str:
    s = exp.scenario
    force = exp.settings().force_n
    return f"{exp.grid}: {s.axis}, lc={s.contact_nd:g}, F*={force:g} N, seed {s.seed}"
