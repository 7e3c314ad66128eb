"""Reading a campaign file (TOML) into a validated :class:`~.definition.Campaign`.

Layout::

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
    kick_n_s = 2e-5                 # optional: the kick test's impulse in stage 3 (N s)
    params_file = "rod.toml"        # optional: this grid's robot, in place of the
                                    # campaign's (e.g. `flexantenna identify`'s output)
    [grid.params]                   # this grid's own overrides (on top of the above)
    [grid.settings]
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...control.settings import ExperimentSettings
from ...params import ParameterError, SystemParams, params_from_dict, params_to_dict
from ...params.toml_io import load_params, read_toml
from ..scenario import Scenario
from .definition import Campaign, CampaignError, Grid, canonical_json

__all__ = ["NAME_PATTERN", "campaign_from_dict", "load_campaign"]

_GRID_KEYS = {
    "name",
    "axes",
    "contact",
    "force_n",
    "touch_angle_rad",
    "repetitions",
    "seed",
    "kick_n_s",
    "params",
    "params_file",
    "settings",
}
_TOP_KEYS = {"name", "description", "params_file", "params", "settings", "grid"}
NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]{1,64}")
"""A campaign's name: it becomes a directory (``out/<name>``), so no path of its own."""

_GRID_SETTINGS = {"force_n"}
"""Settings that the grid's own keys give (one experiment each), not ``[settings]``."""


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _sweep_settings(settings: ExperimentSettings) -> dict[str, Any]:
    """The settings but the force target (which the grid gives)."""
    return {k: v for k, v in dataclasses.asdict(settings).items() if k not in _GRID_SETTINGS}


def campaign_from_dict(
    data: Mapping[str, Any],
    *,
    source: str = "<campaign>",
    base_dir: Path | None = None,
    params: SystemParams | None = None,
) -> Campaign:
    """Build and validate a campaign from a nested dict (as read from TOML).

    Every grid's parameters and settings are validated here, so a bad value is reported
    before anything runs.

    Parameters
    ----------
    data : mapping
        The campaign file's content.
    source : str
        Where it came from (for messages).
    base_dir : Path, optional
        What a relative ``params_file`` is relative to.
    params : SystemParams, optional
        The robot the campaign's own ``params_file`` and ``[params]`` override (default:
        the prototype).
    """
    _refuse_unknown(data, _TOP_KEYS, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or name in (".", ".."):
        raise CampaignError(
            f"{source}: name={name!r} must be a plain name (letters, digits, '.', '_', '-'): "
            "it names the results directory"
        )
    description = data.get("description", "")
    base = params if params is not None else SystemParams()
    if "params_file" in data:
        base = _params_file(data["params_file"], source, base_dir)
    top_params = _table(data, "params", source)
    base_params = _merge(params_to_dict(base), top_params)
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
        grid_base = base_params
        if "params_file" in g:
            own = _params_file(g["params_file"], where, base_dir)
            grid_base = _merge(params_to_dict(own), top_params)
        grid = _grid(g, where, grid_base, base_settings, f"grid{i + 1}")
        if grid.name in names:
            raise CampaignError(f"{where}: the name {grid.name!r} is used twice")
        names.add(grid.name)
        grids.append(grid)
    return Campaign(name, str(description), tuple(grids), source)


def _params_file(value: object, where: str, base_dir: Path | None) -> SystemParams:
    """The parameters of a ``params_file`` key (relative to the campaign file)."""
    if not isinstance(value, str) or not value:
        raise CampaignError(f"{where}: params_file={value!r} must be a file name")
    path = Path(value)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    return load_params(path)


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
    kick = g.get("kick_n_s", 0.0)
    if isinstance(kick, bool) or not isinstance(kick, int | float) or not math.isfinite(kick):
        raise CampaignError(f"{where}: kick_n_s={kick!r} must be a number (N s)")
    try:
        params = params_from_dict(
            _merge(base_params, _table(g, "params", where)), source=f"{where} [params]"
        )
        settings_over = _merge(base_settings, _table(g, "settings", where))
        bad = sorted(_GRID_SETTINGS & set(settings_over))
        if bad:
            raise CampaignError(f"{where} [settings]: {', '.join(bad)} comes from the grid")
        _refuse_unknown(
            settings_over, set(_sweep_settings(ExperimentSettings())), f"{where} [settings]"
        )
        for axis in axes:
            for lc in contact:
                for th in angle:
                    Scenario(axis, lc, th)
        for f in force:
            ExperimentSettings(force_n=f, **settings_over)
    except CampaignError:
        raise
    except (ParameterError, ValueError, TypeError) as exc:
        raise CampaignError(f"{where}: {exc}") from exc
    # Built with the grid's first force target: a force limit below the default target's is
    # valid when the grid's targets lie below it.
    settings = _sweep_settings(ExperimentSettings(force_n=force[0], **settings_over))
    return Grid(
        name=name,
        axes=axes,
        contact_nd=contact,
        force_n=force,
        touch_angle_rad=angle,
        repetitions=reps,
        seed=seed,
        params_json=canonical_json(params_to_dict(params)),
        settings_json=canonical_json(settings),
        kick_n_s=float(kick),
    )


def load_campaign(path: str | Path, *, params: SystemParams | None = None) -> Campaign:
    """Read a campaign file (see the module docstring for its layout).

    Parameters
    ----------
    path : str or Path
        The TOML file.
    params : SystemParams, optional
        The robot its ``params_file`` and ``[params]`` override (default: the prototype).

    Raises
    ------
    CampaignError
        If the file cannot be read or parsed, or names an unknown key or a bad value; the
        message names the file, the grid and the key.
    """
    path = Path(path)
    try:
        data = read_toml(path, "campaign")
        return campaign_from_dict(data, source=str(path), base_dir=path.parent, params=params)
    except ParameterError as exc:
        raise CampaignError(str(exc)) from exc
