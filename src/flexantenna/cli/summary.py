"""What ``run`` prints of a finished experiment: read from its typed metrics, the same for a
run on the twin, over the wire and on a rig."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..experiments.results import RunMetrics

__all__ = ["late_loop_advice", "link_lost_line", "print_run"]


def print_run(m: RunMetrics, force_target_n: float, *, truth: bool) -> None:
    """Print the run's lines.

    Parameters
    ----------
    m : RunMetrics
        The run's metrics.
    force_target_n : float
        ``F*`` (N).
    truth : bool
        Scored on a ground truth (the twin's); a rig's run prints what its controller
        measured.
    """
    print(f"final state       {m.final_state}")
    if truth:
        bound = m.impact_delay_bound_ms
        seen = f"the earliest it could be seen: {bound:.2f} ms; " if math.isfinite(bound) else ""
        print(
            f"impact delay      {m.impact_delay_ms:.2f} ms  ({seen}false impacts: "
            f"{m.false_impacts})"
        )
    if math.isfinite(m.contact_estimate_mm):
        line = f"contact point     {m.contact_estimate_mm:.1f} +- {m.contact_uncertainty_mm:.1f} mm"
        if truth:
            line += f", true {m.contact_true_mm:.1f} mm (error {m.contact_error_mm:+.1f} mm)"
        print(line)
        if m.fused_channels:
            print(
                f"  channels        frequency {m.contact_frequency_mm:.1f} mm, lever arm "
                f"{m.contact_lever_mm:.1f} +- {m.contact_lever_uncertainty_mm:.1f} mm, "
                f"compliance {m.contact_compliance_mm:.1f} +- "
                f"{m.contact_compliance_uncertainty_mm:.1f} mm; fused: "
                f"{m.fused_channels.replace(';', ', ')}"
                + ("" if m.channels_agree else " (they disagree: a contact that slid?)")
            )
            k_min = m.object_stiffness_min_n_per_m
            print(
                f"  object          rigid (stiffer than {k_min:.0f} N/m)"
                if m.object_rigid
                else f"  object          {m.object_stiffness_n_per_m:.0f} N/m"
            )
    elif truth:
        print(f"contact point     not estimated (true {m.contact_true_mm:.1f} mm)")
    else:
        print("contact point     not estimated")
    force_n = m.force_mean_n if truth else m.measured.force_mean_n
    if math.isfinite(force_n):
        error = m.force_error_pct if truth else 100.0 * (1.0 - force_n / force_target_n)
        print(
            f"force             {force_n:.4f} N, target {force_target_n:g} N (error {error:+.2f} %)"
        )
        if truth:
            print(
                f"settling time     {m.settling_time_s:.3f} s (5 % band, from stage 3; "
                f"instantaneous {m.settling_time_instant_s:.3f} s)"
            )
        else:
            print(f"settling time     {m.measured.settling_time_s:.3f} s (5 % band, measured)")
    if math.isfinite(m.tracking_error_pct):
        print(
            f"tracking          {m.tracking_error_pct:.2f} % of F* rms "
            f"(largest {m.tracking_error_max_pct:.2f} %)"
        )
    if math.isfinite(m.pinned_mode_damping_ratio):
        print(
            f"ring after kick   damping {m.pinned_mode_damping_ratio:.4f} (the rod's own "
            f"{m.rod_damping_ratio:.4f}; bounds: ideal +{m.damping_bound_ideal:.4f}, "
            f"this drive +{m.damping_bound_actuator:.4f})"
        )
    if truth:
        print(
            "(scored on the twin's ground truth; summary.json also has the measured-signal metrics)"
        )
    else:
        print("(on the rig: no ground truth; the force is the measured torque over the estimate)")


def late_loop_advice(
    summary: dict[str, object], max_late_ticks: int, *, priority: int | None, lock_memory: bool
) -> str:
    """What a run that ended ``late_loop`` prints: the loop's timing and what to try.

    Parameters
    ----------
    summary : dict
        The run's summary (its ``loop_period_*_us`` and ``late_ticks``).
    max_late_ticks : int
        The late ticks the safety layer allows in a row (``max_late_ticks``).
    priority : int or None
        The real-time priority the run had (``--rt-priority``), if any.
    lock_memory : bool
        Whether its memory was locked (``--lock-memory``).
    """

    def us(key: str) -> str:
        value = summary.get(key)
        return f"{value:.0f}" if isinstance(value, int | float) and math.isfinite(value) else "?"

    lines = [
        "the control loop was late: period p50 "
        f"{us('loop_period_p50_us')} us, p99 {us('loop_period_p99_us')} us, max "
        f"{us('loop_period_max_us')} us; {summary.get('late_ticks', '?')} late ticks "
        f"(more than {max_late_ticks} in a row stop the run)",
        "to try:",
    ]
    if priority is None:
        lines.append("  --rt-priority N   run the loop at a real-time priority (1-99)")
    if not lock_memory:
        lines.append("  --lock-memory     keep its memory from being paged out")
    lines.append("  an idle machine   close what else runs (builds, browsers, other runs)")
    return "\n".join(lines)


def link_lost_line(summary: dict[str, Any]) -> str:
    """The one line a run that ended ``link_lost`` prints: which link, what was seen.

    Parameters
    ----------
    summary : dict
        The run's summary (its ``link_lost`` entry).
    """
    lost = summary.get("link_lost") or {}
    return (
        f"flexantenna: the {lost.get('link', '?')} link was lost: {lost.get('seen', '?')}; "
        "the motors were commanded to zero and the run's files written"
    )
