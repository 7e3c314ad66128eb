"""The damper's table: its root loci over the contact grid, once per robot and drive.

:class:`DamperTable` follows each filter's root locus on the controller's model
(:mod:`.damping`) and keeps, at the start of stage 3, the gain that damps the pinned mode
most within the noise budget the tare's noise sets; a gain must also be safe on the robust
models (:data:`ROBUST_MODELS`).  :func:`damper_table` caches it per process.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError
from ..lazy import lazy_module
from ..params.robot import MotorParams, RobotParams
from .damping import (
    DAMPER_VOLTAGE_RMS_V,
    MODEL_ROD_DAMPING,
    DamperDesign,
    closed_loop_matrix,
    damper_filter,
    higher_damping,
    ideal_damping_bound,
    inner_feedback,
    noise_gain,
    pinned_damping,
    plant,
)

if TYPE_CHECKING:
    import control as ct
else:
    ct = lazy_module("control")

__all__ = [
    "FILTER_RATIOS",
    "GAINS",
    "HIGHER_MODE_KEEP",
    "ROBUST_MODELS",
    "TABLE_STEP",
    "DamperTable",
    "damper_table",
    "tune_damper",
]

FloatArray = NDArray[np.float64]

FILTER_RATIOS = (1.0, 1.5, 2.0)
"""``w_f / alpha`` the search tries (a filter further out reaches the higher modes)."""

ROBUST_MODELS = ((1.0, 0.005), (1.25, 0.005), (1.5, 0.005))
"""The models a damper must also be safe on: ``(higher_scale, rod damping)``.  The lumped
model's second mode lies 20-50 % below the finite-element beam's, and a damper tuned on it
alone destabilised that mode on the twin; a rod damped to 0.005 is the goal's worst."""

HIGHER_MODE_KEEP = 0.5
"""On every robust model, no pole above the pinned band may keep less than this share of
the damping it has without the damper."""


GAINS = np.geomspace(1e-3, 10.0, 28)
"""The gains the search tries, relative to ``alpha J / (K_a n Km)`` (the ideal integral
force feedback's gain in volts)."""


