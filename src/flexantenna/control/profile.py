"""Stage 3's force references beyond a step: a ramp and a sine (an extension).

A :class:`ForceProfile` gives the torque reference ``Gamma_ref(t)`` and its first two
derivatives from the start of stage 3; the force laws track it (the paper's PI on
``Gamma_ref - Gamma``; the fast controller also feeds its motion forward through the
model's DC gain).  A step returns the target itself, float for float.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .stage_settings import ForceSettings

__all__ = ["ForceProfile"]


@dataclass(frozen=True)
class ForceProfile:
    """The torque reference of stage 3 (signed like the push, N m).

    Attributes
    ----------
    kind : {"step", "ramp", "sine"}
        The profile.
    start_nm : float
        Where a ramp starts: the hold torque (N m).
    target_nm : float
        ``Gamma* = F* l_c`` (N m).
    time_s : float
        The ramp's duration, or when the sine begins (s).
    amplitude_nm : float
        The sine's torque amplitude (N m).
    frequency_rad_s : float
        The sine's frequency (rad/s).
    """

    kind: str
    start_nm: float
    target_nm: float
    time_s: float
    amplitude_nm: float = 0.0
    frequency_rad_s: float = 0.0

    @classmethod
    def of(
        cls, settings: ForceSettings, hold_nm: float, target_nm: float, lever_m: float
    ) -> ForceProfile:
        """The profile ``settings`` ask for, from the hold torque to ``target_nm``.

        Parameters
        ----------
        settings : ForceSettings
            ``force_profile`` and its parameters.
        hold_nm : float
            The torque at the end of stage 2 (N m).
        target_nm : float
            ``Gamma*`` (N m).
        lever_m : float
            The estimated contact point (m): a force amplitude's torque.
        """
        st = settings
        return cls(
            st.force_profile,
            hold_nm,
            target_nm,
            st.profile_time_s,
            st.direction * st.profile_amplitude_n * lever_m,
            2 * math.pi * st.profile_frequency_hz,
        )

    @property
    def moves_after_transition(self) -> bool:
        """Whether the reference still moves once the step's transition is over."""
        return self.kind != "step"

    def at(self, t_s: float) -> tuple[float, float, float]:
        """``(Gamma_ref, d/dt, d2/dt2)`` at ``t_s`` into stage 3 (N m, N m/s, N m/s^2).

        Parameters
        ----------
        t_s : float
            Time since stage 3 began (s).
        """
        if self.kind == "step":
            return self.target_nm, 0.0, 0.0
        if self.kind == "ramp":  # a quintic smoothstep: no jump of speed at either end
            x = min(max(t_s / self.time_s, 0.0), 1.0)
            d = self.target_nm - self.start_nm
            T = self.time_s
            s = x**3 * (10 - 15 * x + 6 * x * x)
            v = 30 * x * x * (1 - x) ** 2 / T
            a = 60 * x * (1 - x) * (1 - 2 * x) / (T * T)
            return self.start_nm + d * s, d * v, d * a
        tau = t_s - self.time_s
        if tau <= 0:
            return self.target_nm, 0.0, 0.0
        w, amp = self.frequency_rad_s, self.amplitude_nm
        # The sine's amplitude grows over its first period (no jump of speed at its start).
        period = 2 * math.pi / w
        r, dr = (tau / period, 1.0 / period) if tau < period else (1.0, 0.0)
        sin, cos = math.sin(w * tau), math.cos(w * tau)
        return (
            self.target_nm + r * amp * sin,
            amp * (dr * sin + r * w * cos),
            amp * (2 * dr * w * cos - r * w * w * sin),
        )
