"""Frozen, validated parameter dataclasses in SI units, defaulting to the paper's prototype.

Tables 1-3 of Haro-Olmo et al. (2024).  Every constructor refuses bad values with a
:class:`ParameterError` that names the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Self

from ..units import G_STANDARD_M_S2, Scales
from .validate import ParameterError, finite, negative, nonnegative, positive

__all__ = [
    "BEAM_RANGES",
    "CLAMP_MIN_ND",
    "SAMPLE_TIME_RANGE_S",
    "TIP_MASS_MAX_ND",
    "BeamParams",
    "ControlParams",
    "LumpedLayout",
    "MotorParams",
    "ParameterError",
    "RobotParams",
]

CLAMP_MIN_ND = 0.01
"""The softest clamp a rod may have, ``k L / EI``: below it the rod turns on its clamp
rather than bending (a clamp of 1e-2 EI/L turns a hundred times more than the rod bends)."""
TIP_MASS_MAX_ND = 10.0
"""The heaviest tip mass, in rod masses."""
_LAYOUT_SUM_TOL = 1e-9
"""Tolerance on ``sum(masses) == 1`` and ``positions[-1] == 1`` (round-off of decimal input)."""


SAMPLE_TIME_RANGE_S = (1e-5, 0.01)
"""The loop's period: at most 10 ms (the inner loop is designed for a 60 rad/s pole and a
rod that rings at 20-300 Hz), at least 10 us."""

BEAM_RANGES = {
    "length_m": (1e-3, 10.0),
    "diameter_m": (1e-6, 0.1),
    "youngs_modulus_pa": (1e5, 1e13),
    "area_moment_m4": (1e-24, 1e-4),
    "linear_density_kg_m": (1e-7, 100.0),
}
"""What a rod may be (SI): from a 1 mm whisker to a 10 m pole, from a rubber to a diamond.
Outside, the scales overflow (a length of 1e300 m) or vanish (5e-324 m)."""


@dataclass(frozen=True)
class BeamParams:
    """The flexible rod (Table 2).  All SI.

    Parameters
    ----------
    length_m : float
        Length ``L`` (m).
    diameter_m : float
        Diameter of the circular section (m); used by the twin's contact geometry.
    youngs_modulus_pa : float
        Young's modulus ``E`` (Pa).
    area_moment_m4 : float
        Second moment of area ``I`` (m^4).
    linear_density_kg_m : float
        Mass per unit length ``rho`` (kg/m).
    identified : bool
        Whether ``EI`` and ``rho`` came from ``flexantenna identify`` (the run summary's
        ``rod_identified``); the model's values otherwise.
    flexural_rigidity_rel_std : float
        How uncertain the model's ``EI`` is: its relative standard deviation, in [0, 0.5)
        (0: taken as exact).  ``identify`` writes its own; the static probe's compliance,
        which places the contact through ``EI``, carries it.
    tip_mass_kg : float
        A point mass at the rod's tip (kg), >= 0: a sensor, a ball, glue.  The contact
        frequencies, the free rod of the impact detector and ``identify`` include it;
        the force loop's design (the paper's three-mass fit) does not.
    clamp_stiffness_nm_per_rad : float
        A rotational spring between the force sensor and the rod's base (N m/rad), > 0;
        ``inf`` (the default): a rigid clamp.  The probe's compliance subtracts it, and the
        contact frequencies and the free rod include it.
    """

    length_m: float = 0.475
    diameter_m: float = 1.98e-3
    youngs_modulus_pa: float = 1.15e11
    area_moment_m4: float = 7.54e-13
    linear_density_kg_m: float = 5e-3
    identified: bool = False
    flexural_rigidity_rel_std: float = 0.0
    tip_mass_kg: float = 0.0
    clamp_stiffness_nm_per_rad: float = math.inf

    def __post_init__(self) -> None:
        if not isinstance(self.identified, bool):
            raise ParameterError(
                f"BeamParams: identified={self.identified!r} must be true or false"
            )
        rel = self.flexural_rigidity_rel_std
        if isinstance(rel, bool) or not isinstance(rel, int | float) or not 0 <= rel < 0.5:
            raise ParameterError(
                f"BeamParams: flexural_rigidity_rel_std={rel!r} must lie in [0, 0.5)"
            )
        for name, (lo, hi) in BEAM_RANGES.items():
            v = getattr(self, name)
            positive("BeamParams", name, v)
            if not lo <= v <= hi:
                raise ParameterError(f"BeamParams: {name}={v!r} must lie in [{lo:g}, {hi:g}]")
        nonnegative("BeamParams", "tip_mass_kg", self.tip_mass_kg)
        if not self.tip_mass_kg <= TIP_MASS_MAX_ND * self.mass_kg:
            raise ParameterError(
                f"BeamParams: tip_mass_kg={self.tip_mass_kg!r} must be at most "
                f"{TIP_MASS_MAX_ND:g} times the rod's own mass ({self.mass_kg:.3g} kg): "
                "beyond that the rod is a lever carrying a weight, not a flexible antenna"
            )
        k = self.clamp_stiffness_nm_per_rad
        if isinstance(k, bool) or not isinstance(k, int | float) or not k > 0 or math.isnan(k):
            raise ParameterError(
                f"BeamParams: clamp_stiffness_nm_per_rad={k!r} must be > 0 (N m/rad; inf: rigid)"
            )
        least = CLAMP_MIN_ND * self.flexural_rigidity_nm2 / self.length_m
        if not k >= least:
            raise ParameterError(
                f"BeamParams: clamp_stiffness_nm_per_rad={k!r} must be at least "
                f"{least:.3g} N m/rad ({CLAMP_MIN_ND:g} EI/L): a softer clamp does not hold "
                "the rod (inf: rigid)"
            )

    @property
    def tip_mass_nd(self) -> float:
        """The tip mass in units of the rod's mass ``rho L``."""
        return self.tip_mass_kg / self.mass_kg

    @property
    def clamp_stiffness_nd(self) -> float:
        """The clamp's ``k L / EI`` (``inf``: rigid)."""
        return self.clamp_stiffness_nm_per_rad * self.length_m / self.flexural_rigidity_nm2

    @property
    def clamp_compliance_rad_per_nm(self) -> float:
        """``1 / k`` of the clamp (rad / N m; 0: rigid)."""
        return 1.0 / self.clamp_stiffness_nm_per_rad

    @property
    def clamp_compliance_nd(self) -> float:
        """``EI / (k L)`` (0: rigid)."""
        return 1.0 / self.clamp_stiffness_nd

    @property
    def flexural_rigidity_nm2(self) -> float:
        """``EI`` (N m^2)."""
        return self.youngs_modulus_pa * self.area_moment_m4

    @property
    def mass_kg(self) -> float:
        """Total rod mass ``rho L`` (kg)."""
        return self.linear_density_kg_m * self.length_m

    @property
    def inertia_kg_m2(self) -> float:
        """Rotational inertia of the uniform rod about its base, ``rho L^3 / 3`` (kg m^2)."""
        return self.linear_density_kg_m * self.length_m**3 / 3.0

    @property
    def scales(self) -> Scales:
        """The nondimensional scales of this beam."""
        return Scales(self.length_m, self.linear_density_kg_m, self.flexural_rigidity_nm2)


