"""How well the impact detector does on the twin: delays over a grid of contacts, false
impacts in free sweeps (the goal: a mean delay <= 1 ms, max <= 2 ms, no false impact
in a thousand runs at twice the default noise)."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from ..control.loop import run_on_backend
from ..control.procedure import sweep_procedure
from ..control.settings import AXES, ExperimentSettings
from ..control.supervisor import Supervisor
from ..params import SystemParams
from ..twin import DigitalTwin, place_cylinder
from .detection_bound import impact_delay_bound_ms
from .prepare import controller_config
from .scenario import Scenario

__all__ = ["FINE_GRID", "DetectionStudy", "detection_study", "with_noise_scale"]

FINE_GRID = (
    *(round(0.15 + 0.05 * i, 2) for i in range(12)),  # 0.15 ... 0.70
    *(round(0.74 + 0.01 * i, 2) for i in range(11)),  # 0.74 ... 0.84 (the peak of w1)
    0.85,
    0.9,
    0.95,
    1.0,
)
"""The fine grid of contact points (lc / L) of the sensing studies: every 0.05, and every
0.01 about the peak of ``w1(lc)``."""

FREE_SWEEP_S = 0.4
"""How long each free sweep of the false-impact count runs after the tare (s): the grid's
sweeps reach their object in about 0.16 s."""


@dataclass(frozen=True)
class DetectionStudy:
    """Delays and false impacts of one detector at one noise level.

    Attributes
    ----------
    delays_ms : ndarray
        Detection minus true first contact, one per grid run detected after contact (ms).
    bounds_ms : ndarray
        The earliest each of those runs' impacts could be seen
        (:func:`~.detection_bound.impact_delay_bound_ms`, ms).
    false_in_grid : int
        Grid runs whose detector fired before the contact.
    missed : int
        Grid runs that never detected their contact.
    false_in_free : int
        Free sweeps (no object) in which the detector fired.
    free_runs : int
        How many free sweeps ran.
    """

    delays_ms: np.ndarray
    bounds_ms: np.ndarray
    false_in_grid: int
    missed: int
    false_in_free: int
    free_runs: int

    def summary(self) -> dict[str, float]:
        """Mean, 95th percentile and largest delay (ms), the same of the bound and of the
        delay beyond it, and the false-impact counts."""
        d, b = self.delays_ms, self.bounds_ms
        excess = d - b
        return {
            "delay_mean_ms": float(np.mean(d)) if d.size else math.nan,
            "delay_p95_ms": float(np.percentile(d, 95)) if d.size else math.nan,
            "delay_max_ms": float(np.max(d)) if d.size else math.nan,
            "bound_mean_ms": float(np.mean(b)) if b.size else math.nan,
            "bound_max_ms": float(np.max(b)) if b.size else math.nan,
            "beyond_bound_mean_ms": float(np.mean(excess)) if d.size else math.nan,
            "beyond_bound_max_ms": float(np.max(excess)) if d.size else math.nan,
            "before_bound": float(np.sum(excess < 0)),
            "false_in_grid": float(self.false_in_grid),
            "missed": float(self.missed),
            "false_in_free": float(self.false_in_free),
            "free_runs": float(self.free_runs),
        }


def with_noise_scale(params: SystemParams, scale: float) -> SystemParams:
    """The same robot with its F/T sensor's white noise multiplied by ``scale``.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    scale : float
        The factor (> 0).
    """
    sensor = params.twin.sensor
    noisy = dataclasses.replace(
        sensor,
        noise_force_n=tuple(scale * v for v in sensor.noise_force_n),  # type: ignore[arg-type]
        noise_torque_nm=scale * sensor.noise_torque_nm,
    )
    return dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=noisy))


def _sweep_until_done(twin: DigitalTwin, sup: Supervisor, max_time_s: float) -> None:
    run_on_backend(twin, sup, max_time_s=max_time_s)


def detection_study(
    params: SystemParams,
    settings: ExperimentSettings,
    *,
    contacts: Sequence[float] = FINE_GRID,
    seeds: int = 3,
    free_runs: int = 0,
    progress: bool = False,
) -> DetectionStudy:
    """Sweep into an object at each contact point (both axes, ``seeds`` noise seeds each)
    and through free air ``free_runs`` times; stop each run at the end of its sweep.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin (with a calibrated threshold for the paper's test).
    settings : ExperimentSettings
        The procedure (its ``detector``).
    contacts : sequence of float
        The contact points (lc / L).
    seeds : int
        Noise seeds per contact point and axis.
    free_runs : int
        Free sweeps, alternating the axes.
    progress : bool
        Show a progress bar.
    """
    config = controller_config(params)
    sweep = sweep_procedure(settings)  # each run ends with its sweep, at the impact
    sweep_s = settings.tare_s + FREE_SWEEP_S
    delays: list[float] = []
    bounds: list[float] = []
    false_grid = missed = 0
    grid = list(itertools.product(AXES, contacts, range(seeds)))
    for axis, lc, seed in tqdm(grid, desc="contacts", disable=not progress):
        obj = place_cylinder(params, axis, lc, theta_e_rad=Scenario().theta_e_rad)
        twin = DigitalTwin(params, [obj], seed=1 + 7 * seed)
        sup = Supervisor(config, settings, axis=axis, procedure=sweep)
        _sweep_until_done(twin, sup, settings.tare_s + settings.sweep_timeout_s)
        t_true = twin.ground_truth().first_contact_s[AXES.index(axis)]
        t_det = sup.impact_time_s
        if t_det is None:
            missed += 1
        elif t_true is None or t_det < t_true:
            false_grid += 1
        else:
            delays.append((t_det - t_true) * 1e3)
            log = sup.log.arrays()
            rate = settings.false_alarm_rate_per_s
            bounds.append(impact_delay_bound_ms(params, obj, axis, log, rate, t_true))
    false_free = 0
    for i in tqdm(range(free_runs), desc="free sweeps", disable=not progress):
        axis = AXES[i % 2]
        twin = DigitalTwin(params, [], seed=90_000 + i)
        sup = Supervisor(config, settings, axis=axis, procedure=sweep)
        _sweep_until_done(twin, sup, sweep_s)
        false_free += sup.impact_time_s is not None
    return DetectionStudy(
        np.asarray(delays), np.asarray(bounds), false_grid, missed, false_free, free_runs
    )
