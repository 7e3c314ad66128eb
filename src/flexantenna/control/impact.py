"""The impact detector (Sec. 6.2).

The free three-mass model (eq. 31-32), driven by the measured motor angle, predicts the
coupling torque ``Gamma_e`` of free motion (no gravity).  The residual
``r = Gamma_m - (Gamma_e + Gamma_g)`` with the gravity torque
``Gamma_g = 0.5 rho L^2 g cos(theta_el)`` (elevation only) stays small while the antenna
moves freely; an impact makes ``|d|r|/dt|`` exceed the threshold.  (The paper prints
``0.5 rho L g cos``: a force, not a torque; one ``L`` is missing.)
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..beam.lumped import LumpedBeam
from ..params.robot import RobotParams

__all__ = ["ImpactDetector", "gravity_torque_nm"]


def gravity_torque_nm(params: RobotParams, elevation_rad: float) -> float:
    """Weight torque of the rod at elevation ``theta_el`` (N m): ``m g L cos / 2``.

    Parameters
    ----------
    params : RobotParams
        The robot (rod mass and length, gravity).
    elevation_rad : float
        The elevation angle (rad).
    """
    beam = params.beam
    return 0.5 * beam.mass_kg * params.gravity_m_s2 * beam.length_m * math.cos(elevation_rad)


class ImpactDetector:
    """Residual-based impact detection for one axis.

    Parameters
    ----------
    params : RobotParams
        Beam, lumped layout, sampling time and threshold (``control.impact_threshold_nm_s``).
    with_gravity : bool
        Subtract the rod's weight torque (elevation axis).
    threshold_nm_s : float, optional
        Override of the threshold (N m / s).
    """

    def __init__(
        self, params: RobotParams, *, with_gravity: bool, threshold_nm_s: float | None = None
    ) -> None:
        self.params = params
        self.with_gravity = with_gravity
        self.threshold_nm_s = (
            params.control.impact_threshold_nm_s if threshold_nm_s is None else threshold_nm_s
        )
        model = LumpedBeam(params.layout).free()
        scales = params.beam.scales
        ts = params.control.sample_time_s
        h = ts / scales.time_s
        m = model.order
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:, :m] = -model.K
        B = np.zeros(2 * m)
        B[m:] = model.k_m
        # First-order hold on the sampled angle: exact for a piecewise-linear theta_m.
        aug = np.zeros((2 * m + 2, 2 * m + 2))
        aug[: 2 * m, : 2 * m] = A * h
        aug[: 2 * m, 2 * m] = B * h
        aug[2 * m, 2 * m + 1] = 1.0
        E = scipy.linalg.expm(aug)
        self._phi = E[: 2 * m, : 2 * m]
        g1, g2 = E[: 2 * m, 2 * m], E[: 2 * m, 2 * m + 1]
        self._g0 = g1 - g2  # weight of theta_k
        self._g1 = g2  # weight of theta_{k+1}
        torque = scales.factor("torque")
        self._c = np.concatenate([model.c_q, np.zeros(m)]) * torque
        self._cm = model.c_m * torque
        self._ts = ts
        self.reset(0.0)

    def reset(self, angle_rad: float) -> None:
        """Start at rest at ``angle_rad`` (the rod undeflected relative to the motor)."""
        m = self._phi.shape[0] // 2
        self.x = np.concatenate([np.full(m, angle_rad), np.zeros(m)])
        self._angle = angle_rad
        self._abs_r: float | None = None
        self.residual_nm = 0.0
        self.rate_nm_s = 0.0
        self.predicted_nm = 0.0

    def update(
        self, angle_rad: float, measured_nm: float, elevation_rad: float = 0.0, steps: int = 1
    ) -> bool:
        """Feed one sample; return True when ``|d|r|/dt|`` exceeds the threshold.

        Parameters
        ----------
        angle_rad : float
            The measured motor angle (rad).
        measured_nm : float
            The measured coupling torque (N m).
        elevation_rad : float
            The elevation angle (rad), for the weight torque.
        steps : int
            Sample times since the last sample (more than 1 after a late tick): the model
            is stepped through them, the angle interpolated linearly.
        """
        start = self._angle
        for i in range(1, steps + 1):
            angle = start + (angle_rad - start) * i / steps
            self.x = self._phi @ self.x + self._g0 * self._angle + self._g1 * angle
            self._angle = angle
        self.predicted_nm = float(self._c @ self.x) + self._cm * angle_rad
        gravity = gravity_torque_nm(self.params, elevation_rad) if self.with_gravity else 0.0
        self.residual_nm = measured_nm - (self.predicted_nm + gravity)
        a = abs(self.residual_nm)
        self.rate_nm_s = 0.0 if self._abs_r is None else (a - self._abs_r) / (self._ts * steps)
        self._abs_r = a
        return abs(self.rate_nm_s) > self.threshold_nm_s
