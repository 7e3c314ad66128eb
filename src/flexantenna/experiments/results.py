"""One experiment's typed result: :class:`RunMetrics` (with :class:`MeasuredMetrics`) is
the one definition of a run's numbers (``summary.json``, a campaign's row schema and its CSV
are all made from its fields), and :class:`RunResult` the run with its series."""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, Union, get_args, get_origin, get_type_hints

import numpy as np
from numpy.typing import NDArray

from ..control.settings import EstimateSource, ExperimentSettings, FinalState
from ..errors import UserError
from ..params import SystemParams
from ..twin import GroundTruth
from .scenario import Scenario

if TYPE_CHECKING:
    import pandas
    import pyarrow

__all__ = [
    "RAW_COLUMNS",
    "SCORED_ON",
    "MeasuredMetrics",
    "RunMetrics",
    "RunResult",
    "metric_columns",
]

FloatArray = NDArray[np.float64]

SCORED_ON = (
    "twin ground truth (true contact instant, point and force); settling of the true force "
    "averaged over one period of the pinned mode (mode_frequency_hz), with the ripple about "
    "that mean and the instantaneous settling reported next to it; 'measured' gives the "
    "same metrics from the noisy sensor, as the paper computed them"
)


RAW_COLUMNS = (
    "time_s", "plant_sample", "encoder_counts_azimuth", "encoder_counts_elevation",
    "tick_start_s", "previous_compute_s", "rdt_sequence", "ft_raw_0", "ft_raw_1",
    "ft_raw_2", "ft_raw_3", "ft_raw_4", "ft_raw_5",
)  # fmt: skip
"""The raw record of a real-time run: per sample, the encoder counts and the six F/T
channels as received (a Net F/T box's counts, or a DAQ's gauge volts), with the sequence
numbers; when the tick's sample arrived
(``tick_start_s``, wall clock from the start) and how long the previous tick computed."""


@dataclass(frozen=True)
class MeasuredMetrics:
    """The force metrics computed the paper's way, from the noisy measured signals.

    Attributes
    ----------
    force_mean_n : float
        Measured torque over the estimated lever arm, mean of the last 0.5 s (N).
    force_std_n : float
        Its standard deviation (N).
    force_error_pct : float
        The paper's force error, ``100 (1 - lc_est / lc)`` (%).
    settling_time_s : float
        5 % settling of the measured torque's period mean (s).
    settled : bool
        Whether it settled.
    pinned_mode_damping_ratio : float
        A kick test's ring identified from the measured coupling torque, as on the rig
        (its ring at the base is small against the sensor's noise: a rough figure).
    """

    force_mean_n: float = math.nan
    force_std_n: float = math.nan
    force_error_pct: float = math.nan
    settling_time_s: float = math.nan
    settled: bool = False
    pinned_mode_damping_ratio: float = math.nan


