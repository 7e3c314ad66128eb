"""One complete three-stage experiment on the twin (``flexantenna run``).

The run is scored on the twin's ground truth (the true contact force and instant), not on
the noisy measurement; the same metrics computed the paper's way, from the measured
signals, are reported alongside (``measured``).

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
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from ..control.calibrate import Calibration, calibrate_threshold
from ..control.supervisor import ExperimentSettings, Supervisor, run_on_backend
from ..jsonutil import jsonable
from ..params import SystemParams
from ..twin import DigitalTwin, GroundTruth, place_cylinder, twin_frequencies_nd

__all__ = [
    "RunResult",
    "Scenario",
    "calibrated_params",
    "period_mean",
    "run_scenario",
    "settling_time",
    "write_run",
]

FloatArray = NDArray[np.float64]
SETTLING_BAND = 0.05
FINAL_WINDOW_S = 0.5


@dataclass(frozen=True)
class Scenario:
    """An experiment on the twin.

    Parameters
    ----------
    axis : {"azimuth", "elevation"}
        The axis that sweeps.
    contact_nd : float
        Where the object stands, as the contact point it makes with the undeformed rod.
    force_n : float
        Force target (N).
    theta_e_rad : float
        Rod angle at which it touches (rad), relative to the start.
    seed : int
        Seed of the twin's sensor noise.
    """

    axis: Literal["azimuth", "elevation"] = "azimuth"
    contact_nd: float = 0.9
    force_n: float = 0.15
    theta_e_rad: float = 0.08
    seed: int = 0

    def __post_init__(self) -> None:
        if self.axis not in ("azimuth", "elevation"):
            raise ValueError(f"Scenario: axis={self.axis!r} must be 'azimuth' or 'elevation'")
        if not 0.05 <= self.contact_nd <= 1.0:
            raise ValueError(f"Scenario: contact_nd={self.contact_nd!r} must lie in [0.05, 1]")
        if not (math.isfinite(self.force_n) and 0 < self.force_n <= 1.0):
            raise ValueError(f"Scenario: force_n={self.force_n!r} must lie in (0, 1] N")


@dataclass(frozen=True)
class RunResult:
    """A finished experiment.

    Attributes
    ----------
    scenario : Scenario
        What was run.
    params : SystemParams
        With the impact threshold actually used.
    series : dict of str to ndarray
        Time series, one row per sample (controller log and ground truth).
    truth : GroundTruth
        The twin's record.
    summary : dict
        The metrics (``summary.json``).
    """

    scenario: Scenario
    params: SystemParams
    series: dict[str, FloatArray]
    truth: GroundTruth
    summary: dict[str, Any]


def settling_time(time_s: FloatArray, value: FloatArray, start_s: float) -> tuple[float, bool]:
    """Time from ``start_s`` until ``value`` stays within 5 % of its final value.

    The final value is the mean over the last 0.5 s.  Returns ``(time, settled)``; when it
    never settles, the time to the end and False.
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


def calibrated_params(
    params: SystemParams, settings: ExperimentSettings
) -> tuple[SystemParams, Calibration]:
    """Calibrate the impact threshold on free twins (seeds 1000, 1001, ...)."""
    cal = calibrate_threshold(params, lambda i: DigitalTwin(params, seed=1000 + i), settings)
    control = dataclasses.replace(
        params.control, impact_threshold_nm_s=cal.threshold_nm_s, impact_threshold_calibrated=True
    )
    return dataclasses.replace(params, control=control), cal


def run_scenario(
    params: SystemParams,
    scenario: Scenario,
    *,
    settings: ExperimentSettings | None = None,
    progress: bool = False,
) -> RunResult:
    """Run ``scenario`` on the twin and score it on the ground truth."""
    settings = settings or ExperimentSettings(axis=scenario.axis, force_n=scenario.force_n)
    calibration: Calibration | None = None
    if not params.control.impact_threshold_calibrated:
        params, calibration = calibrated_params(params, settings)
    obj = place_cylinder(
        params, scenario.axis, scenario.contact_nd, theta_e_rad=scenario.theta_e_rad
    )
    twin = DigitalTwin(params, [obj], seed=scenario.seed)
    supervisor = Supervisor(params, settings)
    max_time = (
        settings.tare_s
        + settings.sweep_timeout_s
        + params.control.window_s
        + settings.force_s
        + 1.0
    )
    with tqdm(
        total=None, desc="experiment", unit="sample", disable=not progress, mininterval=0.2
    ) as bar:
        run_on_backend(twin, supervisor, max_time_s=max_time, on_tick=lambda _: bar.update())
    truth = twin.ground_truth()
    log = supervisor.log.arrays()
    n = min(truth.time_s.size, log["time_s"].size)
    k = 0 if scenario.axis == "azimuth" else 1
    series = {name: values[:n] for name, values in log.items()}
    series.update(
        true_in_contact=truth.in_contact[:n, k].astype(float),
        true_contact_force_n=truth.contact_force_n[:n, k],
        true_coupling_torque_nm=truth.coupling_torque_nm[:n, k],
        true_motor_angle_rad=truth.motor_angle_rad[:n, k],
        true_tip_deflection_m=truth.tip_deflection_m[:n, k],
    )
    summary = _summary(params, scenario, settings, supervisor, truth, series, calibration)
    return RunResult(scenario, params, series, truth, summary)


