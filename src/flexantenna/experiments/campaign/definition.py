"""What a campaign is: grids of experiments, each a pure function of its definition.

Every experiment carries its complete parameters, settings and scenario, so it runs the
same on any machine; its ``key`` is a hash of that definition.  The impact threshold is
calibrated once per distinct robot and sweep (unless the parameters say it is calibrated
already), and the calibration is itself such a task (:class:`CalibrationTask`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ...control.calibrate import calibration_settings, settings_for_calibration
from ...control.settings import Axis, ExperimentSettings
from ...errors import UserError
from ...params import SystemParams, params_from_dict
from ..scenario import Scenario

__all__ = [
    "SCHEMA_VERSION",
    "CalibrationTask",
    "Campaign",
    "CampaignError",
    "Experiment",
    "Grid",
    "canonical_json",
    "digest",
    "experiment_seed",
]

SCHEMA_VERSION = 2
"""Bumped when the meaning of a definition changes (it is part of every key).  2: the force
target moved from the scenario to the settings."""

MAX_EXPERIMENTS = 1_000_000
"""A campaign may hold at most this many experiments (a typo in ``repetitions`` would
otherwise exhaust the memory before anything runs)."""


class CampaignError(UserError):
    """A campaign file or run that cannot go on; the message says where and why."""


def canonical_json(obj: Any) -> str:
    """Sorted, compact JSON: equal values, equal text (infinity allowed, as ``Infinity``).

    Parameters
    ----------
    obj : Any
        Plain JSON data.
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def digest(obj: Any) -> str:
    """A 20-hex-digit SHA-256 of :func:`canonical_json` of ``obj``.

    Parameters
    ----------
    obj : Any
        Plain JSON data.
    """
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:20]


@dataclass(frozen=True)
class CalibrationTask:
    """A threshold calibration task: a robot, the sweep settings and the axis.

    ``settings_json`` holds only the settings a free sweep reads
    (:data:`~flexantenna.control.calibrate.CALIBRATION_SETTINGS`): experiments that differ
    only after the impact (the force target, the estimator, the probe, the force
    controller) share one calibration.
    """

    params_json: str
    settings_json: str
    axis: Axis

    @property
    def key(self) -> str:
        """A hash of the definition."""
        return digest(
            {
                "schema": SCHEMA_VERSION,
                "calibration": True,
                "params": json.loads(self.params_json),
                "settings": json.loads(self.settings_json),
                "axis": self.axis,
            }
        )

    def params(self) -> SystemParams:
        """The parameters."""
        return params_from_dict(json.loads(self.params_json), source=f"calibration {self.key}")

    def settings(self) -> ExperimentSettings:
        """The sweep settings (with defaults for what the sweep never uses)."""
        return settings_for_calibration(json.loads(self.settings_json))


