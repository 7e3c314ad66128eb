"""Tables for the runtime (Sec. 7.1): PI gains against (lc, theta_e), and w1 -> lc.

Computed once from the model, stored in one ``.npz`` file together with the TOML text of
the parameters they came from, and reloaded without recomputation.  A file made for other
parameters is refused.
"""

from __future__ import annotations

import dataclasses
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import tomli_w
from numpy.typing import NDArray

from ..beam.exact import exact_frequencies, exact_w1_table
from ..beam.grids import contact_grid
from ..files import write_atomic
from ..linear.transfer import TruncationKind, static_gains_nm_per_rad, truncation_coefficients
from ..linear.truncated import alpha_rad_s, beta_squared_rad2_s2, ka_nm_per_rad
from ..params.robot import ControlParams, RobotParams
from ..params.validate import ParameterError, build_dataclass, dataclass_to_dict
from ..units import DEG
from .force_pi import ForcePI, double_root_gains

__all__ = ["TABLES_FORMAT", "ContactCandidates", "DesignTables", "same_design"]

FloatArray = NDArray[np.float64]
TABLES_FORMAT = 3
EXACT_MARGIN = 0.01
"""With the exact table, a measured frequency up to 1 % beyond a branch's end (above the
peak, below the tip's) is taken as that end: the FFT peak of a 0.7 s window spreads by
about that much, and the exact beam reaches the ends only on the nominal rod."""
"""Version of the ``.npz`` layout."""


@dataclass(frozen=True)
class ContactCandidates:
    """The two contact points that share a first frequency (Sec. 6.3).

    Attributes
    ----------
    rising_nd : float or None
        On the branch where ``w1`` grows with ``lc`` (from the clamp to the peak).
    falling_nd : float or None
        On the branch beyond the peak, towards the tip; None if the frequency is outside
        a branch's range.
    """

    rising_nd: float | None
    falling_nd: float | None