def _summary(
    params: SystemParams,
    scenario: Scenario,
    settings: ExperimentSettings,
    sup: Supervisor,
    truth: GroundTruth,
    series: dict[str, FloatArray],
    calibration: Calibration | None,
) -> dict[str, Any]:
    k = 0 if scenario.axis == "azimuth" else 1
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
    est = sup.estimate
    contact_est = est.contact_m if est is not None else math.nan
    t = series["time_s"]
    force = series["true_contact_force_n"]
    # The rod's first frequency pinned at the true contact, motor held (the twin's truth).
    w1 = float(twin_frequencies_nd(params, min(contact_true / L, 1.0), modes=1)[0])
    mode_hz = float(params.beam.scales.from_nd(w1, "frequency")) / (2 * math.pi)
    out: dict[str, Any] = {
        "scored_on": "twin ground truth (true contact instant, point and force); settling "
        "of the true force averaged over one period of the pinned mode (mode_frequency_hz), "
        "with the ripple about that mean and the instantaneous settling reported next to "
        "it; 'measured' gives the same metrics from the noisy sensor, as the paper "
        "computed them",
        "axis": scenario.axis,
        "seed": scenario.seed,
        "impact_threshold_nm_s": params.control.impact_threshold_nm_s,
        "impact_threshold_calibrated_here": calibration is not None,
        "impact_delay_ms": delay,
        "false_impacts": false_impacts,
        "contact_true_mm": contact_true * 1e3,
        "contact_estimate_mm": contact_est * 1e3,
        "contact_error_mm": (contact_est - contact_true) * 1e3,
        "frequency_hz": est.frequency_hz if est is not None else math.nan,
        "contact_candidates_mm": [c * 1e3 for c in est.candidates_m] if est is not None else [],
        "contact_static_mm": est.static_m * 1e3 if est is not None else math.nan,
        "estimate_source": sup.estimate_source,
        "mode_frequency_hz": mode_hz,
        "force_target_n": scenario.force_n,
        "max_force_n": float(np.max(force)) if force.size else math.nan,
        "final_state": sup.final_state,
    }
    if sup.force_start_s is not None and sup.final_state == "completed":
        last = t > t[-1] - FINAL_WINDOW_S
        f_mean = float(np.mean(force[last]))
        period = 1.0 / mode_hz
        t_avg, f_avg = period_mean(t, force, period)
        ts, settled = settling_time(t_avg, f_avg, sup.force_start_s)
        ts_i, settled_i = settling_time(t, force, sup.force_start_s)
        ripple = force[last] - np.interp(t[last], t_avg, f_avg)
        lost = 1.0 - series["true_in_contact"][last]
        meas_torque = series["torque_measured_nm"] * settings.direction
        meas_force = meas_torque / contact_est
        t_m, tq_m = period_mean(t, meas_torque, period)
        ts_m, settled_m = settling_time(t_m, tq_m, sup.force_start_s)
        out.update(
            force_mean_n=f_mean,
            force_error_pct=100.0 * (1.0 - f_mean / scenario.force_n),
            settling_time_s=ts,
            settled=settled,
            settling_time_instant_s=ts_i,
            settled_instant=settled_i,
            ripple_n=float(np.std(ripple)),
            contact_lost_pct=100.0 * float(np.mean(lost)),
            measured={
                "force_mean_n": float(np.mean(meas_force[last])),
                "force_std_n": float(np.std(meas_force[last])),
                "force_error_pct": 100.0 * (1.0 - contact_est / contact_true),
                "settling_time_s": ts_m,
                "settled": settled_m,
            },
        )
    else:
        out.update(
            force_mean_n=math.nan,
            force_error_pct=math.nan,
            settling_time_s=math.nan,
            settled=False,
            settling_time_instant_s=math.nan,
            settled_instant=False,
            ripple_n=math.nan,
            contact_lost_pct=math.nan,
        )
    return out


def write_run(result: RunResult, out_dir: str | Path) -> list[str]:
    """Write ``timeseries.parquet``, ``summary.json`` and Figs. 8, 10, 12, 14; return names."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..plots.run import plot_run_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pq.write_table(
        pa.table({k: pa.array(v) for k, v in result.series.items()}), out / "timeseries.parquet"
    )
    (out / "summary.json").write_text(json.dumps(jsonable(result.summary), indent=2) + "\n")
    names = ["timeseries.parquet", "summary.json"]
    for name, fig in plot_run_figures(result).items():
        fig.savefig(out / name, dpi=110)
        names.append(name)
    return names
