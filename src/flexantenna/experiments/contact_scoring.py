"""What a run says of the contact: the supervisor's estimate with its uncertainty, and the
contact channels' fields of the metrics (the static probe's, where it ran)."""

from __future__ import annotations

import math
from typing import Any

from ..control.estimator import ContactEstimate, with_uncertainty
from ..control.supervisor import Supervisor

__all__ = ["channel_metrics", "scored_estimate"]


def scored_estimate(sup: Supervisor) -> ContactEstimate | None:
    """The supervisor's contact estimate with its uncertainty, computed from the hold
    window after the run (the real-time tick leaves it out).

    Parameters
    ----------
    sup : Supervisor
        The controller after the run.
    """
    est = sup.estimate
    if est is None or sup.hold_window is None or math.isfinite(est.uncertainty_m):
        return est  # none to compute, or the static probe's fusion gave it
    torque = sup.hold_window[0]
    return with_uncertainty(sup.config.tables, est, torque, sup.ts, table=sup.settings.estimator)


def channel_metrics(sup: Supervisor) -> dict[str, Any]:
    """The contact channels' fields of :class:`RunMetrics` (the static probe's, where it
    ran; the frequency's alone otherwise).

    Parameters
    ----------
    sup : Supervisor
        The controller after the run.
    """
    est, ch, t_det = sup.estimate, sup.channels, sup.impact_time_s
    hold_ready = (
        sup.force_start_s - t_det
        if ch is None and sup.force_start_s is not None and t_det is not None
        else math.nan
    )
    if ch is None:
        frequency = (
            est.contact_m if est is not None and sup.estimate_source == "frequency" else math.nan
        )
        return {"contact_frequency_mm": frequency * 1e3, "estimate_ready_s": hold_ready}
    st, fu = ch.static, ch.fusion
    return {
        "contact_frequency_mm": ch.frequency_contact_m * 1e3,
        "contact_lever_mm": st.lever_m * 1e3,
        "contact_lever_uncertainty_mm": st.lever_std_m * 1e3,
        "contact_compliance_mm": st.contact_compliance_m * 1e3,
        "contact_compliance_uncertainty_mm": st.contact_compliance_std_m * 1e3,
        "probe_compliance_rad_per_nm": st.compliance_rad_per_nm,
        "probe_compliance_uncertainty_rad_per_nm": st.compliance_std_rad_per_nm,
        "fused_channels": ";".join(fu.channels),
        "channels_agree": fu.agree,
        "object_rigid": st.object_rigid,
        "object_stiffness_n_per_m": math.nan if st.object_rigid else st.object_stiffness_n_per_m,
        "object_stiffness_min_n_per_m": st.object_stiffness_min_n_per_m,
        "estimate_ready_s": ch.ready_s - t_det if t_det is not None else math.nan,
    }
