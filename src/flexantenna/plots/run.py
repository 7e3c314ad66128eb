"""Figures of one experiment, equivalent to the paper's Figs. 8, 10, 12 and 14."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..control.settings import STAGES, StageName, axis_index
from ..experiments.results import RunResult

__all__ = ["RUN_FIGURES", "plot_run", "plot_run_figures"]

RUN_FIGURES = (
    "fig8_complete.png",
    "fig10_stage1_free_motion.png",
    "fig12_stage2_post_impact.png",
    "fig14_stage3_force_control.png",
    "probe_static_press.png",
)
"""Every figure :func:`plot_run_figures` may draw (a stage the run never reached has none)."""

_STAGE_COLORS = {
    "tare": "0.92",
    "sweep": "#dbe9f6",
    "hold": "#fde7c8",
    "probe": "#eadcf4",
    "force": "#dff2da",
    "retract": "#f6d5d5",
}


def plot_run(
    result: RunResult, *, window_s: tuple[float, float] | None = None, title: str = ""
) -> Figure:
    """Motor reference and angle, torque, and force against time, stages shaded.

    Parameters
    ----------
    result : RunResult
        The experiment.
    window_s : tuple of float, optional
        The time window to show (s); all of it if not given.
    title : str
        The figure's title (a default names the scenario).
    """
    s = result.series
    t = s["time_s"]
    sel = (
        np.ones(t.size, dtype=bool) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
    )
    fig, axes = plt.subplots(3, 1, figsize=(9.0, 8.0), sharex=True, layout="constrained")
    ts = t[sel]
    stage = s["stage"][sel]
    labels = {
        "tare": "tare",
        "sweep": "1: sweep",
        "hold": "2: hold",
        "probe": "probe",
        "force": "3: force",
        "retract": "retract",
    }
    for j, ax in enumerate(axes):
        start = 0
        for i in range(1, ts.size + 1):
            if i == ts.size or stage[i] != stage[start]:
                name = STAGES[int(stage[start])]
                if name in _STAGE_COLORS:
                    ax.axvspan(ts[start], ts[i - 1], color=_STAGE_COLORS[name], zorder=0, lw=0)
                    if j == 0 and ts[i - 1] - ts[start] > 0.08 * (ts[-1] - ts[0]):
                        ax.text(
                            0.5 * (ts[start] + ts[i - 1]),
                            1.01,
                            labels[name],
                            ha="center",
                            va="bottom",
                            fontsize=8,
                            transform=ax.get_xaxis_transform(),
                        )
                start = i
    axes[0].plot(
        ts, np.degrees(s["reference_rad"][sel]), "k--", lw=1.2, label=r"reference $\theta_m^*$"
    )
    axes[0].plot(ts, np.degrees(s["angle_rad"][sel]), "C0-", lw=1.2, label=r"encoder $\theta_m$")
    axes[0].set_ylabel("motor angle (deg)")
    axes[1].plot(
        ts, s["torque_measured_nm"][sel], "C0-", lw=0.8, label="measured (F/T, gravity corrected)"
    )
    axes[1].plot(
        ts,
        s["torque_predicted_nm"][sel],
        "C3-",
        lw=1.2,
        label="predicted by the detector's free model",
    )
    ref_t = s["torque_reference_nm"][sel]
    axes[1].plot(ts, ref_t, "k--", lw=1.0, label=r"reference $\Gamma^* = F^* l_c$")
    in_force = ref_t != 0
    if in_force.any():  # the 5 % band around the reference, next to the sensor noise
        axes[1].fill_between(
            ts,
            0.95 * ref_t,
            1.05 * ref_t,
            where=in_force,
            color="0.6",
            alpha=0.4,
            lw=0,
            label=r"5 % band of $\Gamma^*$",
        )
    axes[1].set_ylabel("torque (N m)")
    est = result.metrics.contact_estimate_mm
    lc = est / 1e3 if math.isfinite(est) and est > 0 else None
    if lc is not None:
        axes[2].plot(
            ts,
            s["torque_measured_nm"][sel] / lc,
            "C0-",
            lw=0.6,
            alpha=0.8,
            label=r"measured torque / estimated $l_c$",
        )
    axes[2].plot(
        ts, s["true_contact_force_n"][sel], "C2-", lw=1.0, label="true contact force (twin)"
    )
    mode_hz = result.metrics.mode_frequency_hz
    t_avg, f_avg = result.force_period_mean
    if t_avg.size:
        # What settling_time_s is scored on: the force with the pinned mode's ring removed.
        keep = (t_avg >= ts[0]) & (t_avg <= ts[-1]) if ts.size else t_avg < 0
        axes[2].plot(
            t_avg[keep],
            f_avg[keep],
            "k-",
            lw=1.4,
            label=f"true force, mean over one period ({mode_hz:.1f} Hz)",
        )
    target = result.settings.force_n
    axes[2].axhline(target, color="k", ls="--", lw=1.0, label=rf"$F^*$ = {target:g} N")
    axes[2].axhspan(0.95 * target, 1.05 * target, color="0.8", alpha=0.5, lw=0, label="5 % band")
    # Scale to the bulk of the force: impact spikes (true height in summary.json,
    # max_force_n) would flatten the target and its 5 % band.
    bulk = float(np.percentile(s["true_contact_force_n"][sel], 99.5)) if sel.any() else target
    top = max(3.0 * target, 1.2 * bulk)
    axes[2].set_ylim(-0.1 * top, top)
    axes[2].set_ylabel("force (N), spikes clipped")
    axes[2].set_xlabel("time (s)")
    true_t = result.truth.first_contact_s[axis_index(result.scenario.axis)]
    for ax in axes:
        if true_t is not None and (window_s is None or window_s[0] <= true_t <= window_s[1]):
            ax.axvline(true_t, color="C2", lw=1.0, ls=":", label="true contact instant")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(
        title or f"{result.scenario.axis}, lc = {result.scenario.contact_nd:g}, F* = {target:g} N"
    )
    return fig


def plot_run_figures(result: RunResult) -> dict[str, Figure]:
    """Fig. 8 (all stages), Fig. 10 (stage 1), Fig. 12 (stage 2), Fig. 14 (stage 3).

    Parameters
    ----------
    result : RunResult
        The experiment.
    """
    s = result.series
    t, stage = s["time_s"], s["stage"]

    def span(name: StageName, pad: float) -> tuple[float, float] | None:
        idx = np.flatnonzero(stage == STAGES.index(name))
        return (float(t[idx[0]]) - pad, float(t[idx[-1]]) + pad) if idx.size else None

    figs = {"fig8_complete.png": plot_run(result, title="Complete experiment (Fig. 8)")}
    views: tuple[tuple[str, StageName, str], ...] = (
        ("fig10_stage1_free_motion.png", "sweep", "Stage 1: free motion and impact (Fig. 10)"),
        ("fig12_stage2_post_impact.png", "hold", "Stage 2: post-impact hold (Fig. 12)"),
        ("fig14_stage3_force_control.png", "force", "Stage 3: force control (Fig. 14)"),
        ("probe_static_press.png", "probe", "The static probe: a second load on the contact"),
    )
    for name, stage_name, label in views:
        window = span(stage_name, 0.02)
        if window is not None:
            figs[name] = plot_run(result, window_s=window, title=label)
    return figs
