"""The PI force (torque) loop at Ts (Sec. 6.4), sampled with Tustin.

``theta_m* = theta_hold + C(z) (Gamma* - Gamma)`` with ``Gamma* = F* l_c`` and the
gravity-corrected F/T torque as feedback; gains scheduled from the estimated ``l_c``.
"""

from __future__ import annotations

from ..design.force_pi import ForcePI

__all__ = ["DiscreteForcePI"]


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
