"""Everything that defines one simulated antenna: the robot and the twin's own parameters."""

from __future__ import annotations

from dataclasses import dataclass, field

from .robot import RobotParams
from .twin import TwinParams
from .validate import ParameterError

__all__ = ["SystemParams"]


@dataclass(frozen=True)
class SystemParams(RobotParams):
    """The robot (:class:`~flexantenna.params.robot.RobotParams`) and its digital twin.

    Parameters
    ----------
    beam, azimuth, elevation, control, layout, gravity_m_s2
        As in :class:`~flexantenna.params.robot.RobotParams`.
    twin : TwinParams
        The digital twin's own parameters (rod mesh, friction, sensor, contact).
    """

    twin: TwinParams = field(default_factory=TwinParams)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.twin, TwinParams):
            raise ParameterError(f"SystemParams: twin={self.twin!r} must be a TwinParams")
