"""Where a campaign keeps its results: a Parquet dataset, one file per finished experiment.

Layout of a results directory::

    DIR/results/<key>.parquet   one row each (ROW_SCHEMA); together one Parquet dataset
    DIR/results/_quarantine/    row files (and calibrations) found corrupt or foreign, set
                                aside with a warning; their experiments run again
    DIR/calibrations.json       impact thresholds, by calibration key
    DIR/failures.jsonl          experiments that raised (retried on the next run)
    DIR/campaign.json           the definition last run here
    DIR/.lock                   held while a campaign runs

A row is written to a hidden temporary file and renamed into place, so a killed campaign
leaves only whole rows: it loses at most the experiments in flight, and the next run skips
every key that has a file.  Keys hash what an experiment depends on, not the campaign's
name: another campaign with the same experiment in the same directory reuses its row
(whose ``campaign`` and ``grid`` columns say who wrote it).  Read the dataset with
``pyarrow.dataset.dataset(DIR/results)`` or :meth:`ResultStore.table`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import filelock
import pyarrow as pa
import pyarrow.parquet as pq

from ...files import write_atomic
from ..results import metric_columns
from .definition import Campaign, Experiment
from .tasks import DEFINITION_COLUMNS

__all__ = ["ROW_SCHEMA", "ResultStore", "StoreLockedError"]

logger = logging.getLogger(__name__)

_KINDS = {
    "float": pa.float64(),
    "int": pa.int64(),
    "bool": pa.bool_(),
    "str": pa.string(),
    "list[float]": pa.list_(pa.float64()),
}
_DEFINITION_TYPES = {
    "key": "str",
    "campaign": "str",
    "grid": "str",
    "axis": "str",
    "contact_nd": "float",
    "force_n": "float",
    "touch_angle_rad": "float",
    "repetition": "int",
    "seed": "int",
}
ROW_SCHEMA = pa.schema(
    [(name, _KINDS[_DEFINITION_TYPES[name]]) for name in DEFINITION_COLUMNS]
    + [(name, _KINDS[kind]) for name, kind in metric_columns()]
    + [("version", pa.string()), ("wall_time_s", pa.float64()), ("worker", pa.string())]
)
"""One experiment's row (:func:`~.tasks.run_experiment`): the definition, every field of
:class:`~flexantenna.experiments.scenario.RunMetrics`, the version and the place."""


class StoreLockedError(OSError):
    """Another campaign is running in the same directory."""


def _row_problem(path: Path) -> str | None:
    """What is wrong with a row file (None: a whole row of ``ROW_SCHEMA``)."""
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        return f"not a readable Parquet file ({exc})"
    if table.num_rows != 1:
        return f"{table.num_rows} rows, not one"
    if table.schema.names != ROW_SCHEMA.names:
        return "not a row of this schema (a foreign or older file)"
    if table.column("key")[0].as_py() != path.stem:
        return "its key is not its file name"
    return None


def _none_for_nan(x: Any) -> Any:
    return None if isinstance(x, float) and not math.isfinite(x) else x


class ResultStore:
    """The results directory of a campaign (see the module docstring)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.results = self.root / "results"
        # "_quarantine": pyarrow's dataset discovery skips names that start with "_", so
        # pyarrow.dataset.dataset(results) still reads only whole rows.
        self.quarantine = self.results / "_quarantine"
        self.results.mkdir(parents=True, exist_ok=True)

    @contextlib.contextmanager
    def locked(self) -> Iterator[ResultStore]:
        """Hold the directory's lock (one campaign at a time writes here).

        The lock is the operating system's (``filelock``: ``flock`` on POSIX, ``msvcrt`` on
        Windows), so a killed campaign never leaves it held.
        """
        lock = filelock.FileLock(self.root / ".lock", timeout=0)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise StoreLockedError(
                f"another campaign is writing to {self.root} (it holds {self.root / '.lock'})"
            ) from None
        try:
            for tmp in self.results.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)
            self.quarantine_bad_rows()
            yield self
        finally:
            lock.release()

    # -- results ---------------------------------------------------------------------------
    def keys(self) -> set[str]:
        """Keys of the experiments with a stored row."""
        return {p.stem for p in self.results.glob("*.parquet")}

    def quarantine_bad_rows(self) -> list[Path]:
        """Move every row file that is not a whole row of this schema (truncated by a crash
        or a full disk, or a foreign Parquet file) to ``results/_quarantine/``; return them.

        Their experiments have no row then, so the next run does them again.
        """
        moved = []
        for path in sorted(self.results.glob("*.parquet")):
            problem = _row_problem(path)
            if problem is None:
                continue
            self.quarantine.mkdir(exist_ok=True)
            target = self.quarantine / path.name
            os.replace(path, target)
            moved.append(target)
            logger.warning("%s: %s; moved to %s, its experiment runs again", path, problem, target)
        return moved

    def append(self, row: dict[str, Any]) -> Path:
        """Store one experiment's row (atomically); return its file."""
        clean = {name: [_none_for_nan(row.get(name))] for name in ROW_SCHEMA.names}
        table = pa.Table.from_pydict(clean, schema=ROW_SCHEMA)
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        path = self.results / f"{row['key']}.parquet"
        write_atomic(path, sink.getvalue().to_pybytes())
        return path

    def write_csv(self, path: str | Path, keys: Iterable[str]) -> Path:
        """Write the rows of ``keys`` (in that order) as CSV, for a spreadsheet.

        Parameters
        ----------
        path : str or Path
            The CSV file.
        keys : iterable of str
            The rows, in this order.
        """
        import pyarrow.csv as pcsv

        table = self.table(keys)
        flat = table.set_column(
            table.schema.get_field_index("contact_candidates_mm"),
            "contact_candidates_mm",
            pa.array(
                [
                    ";".join(f"{v:.3f}" for v in c or [])
                    for c in table["contact_candidates_mm"].to_pylist()
                ],
                pa.string(),
            ),
        )
        path = Path(path)
        sink = pa.BufferOutputStream()
        pcsv.write_csv(flat, sink)
        write_atomic(path, sink.getvalue().to_pybytes())
        return path

    def table(self, keys: Iterable[str] | None = None) -> pa.Table:
        """The stored rows (only ``keys``, in that order, if given)."""
        wanted = list(keys) if keys is not None else sorted(self.keys())
        files = [self.results / f"{k}.parquet" for k in wanted]
        files = [f for f in files if f.exists()]
        if not files:
            return ROW_SCHEMA.empty_table()
        return pa.concat_tables([pq.read_table(f, schema=ROW_SCHEMA) for f in files])

    # -- calibrations, failures, definition ----------------------------------------------------
    def calibrations(self) -> dict[str, dict[str, Any]]:
        """Stored calibrations by key."""
        path = self.root / "calibrations.json"
        if not path.exists():
            return {}
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(data, dict) or not all(
                isinstance(v, dict) and "threshold_nm_s" in v for v in data.values()
            ):
                raise ValueError("not a table of calibrations")
        except (ValueError, UnicodeDecodeError) as exc:
            self.quarantine.mkdir(parents=True, exist_ok=True)
            target = self.quarantine / f"calibrations.{time.strftime('%Y%m%dT%H%M%S')}.json"
            os.replace(path, target)
            logger.warning(
                "%s is unreadable (%s); moved to %s, the calibrations run again",
                path,
                exc,
                target,
            )
            return {}
        out: dict[str, dict[str, Any]] = data
        return out

    def add_calibration(self, record: dict[str, Any]) -> None:
        """Store one calibration (atomically)."""
        data = self.calibrations()
        data[record["key"]] = record
        write_atomic(self.root / "calibrations.json", (json.dumps(data, indent=2) + "\n").encode())

    def add_failure(self, exp: Experiment, error: str) -> None:
        """Append a failed experiment to ``failures.jsonl``.

        Parameters
        ----------
        exp : Experiment
            The experiment that raised.
        error : str
            Its error message.
        """
        line = {
            "key": exp.key,
            "grid": exp.grid,
            "scenario": dataclasses.asdict(exp.scenario),
            "error": error,
            "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        with open(self.root / "failures.jsonl", "a", encoding="utf-8") as f:
            f.write(json.dumps(line) + "\n")

    def write_definition(self, campaign: Campaign) -> None:
        """Record the campaign last run here (``campaign.json``)."""
        data = {
            "name": campaign.name,
            "description": campaign.description,
            "source": campaign.source,
            "grids": [
                {
                    **{
                        k: v
                        for k, v in dataclasses.asdict(g).items()
                        if k not in ("params_json", "settings_json")
                    },
                    "params": json.loads(g.params_json),
                    "settings": json.loads(g.settings_json),
                }
                for g in campaign.grids
            ],
            "keys": [e.key for e in campaign.experiments()],
        }
        write_atomic(self.root / "campaign.json", (json.dumps(data, indent=2) + "\n").encode())
