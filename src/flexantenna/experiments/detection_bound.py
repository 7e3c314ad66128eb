"""The earliest an impact can be seen at the base: the bound a run's detection delay is
measured against (``impact_delay_bound_ms``).

A contact at ``lc`` reaches the base torque only through the rod's bending, whose waves are
dispersive, and the sensor reads it through its latency and among its noise.  The signal a
detector has to find is therefore the difference between the base torque the sensor reads
with the contact and without it, for the same motor voltages: two noise-free replays of the
run's commands on its twin, one with the object and one without (the plant is driven by the
voltages; only the sensor is noisy).

Given that signal ``s_k`` from the contact on, and white noise of deviation ``sigma`` per
sample, the most powerful test at sample ``n`` of "the contact began at ``t_c`` with this
shape" against "no contact" is the matched filter, ``sum s_k y_k / ||s||``: Gaussian, mean 0
without the contact and ``||s_1..n|| / sigma`` with it (Neyman-Pearson).  At the false-alarm
probability ``alpha`` a look, it fires with probability one half once
``||s_1..n|| / sigma >= z = Phi^-1(1 - alpha)``.  No detector that does not know when the
contact came, or what it looks like, can fire earlier in the median at that false-alarm
rate; the bound is that sample's time minus the contact's.  ``alpha`` is the false-alarm
rate asked of the CUSUM test times the sample time (the whole budget on one look): the
bound is the same for both detectors.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

from ..backend import coupling_torques_nm
from ..control.settings import Axis, axis_index
from ..params import SystemParams
from ..twin import Cylinder, DigitalTwin

__all__ = ["delay_bound_s", "impact_delay_bound_ms", "impact_signal_nm"]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

WINDOW_S = 0.05
"""How long after the contact the signal is replayed: beyond the latest detection seen
(a few ms at twice the noise) by far."""


def delay_bound_s(
    time_s: FloatArray, signal_nm: FloatArray, contact_s: float, noise_nm: float, alpha: float
) -> float:
    """The matched filter's median detection time after ``contact_s`` (s); ``inf`` when the
    signal never stands out.

    Parameters
    ----------
    time_s : ndarray
        The sample times (s).
    signal_nm : ndarray
        The contact's signal at those samples (N m): zero before the contact.
    contact_s : float
        When the contact began (s).
    noise_nm : float
        The noise's deviation per sample (N m), > 0.
    alpha : float
        The false-alarm probability of one look, in (0, 0.5).
    """
    if not noise_nm > 0 or not 0 < alpha < 0.5:
        raise ValueError(f"delay_bound_s: {noise_nm=} must be > 0 and {alpha=} in (0, 0.5)")
    after = time_s > contact_s
    z = float(-ndtri(alpha))
    snr = np.sqrt(np.cumsum(signal_nm[after] ** 2)) / noise_nm
    seen = np.nonzero(snr >= z)[0]
    if seen.size == 0:
        return math.inf
    return float(time_s[after][seen[0]] - contact_s)


def impact_signal_nm(
    params: SystemParams,
    obj: Cylinder,
    axis: Axis,
    voltages_v: Sequence[tuple[float, float]],
) -> tuple[FloatArray, FloatArray, float | None]:
    """The contact's signal in the coupling torque the sensor reads on ``axis``: the run's
    voltages replayed on two noise-free twins, with the object and without.

    Parameters
    ----------
    params : SystemParams
        The run's robot and twin.
    obj : Cylinder
        The run's object.
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    voltages_v : sequence of (float, float)
        The voltages of the run's ticks, in order (the first applied after the reset).

    Returns
    -------
    time_s, signal_nm : ndarray
        Each sample's time and the torque with the object minus without (N m).
    contact_s : float or None
        The replay's first contact on ``axis`` (the run's: the plant is the same).
    """
    sensor = dataclasses.replace(
        params.twin.sensor,
        noise_force_n=(0.0, 0.0, 0.0),
        noise_torque_nm=0.0,
        drift_force_n_per_sqrt_s=0.0,
        drift_torque_nm_per_sqrt_s=0.0,
        resolution_force_n=(0.0, 0.0, 0.0),
        resolution_torque_nm=0.0,
    )
    quiet = dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=sensor))
    k = axis_index(axis)

    def replay(objects: list[Cylinder]) -> tuple[DigitalTwin, FloatArray, FloatArray]:
        twin = DigitalTwin(quiet, objects, seed=0)
        twin.reset()
        times, torques = [], []
        for v_az, v_el in voltages_v:
            sample = twin.step(v_az, v_el)
            times.append(sample.time_s)
            torques.append(coupling_torques_nm(sample.ft)[k])
        return twin, np.asarray(times, dtype=float), np.asarray(torques, dtype=float)

    touched, t, with_object = replay([obj])
    _, _, free = replay([])
    return t, with_object - free, touched.ground_truth().first_contact_s[k]


def impact_delay_bound_ms(
    params: SystemParams,
    obj: Cylinder,
    axis: Axis,
    log: Mapping[str, FloatArray],
    false_alarm_rate_per_s: float,
    contact_s: float,
) -> float:
    """The earliest median detection delay of a run's impact (ms): the matched filter on the
    noise-free signal of its contact (module docstring).

    Parameters
    ----------
    params : SystemParams
        The run's robot and twin.
    obj : Cylinder
        The run's object.
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    log : mapping
        The supervisor's log (``time_s``, ``voltage_azimuth_v``, ``voltage_elevation_v``).
    false_alarm_rate_per_s : float
        The false-alarm rate the detectors are held to (1/s).
    contact_s : float
        The run's first contact on ``axis`` (s).

    Returns
    -------
    float
        The bound (ms); ``inf`` if the signal never stands out, NaN (with a warning) if the
        replay does not touch when the run did.
    """
    ts = params.control.sample_time_s
    keep = log["time_s"] <= contact_s + WINDOW_S
    volts = list(zip(log["voltage_azimuth_v"][keep], log["voltage_elevation_v"][keep], strict=True))
    # A run that stopped at its detection (the detection study's) holds its last voltages
    # for the rest of the window: a sweep's, a few milliseconds on.
    volts += volts[-1:] * max(0, math.ceil((contact_s + WINDOW_S) / ts) - len(volts))
    t, signal, replayed = impact_signal_nm(params, obj, axis, volts)
    if replayed is None or not math.isclose(replayed, contact_s, abs_tol=1e-9):
        # Not the run's plant (something beside the voltages moved it): no bound, and the
        # run keeps its other results.
        logger.warning(
            "no detection bound: the replay touched at %s s, the run at %s s", replayed, contact_s
        )
        return math.nan
    alpha = false_alarm_rate_per_s * ts
    return 1e3 * delay_bound_s(t, signal, contact_s, params.twin.sensor.noise_torque_nm, alpha)
