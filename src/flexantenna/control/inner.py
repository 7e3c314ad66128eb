"""The motor position loop at Ts (Sec. 6.1), as it runs on the robot.

The two-degree-of-freedom controller of :mod:`flexantenna.design.inner_loop`, sampled with
Tustin, as a 2-state difference equation in plain floats.  Around it: the coupling-torque
compensator (``+ Gamma / (n Km)``), the dead-zone (stiction) compensator
(``+ sign(V) V_f``, smoothed), saturation at ``+-v_sat`` and anti-windup (the controller's
state is not advanced while the output saturates).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..design.inner_loop import InnerLoopDesign
from .force import ForceCommand

__all__ = ["DiscreteInnerLoop", "drive", "tustin"]

FloatArray = NDArray[np.float64]


def tustin(
    A: FloatArray, B: FloatArray, C: FloatArray, D: FloatArray, sample_time_s: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """A continuous state-space system sampled with the bilinear (Tustin) transform.

    With ``M = (I - A T/2)^-1``: ``Ad = M (I + A T/2)``, ``Bd = M B T``,
    ``Cd = C M`` and ``Dd = D + C M B T/2`` (the realisation python-control and
    :func:`scipy.signal.cont2discrete` return for ``method="tustin"`` / ``"bilinear"``),
    computed here so that a run does not load a control-design package, with the same
    solves as scipy's, so that the sampled loop is the same to the last bit: the twin's
    stiction makes stage 3 sensitive to it (docs/reproduction.md).

    Parameters
    ----------
    A, B : ndarray
        The state matrix ``(n, n)`` and the input matrix ``(n, m)``.
    C, D : ndarray
        The one output's row ``(n,)`` and its feedthrough ``(m,)``.
    sample_time_s : float
        ``T`` (s).

    Returns
    -------
    tuple of ndarray
        ``(Ad, Bd, Cd, Dd)``, shaped as the inputs.
    """
    n = A.shape[0]
    half = 0.5 * sample_time_s * A
    M_inv = np.eye(n) - half
    Ad = np.asarray(np.linalg.solve(M_inv, np.eye(n) + half), dtype=np.float64)
    Bd = np.asarray(np.linalg.solve(M_inv, sample_time_s * B), dtype=np.float64)
    Cd = np.asarray(np.linalg.solve(M_inv.T, C[:, None])[:, 0], dtype=np.float64)
    return Ad, Bd, Cd, D + 0.5 * (C @ Bd)


class DiscreteInnerLoop:
    """One motor's discrete position controller.

    Parameters
    ----------
    design : InnerLoopDesign
        The continuous design.
    sample_time_s : float
        ``Ts`` (s).
    dead_zone_band_v : float
        Width of the linear ramp of the dead-zone compensation around zero (V).  The
        motor breaks away only once the controller's output leaves the band, so the band
        sets the positioning dead band (about ``band / Kp``: 0.23 mrad at 0.005 V).  Near
        the clamp at 0.05 N the 5 % force band is 0.19 mrad of motor travel, so the band
        must stay below that (docs/reproduction.md has the runs that chose 0.005 V).
    """

    def __init__(
        self, design: InnerLoopDesign, sample_time_s: float, *, dead_zone_band_v: float = 0.005
    ) -> None:
        self.design = design
        tau = design.tau_s
        # V = [T(s) r - R(s) y] / (tau s^2 + s): both channels share the denominator, so
        # the observable canonical form has one A and C and a B column per input.
        a1, a0 = 1.0 / tau, 0.0
        cols, feed = [], []
        for num in (design.t_poly, -np.array([design.k2, design.k1, design.k0])):
            b2, b1, b0 = np.asarray(num, dtype=float) / tau
            cols.append([b0 - b2 * a0, b1 - b2 * a1])
            feed.append(b2)
        A = np.array([[0.0, -a0], [1.0, -a1]])
        # The controller's continuous realisation (A, B, C, D), inputs [r, y].
        self.continuous = (A, np.array(cols).T, np.array([0.0, 1.0]), np.array(feed))
        A_, B_, C_, D_ = tustin(*self.continuous, sample_time_s)
        self._A = A_.tolist()
        self._B = B_.tolist()
        self._C = C_.tolist()
        self._D = D_.tolist()
        self._n = A_.shape[0]
        m = design.motor
        self.gain_nm_per_v = m.torque_constant_output_nm_per_v
        self.dead_zone_v = m.dead_zone_v
        self.v_sat = m.saturation_v
        self.band_v = dead_zone_band_v
        # The state of the loop at rest at 1 rad, reference equal to the measurement and
        # output zero: stationary (x = A x + B [1, 1]) with C x + D [1, 1] = 0.  The
        # controller's integrator makes (I - A) singular; the output condition fixes it.
        M = np.vstack([np.eye(self._n) - A_, C_[None, :]])
        rhs = np.concatenate([B_[:, 0] + B_[:, 1], [-(D_[0] + D_[1])]])
        self._x_rest = np.linalg.lstsq(M, rhs, rcond=None)[0].tolist()
        # The integrator's mode of the sampled controller (its eigenvalue 1): ``frozen``
        # holds that component of the state and lets the derivative filter's run on.
        lam, V = np.linalg.eig(A_)
        k = int(np.argmin(np.abs(lam - 1.0)))
        self.integrator_projection = np.real(np.outer(V[:, k], np.linalg.inv(V)[k]))
        self._p_int = self.integrator_projection.tolist()
        self.reset()

    def reset(self, reference_rad: float = 0.0, measured_rad: float = 0.0) -> None:
        """Zero the controller state (at rest, reference equal to the measurement).

        Parameters
        ----------
        reference_rad : float
            The reference it starts at (rad).
        measured_rad : float
            The measured angle it starts at (rad).
        """
        self.x = [0.0] * self._n
        self.saturated = False

    def hold(self, angle_rad: float) -> None:
        """Set the state to the loop at rest at ``angle_rad`` (reference = measurement, no
        output): a bumpless start for a new reference from there (the supervisor's stops).

        Parameters
        ----------
        angle_rad : float
            The measured angle (rad).
        """
        self.x = [v * angle_rad for v in self._x_rest]
        self.saturated = False

    def update(
        self,
        reference_rad: float,
        measured_rad: float,
        coupling_torque_nm: float = 0.0,
        feedforward_v: float = 0.0,
        friction_direction: float | None = None,
        frozen: bool = False,
    ) -> float:
        """One sample: the voltage to apply (V), compensated and saturated.

        Parameters
        ----------
        reference_rad : float
            The motor angle reference (rad).
        measured_rad : float
            The measured motor angle (rad).
        coupling_torque_nm : float
            The measured coupling torque (N m), fed forward.
        feedforward_v : float
            A planned motion's voltage (V), added to the controller's output before the
            dead-zone compensation (it is a demand for motion).
        friction_direction : float, optional
            The direction of a planned motion, in [-1, 1]: the dead zone is then
            compensated in that direction instead of the controller output's (which, near
            the end of a move, turns to brake while the motor still moves).
        frozen : bool
            Hold the controller's integrator as it is (the derivative filter runs on): the
            force loop then does the integrating, and a motor held by its stiction is not
            wound up against it until it jumps.
        """
        x, C, D = self.x, self._C, self._D
        v = D[0] * reference_rad + D[1] * measured_rad + feedforward_v
        for i in range(self._n):
            v += C[i] * x[i]
        # The dead zone is compensated in the direction the position controller demands
        # (its own output); the coupling-torque feed-forward only cancels the rod's load,
        # so it is added outside the sign logic (inside, a load of more than ``band``
        # volts would make the break-away asymmetric and the motor hunt).
        side = v / self.band_v if friction_direction is None else friction_direction
        v += self.dead_zone_v * max(-1.0, min(1.0, side))
        v += coupling_torque_nm / self.gain_nm_per_v
        out = max(-self.v_sat, min(self.v_sat, v))
        self.saturated = out != v
        if not self.saturated:  # anti-windup: hold the state while saturated
            A, B = self._A, self._B
            new = [
                sum(A[i][j] * x[j] for j in range(self._n))
                + B[i][0] * reference_rad
                + B[i][1] * measured_rad
                for i in range(self._n)
            ]
            if frozen:  # take the integrator's part of the step back out
                P = self._p_int
                step = [n - o for n, o in zip(new, x, strict=True)]
                new = [
                    new[i] - sum(P[i][j] * step[j] for j in range(self._n)) for i in range(self._n)
                ]
            self.x = new
        return float(out)


def drive(
    loops: Sequence[DiscreteInnerLoop],
    references_rad: Sequence[float],
    angles_rad: Sequence[float],
    coupling_nm: Sequence[float],
    command: ForceCommand,
    axis: int,
) -> tuple[float, float]:
    """One sample of both inner loops: the pushing axis with stage 3's command, the other
    holding its reference.  Returns the two voltages (V).

    Parameters
    ----------
    loops : sequence of DiscreteInnerLoop, shape (2,)
        The azimuth and elevation loops.
    references_rad, angles_rad : sequence of float, shape (2,)
        The motor references and the measured angles (rad).
    coupling_nm : sequence of float, shape (2,)
        The coupling torques fed forward (N m).
    command : ForceCommand
        The force law's command for the pushing axis (its planned motion and voltage).
    axis : {0, 1}
        The pushing axis.
    """
    idle = ForceCommand(0.0)
    out = []
    for i in range(2):
        c = command if i == axis else idle
        out.append(
            loops[i].update(
                references_rad[i],
                angles_rad[i] - c.track_rad,
                coupling_nm[i],
                c.feedforward_v,
                c.friction_direction,
                c.hold,
            )
        )
    return out[0], out[1]
