"""The retract: the controlled stop (ISO 10218 category 2, and the motion of category 1),
and a step of a procedure that backs off the object.

Its reference starts bumpless from where the motor is, brakes its motion smoothly, backs
away to ``retract_rad`` behind the first contact (or behind the sweep's start where no
contact was seen), and ends only with the motors at rest and
the rod released (backing off again if it is not).  As a stop it follows the trip's
reaction: a force-limit reflex first (full reverse voltage until the load is off), or, for
a category-0 stop, no motion at all (the drives are off) until the motors rest."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .constants import COAST_MAX_S, REFLEX_CLEAR_SAMPLES, REFLEX_MAX_S, REFLEX_RELEASE
from .context import Outcome, RunContext
from .force import ForceCommand
from .measure import Measure
from .settings import StageName
from .stage_settings import RetractSettings

__all__ = [
    "BRAKE_ACCEL_RAD_S2",
    "BRAKE_RATE_FACTOR",
    "MAX_RETRACT_RAMPS",
    "REST_SAMPLES",
    "RETRACT_SETTLE_S",
    "Retract",
    "RetractPlan",
    "smoothstep",
]

REST_SAMPLES = 20
"""The retract ends only after both motors have stayed within one encoder count for 20
samples (at rest: slower than 1 count in 20 ms, 0.8 mrad/s) with the torque below
``release_torque_nm`` (out of contact)."""

RETRACT_SETTLE_S = 0.5
"""After its ramp, a retract waits up to 0.5 s for rest and release, then backs off one
more ``retract_rad`` (at most ``MAX_RETRACT_RAMPS`` ramps in all)."""

MAX_RETRACT_RAMPS = 3
"""A retract backs off at most three times ``retract_rad`` before it gives up."""

BRAKE_ACCEL_RAD_S2 = 20.0
"""A retract's reference decelerates from its rate at most this fast (rad/s^2): a third of
what the motor can at saturation (0.36 N m on 6.2e-3 kg m^2), so the loop tracks it."""

BRAKE_RATE_FACTOR = 1.5
"""The motor speed a retract brakes from is clipped to 1.5 x the sweep speed (the fastest
the supervisor moves the motor on purpose; one encoder difference is noisy)."""


def smoothstep(x: float) -> float:
    """``3 x^2 - 2 x^3``: from 0 to 1 on ``[0, 1]`` with zero slope at both ends.

    Parameters
    ----------
    x : float
        The fraction of the way, in [0, 1].
    """
    return 3 * x * x - 2 * x**3


@dataclass
class RetractPlan:
    """One retract's reference, from its start.

    Attributes
    ----------
    settings : RetractSettings
        ``retract_rad``, ``retract_s``, ``direction``, ``sweep_speed_rad_s``.
    start_rad : float
        The motor angle it starts from (rad).
    rate_rad_s : float
        The motor's speed then (rad/s), clipped to ``BRAKE_RATE_FACTOR`` x the sweep speed.
    back_rad : float
        How far it backs away (rad).
    ramps : int
        How many ramps it has begun (at most ``MAX_RETRACT_RAMPS``).
    """

    settings: RetractSettings
    start_rad: float
    rate_rad_s: float
    back_rad: float
    ramps: int = 1

    @classmethod
    def begin(
        cls,
        settings: RetractSettings,
        angle_rad: float,
        speed_rad_s: float,
        contact_angle_rad: float | None,
    ) -> RetractPlan:
        """Plan a retract from ``angle_rad`` moving at ``speed_rad_s``.

        Parameters
        ----------
        settings : RetractSettings
            The procedure.
        angle_rad : float
            The sweeping motor's angle (rad).
        speed_rad_s : float
            Its speed (rad/s, signed).
        contact_angle_rad : float or None
            Where the rod first touched (rad); it backs away to ``retract_rad`` behind it,
            so that it ends out of contact however far it had pushed past it.
        """
        cap = BRAKE_RATE_FACTOR * settings.sweep_speed_rad_s
        rate = max(-cap, min(cap, speed_rad_s))
        past = 0.0
        if contact_angle_rad is not None:
            past = max(0.0, settings.direction * (angle_rad - contact_angle_rad))
        # Braking from ``rate`` carries the motor on by ``rate T_b / 3`` (T_b = 2 |rate| /
        # BRAKE_ACCEL_RAD_S2): the ramp backs that far too, so that it ends ``retract_rad``
        # behind the contact however fast the motor went at the stop.
        coast = max(0.0, settings.direction * rate * abs(rate) / (1.5 * BRAKE_ACCEL_RAD_S2))
        return cls(settings, angle_rad, rate, settings.retract_rad + past + coast)

    @property
    def brake_s(self) -> float:
        """How long the braking of the initial motion lasts (s)."""
        return 2.0 * abs(self.rate_rad_s) / BRAKE_ACCEL_RAD_S2

    @property
    def ramp_s(self) -> float:
        """How long the ramp back lasts (s): its peak rate stays 1.5 retract_rad / retract_s,
        however far it goes."""
        st = self.settings
        return st.retract_s * self.back_rad / st.retract_rad

    def reference(self, tau_s: float, angle_rad: float) -> float:
        """The reference ``tau_s`` after the start, with the motor at ``angle_rad``.

        ``h(t) = t - t^2/T_b + t^3/(3 T_b^2)`` carries the initial rate down to zero over
        ``T_b`` (a deceleration of at most ``BRAKE_ACCEL_RAD_S2``) while the smoothstep
        ramp backs away.  Once braked, the reference never pulls the motor towards the
        object: a motor that overshot backwards waits for the ramp to pass it.

        Parameters
        ----------
        tau_s : float
            Time since the start (s).
        angle_rad : float
            The motor's measured angle (rad).
        """
        sigma = self.settings.direction
        t_brake = self.brake_s
        tb = min(tau_s, t_brake)
        coast = tb - tb * tb / t_brake + tb**3 / (3 * t_brake**2) if t_brake > 0 else 0.0
        back = self.back_rad * smoothstep(min(tau_s / self.ramp_s, 1.0))
        ref = self.start_rad + self.rate_rad_s * coast - sigma * back
        if tau_s >= t_brake and sigma * (ref - angle_rad) > 0:
            ref = angle_rad
        return ref

    def verdict(
        self, tau_s: float, at_rest: bool, released: bool
    ) -> Literal["going", "done", "again", "gave_up"]:
        """What the retract does next.

        Parameters
        ----------
        tau_s : float
            Time since the start (s).
        at_rest : bool
            Both motors at rest (``REST_SAMPLES`` within a count).
        released : bool
            The rod out of contact (or the force sensor not to be trusted).
        """
        if tau_s < max(self.ramp_s, self.brake_s):
            return "going"
        if at_rest and released:
            return "done"
        if tau_s < max(self.ramp_s, self.brake_s) + RETRACT_SETTLE_S:
            return "going"
        return "again" if not released and self.ramps < MAX_RETRACT_RAMPS else "gave_up"


class Retract:
    """Back off the object: as a procedure's step (``done`` once the rod is released and
    the motors rest, ``retract_failed`` if it is still loaded after ``MAX_RETRACT_RAMPS``
    ramps), or as the stop the supervisor enters from any stage after ``ctx.trip`` is set.

    Parameters
    ----------
    settings : RetractSettings
        How far and how fast, and when the rod counts as released.

    Attributes
    ----------
    reflex : bool
        A force-limit reflex is on: the supervisor drives the pushing axis at full reverse
        voltage, bypassing its loop.
    """

    kind: StageName = "retract"
    guarded = False

    def __init__(self, settings: RetractSettings) -> None:
        self.settings = settings
        self.reflex = False
        self._plan: RetractPlan | None = None
        self._t0 = 0.0
        self._reflex_from = 0.0
        self._reflex_ok = 0
        self._waiting_from: float | None = None

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        """Start from where the motor is, as the trip (if any) says.

        Parameters
        ----------
        ctx : RunContext
            The run (its ``trip``).
        m : Measure
            The sample at which the retract begins.
        """
        ctx.command = ForceCommand(0.0)  # bumpless: the loop is reset where the motor is
        self.reflex, self._plan, self._t0 = False, None, m.t
        self._waiting_from = None
        trip = ctx.trip
        if trip is not None and trip.reaction == "power_off":
            return None  # the drives are off: wait for rest
        if trip is not None and trip.state == "force_limit":
            self.reflex, self._reflex_ok = True, 0
            self._reflex_from = m.angles[ctx.axis_index]
            return None
        self._begin(ctx, m)
        return None

    def _begin(self, ctx: RunContext, m: Measure) -> None:
        """The smooth retract from where the motor is and how fast it moves."""
        k = ctx.axis_index
        speed = (m.angles[k] - ctx.prev_angle_rad) / ctx.sample_time_s
        touch = ctx.contact_angle_rad
        if touch is None:
            # No contact seen: an impact may have been missed, or the stop came before the
            # detector saw it (the sensor, in a category-1 stop, is not asked).  Back to
            # where the rod was last known free, the sweep's start, however far that is.
            touch = ctx.start_rad[k]
        self._plan = RetractPlan.begin(self.settings, m.angles[k], speed, touch)
        # The loop's state is set to rest there, whatever it was doing (saturated included).
        ctx.inner[k].hold(m.angles[k])
        self._t0 = m.t

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        """Brake and back off; with the force sensor in doubt (a category-1 stop) only the
        encoders decide.

        Parameters
        ----------
        ctx : RunContext
            The run.
        m : Measure
            This tick's sample.
        tau_s : float
            Time since the retract began (s).
        """
        st, k, trip = self.settings, ctx.axis_index, ctx.trip
        if trip is not None and trip.reaction == "power_off":
            if ctx.rest_samples >= REST_SAMPLES or tau_s >= COAST_MAX_S:
                return Outcome("done")
            return None
        if self.reflex:
            below = (
                abs(m.force_c) < REFLEX_RELEASE * st.force_limit_n
                and abs(m.torque_c) < REFLEX_RELEASE * st.torque_limit_nm
            )
            self._reflex_ok = self._reflex_ok + 1 if below else 0
            backed = st.direction * (self._reflex_from - m.angles[k]) > st.retract_rad
            if self._reflex_ok >= REFLEX_CLEAR_SAMPLES or backed or tau_s > REFLEX_MAX_S:
                self.reflex = False
                self._begin(ctx, m)
            return None
        if self._waiting_from is not None:  # given up on the sensor: wait for rest
            if ctx.rest_samples >= REST_SAMPLES or m.t - self._waiting_from >= COAST_MAX_S:
                if trip is not None:
                    return Outcome("done")
                return Outcome("retract_failed", abs(m.torque_c), st.release_torque_nm)
            return None
        plan = self._plan
        if plan is None:  # pragma: no cover - enter() or the reflex makes one first
            raise RuntimeError("Retract: a tick without a plan")
        tau = m.t - self._t0
        ctx.reference_rad[k] = plan.reference(tau, m.angles[k])
        trusted = trip is None or trip.reaction == "retract"
        released = not trusted or abs(m.torque_c) < st.release_torque_nm
        verdict = plan.verdict(tau, ctx.rest_samples >= REST_SAMPLES, released)
        if verdict == "again":
            back = RetractPlan(st, ctx.reference_rad[k], 0.0, st.retract_rad, plan.ramps + 1)
            self._plan, self._t0 = back, m.t
            ctx.command = ForceCommand(0.0)
        elif verdict != "going":
            ctx.retract_released = released
            if released:
                return Outcome("done")
            # Still loaded after backing off MAX_RETRACT_RAMPS times: the sensor reads a
            # load the rod cannot bear any more (a drifted bias).  Its feed-forward off,
            # the motors come to rest on the encoders before the run ends.
            ctx.sensor_distrusted, self._waiting_from = True, m.t
        return None

    def exit(self, ctx: RunContext) -> None:
        """The reflex, if still on, ends with the stage.

        Parameters
        ----------
        ctx : RunContext
            The run.
        """
        self.reflex = False