@dataclass(frozen=True)
class DesignTables:
    """Controller gains and the frequency table of one antenna.

    Attributes
    ----------
    params : RobotParams
        The parameters the tables came from.
    contact_nd : ndarray, shape (C,)
        Contact grid.
    theta_e_rad : ndarray, shape (E,)
        Surface-angle grid (rad).
    kc_rad_per_nm, ac_per_s : ndarray, shape (C, E)
        PI gains (eq. 97-98).
    w1_rad_s : ndarray, shape (C,)
        First rigid-contact frequency of the lumped model (rad/s).
    w1_exact_rad_s : ndarray, shape (C,)
        The same of the exact Euler-Bernoulli beam, pinned at ``lc`` on a clamped base
        (Wittrick-Williams, :func:`~flexantenna.beam.exact.exact_frequencies`): what the
        contact estimator inverts unless told to do as the paper does.
    static_bending_nm_per_rad, static_gravity_nm_per_rad : ndarray, shape (C,)
        The full model's DC gain ``G(0) = bending + gravity sin(theta_e)`` (N m / rad),
        all modes (:func:`~flexantenna.linear.transfer.static_gains_nm_per_rad`): what
        the fast force controller's feed-forward divides by.
    """

    params: RobotParams
    contact_nd: FloatArray
    theta_e_rad: FloatArray
    kc_rad_per_nm: FloatArray
    ac_per_s: FloatArray
    w1_rad_s: FloatArray
    w1_exact_rad_s: FloatArray
    static_bending_nm_per_rad: FloatArray
    static_gravity_nm_per_rad: FloatArray

    @classmethod
    def compute(
        cls,
        params: RobotParams,
        *,
        contact_step: float = 0.001,
        theta_step_deg: float = 1.0,
        truncation: TruncationKind = "high_frequency",
    ) -> DesignTables:
        """Compute the tables on ``lc = step ... 1`` and ``theta_e = -90 ... 90`` deg.

        Parameters
        ----------
        params : RobotParams
            The robot (a SystemParams is reduced to it).
        contact_step : float
            Spacing of the contact grid.
        theta_step_deg : float
            Spacing of the surface-angle grid (deg).
        truncation : {'high_frequency', 'static'}
            Which first-mode truncation.
        """
        lc = contact_grid(contact_step)
        theta = np.linspace(-90.0, 90.0, round(180.0 / theta_step_deg) + 1) * DEG
        a, b, c, d = truncation_coefficients(params, lc, truncation=truncation)
        scales = params.beam.scales
        g_sin = params.gravity_nd * np.sin(theta)[None, :]
        alpha = alpha_rad_s(a, scales)
        kc, ac = double_root_gains(
            alpha[:, None],
            beta_squared_rad2_s2(a[:, None], b[:, None], c[:, None], d[:, None], g_sin, scales),
            ka_nm_per_rad(d, scales)[:, None],
            eps_s=params.control.inner_time_constant_s,
            pole_rad_s=params.control.outer_pole_rad_s,
        )
        static = static_gains_nm_per_rad(params, lc)
        return cls(params.robot, lc, theta, kc, ac, alpha, exact_w1_rad_s(params, lc), *static)

    @property
    def peak_index(self) -> int:
        """Index of the largest ``w1``: the two branches meet there."""
        return int(np.argmax(self.w1_rad_s))

    def gains(self, contact_nd: float, theta_e_rad: float = 0.0) -> ForcePI:
        """PI gains at ``(lc, theta_e)`` by bilinear interpolation in the tables.

        Parameters
        ----------
        contact_nd : float
            The contact point (fraction of L).
        theta_e_rad : float
            The surface angle (rad).
        """
        lc = float(np.clip(contact_nd, self.contact_nd[0], self.contact_nd[-1]))
        th = float(np.clip(theta_e_rad, self.theta_e_rad[0], self.theta_e_rad[-1]))

        def interp(table: FloatArray) -> float:
            i = int(np.clip(np.searchsorted(self.contact_nd, lc) - 1, 0, self.contact_nd.size - 2))
            j = int(
                np.clip(np.searchsorted(self.theta_e_rad, th) - 1, 0, self.theta_e_rad.size - 2)
            )
            u = (lc - self.contact_nd[i]) / (self.contact_nd[i + 1] - self.contact_nd[i])
            v = (th - self.theta_e_rad[j]) / (self.theta_e_rad[j + 1] - self.theta_e_rad[j])
            return float(
                (1 - u) * (1 - v) * table[i, j]
                + u * (1 - v) * table[i + 1, j]
                + (1 - u) * v * table[i, j + 1]
                + u * v * table[i + 1, j + 1]
            )

        return ForcePI(
            interp(self.kc_rad_per_nm),
            interp(self.ac_per_s),
            self.params.control.inner_time_constant_s,
        )

    def static_gain_nm_per_rad(self, contact_nd: float, theta_e_rad: float = 0.0) -> float:
        """The full model's DC gain ``G(0)`` at ``(lc, theta_e)`` (N m / rad), interpolated.

        Parameters
        ----------
        contact_nd : float
            The contact point (fraction of L).
        theta_e_rad : float
            The surface angle (rad).
        """
        lc = float(np.clip(contact_nd, self.contact_nd[0], self.contact_nd[-1]))
        bending = float(np.interp(lc, self.contact_nd, self.static_bending_nm_per_rad))
        gravity = float(np.interp(lc, self.contact_nd, self.static_gravity_nm_per_rad))
        return bending + gravity * math.sin(theta_e_rad)

    def contact_candidates(
        self, w1_rad_s: float, *, table: Literal["exact", "paper"] = "paper"
    ) -> ContactCandidates:
        """The contact points whose ``w1`` equals ``w1_rad_s``, one per branch.

        With the paper's (lumped) table, a frequency outside a branch's range has no
        candidate there.  With the exact one, a frequency a little above the peak (by
        :data:`EXACT_MARGIN`, the measurement's spread) is the peak itself on both branches,
        and one a little below the tip's is the tip.

        Parameters
        ----------
        w1_rad_s : float
            The measured first pinned frequency (rad/s).
        table : {"exact", "paper"}
            Which ``w1(lc)``.
        """
        w_all = self.w1_exact_rad_s if table == "exact" else self.w1_rad_s
        k = int(np.argmax(w_all))
        rising_w, rising_lc = w_all[: k + 1], self.contact_nd[: k + 1]
        falling_w, falling_lc = w_all[k:][::-1], self.contact_nd[k:][::-1]
        margin = EXACT_MARGIN if table == "exact" else 0.0

        def lookup(w: FloatArray, lc: FloatArray) -> float | None:
            if not (w[0] * (1 - margin) <= w1_rad_s <= w[-1] * (1 + margin)):
                return None
            return float(np.interp(w1_rad_s, w, lc))

        return ContactCandidates(lookup(rising_w, rising_lc), lookup(falling_w, falling_lc))

    def save(self, path: str | Path, *, extra: Mapping[str, FloatArray] | None = None) -> None:
        """Write the tables and the TOML of their parameters to one ``.npz`` file.

        Parameters
        ----------
        path : str or Path
            The file (written as given: a name without ``.npz`` is not extended).
        extra : mapping of str to ndarray, optional
            More arrays to store beside the tables (read back by :meth:`load_with_extra`).
        """
        arrays = {
            "format": np.array(TABLES_FORMAT),
            "params_toml": np.array(tomli_w.dumps(dataclass_to_dict(self.params))),
            "contact_nd": self.contact_nd,
            "theta_e_rad": self.theta_e_rad,
            "kc_rad_per_nm": self.kc_rad_per_nm,
            "ac_per_s": self.ac_per_s,
            "w1_rad_s": self.w1_rad_s,
            "w1_exact_rad_s": self.w1_exact_rad_s,
            "static_bending_nm_per_rad": self.static_bending_nm_per_rad,
            "static_gravity_nm_per_rad": self.static_gravity_nm_per_rad,
            **(extra or {}),
        }
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
        write_atomic(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path: str | Path, *, expected: RobotParams | None = None) -> DesignTables:
        """Read tables saved by :meth:`save`; refuse them if made for another robot.

        Parameters
        ----------
        path : str or Path
            The ``.npz`` file.
        expected : RobotParams, optional
            The robot the tables must be for (its impact threshold does not matter).
        """
        return cls.load_with_extra(path, expected=expected)[0]

    @classmethod
    def load_with_extra(
        cls,
        path: str | Path,
        *,
        expected: RobotParams | None = None,
        extra: Sequence[str] = (),
    ) -> tuple[DesignTables, dict[str, FloatArray]]:
        """:meth:`load`, and the ``extra`` arrays stored beside the tables.

        Parameters
        ----------
        path : str or Path
            The ``.npz`` file.
        expected : RobotParams, optional
            As in :meth:`load`.
        extra : sequence of str
            Names of the extra arrays; a missing one is an error.
        """
        import tomllib

        try:
            with np.load(Path(path), allow_pickle=False) as data:
                if int(data["format"]) != TABLES_FORMAT:
                    raise ParameterError(
                        f"{path}: tables format {int(data['format'])}, expected {TABLES_FORMAT}"
                    )
                params = build_dataclass(
                    RobotParams, tomllib.loads(str(data["params_toml"])), str(path)
                )
                arrays = {
                    k: np.array(data[k])
                    for k in (
                        "contact_nd",
                        "theta_e_rad",
                        "kc_rad_per_nm",
                        "ac_per_s",
                        "w1_rad_s",
                        "w1_exact_rad_s",
                        "static_bending_nm_per_rad",
                        "static_gravity_nm_per_rad",
                    )
                }
                more = {k: np.array(data[k]) for k in extra}
        except (OSError, KeyError, ValueError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(f"cannot read design tables {str(path)!r}: {exc}") from exc
        if expected is not None and not same_design(params, expected):
            raise ParameterError(
                f"{path}: tables were computed for other parameters; recompute them"
            )
        return cls(params, **arrays), more


def exact_w1_rad_s(params: RobotParams, contact_nd: FloatArray) -> FloatArray:
    """The exact pinned ``w1`` (rad/s) of ``params``' beam at each contact point (with its
    tip mass and its clamp's compliance).

    Parameters
    ----------
    params : RobotParams
        The robot (its beam's scales, tip mass and clamp).
    contact_nd : ndarray
        The contact points, a :func:`~flexantenna.beam.grids.contact_grid` (cached) or any.
    """
    beam = params.beam
    if beam.tip_mass_kg or math.isfinite(beam.clamp_stiffness_nm_per_rad):
        w_rod = exact_frequencies(
            contact_nd,
            modes=1,
            tip_mass_nd=beam.tip_mass_nd,
            clamp_stiffness_nd=beam.clamp_stiffness_nd,
        )[..., 0]
        rod: FloatArray = np.asarray(beam.scales.from_nd(w_rod, "frequency"), dtype=np.float64)
        return rod
    n = contact_nd.size
    lc_grid, w_grid = exact_w1_table(1.0 / n) if n > 0 else (contact_nd, contact_nd)
    if lc_grid.shape == contact_nd.shape and np.allclose(lc_grid, contact_nd, rtol=0, atol=1e-12):
        w_nd = w_grid
    else:
        w_nd = exact_frequencies(contact_nd, modes=1)[..., 0]
    out: FloatArray = np.asarray(params.beam.scales.from_nd(w_nd, "frequency"), dtype=np.float64)
    return out


def same_design(a: RobotParams, b: RobotParams) -> bool:
    """Whether the tables of robot ``a`` serve robot ``b``: equal but for the impact
    detector's calibration.

    Parameters
    ----------
    a, b : RobotParams
        The two robots (a subclass's extras, such as the twin's parameters, are ignored).
    """

    def key(r: RobotParams) -> RobotParams:
        control = dataclasses.replace(
            r.control,
            impact_threshold_nm_s=ControlParams.impact_threshold_nm_s,
            impact_threshold_calibrated=False,
            impact_model_error_nm=ControlParams.impact_model_error_nm,
        )
        return dataclasses.replace(r.robot, control=control)

    return key(a) == key(b)
