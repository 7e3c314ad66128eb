"""What a controller is built from, computed once by the design layer (Sec. 7.1).

A :class:`ControllerConfig` holds everything the runtime needs and nothing it would have to
compute: the robot's model, the PI gain and frequency tables, the two inner-loop designs,
the F/T sensor's range and the calibrated impact threshold.  The supervisor is built from
one; on a real robot it is loaded from the ``.npz`` file ``flexantenna tables`` writes, so
the controller never designs and never sees a twin.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params.robot import RobotParams
from ..params.validate import ParameterError
from .inner_loop import InnerLoopDesign, design_inner_loop
from .tables import DesignTables, same_design

__all__ = ["ControllerConfig", "FTRange"]

FTRange = tuple[float, float, float, float, float, float]
"""The saturation of the six F/T channels, Fx, Fy, Fz (N), Tx, Ty, Tz (N m)."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a :class:`~flexantenna.control.supervisor.Supervisor` is built from.

    Attributes
    ----------
    robot : RobotParams
        The robot as the controller knows it; ``robot.control.impact_threshold_nm_s`` is the
        impact threshold.
    tables : DesignTables
        PI gains over ``(lc, theta_e)`` and the ``w1 -> lc`` table, for ``robot``.
    inner : tuple of InnerLoopDesign, shape (2,)
        The azimuth and elevation inner-loop designs.
    sensor_range : tuple of float, shape (6,)
        Saturation of the F/T channels (N, N m), as the DAQ configuration knows it: a
        reading at it is invalid.
    """

    robot: RobotParams
    tables: DesignTables
    inner: tuple[InnerLoopDesign, InnerLoopDesign]
    sensor_range: FTRange

    def __post_init__(self) -> None:
        if not same_design(self.tables.params, self.robot):
            raise ParameterError("ControllerConfig: the tables were computed for another robot")
        if len(self.sensor_range) != 6 or not all(
            math.isfinite(r) and r > 0 for r in self.sensor_range
        ):
            raise ParameterError(
                f"ControllerConfig: sensor_range={self.sensor_range!r} must hold 6 values > 0"
            )

    @classmethod
    def design(
        cls,
        robot: RobotParams,
        *,
        sensor_range: FTRange,
        tables: DesignTables | None = None,
    ) -> ControllerConfig:
        """Design the controller of ``robot`` (the tables take about a second).

        Parameters
        ----------
        robot : RobotParams
            The robot (a :class:`~flexantenna.params.SystemParams` is reduced to it).
        sensor_range : tuple of float, shape (6,)
            Saturation of the F/T channels (N, N m).
        tables : DesignTables, optional
            Tables already computed for ``robot`` (computed here if not given).
        """
        robot = robot.robot
        tables = tables if tables is not None else DesignTables.compute(robot)
        inner = (
            design_inner_loop(robot.azimuth, robot.control),
            design_inner_loop(robot.elevation, robot.control),
        )
        return cls(robot, tables, inner, tuple(float(r) for r in sensor_range))  # type: ignore[arg-type]

    @property
    def impact_threshold_nm_s(self) -> float:
        """The impact detector's threshold on ``|d|r|/dt|`` (N m / s)."""
        return self.robot.control.impact_threshold_nm_s

    def with_threshold(
        self, threshold_nm_s: float, model_error_nm: float = 0.0
    ) -> ControllerConfig:
        """The same controller with a calibrated impact detector (nothing is redesigned).

        Parameters
        ----------
        threshold_nm_s : float
            The paper's threshold (N m / s), > 0.
        model_error_nm : float
            The free model's error for the CUSUM test (N m), >= 0.
        """
        robot = self.robot.with_impact_threshold(threshold_nm_s, model_error_nm)
        return dataclasses.replace(self, robot=robot)

    def save(self, path: str | Path) -> Path:
        """Write the tables, the robot and the sensor range to one ``.npz`` file; return it."""
        path = Path(path)
        self.tables.save(path, extra={"sensor_range": np.asarray(self.sensor_range)})
        return path

    @classmethod
    def load(cls, path: str | Path, *, expected: RobotParams | None = None) -> ControllerConfig:
        """Read a file written by :meth:`save` (or ``flexantenna tables``).

        Nothing is recomputed but the two inner-loop designs (closed-form pole placement).

        Parameters
        ----------
        path : str or Path
            The ``.npz`` file.
        expected : RobotParams, optional
            Refuse the file if it was made for another robot.
        """
        tables, extra = DesignTables.load_with_extra(
            path, expected=expected, extra=("sensor_range",)
        )
        sensor_range = tuple(float(v) for v in extra["sensor_range"])
        return cls.design(tables.params, sensor_range=sensor_range, tables=tables)  # type: ignore[arg-type]
