"""Open the rig a ``[hardware]`` section describes."""

from __future__ import annotations

from ..backend import Backend
from ..params.hardware import HardwareParams
from .daq import DaqBackend, HardwareError
from .hil import HilBackend

__all__ = ["open_rig"]


def open_rig(hw: HardwareParams, sample_time_s: float) -> Backend:
    """The backend of the rig: DAQ motors (with DAQ gauges or a Net F/T box), or a motor box
    on the motor link with a Net F/T box (a served twin is one).

    Parameters
    ----------
    hw : HardwareParams
        The ``[hardware]`` section.
    sample_time_s : float
        The loop's period (s).
    """
    hw.check_complete()
    if hw.motors == "udp":
        if hw.sensor != "netft":
            raise HardwareError(
                "[hardware]: motors='udp' needs sensor='netft' (the motor link carries no "
                "gauge voltages)"
            )
        return HilBackend(
            hw.motor_host,
            motor_port=hw.motor_port,
            rdt_port=hw.netft_rdt_port,
            http_port=hw.netft_http_port,
            rotation=hw.rotation,
        )
    return DaqBackend(hw, sample_time_s)
