"""The files of one experiment: ``timeseries.parquet``, ``summary.json``, Figs. 8-14."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..experiments.results import RunResult
from ..files import staging, write_atomic, write_text
from ..jsonutil import jsonable
from ..plots.run import RUN_FIGURES, plot_run_figures
from .files import save_figures

__all__ = ["write_run"]


def _write_raw(result: RunResult, stage: Path) -> str:
    """``raw.parquet``: what the backend received, with the parameters and the version."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import tomli_w

    from .._version import __version__
    from ..experiments.results import RAW_COLUMNS
    from ..params import params_to_dict

    raw = result.raw if result.raw is not None and result.raw.size else None
    cols = {c: pa.array(raw[:, i] if raw is not None else [], pa.float64())
            for i, c in enumerate(RAW_COLUMNS)}  # fmt: skip
    meta = {
        "flexantenna_version": __version__,
        "params_toml": tomli_w.dumps(params_to_dict(result.params)),
        "settings": json.dumps(jsonable(dataclasses.asdict(result.settings))),
        "loop": json.dumps(jsonable(result.loop or {})),
    }
    table = pa.table(cols).replace_schema_metadata(meta)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    write_atomic(stage / "raw.parquet", sink.getvalue().to_pybytes())
    return "raw.parquet"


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
        if result.raw is not None:
            names.append(_write_raw(result, stage))
        names += save_figures(plot_run_figures(result), stage)
    # A figure of a stage this run never reached must not be left from an earlier run.
    for stale in set(RUN_FIGURES) - set(names):
        (out / stale).unlink(missing_ok=True)
    return names
