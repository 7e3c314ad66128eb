"""The files of one experiment: ``timeseries.parquet``, ``summary.json``, Figs. 8-14."""

from __future__ import annotations

import json
from pathlib import Path

from ..experiments.scenario import RunResult
from ..files import staging, write_atomic, write_text
from ..jsonutil import jsonable
from ..plots.run import RUN_FIGURES, plot_run_figures
from .files import save_figures

__all__ = ["write_run"]


def write_run(result: RunResult, out_dir: str | Path) -> list[str]:
    """Write ``timeseries.parquet``, ``summary.json`` and Figs. 8, 10, 12, 14; return names.

    Parameters
    ----------
    result : RunResult
        The finished experiment.
    out_dir : str or Path
        The directory (created).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # Everything is written to a staging directory first and then renamed into place: a
    # full disk or a crash while writing leaves the old outputs, never half of the new.
    with staging(out) as stage:
        sink = pa.BufferOutputStream()
        pq.write_table(result.to_arrow(), sink)
        write_atomic(stage / "timeseries.parquet", sink.getvalue().to_pybytes())
        write_text(stage / "summary.json", json.dumps(jsonable(result.summary), indent=2) + "\n")
        names = ["timeseries.parquet", "summary.json"]
        names += save_figures(plot_run_figures(result), stage)
    # A figure of a stage this run never reached must not be left from an earlier run.
    for stale in set(RUN_FIGURES) - set(names):
        (out / stale).unlink(missing_ok=True)
    return names