@dataclass(frozen=True)
class RunMetrics:
    """The numbers of one run, scored on the twin's ground truth (see :data:`SCORED_ON`).

    NaN marks a metric that does not apply (no impact, the run ended before stage 3).

    Attributes
    ----------
    final_state : FinalState
        ``completed``, or why the run stopped.
    impact_threshold_nm_s : float
        The impact detector's threshold (N m / s).
    impact_threshold_calibrated_here : bool
        Whether it was calibrated for this run.
    impact_delay_ms : float
        Detection minus true first contact (ms).
    false_impacts : int
        1 if the detector fired before any contact.
    contact_true_mm, contact_estimate_mm, contact_error_mm : float
        The true contact point (median while in contact), the estimate, their difference (mm).
    frequency_hz : float
        The first frequency the estimator measured (Hz).
    contact_candidates_mm : tuple of float
        The table's candidates for that frequency (mm).
    contact_static_mm : float
        The static estimate, torque over force (mm).
    estimate_source : EstimateSource
        Which estimate stage 3 used.
    mode_frequency_hz : float
        The twin rod's first pinned frequency at the true contact, motor held (Hz).
    max_force_n : float
        Largest true contact force (N).
    force_mean_n : float
        True force, mean of the last 0.5 s (N).
    force_error_pct : float
        ``100 (1 - force_mean / F*)`` (%).
    settling_time_s : float
        5 % settling of the true force's period mean, from the start of stage 3 (s).
    settled : bool
        Whether it settled.
    settling_time_instant_s : float
        The same on the instantaneous true force (s).
    settled_instant : bool
        Whether that settled.
    ripple_n : float
        Standard deviation of the true force about its period mean, last 0.5 s (N).
    contact_lost_pct : float
        Share of the last 0.5 s out of contact (%).
    peak_force_1ms_n : float
        The largest true contact force averaged over one sample (1 ms) (N): the raw peak of
        a rigid impact (``max_force_n``) is not physical at any sampling.
    time_over_limit_ms : float
        The longest stretch of that 1 ms force above the force limit, impact included (ms).
    reaction : str
        The stop the run ended in: ``none`` (it completed or timed out), ``retract``,
        ``retract_then_off`` or ``power_off``.
    trip_time_s, trip_value, trip_limit : float
        When the limit tripped (s), what was read and the limit (its units; NaN: no trip).
    ended_out_of_contact, ended_at_rest : bool
        The twin's truth at the end: the rod touching nothing, both motors still (within two
        encoder counts over the last 20 samples).
    estimation_window_s : float
        From the impact to the contact estimate stage 3 uses (s).
    contact_uncertainty_mm : float
        The estimator's own uncertainty on the contact point (mm): the half-width of the
        contact points the window cannot tell from its estimate (one standard deviation
        of the measured frequency, both branches where the static ratio cannot choose).
    rod_identified : bool
        Whether the controller's ``[beam]`` came from ``flexantenna identify``.
    tracking_error_pct, tracking_error_max_pct : float
        With a ramp or a sine for reference (``force_profile``): the rms and the largest
        deviation of the true force from it, relative to ``F*`` (%), over what stage 3 ran
        (a run that did not complete included); NaN for a step.
    pinned_mode_damping_ratio : float
        A kick test's result: the damping ratio of the ring after the kick, identified
        from the true contact force (1 ms averages; a damped-mode fit); NaN without a
        kick.  ``measured`` has the same from the measured torque.
    rod_damping_ratio : float
        The twin rod's own damping of that mode in contact, the motor held (its truth).
    damping_bound_ideal, damping_bound_actuator : float
        What feedback of the coupling torque can add to it: through a perfect position
        source (the collocated bound) and through this drive within its noise budget, on
        the controller's model at the estimated contact (``docs/force-control.md``).
    contact_frequency_mm : float
        The ring's frequency channel: its candidate nearest the estimate stage 3 used (mm;
        NaN where it gave none).
    contact_lever_mm, contact_lever_uncertainty_mm : float
        The static probe's lever arm ``d tau / d F`` and its standard deviation (mm; NaN
        without the probe).
    contact_compliance_mm, contact_compliance_uncertainty_mm : float
        The contact point the probe's rotational compliance gives on a rigid object, and
        its standard deviation (mm).
    probe_compliance_rad_per_nm, probe_compliance_uncertainty_rad_per_nm : float
        That compliance itself, ``d theta / d tau`` between the probe's two loads, and its
        standard deviation (rad / N m): with the lever arm, what ``identify --press-runs``
        reads of a press on a rigid object.
    fused_channels : str
        The channels the estimate fused, ``;``-separated (``frequency;lever;compliance``;
        empty without the probe).
    channels_agree : bool
        Every fused channel within three of its deviations of the estimate (False without
        the probe); a contact that slid or an object that moved makes them disagree.
    object_rigid : bool
        The object's compliance is below what the probe resolves.
    object_stiffness_n_per_m : float
        The object's stiffness where its compliance is resolved (N/m; NaN if rigid or
        without the probe).
    object_stiffness_min_n_per_m : float
        A lower bound on it (N/m).
    estimate_ready_s : float
        From the impact to the contact estimate stage 3 uses (s): the hold's window, and
        the probe's press where there is one.
    impact_delay_bound_ms : float
        The earliest median delay at which a detector held to ``false_alarm_rate_per_s``
        can see this run's impact at the base
        (:mod:`~flexantenna.experiments.detection_bound`; the twin's runs only).
    bias_drift_n, bias_drift_nm : float
        How far the F/T bias moved over the run, on the pushing axis's shear (N) and torque
        (N m): the tare with the rod free after the release, less the first (NaN: no
        release, :mod:`~flexantenna.control.release`).
    drift_force_error_pct : float
        The force stage 3 ended with, read on the shear with that drift taken out, as an
        error relative to ``F*`` (%; past ``drift_budget_pct`` and its noise the run ends
        ``sensor_drift``).
    measured : MeasuredMetrics
        The paper's way, from the measured signals.
    """

    final_state: FinalState
    impact_threshold_nm_s: float
    impact_threshold_calibrated_here: bool
    impact_delay_ms: float
    false_impacts: int
    contact_true_mm: float
    contact_estimate_mm: float
    contact_error_mm: float
    frequency_hz: float
    contact_candidates_mm: tuple[float, ...]
    contact_static_mm: float
    estimate_source: EstimateSource
    mode_frequency_hz: float
    max_force_n: float
    force_mean_n: float = math.nan
    force_error_pct: float = math.nan
    settling_time_s: float = math.nan
    settled: bool = False
    settling_time_instant_s: float = math.nan
    settled_instant: bool = False
    ripple_n: float = math.nan
    contact_lost_pct: float = math.nan
    peak_force_1ms_n: float = math.nan
    time_over_limit_ms: float = 0.0
    reaction: Literal["none", "retract", "retract_then_off", "power_off"] = "none"
    trip_time_s: float = math.nan
    trip_value: float = math.nan
    trip_limit: float = math.nan
    ended_out_of_contact: bool = False
    ended_at_rest: bool = False
    estimation_window_s: float = math.nan
    contact_uncertainty_mm: float = math.nan
    rod_identified: bool = False
    tracking_error_pct: float = math.nan
    tracking_error_max_pct: float = math.nan
    pinned_mode_damping_ratio: float = math.nan
    rod_damping_ratio: float = math.nan
    damping_bound_ideal: float = math.nan
    damping_bound_actuator: float = math.nan
    contact_frequency_mm: float = math.nan
    contact_lever_mm: float = math.nan
    contact_lever_uncertainty_mm: float = math.nan
    contact_compliance_mm: float = math.nan
    contact_compliance_uncertainty_mm: float = math.nan
    probe_compliance_rad_per_nm: float = math.nan
    probe_compliance_uncertainty_rad_per_nm: float = math.nan
    fused_channels: str = ""
    channels_agree: bool = False
    object_rigid: bool = False
    object_stiffness_n_per_m: float = math.nan
    object_stiffness_min_n_per_m: float = math.nan
    estimate_ready_s: float = math.nan
    impact_delay_bound_ms: float = math.nan
    bias_drift_n: float = math.nan
    bias_drift_nm: float = math.nan
    drift_force_error_pct: float = math.nan
    measured: MeasuredMetrics = dataclasses.field(default_factory=MeasuredMetrics)

    def to_json(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (``measured`` nested; NaN stays NaN)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["contact_candidates_mm"] = list(self.contact_candidates_mm)
        out["measured"] = dataclasses.asdict(self.measured)
        return out

    def to_row(self) -> dict[str, Any]:
        """The fields flat, ``measured`` as ``measured_*``: one row of a results table."""
        row = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "measured"
        }
        row["contact_candidates_mm"] = list(self.contact_candidates_mm)
        for f in dataclasses.fields(self.measured):
            row[f"measured_{f.name}"] = getattr(self.measured, f.name)
        return row


