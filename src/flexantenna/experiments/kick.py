"""The kick test: strike the rod during stage 3 and measure how fast its ring dies.

The scenario's ``kick_n_s`` is applied to the twin's rod ``kick_after_s`` into stage 3
(:meth:`~flexantenna.twin.DigitalTwin.kick`); the ring that follows is identified by a fit
of one damped mode near the pinned frequency
(:func:`~flexantenna.control.modal.fit_damped_modes`) to the true contact force, and, as
on the rig, to the measured torque (``measured``; the ring at the base is small against
the sensor's noise, and the damper's own motion shows in it, so that figure is rough).
Beside it: the rod's own damping of that mode (the twin's truth, the motor held) and what
the coupling torque's feedback can add to it, ideal and through this drive
(:mod:`flexantenna.design.damping`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from ..backend import Sample
from ..control.modal import fit_damped_modes
from ..control.settings import axis_index
from ..control.supervisor import Supervisor
from ..design.damper_table import damper_table
from ..params import SystemParams
from ..twin import DigitalTwin
from .results import RunMetrics
from .scenario import Scenario

__all__ = ["FIT_DELAY_S", "FIT_WINDOW_S", "KickTest", "identified_damping_ratio"]

FloatArray = NDArray[np.float64]

FIT_DELAY_S = 0.003
"""The fit starts this long after the kick (the impulse's own transient of higher modes)."""

FIT_WINDOW_S = 0.3
"""The fit covers at most this long after the kick (s)."""


class KickTest:
    """Applies a scenario's kick on time and scores its ring.

    Parameters
    ----------
    twin : DigitalTwin
        The twin the run is on.
    supervisor : Supervisor
        The controller (its stage 3 start times the kick).
    scenario : Scenario
        The world, with the kick.
    """

    def __init__(self, twin: DigitalTwin, supervisor: Supervisor, scenario: Scenario) -> None:
        self.twin, self.sup, self.scenario = twin, supervisor, scenario
        self.kick_time_s: float | None = None

    def on_tick(self, sample: Sample) -> None:
        """Kick once, when stage 3 has run ``kick_after_s``.

        Parameters
        ----------
        sample : Sample
            The sample the controller just saw.
        """
        sc, start = self.scenario, self.sup.force_start_s
        if sc.kick_n_s == 0 or self.kick_time_s is not None or start is None:
            return
        if self.sup.stage == "force" and sample.time_s >= start + sc.kick_after_s - 1e-9:
            length = self.twin.params.beam.length_m
            self.twin.kick(sc.axis, sc.kick_position_nd * length, sc.kick_n_s)
            self.kick_time_s = sample.time_s

    def metrics(
        self, params: SystemParams, metrics: RunMetrics, series: dict[str, FloatArray]
    ) -> RunMetrics:
        """``metrics`` with the damping keys filled in.

        Parameters
        ----------
        params : SystemParams
            The robot and its twin.
        metrics : RunMetrics
            The run's other metrics.
        series : dict of str to ndarray
            The run's time series.
        """
        sc, sup = self.scenario, self.sup
        rod = ideal = actuator = identified = from_torque = math.nan
        if sup.force_start_s is not None:
            rod = self.twin.pinned_damping_ratio(sc.axis)[1]
        est = sup.estimate
        if sc.kick_n_s != 0 and est is not None and math.isfinite(est.contact_m):
            motor = params.azimuth if axis_index(sc.axis) == 0 else params.elevation
            lc = min(est.contact_m / params.beam.length_m, 1.0)
            d = damper_table(params.robot, motor).choose(lc, sup.torque_noise_nm)
            ideal, actuator = d.ideal_bound, d.added_damping
        if self.kick_time_s is not None and math.isfinite(metrics.mode_frequency_hz):
            t, stage, w = series["time_s"], series["stage"], 2 * math.pi * metrics.mode_frequency_hz
            identified = identified_damping_ratio(
                t, series["true_contact_force_1ms_n"], stage, self.kick_time_s, w
            )
            from_torque = identified_damping_ratio(
                t, series["torque_measured_nm"], stage, self.kick_time_s, w
            )
        measured = dataclasses.replace(metrics.measured, pinned_mode_damping_ratio=from_torque)
        return dataclasses.replace(
            metrics,
            measured=measured,
            pinned_mode_damping_ratio=identified,
            rod_damping_ratio=rod,
            damping_bound_ideal=ideal,
            damping_bound_actuator=actuator,
        )


def identified_damping_ratio(
    time_s: FloatArray,
    torque_nm: FloatArray,
    stage: FloatArray,
    kick_time_s: float,
    near_rad_s: float,
) -> float:
    """The damping ratio of the ring after a kick, from the measured torque.

    One damped mode near ``near_rad_s`` (within 30 %) with a constant and a ramp is fitted
    from :data:`FIT_DELAY_S` after the kick for :data:`FIT_WINDOW_S` or until stage 3 ends.

    Parameters
    ----------
    time_s, torque_nm, stage : ndarray, shape (N,)
        The run's times (s), measured torque (N m) and stage index.
    kick_time_s : float
        When the kick struck (s).
    near_rad_s : float
        Where to look for the mode (rad/s), e.g. the rod's pinned frequency.
    """
    force_stage = stage == float(3)
    window = (
        (time_s >= kick_time_s + FIT_DELAY_S) & (time_s <= kick_time_s + FIT_WINDOW_S) & force_stage
    )
    if np.count_nonzero(window) < 30:
        return math.nan
    y = torque_nm[window]
    ts = float(np.median(np.diff(time_s)))
    fit = fit_damped_modes(
        y - float(np.mean(y)), ts, [near_rad_s], bounds_rad_s=[(0.7 * near_rad_s, 1.3 * near_rad_s)]
    )
    w, sigma = float(fit.frequencies_rad_s[0]), float(fit.decays_1_s[0])
    return sigma / math.hypot(w, sigma)
