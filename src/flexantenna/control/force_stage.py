"""Stage 3 as a stage: the force law (:mod:`.laws`) on the estimated contact, towards
``Gamma* = F* l_c``, with its checks (a lost contact, a drifted lever arm, the target).
The law is designed beside the loop (:mod:`.background`) while the hold goes on; stage 3's
clock (``force_start_s``) starts when it is ready."""

from __future__ import annotations

import math

from .background import BackgroundJob
from .constants import CONTACT_LOST_GRACE_S, MAX_CONTACT_FRACTION, TARGET_CHECK_S
from .context import Outcome, RunContext
from .force import RecentWindow, stage3_verdict
from .laws import FastForce, PaperForce, force_law
from .measure import Measure
from .settings import StageName
from .stage_settings import ForceSettings
from .stages import StageBase

__all__ = ["Force"]


class Force(StageBase):
    """Stage 3: push with the force law for ``force_s`` on the contact estimate the hold
    left in the context (``done``), or stop (``estimation_failed``, ``contact_lost``,
    ``estimate_inconsistent``, ``target_not_reached``).

    Parameters
    ----------
    settings : ForceSettings
        The target, the law and its checks.
    """

    kind: StageName = "force"
    guarded = True

    def __init__(self, settings: ForceSettings) -> None:
        self.settings = settings
        self._law: PaperForce | FastForce | None = None
        self._job: BackgroundJob[PaperForce | FastForce] | None = None
        self._target_nm = self._lever_m = math.nan
        self._from = self._t0 = 0.0
        self._lost = 0
        self._torque, self._force = RecentWindow(1), RecentWindow(1)

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Schedule the law on the estimate; refuse one that is not on the rod.

        Parameters
        ----------
        ctx : RunContext
            The run (its ``estimate`` and ``hold_window``).
        m : Measure
            The sample at which stage 3 begins.
        """
        st, k, L = self.settings, ctx.axis_index, ctx.robot.beam.length_m
        est, window = ctx.estimate, ctx.hold_window
        lc_m = est.contact_m if est is not None else math.nan
        on_rod = math.isfinite(lc_m) and 0 < lc_m <= L * MAX_CONTACT_FRACTION
        if est is None or window is None or not on_rod:
            return Outcome("estimation_failed", lc_m, L * MAX_CONTACT_FRACTION)
        lc_nd = min(lc_m / L, 1.0)
        theta_e = m.angles[k] if k == 1 else 0.0
        target = st.direction * st.force_n * lc_m
        config, frequency_hz, dampers, noise = (
            ctx.config,
            est.frequency_hz,
            ctx.dampers,
            ctx.torque_noise_nm,
        )

        def design() -> PaperForce | FastForce:
            return force_law(
                config, st, k, (lc_nd, theta_e), target, frequency_hz, window[0], dampers, noise
            )

        self._law = None
        self._job = BackgroundJob(design, "flexantenna-force-law")  # the hold goes on
        self._target_nm, self._lever_m = target, lc_m
        self._lost = 0
        n = max(1, round(TARGET_CHECK_S / ctx.sample_time_s))
        self._torque, self._force = RecentWindow(n), RecentWindow(n)
        return None

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """The law's command; watch the contact, the lever arm and, at the end, the target.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time in stage 3 (s); the law counts its own from when its design is ready.
        """
        st, k = self.settings, ctx.axis_index
        if self._job is not None:  # the law is being designed: hold on where the hold was
            if not self._job.due():
                return None
            self._law, self._job = self._job.result(), None
            ctx.torque_reference_nm, ctx.estimate_lever_m = self._target_nm, self._lever_m
            self._from, self._t0 = ctx.reference_rad[k], m.t
            ctx.force_start_s = m.t
            return None
        law = self._law
        if law is None:  # pragma: no cover - enter() starts its design before the first tick
            raise RuntimeError("Force: a tick before enter()")
        tau_s = m.t - self._t0
        ctx.command = law.update(m.torque_c, tau_s, ctx.inner[k].saturated)
        ctx.reference_rad[k] = self._from + ctx.command.offset_rad
        ctx.torque_reference_nm = law.reference_nm
        limit = st.contact_lost_fraction * abs(ctx.torque_reference_nm)
        if st.direction * m.torque_c < limit and tau_s > CONTACT_LOST_GRACE_S:
            self._lost += 1
            if self._lost >= st.contact_lost_samples:
                return Outcome("contact_lost", st.direction * m.torque_c, limit)
        else:
            self._lost = 0
        self._torque.append(m.torque_c)
        self._force.append(m.force_c)
        verdict = stage3_verdict(
            st, tau_s, self._torque, self._force, law.mean_reference_nm,
            ctx.estimate_lever_m, ctx.robot.beam.length_m,
            law.mean_reference_force_n(ctx.estimate_lever_m),
        )  # fmt: skip
        if verdict is not None:
            return Outcome(*verdict)
        if tau_s >= st.force_s:
            return Outcome("done")
        return None
