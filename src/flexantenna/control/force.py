"""Stage 3's parts at Ts: the paper's PI (Sec. 6.4) sampled with Tustin, what a force law
commands (:class:`ForceCommand`), and the checks that end stage 3.  The laws themselves
are in :mod:`.laws`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..design.force_pi import ForcePI
from .constants import CONTACT_LOST_GRACE_S, TARGET_BAND
from .estimator import lever_arm_drifted
from .settings import FinalState
from .stage_settings import ForceSettings

__all__ = ["DiscreteForcePI", "ForceCommand", "RecentWindow", "missed_target", "stage3_verdict"]


class RecentWindow:
    """The last ``maxlen`` values of a signal and their mean, at a constant cost a sample:
    the sum follows the values in and out, and is summed anew (exactly) each time the
    window has turned over, so that round-off does not build up.  The mean is what
    ``numpy.mean`` gives for the values, non-finite ones included (NaN, or an infinity).

    Parameters
    ----------
    maxlen : int
        The window's length (samples), >= 1.
    """

    def __init__(self, maxlen: int) -> None:
        if maxlen < 1:
            raise ValueError(f"RecentWindow: maxlen={maxlen!r} must be >= 1")
        self.maxlen = maxlen
        self.values: deque[float] = deque(maxlen=maxlen)
        self._sum = 0.0  # of the finite values
        self._since = 0  # values in since the sum was last made anew
        self._nan = self._pos_inf = self._neg_inf = 0  # the non-finite values, by kind

    def _count(self, value: float, step: int) -> bool:
        """Count a non-finite value in (``step`` 1) or out (-1); False for a finite one."""
        if value != value:
            self._nan += step
        elif value == math.inf:
            self._pos_inf += step
        elif value == -math.inf:
            self._neg_inf += step
        else:
            return False
        return True

    def append(self, value: float) -> None:
        """Add the newest value (the oldest leaves a full window)."""
        values = self.values
        if len(values) == self.maxlen:
            old = values[0]
            if not self._count(old, -1):
                self._sum -= old
        values.append(value)
        if not self._count(value, 1):
            self._sum += value
        self._since += 1
        if self._since >= self.maxlen:
            self._sum = math.fsum(v for v in values if math.isfinite(v))
            self._since = 0

    def __len__(self) -> int:
        return len(self.values)

    @property
    def full(self) -> bool:
        """Whether the window holds ``maxlen`` values."""
        return len(self.values) == self.maxlen

    def mean(self) -> float:
        """The mean of the values (NaN for none)."""
        if not self.values or self._nan or (self._pos_inf and self._neg_inf):
            return math.nan
        if self._pos_inf:
            return math.inf
        if self._neg_inf:
            return -math.inf
        return self._sum / len(self.values)


@dataclass(frozen=True)
class ForceCommand:
    """What a force law asks of the pushing axis's inner loop for one sample.

    Attributes
    ----------
    offset_rad : float
        Added to the held motor reference (the loop's reference path, ``1/(1 + eps s)^2``).
    track_rad : float
        A planned motion the motor follows without the loop's lag: subtracted from the
        measured angle in the loop's feedback path, its voltage fed forward.
    feedforward_v : float
        The voltage that drives ``track_rad`` (V).
    friction_direction : float or None
        While ``track_rad`` moves, its direction in [-1, 1]: where the inner loop
        compensates the drive's dead zone (None: where its own output points).
    hold : bool
        The force is where it should be: the inner loop's state is held.
    """

    offset_rad: float
    track_rad: float = 0.0
    feedforward_v: float = 0.0
    friction_direction: float | None = None
    hold: bool = False


class DiscreteForcePI:
    """``u_k = u_{k-1} + K_c [(1 + a_c Ts/2) e_k - (1 - a_c Ts/2) e_{k-1}]`` (rad).

    Parameters
    ----------
    pi : ForcePI
        Gains.
    sample_time_s : float
        ``Ts`` (s).
    """

    def __init__(self, pi: ForcePI, sample_time_s: float) -> None:
        self.pi = pi
        h = pi.ac_per_s * sample_time_s / 2
        self._b0 = pi.kc_rad_per_nm * (1 + h)
        self._b1 = pi.kc_rad_per_nm * (1 - h)
        self.u = 0.0
        self._e = 0.0

    def update(self, error_nm: float) -> float:
        """One sample: the correction to the motor reference (rad)."""
        self.u += self._b0 * error_nm - self._b1 * self._e
        self._e = error_nm
        return self.u


def missed_target(
    torque_nm: Sequence[float],
    torque_target_nm: float,
    force_n: Sequence[float],
    force_target_n: float,
    direction: int,
    band: float,
    allowance_n: float,
) -> tuple[float, float] | None:
    """Whether stage 3 missed its target: the mean torque outside ``band`` of its target,
    or the mean measured force (signed by ``direction``) outside ``band`` of its target
    widened by three standard errors and ``allowance_n``.  Returns (value, limit) of the
    missed one, or None.

    Parameters
    ----------
    torque_nm, torque_target_nm : sequence of float, float
        The recent measured torque and its target (N m).
    force_n, force_target_n : sequence of float, float
        The recent measured force and the target force, > 0 (N).
    direction : {+1, -1}
        The push direction.
    band : float
        The relative band (0.05).
    allowance_n : float
        The force channel's drift allowance (N).
    """
    mean = float(np.mean(torque_nm))
    if abs(mean - torque_target_nm) > band * abs(torque_target_nm):
        return mean, torque_target_nm
    f = np.asarray(force_n, dtype=float) * direction
    error = 3.0 * float(np.std(f)) / math.sqrt(f.size) if f.size > 1 else 0.0
    if abs(float(np.mean(f)) - force_target_n) > band * force_target_n + error + allowance_n:
        return float(np.mean(f)), force_target_n
    return None


def stage3_verdict(
    settings: ForceSettings,
    tau_s: float,
    torque_nm: RecentWindow,
    force_n: RecentWindow,
    torque_target_nm: float,
    lever_m: float,
    length_m: float,
    force_target_n: float | None = None,
) -> tuple[FinalState, float, float] | None:
    """Whether stage 3 must stop now: ``(state, value, limit)``, or None to go on.

    ``estimate_inconsistent`` when the static lever arm has drifted from the estimate
    (:func:`~.estimator.lever_arm_drifted`, once the recent window is full and the grace
    time is over); at the end of stage 3 (``tau_s >= force_s``), ``target_not_reached``
    when :func:`missed_target` says so.

    Parameters
    ----------
    settings : ForceSettings
        Stage 3's settings.
    tau_s : float
        Time in stage 3 (s).
    torque_nm, force_n : RecentWindow
        The recent measured torque (N m) and force (N).
    torque_target_nm : float
        ``Gamma*`` (N m).
    lever_m : float
        The contact estimate stage 3 is scheduled on (m).
    length_m : float
        The rod's length (m).
    force_target_n : float, optional
        The force the recent window should average to (N); ``settings.force_n`` if None
        (a profile that moves gives its own mean).
    """
    st = settings
    force_target = st.force_n if force_target_n is None else force_target_n
    frac = st.consistency_fraction if force_n.full and tau_s >= CONTACT_LOST_GRACE_S else None
    torque_mean, force_mean = torque_nm.mean(), force_n.mean()
    if lever_arm_drifted(torque_mean, force_mean, st.direction, lever_m, frac, length_m):
        return "estimate_inconsistent", torque_mean / force_mean, lever_m
    if tau_s >= st.force_s:
        # Completed only if the torque and the measured force got to their targets.
        missed = missed_target(
            torque_nm.values, torque_target_nm, force_n.values, force_target, st.direction,
            TARGET_BAND, st.force_check_n,
        )  # fmt: skip
        if missed is not None:
            return "target_not_reached", *missed
    return None
