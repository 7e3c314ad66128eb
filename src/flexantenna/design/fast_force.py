"""The fast force controller's design at one contact (an extension; ``docs/force-control.md``).

The paper's PI (:mod:`.force_pi`) is designed on the first-mode truncation, whose gain
``K_a`` is the plant's high-frequency gain, not its DC gain, and it starts from the hold
force with a step of the torque reference.  The fast controller splits the job:

* **feed-forward**: the motor moves by ``(Gamma* - Gamma_hold) / G(0)``, with ``G(0)`` the
  full model's DC gain (:func:`~flexantenna.linear.transfer.static_gains_nm_per_rad`), in
  one shaped transition (:class:`~.shaping.ShapedMove`): a quintic smoothstep as short as
  the drive allows, convolved with a ZV/ZVD shaper at the *measured* pinned frequency, so
  that the move itself leaves no ring.  The motor follows the move without the inner
  loop's lag: the move goes to the loop's feedback path and its acceleration is fed
  forward as the voltage ``(J q'' + B q') / (n Km)``;
* **feedback**: an integral loop ``u = K_i / s (Gamma_plan - Gamma)`` on what the model did
  not predict (a DC-gain error: a contact-point error, a compliant contact or clamp),
  through the inner loop ``1 / (1 + eps s)^2``; ``K_i = w_c / G(0)`` puts the crossover at
  ``w_c`` whatever the contact.

The drive bounds the transition (:func:`drive_accelerations_rad_s2`): pushing against the
rod it has ``n Km (v_sat - V_f) - |Gamma|`` to accelerate with, braking ``n Km (v_sat + V_f)``
and the load; the move takes a share of each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import UserError
from ..params.robot import MotorParams
from .damping import DamperDesign
from .shaping import GRID_PER_SAMPLE, ShapedMove, ShaperKind, shaper_impulses

__all__ = [
    "ACCELERATION_MARGIN",
    "CROSSOVER_RAD_S",
    "MIN_TRANSITION_S",
    "SPEED_MARGIN",
    "FastForceDesign",
    "design_fast_force",
    "drive_accelerations_rad_s2",
]

CROSSOVER_RAD_S = 30.0
"""``w_c`` of the integral loop (rad/s).  With the inner loop's double pole at 60 rad/s its
phase margin is 44 deg at every contact.  It takes little of the pinned mode's damping (the
kick test without the damper measures how little: docs/force-control.md)."""

ACCELERATION_MARGIN = 0.95
"""The transition uses this share of the drive's free acceleration; the rest is left to the
integral loop, the ring and the model's errors."""

SPEED_MARGIN = 0.8
"""The move cruises at this share of the safety layer's speed limit at most."""

MIN_TRANSITION_S = 0.03
"""The shortest unshaped transition (s): its spectrum is then small at the second mode
(540-760 rad/s on the prototype)."""


def drive_accelerations_rad_s2(
    motor: MotorParams, hold_torque_nm: float, target_torque_nm: float, fraction: float
) -> tuple[float, float]:
    """What the drive can give a move from ``hold`` to ``target``: ``(accel, decel)`` (rad/s^2).

    The inner loop's voltage is ``V = V_ff + V_f d + Gamma / (n Km)`` (the feed-forward
    of the motion, the dead-zone compensation in the direction of motion ``d``, the rod's
    load cancelled) and may not exceed ``v_sat``.  Accelerating in ``d`` leaves
    ``J a <= n Km (v_sat - V_f) - d Gamma``; braking, the compensation and the load help:
    ``J b <= n Km (v_sat + V_f) + d Gamma``.  The load ``Gamma`` is taken at its worst over
    the phase: the move's first ``fraction`` of its distance for the acceleration, the
    rest for the braking (it is linear along the move).

    Parameters
    ----------
    motor : MotorParams
        The drive.
    hold_torque_nm, target_torque_nm : float
        The rod's torque on the output at the start and at the end (N m).
    fraction : float
        The share of the distance covered while accelerating, in [0, 1].
    """
    d = 1.0 if target_torque_nm >= hold_torque_nm else -1.0
    gain, j = motor.torque_constant_output_nm_per_v, motor.inertia_output_kg_m2
    at = hold_torque_nm + fraction * (target_torque_nm - hold_torque_nm)
    load_accel = max(d * hold_torque_nm, d * at)
    load_brake = min(d * at, d * target_torque_nm)
    accel = (gain * (motor.saturation_v - motor.dead_zone_v) - load_accel) / j
    brake = (gain * (motor.saturation_v + motor.dead_zone_v) + load_brake) / j
    return max(0.0, accel), max(0.0, brake)