@dataclass(frozen=True)
class MotorParams:
    """One DC motor with its gear (Table 1).

    Table 1 gives motor-side values (inertia and viscous friction of the rotor, before the
    1:100 Harmonic Drive); the output-side values are the ``*_output`` properties.

    Parameters
    ----------
    torque_constant_nm_per_v : float
        Electromechanical constant ``Km`` (N m / V), motor side.
    inertia_kg_m2 : float
        Rotor inertia ``J0`` (kg m^2), motor side.
    viscous_friction_nm_s : float
        Viscous friction ``v`` (N m s / rad), motor side.
    dead_zone_v : float
        Dead zone of the drive (stiction), ``V_f`` (V).
    saturation_v : float
        Input saturation ``v_sat`` (V).
    gear_ratio : float
        Reduction ratio ``n`` (motor turns per output turn).
    """

    torque_constant_nm_per_v: float = 0.003
    inertia_kg_m2: float = 6.18e-7
    viscous_friction_nm_s: float = 3.04e-6
    dead_zone_v: float = 0.40
    saturation_v: float = 1.20
    gear_ratio: float = 100.0

    def __post_init__(self) -> None:
        for name in ("torque_constant_nm_per_v", "inertia_kg_m2", "saturation_v", "gear_ratio"):
            positive("MotorParams", name, getattr(self, name))
        for name in ("viscous_friction_nm_s", "dead_zone_v"):
            nonnegative("MotorParams", name, getattr(self, name))
        if self.dead_zone_v >= self.saturation_v:
            raise ParameterError(
                f"MotorParams: dead_zone_v={self.dead_zone_v!r} must be below "
                f"saturation_v={self.saturation_v!r}"
            )

    @property
    def inertia_output_kg_m2(self) -> float:
        """Rotor inertia reflected to the output shaft, ``n^2 J0`` (kg m^2)."""
        return self.gear_ratio**2 * self.inertia_kg_m2

    @property
    def viscous_friction_output_nm_s(self) -> float:
        """Viscous friction reflected to the output shaft, ``n^2 v`` (N m s / rad)."""
        return self.gear_ratio**2 * self.viscous_friction_nm_s

    @property
    def torque_constant_output_nm_per_v(self) -> float:
        """Output-shaft torque per volt, ``n Km`` (N m / V)."""
        return self.gear_ratio * self.torque_constant_nm_per_v