@dataclass(frozen=True)
class DamperTable:
    """The damper's root loci over a contact grid, for one drive: what each gain adds.

    The noise budget and the sensor's noise are chosen later (:meth:`choose`), at the start
    of stage 3, from the noise the tare measured: the table does not depend on them.

    Attributes
    ----------
    contact_nd : ndarray, shape (C,)
        The grid.
    pinned_rad_s, rod_damping, ideal_bound : ndarray, shape (C,)
        ``alpha``, the loop's pinned damping without a damper, :func:`ideal_damping_bound`.
    gain_v_s_per_nm : ndarray, shape (C, G)
        The gains tried at each contact (V s / (N m)).
    added : ndarray, shape (C, R, G)
        The damping each (filter, gain) adds; NaN where the loop is unstable.
    noise_gain : ndarray, shape (R,)
        The unit-gain damper's noise voltage per unit torque noise, per filter ratio (it
        depends on ``w_f Ts`` only, so per contact: see :meth:`choose`).
    """

    contact_nd: FloatArray
    pinned_rad_s: FloatArray
    rod_damping: FloatArray
    ideal_bound: FloatArray
    gain_v_s_per_nm: FloatArray
    added: FloatArray
    noise_gain: FloatArray

    @classmethod
    def compute(
        cls, params: RobotParams, motor: MotorParams, contact_nd: FloatArray
    ) -> DamperTable:
        """Follow the root loci at each contact.

        Parameters
        ----------
        params : RobotParams
            The robot as the controller knows it.
        motor : MotorParams
            The pushing axis's drive.
        contact_nd : ndarray, shape (C,)
            Contact points, each in (0, 1].
        """
        ts = params.control.sample_time_s
        inner_d = inner_feedback(motor, params, ts)
        gain = motor.torque_constant_output_nm_per_v
        lcs = np.asarray(contact_nd, dtype=float)
        n_c, n_r, n_g = lcs.size, len(FILTER_RATIOS), GAINS.size
        alpha, zeta0, ideal = np.empty(n_c), np.empty(n_c), np.empty(n_c)
        gains, added = np.empty((n_c, n_g)), np.full((n_c, n_r, n_g), np.nan)
        noise = np.empty((n_c, n_r))
        for i, lc in enumerate(lcs):
            nominal, alpha[i] = plant(params, motor, float(lc), 0.0, MODEL_ROD_DAMPING)
            plant_d = ct.sample_system(nominal, ts, method="zoh")
            zeta0[i] = pinned_damping(
                closed_loop_matrix(plant_d, inner_d, None, gain), ts, alpha[i]
            )
            robust = []
            for scale, zeta in ROBUST_MODELS:
                pd = ct.sample_system(
                    plant(params, motor, float(lc), 0.0, zeta, scale)[0], ts, method="zoh"
                )
                base = higher_damping(closed_loop_matrix(pd, inner_d, None, gain), ts, alpha[i])
                robust.append((pd, base))
            ideal[i] = ideal_damping_bound(params, float(lc))
            ka = abs(float(np.asarray(nominal.C)[1, 0]))
            gains[i] = GAINS * alpha[i] / max(ka, 1e-12) * motor.inertia_output_kg_m2 / gain
            for r, ratio in enumerate(FILTER_RATIOS):
                noise[i, r] = noise_gain(ratio * alpha[i], ts)
                for g, c in enumerate(gains[i]):
                    filt = damper_filter(c, ratio * alpha[i], ts)
                    M = closed_loop_matrix(plant_d, inner_d, filt, gain)
                    if np.max(np.abs(np.linalg.eigvals(M))) >= 1.0:
                        break
                    if any(
                        higher_damping(closed_loop_matrix(pd, inner_d, filt, gain), ts, alpha[i])
                        < HIGHER_MODE_KEEP * base
                        for pd, base in robust
                    ):
                        break
                    added[i, r, g] = pinned_damping(M, ts, alpha[i]) - zeta0[i]
        return cls(lcs, alpha, zeta0, ideal, gains, added, noise)

    def choose(
        self, contact_nd: float, noise_nm: float, voltage_rms_v: float = DAMPER_VOLTAGE_RMS_V
    ) -> DamperDesign:
        """The damper at the grid's contact nearest ``contact_nd``, within the noise budget.

        Parameters
        ----------
        contact_nd : float
            The estimated contact point (fraction of L).
        noise_nm : float
            The torque noise (N m, standard deviation per sample), >= 0.
        voltage_rms_v : float
            The damper's noise voltage budget (V rms), > 0.
        """
        if not (noise_nm >= 0 and voltage_rms_v > 0):
            raise UserError(f"DamperTable.choose: need {noise_nm=} >= 0 and {voltage_rms_v=} > 0")
        i = int(np.argmin(np.abs(self.contact_nd - contact_nd)))
        added = self.added[i]
        volts = self.noise_gain[i][:, None] * self.gain_v_s_per_nm[i][None, :] * noise_nm
        ok = np.where(volts <= voltage_rms_v, added, np.nan)
        no_budget = float(np.nanmax(added)) if np.isfinite(added).any() else 0.0
        if not np.isfinite(ok).any() or np.nanmax(ok) <= 0:
            r, g, best = 0, 0, 0.0
            gain_c = 0.0
        else:
            flat = np.unravel_index(int(np.nanargmax(ok)), ok.shape)
            r, g = int(flat[0]), int(flat[1])
            best, gain_c = float(ok[r, g]), float(self.gain_v_s_per_nm[i, g])
        return DamperDesign(
            gain_v_s_per_nm=gain_c,
            filter_rad_s=FILTER_RATIOS[int(r)] * float(self.pinned_rad_s[i]),
            pinned_rad_s=float(self.pinned_rad_s[i]),
            rod_damping=float(self.rod_damping[i]),
            added_damping=best,
            added_damping_no_budget=max(no_budget, 0.0),
            ideal_bound=float(self.ideal_bound[i]),
            voltage_rms_v=float(volts[r, g]) if gain_c > 0 else 0.0,
        )


TABLE_STEP = 0.05
"""Spacing of the contact grid of :func:`damper_table`."""


@functools.lru_cache(maxsize=8)
def damper_table(params: RobotParams, motor: MotorParams) -> DamperTable:
    """The damper table of a robot's drive on ``lc = 0.05 ... 1`` (computed once per
    process and drive; the supervisor asks for it before the run, never in its loop).

    Parameters
    ----------
    params : RobotParams
        The robot as the controller knows it (hashable: it is the cache's key).
    motor : MotorParams
        The drive.
    """
    grid = np.round(np.arange(TABLE_STEP * 2, 1.0 + 1e-9, TABLE_STEP), 6)
    return DamperTable.compute(params, motor, grid)


def tune_damper(
    params: RobotParams,
    motor: MotorParams,
    contact_nd: float,
    *,
    noise_nm: float,
    voltage_rms_v: float = DAMPER_VOLTAGE_RMS_V,
) -> DamperDesign:
    """The gain and filter that damp the pinned mode most within the noise budget, at one
    contact (:class:`DamperTable` of one point).

    Each filter of :data:`FILTER_RATIOS` is followed along its root locus (the gain
    growing over :data:`GAINS`) until the loop would go unstable; the best gain whose noise
    voltage is within the budget is kept.

    Parameters
    ----------
    params : RobotParams
        The robot as the controller knows it.
    motor : MotorParams
        The pushing axis's drive.
    contact_nd : float
        The contact point (fraction of L).
    noise_nm : float
        The torque sensor's noise (N m, standard deviation per sample).
    voltage_rms_v : float
        The damper's noise voltage budget (V rms).
    """
    table = DamperTable.compute(params, motor, np.array([contact_nd]))
    return table.choose(contact_nd, noise_nm, voltage_rms_v)
