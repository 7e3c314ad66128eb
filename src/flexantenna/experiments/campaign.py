"""Campaigns: declarative grids of experiments on the twin (``flexantenna campaign``).

A campaign file (TOML) names one or more scenario grids::

    name = "small"
    params_file = "robot.toml"      # optional, relative to this file
    [params.twin.rod]               # optional overrides of the parameters, every grid
    damping_ratio = 0.02
    [settings]                      # optional ExperimentSettings overrides, every grid
    force_s = 1.5

    [[grid]]
    name = "az"
    axes = ["azimuth", "elevation"] # or one string
    contact = [0.3, 0.6, 0.9]       # contact points (fraction of L)
    force_n = [0.05, 0.15]          # force targets |F*| (N)
    touch_angle_rad = 0.08          # where the object stands (one value or a list)
    repetitions = 2
    seed = 0                        # each experiment's seed derives from it
    [grid.params]                   # this grid's own overrides (on top of the above)
    [grid.settings]

Every experiment is a pure function of its definition (the full parameters, the scenario
and the settings), so it runs the same on any machine; its ``key`` is a hash of that
definition.  The impact threshold is calibrated once per distinct robot and sweep (unless
the parameters say it is calibrated already), and the calibration is itself such a task.
Where experiments run and where their results are stored is in :mod:`.store` and
:mod:`.executor`; :func:`run_campaign` puts the three together.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import os
import socket
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from .. import __version__
from ..control.supervisor import ExperimentSettings
from ..params import ParameterError, SystemParams, params_from_dict, params_to_dict
from ..params.toml_io import load_params, read_toml
from .run import Scenario, run_scenario

if TYPE_CHECKING:
    from .executor import Executor
    from .store import ResultStore

__all__ = [
    "Calibration",
    "Campaign",
    "CampaignError",
    "CampaignReport",
    "Experiment",
    "Grid",
    "calibrate_task",
    "experiment_seed",
    "load_campaign",
    "run_campaign",
    "run_experiment",
]

SCHEMA_VERSION = 1
"""Bumped when the meaning of a definition changes (it is part of every key)."""

_GRID_KEYS = {
    "name",
    "axes",
    "contact",
    "force_n",
    "touch_angle_rad",
    "repetitions",
    "seed",
    "params",
    "settings",
}
_TOP_KEYS = {"name", "description", "params_file", "params", "settings", "grid"}
_SCENARIO_SETTINGS = {"axis", "force_n"}


class CampaignError(ValueError):
    """A campaign file or run that cannot go on; the message says where and why."""


def _canonical(obj: Any) -> str:
    # Infinity is allowed (e.g. ``consistency_fraction = inf``); json reads it back.
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def _digest(obj: Any) -> str:
    return hashlib.sha256(_canonical(obj).encode()).hexdigest()[:20]


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _settings_dict(settings: ExperimentSettings) -> dict[str, Any]:
    return {k: v for k, v in dataclasses.asdict(settings).items() if k not in _SCENARIO_SETTINGS}


@dataclass(frozen=True)
class Experiment:
    """One experiment of a campaign: everything needed to run it anywhere.

    Attributes
    ----------
    campaign, grid : str
        Names, for the results table.
    scenario : Scenario
        Axis, contact point, force, touch angle, seed.
    repetition : int
        Index within its grid cell.
    params_json : str
        The complete parameters, canonical JSON (what :func:`params_to_dict` gives).
    settings_json : str
        The :class:`ExperimentSettings` fields other than axis and force, canonical JSON.
    """

    campaign: str
    grid: str
    scenario: Scenario
    repetition: int
    params_json: str
    settings_json: str

    @property
    def definition(self) -> dict[str, Any]:
        """What the experiment's result depends on (the key hashes this)."""
        return {
            "schema": SCHEMA_VERSION,
            "params": json.loads(self.params_json),
            "settings": json.loads(self.settings_json),
            "scenario": dataclasses.asdict(self.scenario),
        }

    @property
    def key(self) -> str:
        """A hash of :attr:`definition`: equal definitions, equal keys, wherever they run."""
        return _digest(self.definition)

    def params(self) -> SystemParams:
        """The parameters."""
        return params_from_dict(json.loads(self.params_json), source=f"experiment {self.key}")

    def settings(self) -> ExperimentSettings:
        """The settings, with this experiment's axis and force."""
        return ExperimentSettings(
            axis=self.scenario.axis, force_n=self.scenario.force_n, **json.loads(self.settings_json)
        )

    def calibration(self) -> Calibration | None:
        """The calibration this experiment needs (None if its threshold is given)."""
        params = json.loads(self.params_json)
        if params["control"]["impact_threshold_calibrated"]:
            return None
        settings = json.loads(self.settings_json)
        return Calibration(_canonical(params), _canonical(settings), self.scenario.axis)


