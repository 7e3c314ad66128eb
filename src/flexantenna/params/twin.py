"""Parameters of the digital twin: what the simulated robot has that the controller's model
lacks (a distributed rod, friction, sensor imperfections, compliant contact).  SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .validate import ParameterError, finite, nonnegative, positive

__all__ = [
    "COUNTS_RANGE",
    "MAX_LATENCY_SAMPLES",
    "ContactParams",
    "FrictionParams",
    "RodParams",
    "SensorParams",
    "TwinParams",
]

MAX_LATENCY_SAMPLES = 50
"""A sensor more than 50 samples late (50 ms at 1 kHz) is no force sensor for this loop."""

COUNTS_RANGE = (1000, 2**31 - 1)
"""Encoder counts per output revolution: below 1000 (6 mrad a count) the inner loop has no
position to hold at the resolution a force of 0.05 N needs near the clamp."""


@dataclass(frozen=True)
class RodParams:
    """The distributed rod.

    Parameters
    ----------
    n_elements : int
        Hermite elements along the rod (16 gives the first three frequencies to < 3e-5).
    damping_ratio : float
        Modal damping ratio of every rod mode (clamped base), >= 0.  Not in the paper
        (its model neglects the rod's friction).  0.02 is the smallest round value with
        which the twin can do what the paper's prototype did (Table 6: settling in about
        0.5 s at lc = 0.3 and 0.05 N): at 0.005 the ringing the impact leaves at the
        pinned mode outlasts stage 3 above the force target, the rod bounces on the
        object, and no base-torque feedback can damp that mode by more than about
        (alpha - beta) / (2 beta) = 1.8 % (docs/reproduction.md).
    flexural_rigidity_n_m2 : float, optional
        The twin's rod's own ``EI`` (N m^2); absent (None): the ``[beam]`` the controller
        knows.  A rod unlike the controller's model (for the estimation study on rods off
        nominal).
    linear_density_kg_m : float, optional
        Its own linear density (kg/m); absent: the ``[beam]``'s.
    tip_mass_kg : float, optional
        A point mass at its tip (kg), >= 0; absent: the ``[beam]``'s.
    clamp_stiffness_nm_per_rad : float, optional
        A rotational spring between the sensor and the rod's base (N m/rad), > 0;
        ``inf``: a rigid clamp; absent: the ``[beam]``'s.
    """

    n_elements: int = 16
    damping_ratio: float = 0.02
    flexural_rigidity_n_m2: float | None = None
    linear_density_kg_m: float | None = None
    tip_mass_kg: float | None = None
    clamp_stiffness_nm_per_rad: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.n_elements, bool) or not isinstance(self.n_elements, int):
            raise ParameterError(f"RodParams: n_elements={self.n_elements!r} must be an integer")
        if not 2 <= self.n_elements <= 200:
            raise ParameterError(f"RodParams: n_elements={self.n_elements!r} must be in 2 ... 200")
        nonnegative("RodParams", "damping_ratio", self.damping_ratio)
        if self.damping_ratio >= 1:
            raise ParameterError(f"RodParams: damping_ratio={self.damping_ratio!r} must be < 1")
        for name in ("flexural_rigidity_n_m2", "linear_density_kg_m"):
            if getattr(self, name) is not None:
                positive("RodParams", name, getattr(self, name))
        if self.tip_mass_kg is not None:
            nonnegative("RodParams", "tip_mass_kg", self.tip_mass_kg)
        k = self.clamp_stiffness_nm_per_rad
        if k is None:
            return
        if isinstance(k, bool) or not isinstance(k, int | float) or not k > 0 or math.isnan(k):
            raise ParameterError(
                f"RodParams: clamp_stiffness_nm_per_rad={k!r} must be > 0 (N m/rad; inf: rigid)"
            )


@dataclass(frozen=True)
class FrictionParams:
    """Motor friction beyond the viscous term of Table 1.

    The break-away (stiction) torque is the one the drive's dead zone reveals,
    ``n Km V_f`` at the output (Table 1's dead zone); sliding (Coulomb) friction is a
    fraction of it.  The default 1 is what the paper's dead-zone compensator assumes (a
    constant friction ``V_f`` while moving); lower values make that compensator
    over-compensate every slip.

    Parameters
    ----------
    coulomb_ratio : float
        Coulomb torque / stiction torque, in [0, 1] (assumed; not in the paper).
    """

    coulomb_ratio: float = 1.0

    def __post_init__(self) -> None:
        v = finite("FrictionParams", "coulomb_ratio", self.coulomb_ratio)
        if not 0 <= v <= 1:
            raise ParameterError(f"FrictionParams: coulomb_ratio={v!r} must lie in [0, 1]")


@dataclass(frozen=True)
class SensorParams:
    """The six-axis F/T sensor (ATI Mini40 SI-20-1 on a DAQ at 1 kHz; assumed defaults).

    Parameters
    ----------
    noise_force_n : tuple of float, shape (3,)
        Standard deviation of the white noise on Fx, Fy, Fz (N).
    noise_torque_nm : float
        Standard deviation on Tx, Ty, Tz (N m).
    bias_force_n, bias_torque_nm : float
        Standard deviation of the constant bias drawn at reset (N, N m).
    drift_force_n_per_sqrt_s, drift_torque_nm_per_sqrt_s : float
        Random-walk drift of the bias (per square root of a second).
    resolution_force_n : tuple of float, shape (3,)
        Quantisation step of Fx, Fy, Fz (N).
    resolution_torque_nm : float
        Quantisation step of the torques (N m).
    range_force_n : tuple of float, shape (3,)
        Saturation of Fx, Fy, Fz (N).
    range_torque_nm : float
        Saturation of the torques (N m).
    latency_samples : int
        Whole samples of delay, >= 0.
    """

    noise_force_n: tuple[float, float, float] = (0.015, 0.015, 0.03)
    noise_torque_nm: float = 0.0005
    bias_force_n: float = 0.02
    bias_torque_nm: float = 0.0005
    drift_force_n_per_sqrt_s: float = 0.001
    drift_torque_nm_per_sqrt_s: float = 2e-5
    resolution_force_n: tuple[float, float, float] = (1 / 200, 1 / 200, 1 / 100)
    resolution_torque_nm: float = 1 / 8000
    range_force_n: tuple[float, float, float] = (20.0, 20.0, 60.0)
    range_torque_nm: float = 1.0
    latency_samples: int = 0

    @property
    def range_ft(self) -> tuple[float, float, float, float, float, float]:
        """The saturation of the six channels, in the order Fx, Fy, Fz, Tx, Ty, Tz (N, N m)."""
        t = self.range_torque_nm
        return (*self.range_force_n, t, t, t)

    def __post_init__(self) -> None:
        for name in ("noise_force_n", "resolution_force_n", "range_force_n"):
            values = getattr(self, name)
            if len(values) != 3:
                raise ParameterError(f"SensorParams: {name}={values!r} must hold 3 values")
            for i, v in enumerate(values):
                nonnegative("SensorParams", f"{name}[{i}]", v)
            object.__setattr__(self, name, tuple(float(v) for v in values))
        for name in (
            "noise_torque_nm",
            "bias_force_n",
            "bias_torque_nm",
            "drift_force_n_per_sqrt_s",
            "drift_torque_nm_per_sqrt_s",
            "resolution_torque_nm",
        ):
            nonnegative("SensorParams", name, getattr(self, name))
        positive("SensorParams", "range_torque_nm", self.range_torque_nm)
        for i, v in enumerate(self.range_force_n):
            positive("SensorParams", f"range_force_n[{i}]", v)
        if (
            isinstance(self.latency_samples, bool)
            or not isinstance(self.latency_samples, int)
            or not 0 <= self.latency_samples <= MAX_LATENCY_SAMPLES
        ):
            raise ParameterError(
                f"SensorParams: latency_samples={self.latency_samples!r} must be an integer "
                f"in [0, {MAX_LATENCY_SAMPLES}]"
            )

    @classmethod
    def ideal(cls) -> SensorParams:
        """A perfect sensor: no noise, bias, drift or quantisation (for validation)."""
        return cls((0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), 0.0)


@dataclass(frozen=True)
class ContactParams:
    """Default contact law of a "rigid" object (a steel cylinder): a stiff damped spring.

    Parameters
    ----------
    stiffness_n_m : float
        Contact stiffness (N/m); 1e6 makes the pinned frequencies of the prototype exact
        to < 3e-4 at lc >= 0.3.
    damping_ratio : float
        Damping of the contact spring against the rod's local mass (one element).
    friction_coefficient : float
        Coulomb friction along the rod, >= 0.
    """

    stiffness_n_m: float = 1e6
    damping_ratio: float = 1.0
    friction_coefficient: float = 0.0

    def __post_init__(self) -> None:
        positive("ContactParams", "stiffness_n_m", self.stiffness_n_m)
        nonnegative("ContactParams", "damping_ratio", self.damping_ratio)
        nonnegative("ContactParams", "friction_coefficient", self.friction_coefficient)


@dataclass(frozen=True)
class TwinParams:
    """Everything the twin needs beyond :class:`~flexantenna.params.robot.RobotParams`.

    Parameters
    ----------
    rod : RodParams
        The distributed rod.
    friction : FrictionParams
        Motor friction.
    sensor : SensorParams
        The F/T sensor.
    contact : ContactParams
        Default contact law of rigid objects.
    counts_per_rev : int
        Encoder counts per output revolution (assumed 400,000; not in the paper).
    event_substeps : int
        Substeps of a sample that holds an event (touch, release, stick, slip).
    """

    rod: RodParams = field(default_factory=RodParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    contact: ContactParams = field(default_factory=ContactParams)
    counts_per_rev: int = 400_000
    event_substeps: int = 20

    def __post_init__(self) -> None:
        for name, (lo, hi) in (("counts_per_rev", COUNTS_RANGE), ("event_substeps", (1, 1000))):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ParameterError(f"TwinParams: {name}={v!r} must be an integer in [{lo}, {hi}]")