def _arrow_kind(hint: Any) -> str:
    """``float``, ``int``, ``bool``, ``str`` or ``list[float]`` for a field's type hint."""
    if hint in (float, int, bool, str):
        return str(hint.__name__)
    origin = get_origin(hint)
    if origin is typing.Literal:
        return "str"
    if origin is tuple:
        return "list[float]"
    if origin in (Union, types.UnionType):  # X | None
        (inner,) = (a for a in get_args(hint) if a is not type(None))
        return _arrow_kind(inner)
    raise TypeError(f"no column type for {hint!r}")  # a bug: a new field of a new kind


def metric_columns() -> list[tuple[str, str]]:
    """``(name, kind)`` of every column :meth:`RunMetrics.to_row` gives, in its order."""
    hints = get_type_hints(RunMetrics)
    cols = [
        (f.name, _arrow_kind(hints[f.name]))
        for f in dataclasses.fields(RunMetrics)
        if f.name != "measured"
    ]
    measured = get_type_hints(MeasuredMetrics)
    cols += [
        (f"measured_{f.name}", _arrow_kind(measured[f.name]))
        for f in dataclasses.fields(MeasuredMetrics)
    ]
    return cols


@dataclass(frozen=True)
class RunResult:
    """A finished experiment.

    Attributes
    ----------
    scenario : Scenario
        The world.
    settings : ExperimentSettings
        The procedure.
    params : SystemParams
        The robot and twin, with the impact threshold actually used.
    series : dict of str to ndarray, each shape (N,)
        Time series, one row per sample (controller log and ground truth), SI units.
    truth : GroundTruth
        The twin's record.
    metrics : RunMetrics
        The numbers.
    force_period_mean : tuple of ndarray, each shape (M,)
        Times (s) and the true force averaged over one period of the pinned mode (N): what
        ``settling_time_s`` is scored on.
    loop : dict, optional
        A run on a real-time backend (``--hil``, ``--hardware``): the loop's timing and the
        sensor's losses (``loop_period_p50_us`` ...), added to the summary.
    raw : ndarray, optional
        Such a run's raw record, one row per sample (:data:`RAW_COLUMNS`).
    """

    scenario: Scenario
    settings: ExperimentSettings
    params: SystemParams
    series: dict[str, FloatArray]
    truth: GroundTruth
    metrics: RunMetrics
    force_period_mean: tuple[FloatArray, FloatArray]
    loop: dict[str, Any] | None = None
    raw: FloatArray | None = None

    @property
    def summary(self) -> dict[str, Any]:
        """``summary.json``: what was run, and the metrics."""
        return {
            "scored_on": SCORED_ON,
            "axis": self.scenario.axis,
            "seed": self.scenario.seed,
            "force_target_n": self.settings.force_n,
            "estimator": self.settings.estimator,
            "backend": "twin (in process)" if self.loop is None else self.loop["backend"],
            **self.metrics.to_json(),
            **({k: v for k, v in self.loop.items() if k != "backend"} if self.loop else {}),
        }

    def to_arrow(self) -> pyarrow.Table:
        """The time series as a pyarrow Table (one column per series)."""
        import pyarrow as pa

        return pa.table({k: pa.array(v) for k, v in self.series.items()})

    def to_pandas(self) -> pandas.DataFrame:
        """The time series as a pandas DataFrame (needs pandas installed)."""
        try:
            import pandas  # noqa: F401
        except ImportError as exc:
            raise UserError("RunResult.to_pandas needs pandas: pip install pandas") from exc
        return self.to_arrow().to_pandas()