@dataclass(frozen=True)
class FastForceDesign:
    """The fast controller of one stage 3.

    Attributes
    ----------
    static_gain_nm_per_rad : float
        ``G(0)`` at the estimated contact (N m / rad).
    pinned_rad_s : float
        The pinned frequency the shaper cancels (rad/s).
    ki_rad_per_nm_s : float
        The integral gain ``K_i`` (rad / (N m s)).
    move : ShapedMove
        The motor's transition (rad).
    hold_torque_nm, target_torque_nm : float
        Where the torque starts and where it goes (N m).
    inertia_kg_m2, viscous_nm_s, torque_per_volt_nm_v : float
        The drive's output-side ``J``, ``B`` and ``n Km``: the feed-forward voltage.
    damper : DamperDesign or None
        The active damper (None: none).
    """

    static_gain_nm_per_rad: float
    pinned_rad_s: float
    ki_rad_per_nm_s: float
    move: ShapedMove
    hold_torque_nm: float
    target_torque_nm: float
    inertia_kg_m2: float
    viscous_nm_s: float
    torque_per_volt_nm_v: float
    damper: DamperDesign | None = None


def design_fast_force(
    static_gain_nm_per_rad: float,
    motor: MotorParams,
    *,
    pinned_rad_s: float,
    hold_torque_nm: float,
    target_torque_nm: float,
    shaper: ShaperKind = "zv",
    sample_time_s: float = 1e-3,
    max_speed_rad_s: float = math.inf,
    damper: DamperDesign | None = None,
) -> FastForceDesign:
    """The transition and the integral gain for one stage 3.

    Parameters
    ----------
    static_gain_nm_per_rad : float
        ``G(0)`` at the estimated contact (N m / rad), > 0.
    motor : MotorParams
        The pushing axis's drive.
    pinned_rad_s : float
        The measured pinned frequency (rad/s), > 0: where the shaper cancels.
    hold_torque_nm, target_torque_nm : float
        The torque at the end of stage 2 and the target ``F* lc`` (signed, N m).
    shaper : {"zv", "zvd", "none"}
        The shaper.
    sample_time_s : float
        ``Ts`` (s): the move is tabulated at ``Ts / GRID_PER_SAMPLE``.
    max_speed_rad_s : float
        The safety layer's speed limit (rad/s); the move stays below
        :data:`SPEED_MARGIN` of it.
    damper : DamperDesign, optional
        The active damper at this contact (:meth:`~.damping.DamperTable.choose`).
    """
    g0 = static_gain_nm_per_rad
    if not (math.isfinite(g0) and g0 > 0):
        raise UserError(f"design_fast_force: static gain {g0!r} must be > 0")
    fraction = 0.5
    for _ in range(4):  # the share of the distance spent accelerating: a fixed point
        accel, brake = drive_accelerations_rad_s2(motor, hold_torque_nm, target_torque_nm, fraction)
        if accel <= 0 or brake <= 0:
            raise UserError(
                f"design_fast_force: the drive cannot move the rod from {hold_torque_nm:.3g} "
                f"to {target_torque_nm:.3g} N m (v_sat {motor.saturation_v} V, dead zone "
                f"{motor.dead_zone_v} V)"
            )
        fraction = brake / (accel + brake)
    move = ShapedMove.plan(
        (target_torque_nm - hold_torque_nm) / g0,
        accel=ACCELERATION_MARGIN * accel,
        decel=ACCELERATION_MARGIN * brake,
        min_duration_s=MIN_TRANSITION_S,
        impulses=shaper_impulses(shaper, pinned_rad_s),
        step_s=sample_time_s / GRID_PER_SAMPLE,
        max_speed=SPEED_MARGIN * max_speed_rad_s,
    )
    return FastForceDesign(
        static_gain_nm_per_rad=g0,
        pinned_rad_s=pinned_rad_s,
        ki_rad_per_nm_s=CROSSOVER_RAD_S / g0,
        move=move,
        hold_torque_nm=hold_torque_nm,
        target_torque_nm=target_torque_nm,
        inertia_kg_m2=motor.inertia_output_kg_m2,
        viscous_nm_s=motor.viscous_friction_output_nm_s,
        torque_per_volt_nm_v=motor.torque_constant_output_nm_per_v,
        damper=damper,
    )