@dataclass(frozen=True)
class Calibration:
    """A threshold calibration task: a robot, the sweep settings and the axis.

    The force target plays no part in it (calibration runs only the free sweep).
    """

    params_json: str
    settings_json: str
    axis: str

    @property
    def key(self) -> str:
        """A hash of the definition."""
        return _digest(
            {
                "schema": SCHEMA_VERSION,
                "calibration": True,
                "params": json.loads(self.params_json),
                "settings": json.loads(self.settings_json),
                "axis": self.axis,
            }
        )


def calibrate_task(cal: Calibration) -> dict[str, Any]:
    """Run a calibration (on whatever process or worker calls it)."""
    from .run import calibrated_params

    params = params_from_dict(json.loads(cal.params_json), source=f"calibration {cal.key}")
    settings = ExperimentSettings(axis=cal.axis, **json.loads(cal.settings_json))  # type: ignore[arg-type]
    _, result = calibrated_params(params, settings)
    return {
        "key": cal.key,
        "axis": cal.axis,
        "threshold_nm_s": result.threshold_nm_s,
        "max_free_rate_nm_s": result.max_free_rate_nm_s,
        "margin": result.margin,
        "sweeps": result.sweeps,
    }


def run_experiment(exp: Experiment, threshold_nm_s: float | None) -> dict[str, Any]:
    """Run one experiment and return its row of the results table.

    ``threshold_nm_s`` is the calibrated impact threshold (None when the parameters
    carry a calibrated one).  The row holds the scenario, every metric of
    :func:`~.run.run_scenario`'s summary (``measured`` flattened to ``measured_*``), the
    software version, and two columns that depend on where it ran: ``wall_time_s`` and
    ``worker``.
    """
    start = time.perf_counter()
    params = exp.params()
    if threshold_nm_s is not None:
        control = dataclasses.replace(
            params.control, impact_threshold_nm_s=threshold_nm_s, impact_threshold_calibrated=True
        )
        params = dataclasses.replace(params, control=control)
    elif not params.control.impact_threshold_calibrated:
        raise CampaignError(f"experiment {exp.key}: no calibrated impact threshold given")
    result = run_scenario(params, exp.scenario, settings=exp.settings())
    s = result.summary
    measured = s.get("measured", {})
    row: dict[str, Any] = {
        "key": exp.key,
        "campaign": exp.campaign,
        "grid": exp.grid,
        "axis": exp.scenario.axis,
        "contact_nd": exp.scenario.contact_nd,
        "force_n": exp.scenario.force_n,
        "touch_angle_rad": exp.scenario.theta_e_rad,
        "repetition": exp.repetition,
        "seed": exp.scenario.seed,
    }
    for name in RESULT_COLUMNS:
        row[name] = s.get(name)
    for name in MEASURED_COLUMNS:
        row[f"measured_{name}"] = measured.get(name)
    row["version"] = __version__
    row["wall_time_s"] = time.perf_counter() - start
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


RESULT_COLUMNS = (
    "final_state",
    "impact_threshold_nm_s",
    "impact_delay_ms",
    "false_impacts",
    "contact_true_mm",
    "contact_estimate_mm",
    "contact_error_mm",
    "frequency_hz",
    "contact_candidates_mm",
    "contact_static_mm",
    "estimate_source",
    "mode_frequency_hz",
    "max_force_n",
    "force_mean_n",
    "force_error_pct",
    "settling_time_s",
    "settled",
    "settling_time_instant_s",
    "settled_instant",
    "ripple_n",
    "contact_lost_pct",
)
MEASURED_COLUMNS = ("force_mean_n", "force_std_n", "force_error_pct", "settling_time_s", "settled")
PLACE_COLUMNS = ("wall_time_s", "worker")
"""Columns that depend on where and when an experiment ran (all others do not)."""


