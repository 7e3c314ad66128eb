"""The end of an experiment that releases the object: back off (the
:class:`~.retract.Retract` as a step), then tare again with the rod free (:class:`Retare`).

The second tare measures how far the sensor's bias moved over the run: the offsets it
finds, less the first tare's, are the drift (``bias_drift_n`` on the pushing axis's shear,
``bias_drift_nm`` on its torque).  The shear stage 3 ended with, the drift taken out, is
the force the rod pushed with (:func:`corrected_force_error`).  Off ``F*`` by more than
``drift_budget_pct`` (and its own noise) the run pushed wrong and is not completed: it ends
``sensor_drift`` where the drift itself is past that budget (on the shear, or on the torque
over the lever arm: a drift made it push wrong, through the contact estimate, which divides
by a drifted shear, or the torque's own bias), ``target_not_reached`` where it is not (a
wrong contact estimate or model, which stage 3's own check, allowing for a drift it could
not measure, let through).  The rod is free and at rest either way.
Not in the paper, whose experiment ends pushing.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..backend import AXIS_CHANNELS, coupling_torques_nm, shear_forces_n
from .context import Outcome, RunContext
from .measure import Measure
from .stage_settings import RetractSettings
from .stages import Tare, tare_offset

__all__ = ["CHECK_WINDOW_S", "RELEASE_RAD", "Retare", "corrected_force_error", "release_retract"]

RELEASE_RAD = math.radians(1.0)
"""The release backs off to 1 degree behind the first contact (the stop's retract: 3):
out of contact with the rod straight."""


def release_retract(retract: RetractSettings) -> RetractSettings:
    """The stop's retract, made the release's: back to :data:`RELEASE_RAD` behind the
    first contact, its ramp's peak rate the sweep's speed (a stop's retract backs off at a
    quarter of it: it may start from any motion; the release starts at rest).

    Parameters
    ----------
    retract : RetractSettings
        The stop's retract.
    """
    back = min(retract.retract_rad, RELEASE_RAD)
    return dataclasses.replace(  # (the ramp's peak rate is 1.5 retract_rad / retract_s)
        retract, retract_rad=back, retract_s=1.5 * back / retract.sweep_speed_rad_s
    )


CHECK_WINDOW_S = 1.0
"""The end of stage 3 the corrected force is read over (s): its last second (the force
settles within 0.5 s of the stage's start; a noisy sensor's mean gains with every sample)."""


def corrected_force_error(
    ctx: RunContext, drift_n: float, retare_se_n: float, now_s: float
) -> tuple[float, float]:
    """The force stage 3 ended with, read on the shear with the bias drift taken out, as
    an error relative to the force asked for then (``1 - F / F*``, as a run's force
    error); and the error's own allowance, relative to that force too.

    The shear's drift is what a force check at the end of stage 3 cannot see (it is why
    that check allows ``force_check_n``): with the rod free again the second tare measures
    it, a fraction of a second after stage 3 ended, and the shear then tells the force the
    rod pushed with, whatever the contact estimate and the torque's own bias did.  Both are
    averaged over the last ``CHECK_WINDOW_S`` of stage 3 (the force asked for: the torque
    reference over the lever arm).  The allowance: three standard errors of that shear and
    of the second tare's mean, and twice what a random walk that drifted ``drift_n`` over
    the run (less the part of it the two tares' noise accounts for) drifts over the time
    between that window and the second tare, independent errors, added in quadrature.

    Parameters
    ----------
    ctx : RunContext
        The run (its log, its first tare's length, the force stage's end, its lever arm).
    drift_n : float
        The pushing axis's shear drift, in the sign of the run's measured force (N).
    retare_se_n : float
        The second tare's standard error of its shear mean (N).
    now_s : float
        The middle of the second tare (s).
    """
    cols = ctx.log.columns
    end, sign, lever = ctx.force_end_s, ctx.settings.direction, ctx.estimate_lever_m
    if end is None or "force_measured_n" not in cols or not lever > 0:
        return math.nan, math.nan
    t = np.asarray(cols["time_s"])
    keep = (t > end - CHECK_WINDOW_S) & (t <= end)
    f = np.asarray(cols["force_measured_n"])[keep] * sign
    asked = float(np.mean(np.asarray(cols["torque_reference_nm"])[keep])) * sign / lever
    if f.size < 2 or not asked > 0:
        return math.nan, math.nan
    corrected = float(np.mean(f)) - sign * drift_n
    se = math.hypot(float(np.std(f)) / math.sqrt(f.size), retare_se_n)
    gap_s = now_s - float(np.mean(t[keep]))  # (from the window's middle)
    run_s = max(now_s - ctx.settings.tare_s / 2, gap_s)
    # The drift the walk is scaled from, less what the two tares' own noise makes of it
    # (the first tare's mean as noisy as the second's: the same sensor, as long, at rest).
    walked = math.sqrt(max(0.0, drift_n**2 - 2.0 * retare_se_n**2))
    walk = walked * math.sqrt(gap_s / run_s) if run_s > 0 else 0.0
    return 1.0 - corrected / asked, math.hypot(3.0 * se, 2.0 * walk) / asked


class Retare(Tare):
    """Tare again with the rod free: the bias drift since the first tare, and ``done``, or
    ``sensor_drift`` / ``target_not_reached`` where the force stage 3 ended with was wrong.

    Parameters
    ----------
    tare_s : float
        How long to average (s).
    force_n : float
        The force the run pushed with (N).
    budget_pct : float
        The largest force error a drift may have caused (% of ``force_n``).
    """

    def __init__(self, tare_s: float, force_n: float, budget_pct: float) -> None:
        super().__init__(tare_s)
        self.force_n, self.budget_pct = force_n, budget_pct

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Add the raw reading; at the end, the drift and its verdict.

        Parameters
        ----------
        ctx : RunContext
            The run (its first tare's offsets; the drift is left in ``bias_drift``).
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the tare began (s).
        """
        rows = self.averaged(m, tau_s)
        if rows is None:
            return None
        offset = tare_offset(ctx, rows, m)
        drift = tuple(a - b for a, b in zip(offset, ctx.offset, strict=True))
        ctx.bias_drift = drift
        shear_ch = AXIS_CHANNELS[ctx.axis_index][0]
        se = float(np.std(rows[:, shear_ch])) / math.sqrt(rows.shape[0])
        drift_c = shear_forces_n(drift)[ctx.axis_index]  # (the measured force's sign)
        now = m.t - self.tare_s / 2
        error, allowance = corrected_force_error(ctx, drift_c, se, now)
        ctx.drift_force_error, ctx.drift_force_allowance = error, allowance
        if abs(error) > self.budget_pct / 100.0 + allowance:
            # Pushed wrong.  The drift's own size names the cause: past the budget on the
            # shear or on the torque it is the sensor's; within it, the run's (a contact
            # estimate or a model that was wrong): its force check, tightened by the drift
            # now measured, is missed.
            d_torque = coupling_torques_nm(drift)[ctx.axis_index]
            share = max(abs(drift_c), abs(d_torque) / ctx.estimate_lever_m) / self.force_n
            state = "sensor_drift" if 100.0 * share > self.budget_pct else "target_not_reached"
            return Outcome(state, 100.0 * error, self.budget_pct)
        return Outcome("done")