@dataclass(frozen=True)
class Experiment:
    """One experiment of a campaign: everything needed to run it anywhere.

    Attributes
    ----------
    campaign, grid : str
        Names, for the results table.
    scenario : Scenario
        The world: axis, contact point, touch angle, seed.
    repetition : int
        Index within its grid cell.
    params_json : str
        The complete parameters, canonical JSON (what :func:`params_to_dict` gives).
    settings_json : str
        The complete :class:`ExperimentSettings` (force target included), canonical JSON.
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
        return digest(self.definition)

    def params(self) -> SystemParams:
        """The parameters."""
        return params_from_dict(json.loads(self.params_json), source=f"experiment {self.key}")

    def settings(self) -> ExperimentSettings:
        """The settings."""
        return ExperimentSettings(**json.loads(self.settings_json))

    def calibration(self) -> CalibrationTask | None:
        """The calibration this experiment needs (None if its threshold is given)."""
        params = json.loads(self.params_json)
        if params["control"]["impact_threshold_calibrated"]:
            return None
        sweep = calibration_settings(self.settings())
        return CalibrationTask(canonical_json(params), canonical_json(sweep), self.scenario.axis)


def experiment_seed(
    seed: int, repetition: int, axis: str, contact_nd: float, force_n: float, angle_rad: float
) -> int:
    """The sensor-noise seed of one experiment of a grid (0 <= seed < 2**31).

    Every cell and repetition gets its own noise, as every physical repetition does
    (with one seed for all, the same contact point would give the same impact delay at
    every force).  It is a hash, the same on every machine; the row records it, so
    ``flexantenna run --seed`` repeats any one experiment.

    Parameters
    ----------
    seed : int
        The grid's seed.
    repetition : int
        The repetition within the cell.
    axis : str
        The cell's axis.
    contact_nd, force_n, angle_rad : float
        The cell's contact point, force target (N) and touch angle (rad).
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
    params_json : str
        The grid's complete parameters (canonical JSON).
    settings_json : str
        The grid's settings other than the force target (canonical JSON).
    kick_n_s : float
        The kick test's impulse on the rod in stage 3 (N s; 0: none).
    """

    name: str
    axes: tuple[Axis, ...]
    contact_nd: tuple[float, ...]
    force_n: tuple[float, ...]
    touch_angle_rad: tuple[float, ...]
    repetitions: int
    seed: int
    params_json: str
    settings_json: str
    kick_n_s: float = 0.0

    @property
    def size(self) -> int:
        """How many experiments the grid holds."""
        return (
            len(self.axes)
            * len(self.contact_nd)
            * len(self.force_n)
            * len(self.touch_angle_rad)
            * self.repetitions
        )

    def experiments(self, campaign: str) -> list[Experiment]:
        """The grid's experiments, in the order axis, contact, force, angle, repetition.

        Parameters
        ----------
        campaign : str
            The campaign's name (a column of the results).
        """
        base = json.loads(self.settings_json)
        settings = {f: canonical_json({**base, "force_n": f}) for f in self.force_n}
        out = []
        for axis, lc, force, angle, rep in itertools.product(
            self.axes,
            self.contact_nd,
            self.force_n,
            self.touch_angle_rad,
            range(self.repetitions),
        ):
            scenario = Scenario(
                axis=axis,
                contact_nd=lc,
                theta_e_rad=angle,
                seed=experiment_seed(self.seed, rep, axis, lc, force, angle),
                kick_n_s=self.kick_n_s,
            )
            out.append(
                Experiment(campaign, self.name, scenario, rep, self.params_json, settings[force])
            )
        return out


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign file (:func:`~.loader.load_campaign`).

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

    def __post_init__(self) -> None:
        total = sum(g.size for g in self.grids)
        if total > MAX_EXPERIMENTS:
            raise CampaignError(
                f"{self.source}: {total} experiments; a campaign holds at most {MAX_EXPERIMENTS}"
            )

    def experiments(self) -> list[Experiment]:
        """Every experiment, grid after grid; a definition that repeats is run once."""
        seen: dict[str, Experiment] = {}
        for grid in self.grids:
            for exp in grid.experiments(self.name):
                seen.setdefault(exp.key, exp)
        return list(seen.values())

    def with_forces(self, forces_n: Sequence[float]) -> Campaign:
        """The same campaign with every grid's force targets replaced by ``forces_n``.

        Parameters
        ----------
        forces_n : sequence of float
            The force targets (N), each > 0 and finite, none repeated.
        """
        forces = tuple(float(f) for f in forces_n)
        if not forces or any(not (math.isfinite(f) and f > 0.0) for f in forces):
            raise CampaignError(f"force targets {list(forces_n)!r} must be finite and > 0 N")
        if len(set(forces)) != len(forces):
            raise CampaignError(f"force targets {list(forces_n)!r} repeat a value")
        for g in self.grids:  # each grid's settings' own checks (its force limit, say)
            for f in forces:
                try:
                    ExperimentSettings(**{**json.loads(g.settings_json), "force_n": f})
                except (UserError, ValueError) as exc:
                    raise CampaignError(f"force target {f!r} N, grid {g.name!r}: {exc}") from exc
        grids = tuple(dataclasses.replace(g, force_n=forces) for g in self.grids)
        return dataclasses.replace(self, grids=grids)

    def with_contacts(self, contacts_nd: Sequence[float]) -> Campaign:
        """The same campaign with every grid's contact points replaced by ``contacts_nd``.

        Parameters
        ----------
        contacts_nd : sequence of float
            The contact points ``lc / L``, each in (0, 1], none repeated.
        """
        contacts = tuple(float(c) for c in contacts_nd)
        if not contacts or len(set(contacts)) != len(contacts):
            raise CampaignError(f"contact points {list(contacts_nd)!r}: none given, or repeated")
        for c in contacts:
            try:
                Scenario(contact_nd=c)
            except (UserError, ValueError) as exc:
                raise CampaignError(f"contact point {c!r}: {exc}") from exc
        grids = tuple(dataclasses.replace(g, contact_nd=contacts) for g in self.grids)
        return dataclasses.replace(self, grids=grids)

    def with_repetitions(self, repetitions: int) -> Campaign:
        """The same campaign with every grid repeated ``repetitions`` times.

        Parameters
        ----------
        repetitions : int
            Repetitions per cell, >= 1.
        """
        if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
            raise CampaignError(f"repetitions={repetitions!r} must be an integer >= 1")
        grids = tuple(dataclasses.replace(g, repetitions=repetitions) for g in self.grids)
        return dataclasses.replace(self, grids=grids)
