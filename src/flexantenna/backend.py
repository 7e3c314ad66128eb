"""The one interface between the controller and a robot: the twin or the hardware.

A backend advances one sample at a time: motor voltages in; encoder counts, one six-axis
force/torque sample and a timestamp out.  The controller cannot tell a twin from a real
robot.

Lifecycle (the shape of ros2_control's hardware interface): the constructor configures,
:meth:`Backend.reset` activates and returns the first sample, :meth:`Backend.step` writes
the voltages and reads the next sample, :meth:`Backend.close` deactivates (both motors at
zero volts, the hardware released).  ``with backend:`` closes it on every way out.

F/T sensor frame (this project's convention; documented in ``docs/architecture.md``):
``z`` along the rod, ``x`` perpendicular in the elevation (vertical) plane, positive up,
``y`` perpendicular in the azimuth (horizontal) plane, positive in the direction of
positive azimuth.  The sensor reports the load that holds the rod at its base, so pushing
an object with positive force at ``l_c`` reads a positive bending torque ``F l_c``:
``Ty`` is the elevation coupling torque, ``-Tx`` the azimuth coupling torque,
``Fx``/``Fy`` the elevation/azimuth shear forces (on the rod, by the base), ``Fz`` the
axial force.
"""

from __future__ import annotations

from types import TracebackType
from typing import Literal, NamedTuple, Protocol, get_args, runtime_checkable

__all__ = [
    "AXES",
    "AXIS_CHANNELS",
    "FT_CHANNELS",
    "Axis",
    "Backend",
    "LinkLostError",
    "Sample",
    "coupling_torques_nm",
    "shear_forces_n",
]

Axis = Literal["azimuth", "elevation"]
"""A bending plane and the motor that moves the rod in it."""

AXES: tuple[Axis, ...] = get_args(Axis)
"""The two axes, in the order of every pair (azimuth first)."""

FT_CHANNELS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
"""Order of the six F/T channels (N, N, N, N m, N m, N m)."""

AXIS_CHANNELS = ((1, 3), (0, 4))
"""The F/T channels each bending plane reads (azimuth, elevation): its shear force and its
coupling torque (:func:`shear_forces_n`, :func:`coupling_torques_nm`)."""


class Sample(NamedTuple):
    """One sample of a backend (immutable; a named tuple, the cheapest record to make
    once a sample on the twin's hot path).

    Attributes
    ----------
    time_s : float
        Timestamp (s) since the backend was reset.
    encoder_counts : tuple of int, shape (2,)
        Azimuth and elevation encoder counts (output side).
    ft : tuple of float, shape (6,)
        F/T sample in the order of :data:`FT_CHANNELS` (N, N m), sensor frame.
    """

    time_s: float
    encoder_counts: tuple[int, int]
    ft: tuple[float, float, float, float, float, float]


class LinkLostError(RuntimeError):
    """The robot stopped answering in the middle of a run: its plant, its motor link or its
    force sensor went silent (or kept reporting a fault) for longer than the loop allows.

    :func:`~flexantenna.control.loop.run_on_backend` ends the run in ``link_lost``: the
    motors are commanded to zero (a lost plant's own watchdog zeroes them too), nothing is
    reconnected mid-experiment.

    Parameters
    ----------
    link : {"plant", "sensor", "motors"}
        Which link was lost.
    message : str
        What was seen, for the run summary (one line).
    """

    def __init__(self, link: str, message: str) -> None:
        super().__init__(message)
        self.link = link


@runtime_checkable
class Backend(Protocol):
    """What the controller talks to (the twin and the hardware both satisfy it).

    A class may subclass it to inherit the context-manager methods.
    """

    @property
    def sample_time_s(self) -> float:
        """Sampling time ``Ts`` (s)."""
        ...

    @property
    def counts_per_rev(self) -> int:
        """Encoder counts per output revolution."""
        ...

    def reset(self) -> Sample:
        """Start a new run at time 0 and return the first sample."""
        ...

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Hold these motor voltages for one sample time; return the next sample.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages (V), held until the next call.
        """
        ...

    def close(self) -> None:
        """Stop: both motors at zero volts, the hardware released; idempotent.

        ``step`` on a closed backend raises; ``reset`` activates it again.
        """
        ...

    def __enter__(self) -> Backend:
        """Use as a context manager: ``with backend: ...`` closes it at the end."""
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close the backend, whatever ended the block."""
        self.close()


def coupling_torques_nm(ft: tuple[float, ...]) -> tuple[float, float]:
    """``(Gamma_azimuth, Gamma_elevation)`` (N m) from an F/T reading, in the paper's sign."""
    return -ft[3], ft[4]


def shear_forces_n(ft: tuple[float, ...]) -> tuple[float, float]:
    """``(F_azimuth, F_elevation)`` (N): the transverse forces of an F/T reading."""
    return ft[1], ft[0]