def experiment_seed(
    seed: int, repetition: int, axis: str, contact_nd: float, force_n: float, angle_rad: float
) -> int:
    """The sensor-noise seed of one experiment of a grid (0 <= seed < 2**31).

    Every cell and repetition gets its own noise, as every physical repetition does
    (with one seed for all, the same contact point would give the same impact delay at
    every force).  It is a hash, the same on every machine; the row records it, so
    ``flexantenna run --seed`` repeats any one experiment.
    """
    text = f"{seed}|{repetition}|{axis}|{contact_nd!r}|{force_n!r}|{angle_rad!r}"
    return int(hashlib.sha256(text.encode()).hexdigest()[:8], 16) & 0x7FFFFFFF


@dataclass(frozen=True)
class Grid:
    """One ``[[grid]]`` table of a campaign file, resolved.

    Attributes
    ----------
    name : str
    axes : tuple of str
    contact_nd, force_n, touch_angle_rad : tuple of float
    repetitions : int
    seed : int
        The grid's seed; each experiment's own is :func:`experiment_seed`.
    params_json, settings_json : str
        The grid's complete parameters and settings (canonical JSON).
    """

    name: str
    axes: tuple[str, ...]
    contact_nd: tuple[float, ...]
    force_n: tuple[float, ...]
    touch_angle_rad: tuple[float, ...]
    repetitions: int
    seed: int
    params_json: str
    settings_json: str

    def experiments(self, campaign: str) -> list[Experiment]:
        """The grid's experiments, in the order axis, contact, force, angle, repetition."""
        out = []
        for axis, lc, force, angle, rep in itertools.product(
            self.axes,
            self.contact_nd,
            self.force_n,
            self.touch_angle_rad,
            range(self.repetitions),
        ):
            scenario = Scenario(
                axis=axis,  # type: ignore[arg-type]
                contact_nd=lc,
                force_n=force,
                theta_e_rad=angle,
                seed=experiment_seed(self.seed, rep, axis, lc, force, angle),
            )
            out.append(
                Experiment(campaign, self.name, scenario, rep, self.params_json, self.settings_json)
            )
        return out


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign file.

    Attributes
    ----------
    name : str
    description : str
    grids : tuple of Grid
    source : str
        Where it came from (for messages and the report).
    """

    name: str
    description: str
    grids: tuple[Grid, ...]
    source: str = "<campaign>"

    def experiments(self) -> list[Experiment]:
        """Every experiment, grid after grid; a definition that repeats is run once."""
        seen: dict[str, Experiment] = {}
        for grid in self.grids:
            for exp in grid.experiments(self.name):
                seen.setdefault(exp.key, exp)
        return list(seen.values())

    def with_repetitions(self, repetitions: int) -> Campaign:
        """The same campaign with every grid repeated ``repetitions`` times."""
        if repetitions < 1:
            raise CampaignError(f"repetitions={repetitions!r} must be >= 1")
        grids = tuple(dataclasses.replace(g, repetitions=repetitions) for g in self.grids)
        return dataclasses.replace(self, grids=grids)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "<campaign>",
        base_dir: Path | None = None,
        params: SystemParams | None = None,
    ) -> Campaign:
        """Build and validate a campaign from a nested dict (as read from TOML).

        ``params`` is the robot the campaign's own ``params_file`` and ``[params]``
        override (default: the prototype).  Every grid's parameters and settings are
        validated here, so a bad value is reported before anything runs.
        """
        _refuse_unknown(data, _TOP_KEYS, source)
        name = data.get("name", Path(source).stem)
        if not isinstance(name, str) or not name:
            raise CampaignError(f"{source}: name={name!r} must be a non-empty string")
        description = data.get("description", "")
        base = params if params is not None else SystemParams()
        if "params_file" in data:
            path = Path(data["params_file"])
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            base = load_params(path)
        base_params = _merge(params_to_dict(base), _table(data, "params", source))
        base_settings = _table(data, "settings", source)
        grids_data = data.get("grid")
        if not isinstance(grids_data, list) or not grids_data:
            raise CampaignError(f"{source}: needs at least one [[grid]] table")
        grids = []
        names: set[str] = set()
        for i, g in enumerate(grids_data):
            where = f"{source}: grid {i + 1}"
            if not isinstance(g, Mapping):
                raise CampaignError(f"{where}: expected a table, got {g!r}")
            grid = _grid(g, where, base_params, base_settings, f"grid{i + 1}")
            if grid.name in names:
                raise CampaignError(f"{where}: the name {grid.name!r} is used twice")
            names.add(grid.name)
            grids.append(grid)
        return cls(name, str(description), tuple(grids), source)


def _refuse_unknown(data: Mapping[str, Any], known: set[str], where: str) -> None:
    unknown = sorted(set(data) - known)
    if unknown:
        raise CampaignError(
            f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
            f"known keys: {', '.join(sorted(known))}"
        )


def _table(data: Mapping[str, Any], name: str, where: str) -> dict[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, Mapping):
        raise CampaignError(f"{where}: [{name}] must be a table, got {value!r}")
    return dict(value)


def _values(
    g: Mapping[str, Any], name: str, where: str, default: Any, kind: type
) -> tuple[Any, ...]:
    value = g.get(name, default)
    values = value if isinstance(value, list) else [value]
    if not values:
        raise CampaignError(f"{where}: {name} is empty")
    out = []
    for v in values:
        if kind is float and isinstance(v, int | float) and not isinstance(v, bool):
            v = float(v)
            if not math.isfinite(v):
                raise CampaignError(f"{where}: {name} holds {v!r}, not a finite number")
        elif not isinstance(v, kind):
            raise CampaignError(f"{where}: {name} holds {v!r}, expected {kind.__name__}")
        out.append(v)
    if len(set(out)) != len(out):
        raise CampaignError(f"{where}: {name} repeats a value: {values!r}")
    return tuple(out)


def _grid(
    g: Mapping[str, Any],
    where: str,
    base_params: dict[str, Any],
    base_settings: dict[str, Any],
    default_name: str,
) -> Grid:
    _refuse_unknown(g, _GRID_KEYS, where)
    name = g.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise CampaignError(f"{where}: name={name!r} must be a non-empty string")
    where = f"{where} ({name!r})"
    axes = _values(g, "axes", where, "azimuth", str)
    contact = _values(g, "contact", where, 0.9, float)
    force = _values(g, "force_n", where, 0.15, float)
    angle = _values(g, "touch_angle_rad", where, Scenario.theta_e_rad, float)
    reps = g.get("repetitions", 1)
    seed = g.get("seed", 0)
    for key, v, low in (("repetitions", reps, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise CampaignError(f"{where}: {key}={v!r} must be an integer >= {low}")
    try:
        params = params_from_dict(
            _merge(base_params, _table(g, "params", where)), source=f"{where} [params]"
        )
        settings_over = _merge(base_settings, _table(g, "settings", where))
        bad = sorted(_SCENARIO_SETTINGS & set(settings_over))
        if bad:
            raise CampaignError(
                f"{where} [settings]: {', '.join(bad)} come from the grid (axes, force_n)"
            )
        _refuse_unknown(
            settings_over, set(_settings_dict(ExperimentSettings())), f"{where} [settings]"
        )
        for axis in axes:
            for f in force:
                for lc in contact:
                    for th in angle:
                        Scenario(axis, lc, f, th)
                ExperimentSettings(axis=axis, force_n=f, **settings_over)
    except (ParameterError, ValueError, TypeError) as exc:
        if isinstance(exc, CampaignError):
            raise
        raise CampaignError(f"{where}: {exc}") from exc
    settings = _settings_dict(ExperimentSettings(**settings_over))
    return Grid(
        name=name,
        axes=axes,
        contact_nd=contact,
        force_n=force,
        touch_angle_rad=angle,
        repetitions=reps,
        seed=seed,
        params_json=_canonical(params_to_dict(params)),
        settings_json=_canonical(settings),
    )


def load_campaign(path: str | Path, *, params: SystemParams | None = None) -> Campaign:
    """Read a campaign file (see the module docstring for its layout).

    Raises
    ------
    CampaignError
        If the file cannot be read or parsed, or names an unknown key or a bad value; the
        message names the file, the grid and the key.
    """
    path = Path(path)
    try:
        data = read_toml(path, "campaign")
        return Campaign.from_dict(data, source=str(path), base_dir=path.parent, params=params)
    except ParameterError as exc:
        raise CampaignError(str(exc)) from exc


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
    from .executor import make_executor
    from .store import ResultStore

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
            runnable: list[tuple[Experiment, float | None]] = []
            for e in todo:
                c = e.calibration()
                if c is None:
                    runnable.append((e, None))
                elif c.key in thresholds:
                    runnable.append((e, float(thresholds[c.key]["threshold_nm_s"])))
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
    return f"{exp.grid}: {s.axis}, lc={s.contact_nd:g}, F*={s.force_n:g} N, seed {s.seed}"