def _elevation_motor() -> MotorParams:
    return MotorParams(inertia_kg_m2=1.85e-7, viscous_friction_nm_s=2.85e-6, dead_zone_v=0.45)


@dataclass(frozen=True)
class ControlParams:
    """Control settings (Table 3) and the sampling time (Sec. 2).

    Parameters
    ----------
    sample_time_s : float
        Sampling time ``Ts`` (s).
    inner_pole_rad_s : float
        Inner (motor position) loop pole ``p_m`` (1/s, negative).
    outer_pole_rad_s : float
        Outer (force) loop double pole ``p_F`` (1/s, negative).
    impact_threshold_nm_s : float
        Impact detector threshold on ``d|r|/dt`` (N m / s).
    window_s : float
        Contact-point estimator data window ``dt`` (s).
    impact_threshold_calibrated : bool
        Whether ``impact_threshold_nm_s`` was calibrated for this robot
        (``flexantenna calibrate``); if not, ``flexantenna run`` calibrates first.
    impact_model_error_nm : float
        The free model's own error on this robot as the CUSUM impact test sees it (N m,
        >= 0): calibrated on the same free sweeps, added (in quadrature) to the noise the
        test measures during the tare.  0 for a robot the model knows exactly.
    """

    sample_time_s: float = 1e-3
    inner_pole_rad_s: float = -60.0
    outer_pole_rad_s: float = -40.0
    impact_threshold_nm_s: float = 5.0
    window_s: float = 0.7
    impact_threshold_calibrated: bool = False
    impact_model_error_nm: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.impact_threshold_calibrated, bool):
            raise ParameterError(
                f"ControlParams: impact_threshold_calibrated={self.impact_threshold_calibrated!r} "
                "must be true or false"
            )
        for name in ("sample_time_s", "impact_threshold_nm_s", "window_s"):
            positive("ControlParams", name, getattr(self, name))
        err = self.impact_model_error_nm
        if isinstance(err, bool) or not isinstance(err, int | float) or not 0 <= err < math.inf:
            raise ParameterError(
                f"ControlParams: impact_model_error_nm={err!r} must be a number >= 0 (N m)"
            )
        lo, hi = SAMPLE_TIME_RANGE_S
        if not lo <= self.sample_time_s <= hi:
            raise ParameterError(
                f"ControlParams: sample_time_s={self.sample_time_s!r} "
                f"must lie in [{lo:g}, {hi:g}] s"
            )
        for name in ("inner_pole_rad_s", "outer_pole_rad_s"):
            negative("ControlParams", name, getattr(self, name))
        if self.window_s < 4 * self.sample_time_s:
            raise ParameterError(
                f"ControlParams: window_s={self.window_s!r} must hold at least 4 samples of "
                f"sample_time_s={self.sample_time_s!r}"
            )

    @property
    def inner_time_constant_s(self) -> float:
        """``eps = -1 / p_m`` (s)."""
        return -1.0 / self.inner_pole_rad_s


