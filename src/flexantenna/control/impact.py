"""The impact detector (Sec. 6.2).

The free three-mass model (eq. 31-32), driven by the measured motor angle, predicts the
coupling torque ``Gamma_e`` of free motion (no gravity).  The residual
``r = Gamma_m - (Gamma_e + Gamma_g)`` with the gravity torque
``Gamma_g = 0.5 rho L^2 g cos(theta_el)`` (elevation only) stays small while the antenna
moves freely; an impact makes ``|d|r|/dt|`` exceed the threshold.  (The paper prints
``0.5 rho L g cos``: a force, not a torque; one ``L`` is missing.)

The paper's test fires on one large difference of ``|r|``, with a threshold calibrated on
free sweeps at one noise level: at twice that noise it fires in free air.
:class:`CusumTest` (``detector = "cusum"``) takes the residual's innovations over a slowly
tracking baseline, in units of the torque noise measured during the tare, accumulated by
a two-sided CUSUM (Page 1954) and checked one by one for a jump; both thresholds follow
from the false-alarm rate asked for (Siegmund's approximation of the CUSUM's run length,
the Gaussian tail for the jump), so the test adapts to the sensor it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..beam.lumped import LinearBeamModel, LumpedBeam
from ..params.robot import RobotParams
from .cusum import (
    CusumTest,
    calibrate_model_error_nm,
    cusum_run_length,
    noise_from_samples,
)
from .settings import ExperimentSettings, SettingsError

__all__ = [
    "CusumTest",
    "DiscreteFreeRod",
    "ImpactDetector",
    "calibrate_model_error_nm",
    "cusum_run_length",
    "gravity_torque_nm",
    "impact_detector",
    "noise_from_samples",
]

MIN_TARE_SAMPLES = 20
"""The fewest tare samples the CUSUM detector measures the noise on."""


def gravity_torque_nm(params: RobotParams, elevation_rad: float) -> float:
    """Weight torque of the rod at elevation ``theta_el`` (N m): ``(m / 2 + M) g L cos``,
    with the tip mass ``M``.

    Parameters
    ----------
    params : RobotParams
        The robot (rod mass and length, tip mass, gravity).
    elevation_rad : float
        The elevation angle (rad).
    """
    beam = params.beam
    mass = 0.5 * beam.mass_kg + beam.tip_mass_kg
    return mass * params.gravity_m_s2 * beam.length_m * math.cos(elevation_rad)


@dataclass(frozen=True)
class DiscreteFreeRod:
    """A free rod model driven by the sampled motor angle, discretised exactly for a
    first-order hold on the angle: ``x+ = phi x + g0 theta_k + g1 theta_k+1``, torque
    ``c x + cm theta`` (N m).

    Attributes
    ----------
    phi : ndarray, shape (2 m, 2 m)
    g0, g1 : ndarray, shape (2 m,)
    c : ndarray, shape (2 m,)
    cm : float
    """

    phi: NDArray[np.float64]
    g0: NDArray[np.float64]
    g1: NDArray[np.float64]
    c: NDArray[np.float64]
    cm: float

    @classmethod
    def of(
        cls, model: LinearBeamModel, h_nd: float, torque_scale_nm: float, damping_ratio: float = 0.0
    ) -> DiscreteFreeRod:
        """Discretise ``model`` (nondimensional) on the step ``h_nd``.

        Parameters
        ----------
        model : LinearBeamModel
            The free rod (``q'' + K q = k_m theta``, torque ``c_q q + c_m theta``).
        h_nd : float
            The sample time over the model's time scale.
        torque_scale_nm : float
            N m per nondimensional torque.
        damping_ratio : float
            Modal damping of every mode (the rod's own; 0 for the detector's model).
        """
        return cls.from_matrices(
            model.K, model.k_m, model.c_q, model.c_m, h_nd, torque_scale_nm, damping_ratio
        )

    @classmethod
    def from_matrices(
        cls,
        K: NDArray[np.float64],
        k_m: NDArray[np.float64],
        c_q: NDArray[np.float64],
        c_m: float,
        h_nd: float,
        torque_scale_nm: float,
        damping_ratio: float = 0.0,
    ) -> DiscreteFreeRod:
        """:meth:`of` for ``q'' + K q = k_m theta``, torque ``c_q q + c_m theta`` given as arrays.

        Parameters
        ----------
        K, k_m, c_q : ndarray
            The model (nondimensional).
        c_m : float
            The angle's direct torque.
        h_nd : float
            The sample time over the model's time scale.
        torque_scale_nm : float
            N m per nondimensional torque.
        damping_ratio : float
            Modal damping of every mode.
        """
        m = K.shape[0]
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:, :m] = -K
        B = np.zeros(2 * m)
        B[m:] = k_m
        B_rate = np.zeros(2 * m)
        if damping_ratio:
            # Damping acts on the motion relative to the base, q' - lambda theta', where
            # lambda = K^-1 k_m is the rigid rotation (it bears no elastic force either).
            w2, V = np.linalg.eig(K)
            C = (V @ np.diag(2 * damping_ratio * np.sqrt(w2.real)) @ np.linalg.inv(V)).real
            A[m:, m:] = -C
            B_rate[m:] = C @ np.linalg.solve(K, k_m)
        # First-order hold on the sampled angle: exact for a piecewise-linear theta_m.  In
        # the step's own time tau = t / h the angle is u + w tau, its rate w / h.
        aug = np.zeros((2 * m + 2, 2 * m + 2))
        aug[: 2 * m, : 2 * m] = A * h_nd
        aug[: 2 * m, 2 * m] = B * h_nd
        aug[: 2 * m, 2 * m + 1] = B_rate
        aug[2 * m, 2 * m + 1] = 1.0
        E = scipy.linalg.expm(aug)
        g1, g2 = E[: 2 * m, 2 * m], E[: 2 * m, 2 * m + 1]
        c = np.concatenate([c_q, np.zeros(m)]) * torque_scale_nm
        return cls(E[: 2 * m, : 2 * m], g1 - g2, g2, c, float(c_m * torque_scale_nm))

    def torque_nm(self, angles_rad: NDArray[np.float64]) -> NDArray[np.float64]:
        """The predicted coupling torque along ``angles_rad`` (from rest at the first).

        Parameters
        ----------
        angles_rad : ndarray, shape (n,)
            The motor angle, sample by sample (rad).
        """
        m = self.phi.shape[0] // 2
        x = np.concatenate([np.full(m, angles_rad[0]), np.zeros(m)])
        out = np.empty(angles_rad.size)
        out[0] = self.c @ x + self.cm * angles_rad[0]
        for k in range(1, angles_rad.size):
            x = self.phi @ x + self.g0 * angles_rad[k - 1] + self.g1 * angles_rad[k]
            out[k] = self.c @ x + self.cm * angles_rad[k]
        return out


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
    test : CusumTest, optional
        Test the residual with this instead of the paper's rate threshold; it needs the
        noise (:meth:`learn_noise`) before the first :meth:`update`.
    """

    def __init__(
        self,
        params: RobotParams,
        *,
        with_gravity: bool,
        threshold_nm_s: float | None = None,
        test: CusumTest | None = None,
    ) -> None:
        self.params = params
        self.test = test
        self.with_gravity = with_gravity
        self.threshold_nm_s = (
            params.control.impact_threshold_nm_s if threshold_nm_s is None else threshold_nm_s
        )
        beam = params.beam
        model = LumpedBeam(params.layout).free(beam.tip_mass_nd, beam.clamp_compliance_nd)
        scales = params.beam.scales
        ts = params.control.sample_time_s
        d = DiscreteFreeRod.of(model, ts / scales.time_s, scales.factor("torque"))
        self._phi, self._g0, self._g1, self._c, self._cm = d.phi, d.g0, d.g1, d.c, d.cm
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
        if self.test is not None:
            return self.test.update(self.residual_nm)
        return abs(self.rate_nm_s) > self.threshold_nm_s

    def learn_noise(self, noise_nm: float) -> None:
        """Scale the test by the spread of the torque read at rest (the tare's,
        :func:`~.cusum.rest_spread_nm`), with the free model's calibrated error
        (``control.impact_model_error_nm``) added in quadrature; no effect on the paper's
        test.

        Parameters
        ----------
        noise_nm : float
            The axis's torque noise at rest (N m).
        """
        if self.test is not None:
            model_error = self.params.control.impact_model_error_nm
            self.test.set_noise(math.hypot(noise_nm, model_error))


def impact_detector(
    params: RobotParams, settings: ExperimentSettings, k_axis: int
) -> ImpactDetector:
    """The detector ``settings`` ask for (``detector``, ``false_alarm_rate_per_s``) on one axis.

    Parameters
    ----------
    params : RobotParams
        The robot (its free model, sampling time and calibrated threshold).
    settings : ExperimentSettings
        The procedure.
    k_axis : int
        0 for azimuth, 1 for elevation (which subtracts the rod's weight).
    """
    if settings.detector == "paper":
        return ImpactDetector(params, with_gravity=k_axis == 1)
    ts = params.control.sample_time_s
    if settings.tare_s < MIN_TARE_SAMPLES * ts:
        raise SettingsError(
            f"ExperimentSettings: tare_s={settings.tare_s!r} must hold at least "
            f"{MIN_TARE_SAMPLES} samples of {ts:g} s for the cusum detector to measure the "
            "noise (or detector = 'paper')"
        )
    test = CusumTest.for_rate(settings.false_alarm_rate_per_s, ts)
    return ImpactDetector(params, with_gravity=k_axis == 1, test=test)
