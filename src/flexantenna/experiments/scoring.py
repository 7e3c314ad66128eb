"""Score a run on the twin's ground truth (the true contact instant, point and force).

Settling is that of the force *response*: the true contact force averaged over one period
of the rod's first pinned mode (the mode the estimator measures).  The impact leaves that
mode ringing, and it decays at the rod's own damping: no feedback of the base torque to
the motor angle can add more than about ``(alpha - beta) / (2 beta)`` (1.8 % at
``lc = 0.3``), because the mode's pole and zero nearly cancel.  The ripple about the
period mean, the instantaneous settling time and the share of time out of contact are
reported next to it (``ripple_n``, ``settling_time_instant_s``, ``contact_lost_pct``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backend import AXIS_CHANNELS
from ..control.estimator import ContactEstimate
from ..control.retract import REST_SAMPLES
from ..control.settings import ExperimentSettings, axis_index
from ..control.supervisor import Supervisor
from ..params import SystemParams
from ..twin import GroundTruth, twin_frequencies_nd
from .acceptance import (
    ACCEPT_CONTACT_MM,
    ACCEPT_DELAY_MS,
    ACCEPT_FORCE_PCT,
    ACCEPT_SETTLING_S,
    acceptance_misses,
    meets_acceptance,
    over_limit_after_trip_ms,
)
from .contact_scoring import channel_metrics, scored_estimate
from .results import MeasuredMetrics, RunMetrics
from .scenario import Scenario

__all__ = [  # (the acceptance's names too: they were defined here first)
    "ACCEPT_CONTACT_MM",
    "ACCEPT_DELAY_MS",
    "ACCEPT_FORCE_PCT",
    "ACCEPT_SETTLING_S",
    "FINAL_WINDOW_S",
    "PUSHED_STATES",
    "REST_COUNTS",
    "SETTLING_BAND",
    "acceptance_misses",
    "controller_metrics",
    "longest_run",
    "meets_acceptance",
    "over_limit_after_trip_ms",
    "period_mean",
    "score_run",
    "settling_time",
    "tracking_errors",
    "until_force_end",
]

FloatArray = NDArray[np.float64]
SETTLING_BAND = 0.05
"""The settling band: 5 % of the final value (the paper's)."""
FINAL_WINDOW_S = 0.5
"""The final value is the mean of the last 0.5 s."""
REST_COUNTS = 2
"""At rest at the end: each motor within two encoder counts over the last REST_SAMPLES."""


def longest_run(flags: NDArray[np.bool_]) -> int:
    """The length of the longest run of True in ``flags`` (samples).

    Parameters
    ----------
    flags : ndarray of bool, shape (N,)
        One flag per sample.
    """
    if not flags.any():
        return 0
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[::2]))


def settling_time(time_s: FloatArray, value: FloatArray, start_s: float) -> tuple[float, bool]:
    """Time from ``start_s`` until ``value`` stays within 5 % of its final value.

    The final value is the mean over the last 0.5 s.  Returns ``(time, settled)``; when it
    never settles, the time to the end and False.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Sample times (s).
    value : ndarray, shape (N,)
        The signal.
    start_s : float
        Where settling is counted from (s).
    """
    final = float(np.mean(value[time_s > time_s[-1] - FINAL_WINDOW_S]))
    after = time_s >= start_s
    outside = np.abs(value - final) > SETTLING_BAND * abs(final)
    idx = np.flatnonzero(outside & after)
    if idx.size == 0:
        return 0.0, True
    last = int(idx[-1])
    settled = last < time_s.size - 1 and time_s[last] < time_s[-1] - FINAL_WINDOW_S / 2
    return float(time_s[min(last + 1, time_s.size - 1)] - start_s), bool(settled)