@dataclass(frozen=True)
class LumpedLayout:
    """Nondimensional lumped masses and their positions along the rod (Sec. 3.1, 4).

    Parameters
    ----------
    masses : tuple of float, shape (n,)
        ``mu_j = m_j / (rho L)``, each > 0, summing to 1 (eq. 65).
    positions : tuple of float, shape (n,)
        ``lambda_j = l_j / L``, strictly increasing in (0, 1], the last equal to 1.
    """

    masses: tuple[float, ...] = (0.49, 0.41, 0.10)
    positions: tuple[float, ...] = (0.26, 0.70, 1.0)

    def __post_init__(self) -> None:
        owner = "LumpedLayout"
        masses = tuple(finite(owner, f"masses[{i}]", m) for i, m in enumerate(self.masses))
        positions = tuple(finite(owner, f"positions[{i}]", p) for i, p in enumerate(self.positions))
        if not masses:
            raise ParameterError(f"{owner}: masses={self.masses!r} must hold at least one mass")
        if len(masses) != len(positions):
            raise ParameterError(
                f"{owner}: masses={self.masses!r} and positions={self.positions!r} "
                "must have the same length"
            )
        for i, m in enumerate(masses):
            if m <= 0:
                raise ParameterError(f"{owner}: masses[{i}]={m!r} must be > 0")
        total = math.fsum(masses)
        if abs(total - 1.0) > _LAYOUT_SUM_TOL:
            raise ParameterError(f"{owner}: masses={self.masses!r} sum to {total!r}, not 1")
        for i, p in enumerate(positions):
            if not 0.0 < p <= 1.0 + _LAYOUT_SUM_TOL:
                raise ParameterError(f"{owner}: positions[{i}]={p!r} must lie in (0, 1]")
            if i > 0 and p <= positions[i - 1]:
                raise ParameterError(
                    f"{owner}: positions={self.positions!r} must be strictly increasing "
                    f"(positions[{i}]={p!r} <= positions[{i - 1}]={positions[i - 1]!r})"
                )
        if abs(positions[-1] - 1.0) > _LAYOUT_SUM_TOL:
            raise ParameterError(
                f"{owner}: positions[-1]={positions[-1]!r} must be 1 (last mass at the tip)"
            )
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "positions", (*positions[:-1], 1.0))

    @property
    def n(self) -> int:
        """Number of masses."""
        return len(self.masses)


@dataclass(frozen=True)
class RobotParams:
    """One antenna as its controller knows it: rod, motors, control, lumped layout, gravity.

    What a controller design depends on, and all of it: the twin's own parameters
    (:class:`~flexantenna.params.system.SystemParams` adds them) are not here.

    Parameters
    ----------
    beam : BeamParams
        The rod.
    azimuth : MotorParams
        Motor 1 (horizontal plane).
    elevation : MotorParams
        Motor 2 (vertical plane).
    control : ControlParams
        Control settings.
    layout : LumpedLayout
        The lumped-mass model used by the controller (default: the paper's three masses).
    gravity_m_s2 : float
        Gravitational acceleration (m/s^2), >= 0.
    """

    beam: BeamParams = field(default_factory=BeamParams)
    azimuth: MotorParams = field(default_factory=MotorParams)
    elevation: MotorParams = field(default_factory=_elevation_motor)
    control: ControlParams = field(default_factory=ControlParams)
    layout: LumpedLayout = field(default_factory=LumpedLayout)
    gravity_m_s2: float = G_STANDARD_M_S2

    def __post_init__(self) -> None:
        owner = type(self).__name__
        nonnegative(owner, "gravity_m_s2", self.gravity_m_s2)
        for name, kind in (
            ("beam", BeamParams),
            ("azimuth", MotorParams),
            ("elevation", MotorParams),
            ("control", ControlParams),
            ("layout", LumpedLayout),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(
                    f"{owner}: {name}={getattr(self, name)!r} must be a {kind.__name__}"
                )

    @property
    def robot(self) -> RobotParams:
        """Exactly these parameters as a :class:`RobotParams` (a subclass's extras dropped)."""
        if type(self) is RobotParams:
            return self
        return RobotParams(**{f.name: getattr(self, f.name) for f in fields(RobotParams)})

    def with_impact_threshold(self, threshold_nm_s: float, model_error_nm: float = 0.0) -> Self:
        """The same parameters with a calibrated impact threshold (N m / s) and the free
        model's calibrated error (N m, for the CUSUM test).

        Parameters
        ----------
        threshold_nm_s : float
            The threshold, > 0.
        model_error_nm : float
            The model's error, >= 0.
        """
        control = replace(
            self.control,
            impact_threshold_nm_s=threshold_nm_s,
            impact_threshold_calibrated=True,
            impact_model_error_nm=model_error_nm,
        )
        return replace(self, control=control)

    @property
    def gravity_nd(self) -> float:
        """``g_nd = g T^2 / L``."""
        return self.beam.scales.to_nd(self.gravity_m_s2, "acceleration")
