"""The fine free rod the identification fits to free sweeps: its modes (with a tip mass and
a clamp), one second-order filter per mode driven by the measured motor angle, and the
residual after the linear parameters (:mod:`.identify` fits the rest)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

from ..beam.lumped import uniform_free_model

__all__ = ["FREE_RING_MODES", "N_MASSES", "SKIP_S"]

FloatArray = NDArray[np.float64]

N_MASSES = 60
"""Masses of the model of the uniform rod (its first free frequency within 0.02 %)."""
FREE_RING_MODES = 2
"""Modes whose free ring (any amplitude and phase) the fit may add to the prediction."""
SKIP_S = 0.01
"""The start of each sweep left out of the fit (the tap itself, where the encoder's steps
are largest against the motion)."""


@dataclass(frozen=True)
class _Sweep:
    angles_rad: FloatArray
    torque_nm: FloatArray
    elevation_rad: FloatArray
    time_s: FloatArray


@dataclass(frozen=True)
class _RodModes:
    """The fine free rod's modes: squared frequencies, modal inputs and outputs (times
    ``rho L^3 / T^2``: N m), the angle's direct torque, and the sorted frequencies."""

    w2: FloatArray
    b: FloatArray
    d: FloatArray
    c_m: float
    free_rad_nd: FloatArray


@lru_cache(maxsize=8)
def _rod_modes(tip_mass_nd: float = 0.0, clamp_compliance_nd: float = 0.0) -> _RodModes:
    model = uniform_free_model(N_MASSES, tip_mass_nd, clamp_compliance_nd)
    w2, v = (a.real for a in np.linalg.eig(model.K))
    arrays = (
        w2,
        np.linalg.solve(v, model.k_m),
        model.c_q @ v,
        np.sort(np.sqrt(np.linalg.eigvals(model.K).real)),
    )
    for a in arrays:  # (shared by every fit through the cache)
        a.setflags(write=False)
    return _RodModes(arrays[0], arrays[1], arrays[2], model.c_m, arrays[3])


def _modal_filters(
    T: float, zeta: float, rho_l3: float, ts: float, modes: _RodModes
) -> list[tuple[FloatArray, FloatArray]]:
    """The free rod's torque response to the motor angle, one second-order IIR filter per
    mode (each discretised exactly for a first-order hold on the angle, as
    :meth:`~.impact.DiscreteFreeRod.from_matrices` does one mode: all modes in one batch of
    matrix exponentials, and each transfer function from its 2 x 2 state matrix's trace and
    determinant)."""
    h = ts / T
    w2, b, d = modes.w2, modes.b, modes.d * (rho_l3 / T**2)
    damp = 2 * zeta * np.sqrt(w2)  # each mode's damping, on the motion relative to the base
    n = w2.size
    aug = np.zeros((n, 4, 4))
    aug[:, 0, 1] = h
    aug[:, 1, 0] = -w2 * h
    aug[:, 1, 1] = -damp * h
    aug[:, 1, 2] = b * h
    aug[:, 1, 3] = damp * (b / w2)
    aug[:, 2, 3] = 1.0
    E = scipy.linalg.expm(aug)
    P, g2 = E[:, :2, :2], E[:, :2, 3]
    g0 = E[:, :2, 2] - g2
    # x+ = P x + g0 u_k + g2 u_k+1 with y = c x, c = (d, 0): in standard form with
    # xi = x - g2 u, the input vector is P g2 + g0 and the feedthrough d g2[0].
    Bs = np.einsum("nij,nj->ni", P, g2) + g0
    feed = d * g2[:, 0]

    def char(M: FloatArray) -> FloatArray:  # (1, -trace, det) of each 2 x 2
        tr = M[:, 0, 0] + M[:, 1, 1]
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        return np.stack([np.ones(n), -tr, det], axis=1)

    den = char(P)
    closed = P.copy()
    closed[:, :, 0] -= Bs * d[:, None]  # P - B c, c = (d, 0)
    num = char(closed) + (feed - 1.0)[:, None] * den
    return [(num[i], den[i]) for i in range(n)]


def _prediction(
    sweeps: list[_Sweep], T: float, zeta: float, rho_l3: float, ts: float, modes: _RodModes
) -> list[FloatArray]:
    """Predicted torque of each sweep, from rest at its first angle (a rigid rotation
    bears no torque, so the response is that of the angle's change)."""
    filters = _modal_filters(T, zeta, rho_l3, ts, modes)
    out = []
    for s in sweeps:
        u = s.angles_rad - s.angles_rad[0]
        y = np.zeros(u.size)
        for num, den in filters:
            y += scipy.signal.lfilter(num, den, u)
        y += modes.c_m * (rho_l3 / T**2) * u
        out.append(y)
    return out


def _residual(
    sweeps: list[_Sweep],
    x: FloatArray,
    rho_l3: float,
    ts: float,
    skip: int,
    modes: _RodModes,
    *,
    free_ring: int = 0,
    scale: float | None = None,
) -> tuple[FloatArray, float, float]:
    """Residual after the linear parameters, the torque-scale factor found, and that
    factor's standard deviation (linear least squares, at fixed ``T`` and damping).

    ``free_ring`` modes may add their free ring with any amplitude and phase: what the
    model's own start (an abrupt, sampled angle) may have got wrong.  They make ``T``
    robust (docs/reproduction.md) but take part of the amplitude, so ``rho`` is fitted
    without them.  A given ``scale`` is taken as known (its deviation then 0)."""
    T, zeta = float(x[0]), float(x[1])
    preds = _prediction(sweeps, T, zeta, rho_l3, ts, modes)
    w = modes.free_rad_nd[:free_ring] / T
    per = 3 + 2 * free_ring
    cols, rhs, blocks = [], [], []
    for i, (s, p) in enumerate(zip(sweeps, preds, strict=True)):
        n = s.torque_nm.size - skip
        nuis = np.zeros((n, per * len(sweeps)))
        t = s.time_s[skip:] - s.time_s[skip]
        nuis[:, per * i] = 1.0
        nuis[:, per * i + 1] = t
        nuis[:, per * i + 2] = np.cos(s.elevation_rad[skip:]) - math.cos(float(s.elevation_rad[0]))
        for j, wj in enumerate(w):
            env = np.exp(-zeta * wj * t)
            wd = wj * math.sqrt(max(1 - zeta**2, 0.0))
            nuis[:, per * i + 3 + 2 * j] = env * np.cos(wd * t)
            nuis[:, per * i + 4 + 2 * j] = env * np.sin(wd * t)
        if scale is None:
            blocks.append(np.column_stack([p[skip:], nuis]))
            rhs.append(s.torque_nm[skip:])
        else:
            blocks.append(nuis)
            rhs.append(s.torque_nm[skip:] - scale * p[skip:])
        cols.append(n)
    X, y = np.vstack(blocks), np.concatenate(rhs)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r: FloatArray = y - X @ coef
    if scale is not None:
        return r, scale, 0.0
    sigma2 = float(r @ r) / max(r.size - X.shape[1], 1)
    var = float(np.linalg.pinv(X.T @ X)[0, 0]) * sigma2
    return r, float(coef[0]), math.sqrt(max(var, 0.0))