def period_mean(
    time_s: FloatArray, value: FloatArray, period_s: float
) -> tuple[FloatArray, FloatArray]:
    """Centred moving mean over one period (an odd number of samples, at least 1).

    A sinusoid of that period (and its harmonics) averages out, exactly when the period
    is a whole odd number of samples and to the rounding otherwise; what is slower passes.
    Returns the times at the centres of the full windows and the means there.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Sample times (s), evenly spaced.
    value : ndarray, shape (N,)
        The signal.
    period_s : float
        The period to average over (s), > 0.
    """
    if not (math.isfinite(period_s) and period_s > 0):
        raise ValueError(f"period_mean: period_s={period_s!r} must be > 0")
    if time_s.size != value.size:
        raise ValueError(f"period_mean: {time_s.size} times for {value.size} values")
    dt = float(np.median(np.diff(time_s))) if time_s.size > 1 else period_s
    n = max(1, round(period_s / dt))
    n += 1 - n % 2
    if n > value.size:
        return time_s[:0], value[:0]
    mean = np.convolve(value, np.ones(n) / n, mode="valid")
    return time_s[n // 2 : n // 2 + mean.size], mean


PUSHED_STATES = ("completed", "sensor_drift")
"""The runs that pushed as asked to the end of stage 3, whose force is scored (a drift past
its budget found after the release does not undo the push)."""


def until_force_end(series: dict[str, FloatArray], end_s: float | None) -> dict[str, FloatArray]:
    """The rows of a run's record up to the end of its force stage (all of them if it had
    none, or nothing came after it).

    Parameters
    ----------
    series : dict of str to ndarray, each shape (N,)
        The record, with ``time_s``.
    end_s : float or None
        When the force stage ended (s).
    """
    if end_s is None:
        return series
    keep = series["time_s"] <= end_s
    if keep.all():
        return series
    return {k: v[keep] for k, v in series.items()}


def drift_metrics(sup: Supervisor) -> dict[str, Any]:
    """The bias drift the tare after the release found, on the pushing axis's shear and
    torque, and the force error stage 3 ended with on the shear, that drift taken out
    (nothing: no such tare ran).

    Parameters
    ----------
    sup : Supervisor
        The controller after the run.
    """
    drift = sup.ctx.bias_drift
    if drift is None:
        return {}
    shear_ch, torque_ch = AXIS_CHANNELS[sup.k_axis]
    return {
        "bias_drift_n": drift[shear_ch],
        "bias_drift_nm": drift[torque_ch],
        "drift_force_error_pct": 100.0 * sup.ctx.drift_force_error,
    }


def controller_metrics(
    params: SystemParams,
    settings: ExperimentSettings,
    sup: Supervisor,
    *,
    calibrated_here: bool,
    estimate: ContactEstimate | None,
    with_measured: bool = True,
) -> RunMetrics:
    """The metrics the controller's own record gives, without a ground truth (a rig's run).

    What only a ground truth tells (the true contact and force, the delay) is NaN and
    ``false_impacts`` is -1; ``ended_at_rest`` is the encoders' word and
    ``ended_out_of_contact`` the measured torque's; ``measured`` is computed the paper's
    way (the force as the measured torque over the estimated lever arm; settling on the
    measured torque's period mean).

    Parameters
    ----------
    params : SystemParams
        The robot, with the threshold used.
    settings : ExperimentSettings
        The procedure.
    sup : Supervisor
        The controller after the run.
    calibrated_here : bool
        Whether the threshold was calibrated for this run.
    estimate : ContactEstimate or None
        The supervisor's estimate with its uncertainty (:func:`scored_estimate`).
    with_measured : bool
        Compute ``measured`` (a twin's run computes its own, on the true pinned period).
    """
    est = estimate
    trip = sup.trip
    t_det = sup.impact_time_s
    last_torque = sup.log.columns.get("torque_measured_nm", [math.nan])[-1]
    metrics = RunMetrics(
        final_state=sup.final_state,
        impact_threshold_nm_s=params.control.impact_threshold_nm_s,
        impact_threshold_calibrated_here=calibrated_here,
        impact_delay_ms=math.nan,
        false_impacts=-1,
        contact_true_mm=math.nan,
        contact_estimate_mm=est.contact_m * 1e3 if est is not None else math.nan,
        contact_error_mm=math.nan,
        frequency_hz=est.frequency_hz if est is not None else math.nan,
        contact_candidates_mm=tuple(c * 1e3 for c in est.candidates_m) if est is not None else (),
        contact_static_mm=est.static_m * 1e3 if est is not None else math.nan,
        estimate_source=sup.estimate_source,
        mode_frequency_hz=math.nan,
        max_force_n=math.nan,
        peak_force_1ms_n=math.nan,
        time_over_limit_ms=math.nan,
        reaction=trip.reaction if trip is not None else "none",
        trip_time_s=trip.time_s if trip is not None else math.nan,
        trip_value=trip.value if trip is not None else math.nan,
        trip_limit=trip.limit if trip is not None else math.nan,
        estimation_window_s=(sup.force_start_s - t_det)
        if sup.force_start_s is not None and t_det is not None
        else math.nan,
        contact_uncertainty_mm=est.uncertainty_m * 1e3 if est is not None else math.nan,
        rod_identified=params.beam.identified,
        ended_out_of_contact=bool(abs(last_torque) < settings.release_torque_nm),
        ended_at_rest=sup.ctx.rest_samples >= REST_SAMPLES,
        **channel_metrics(sup),
        **drift_metrics(sup),
    )
    completed = sup.final_state in PUSHED_STATES
    if not (with_measured and completed) or est is None or sup.force_start_s is None:
        return metrics
    log = until_force_end(sup.log.arrays(), sup.ctx.force_end_s)
    torque = log["torque_measured_nm"] * settings.direction
    t = log["time_s"]
    last = t > t[-1] - FINAL_WINDOW_S
    force = torque / est.contact_m
    if math.isfinite(est.frequency_hz) and est.frequency_hz > 0:
        t_m, tq_m = period_mean(t, torque, 1.0 / est.frequency_hz)
    else:  # a static estimate: no ring to average over
        t_m, tq_m = t, torque
    ts, settled = settling_time(t_m, tq_m, sup.force_start_s)
    measured = MeasuredMetrics(
        force_mean_n=float(np.mean(force[last])),
        force_std_n=float(np.std(force[last])),
        settling_time_s=ts,
        settled=settled,
    )
    return dataclasses.replace(metrics, measured=measured)


def score_run(
    params: SystemParams,
    scenario: Scenario,
    settings: ExperimentSettings,
    sup: Supervisor,
    truth: GroundTruth,
    series: dict[str, FloatArray],
    *,
    calibrated_here: bool,
) -> tuple[RunMetrics, tuple[FloatArray, FloatArray]]:
    """The metrics of a finished run, and the period mean of the true force they use.

    Parameters
    ----------
    params : SystemParams
        The robot and twin, with the threshold used.
    scenario : Scenario
        The world.
    settings : ExperimentSettings
        The procedure.
    sup : Supervisor
        The controller after the run.
    truth : GroundTruth
        The twin's record.
    series : dict of str to ndarray
        The run's time series (``time_s``, ``true_contact_force_n``, ...).
    calibrated_here : bool
        Whether the threshold was calibrated for this run.
    """
    k = axis_index(scenario.axis)
    L = params.beam.length_m
    t_true = truth.first_contact_s[k]
    t_det = sup.impact_time_s
    delay = (t_det - t_true) * 1e3 if (t_det is not None and t_true is not None) else math.nan
    false_impacts = int(t_det is not None and (t_true is None or t_det < t_true))
    contact_true = (
        float(np.nanmedian(truth.contact_point_m[:, k]))
        if truth.in_contact[:, k].any()
        else scenario.contact_nd * L
    )
    est = scored_estimate(sup)
    contact_est = est.contact_m if est is not None else math.nan
    series = until_force_end(series, sup.ctx.force_end_s)  # stage 3's record (a release after)
    t = series["time_s"]
    force = series["true_contact_force_n"]
    # The rod's first frequency pinned at the true contact, motor held (the twin's truth).
    w1 = float(twin_frequencies_nd(params, min(contact_true / L, 1.0), modes=1)[0])
    mode_hz = float(params.beam.scales.from_nd(w1, "frequency")) / (2 * math.pi)
    period = 1.0 / mode_hz
    t_avg, f_avg = period_mean(t, force, period)
    ts = params.control.sample_time_s
    force_1ms = series["true_contact_force_1ms_n"]
    over = force_1ms > settings.force_limit_n
    angles = truth.motor_angle_rad[-REST_SAMPLES:]
    count_rad = 2 * math.pi / params.twin.counts_per_rev
    base = dataclasses.replace(
        controller_metrics(
            params,
            settings,
            sup,
            calibrated_here=calibrated_here,
            estimate=est,
            with_measured=False,
        ),
        impact_delay_ms=delay,
        false_impacts=false_impacts,
        contact_true_mm=contact_true * 1e3,
        contact_error_mm=(contact_est - contact_true) * 1e3,
        mode_frequency_hz=mode_hz,
        max_force_n=float(np.max(force)) if force.size else math.nan,
        peak_force_1ms_n=float(np.max(force_1ms)) if force_1ms.size else math.nan,
        time_over_limit_ms=longest_run(over) * ts * 1e3,
        ended_out_of_contact=not bool(truth.in_contact[-1].any()),
        ended_at_rest=bool(np.all(np.ptp(angles, axis=0) <= REST_COUNTS * count_rad)),
    )
    if sup.force_start_s is None:
        return base, (t_avg, f_avg)
    tracking = tracking_errors(settings, series, sup.force_start_s, contact_est)
    base = dataclasses.replace(
        base, tracking_error_pct=tracking[0], tracking_error_max_pct=tracking[1]
    )
    if sup.final_state not in PUSHED_STATES:
        return base, (t_avg, f_avg)
    last = t > t[-1] - FINAL_WINDOW_S
    f_mean = float(np.mean(force[last]))
    ts, settled = settling_time(t_avg, f_avg, sup.force_start_s)
    ts_i, settled_i = settling_time(t, force, sup.force_start_s)
    ripple = force[last] - np.interp(t[last], t_avg, f_avg)
    lost = 1.0 - series["true_in_contact"][last]
    meas_torque = series["torque_measured_nm"] * settings.direction
    meas_force = meas_torque / contact_est
    t_m, tq_m = period_mean(t, meas_torque, period)
    ts_m, settled_m = settling_time(t_m, tq_m, sup.force_start_s)
    measured = MeasuredMetrics(
        force_mean_n=float(np.mean(meas_force[last])),
        force_std_n=float(np.std(meas_force[last])),
        force_error_pct=100.0 * (1.0 - contact_est / contact_true),
        settling_time_s=ts_m,
        settled=settled_m,
    )
    metrics = dataclasses.replace(
        base,
        force_mean_n=f_mean,
        force_error_pct=100.0 * (1.0 - f_mean / settings.force_n),
        settling_time_s=ts,
        settled=settled,
        settling_time_instant_s=ts_i,
        settled_instant=settled_i,
        ripple_n=float(np.std(ripple)),
        contact_lost_pct=100.0 * float(np.mean(lost)),
        measured=measured,
    )
    return metrics, (t_avg, f_avg)


def tracking_errors(
    settings: ExperimentSettings,
    series: dict[str, FloatArray],
    start_s: float,
    lever_m: float,
) -> tuple[float, float]:
    """How far the true force strayed from a ramp's or a sine's reference, relative to
    ``F*`` (%): ``(rms, largest)``; NaN for a step.

    The reference force is the torque reference over the estimated lever arm (what the
    controller meant); the ramp is scored from the start of stage 3, the sine once its
    amplitude has grown (one period after it began).

    Parameters
    ----------
    settings : ExperimentSettings
        The profile.
    series : dict of str to ndarray
        The run's ``time_s``, ``true_contact_force_1ms_n`` and ``torque_reference_nm``.
    start_s : float
        When stage 3 began (s).
    lever_m : float
        The estimated contact point (m).
    """
    st = settings
    if st.force_profile == "step":
        return math.nan, math.nan
    t = series["time_s"]
    begin = start_s if st.force_profile == "ramp" else (
        start_s + st.profile_time_s + 1.0 / st.profile_frequency_hz
    )  # fmt: skip
    window = (t > begin) & (t < start_s + st.force_s)  # (the first sample is stage 2's)
    ref = np.abs(series["torque_reference_nm"][window]) / lever_m
    err = (series["true_contact_force_1ms_n"][window] - ref) / st.force_n * 100.0
    if err.size == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
