"""The PI force (torque) loop at Ts (Sec. 6.4), sampled with Tustin.

``theta_m* = theta_hold + C(z) (Gamma* - Gamma)`` with ``Gamma* = F* l_c`` and the
gravity-corrected F/T torque as feedback; gains scheduled from the estimated ``l_c``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..design.force_pi import ForcePI

__all__ = ["DiscreteForcePI", "missed_target"]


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
