"""Everything that defines one simulated antenna: the robot and the twin's own parameters."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from .robot import BeamParams, RobotParams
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
        try:
            _ = self.twin_beam  # the [beam] with [twin.rod]'s own values, checked as one
        except ParameterError as exc:
            raise ParameterError(f"[twin.rod] on this [beam]: {exc}") from None

    @property
    def twin_beam(self) -> BeamParams:
        """The twin's own rod: the ``[beam]`` with ``[twin.rod]``'s ``EI``, density, tip
        mass and clamp where given (the controller's model is ``beam``, always)."""
        rod, beam = self.twin.rod, self.beam
        ei = rod.flexural_rigidity_n_m2

        def own(value: float | None, model: float) -> float:
            return model if value is None else value

        return dataclasses.replace(
            beam,
            youngs_modulus_pa=beam.youngs_modulus_pa if ei is None else ei / beam.area_moment_m4,
            linear_density_kg_m=own(rod.linear_density_kg_m, beam.linear_density_kg_m),
            tip_mass_kg=own(rod.tip_mass_kg, beam.tip_mass_kg),
            clamp_stiffness_nm_per_rad=own(
                rod.clamp_stiffness_nm_per_rad, beam.clamp_stiffness_nm_per_rad
            ),
        )
