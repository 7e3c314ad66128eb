"""The ``[hardware]`` section: how the controller reaches a real rig.

A rig has a force/torque sensor and two motors with encoders:

* ``sensor = "daq"``: the six strain-gauge voltages of the F/T sensor (the paper's Mini40)
  read by an NI DAQ card and converted by the sensor's ATI calibration file;
  ``sensor = "netft"``: an ATI Net F/T box on the network.
* ``motors = "daq"``: the two amplifier voltages written by the DAQ's analog outputs, the
  encoders read by two of its counters, an amplifier-enable digital line; ``motors = "udp"``:
  a motor box speaking this project's motor link (``docs/hardware.md``), such as a served
  twin.

Validated like every other section: each bad value names the section, key and range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .validate import ParameterError, build_dataclass, positive

__all__ = ["HardwareParams", "hardware_from_dict"]

SENSORS = ("daq", "netft")
MOTORS = ("daq", "udp")


@dataclass(frozen=True)
class HardwareParams:
    """A rig (section ``[hardware]``).

    Parameters
    ----------
    sensor : {"daq", "netft"}
        How the F/T sensor is read.
    motors : {"daq", "udp"}
        How the motors are driven and their encoders read.
    gauge_channels : str
        ``daq`` sensor: the six gauge inputs (NI-DAQmx physical channels, e.g.
        ``"Dev1/ai0:5"``).
    gauge_range_v : float
        Their input range, +- volts.
    calibration_file : str
        ``daq`` sensor: the sensor's ATI ``.cal`` file (relative paths from the parameter
        file's directory).
    bias_samples : int
        Samples averaged at rest for the gauge bias.
    netft_host : str
        ``netft`` sensor: the box's address.
    netft_rdt_port, netft_http_port : int
        Its RDT (UDP) and HTTP ports.
    frame_rotation : tuple of float, shape (9,)
        Row-major rotation from the sensor's own frame to the project's sensor frame
        (``docs/architecture.md``).
    motor_channels : str
        ``daq`` motors: the two amplifier inputs (analog outputs, azimuth then elevation).
    encoder_counters : tuple of str, shape (2,)
        ``daq`` motors: the counters of the two encoders (quadrature, X4).
    enable_line : str
        ``daq`` motors: the amplifier-enable digital line (high: enabled), or ``""``.
    motor_host : str
        ``udp`` motors: the motor box's address.
    motor_port : int
        Its motor-link port.
    counts_per_rev : int
        Encoder counts per output revolution (after X4 decoding and the gear).
    voltage_limit_v : float
        The amplifier command never exceeds this (V); the outputs' range.
    watchdog_s : float
        A process that stops writing for this long has its outputs driven to 0 V and the
        amplifiers disabled by the DAQ's watchdog (s).
    """

    sensor: str = "daq"
    motors: str = "daq"
    gauge_channels: str = "Dev1/ai0:5"
    gauge_range_v: float = 10.0
    calibration_file: str = ""
    bias_samples: int = 500
    netft_host: str = ""
    netft_rdt_port: int = 49152
    netft_http_port: int = 80
    frame_rotation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    motor_channels: str = "Dev1/ao0:1"
    encoder_counters: tuple[str, ...] = ("Dev1/ctr0", "Dev1/ctr1")
    enable_line: str = "Dev1/port0/line0"
    motor_host: str = ""
    motor_port: int = 0
    counts_per_rev: int = 400_000
    voltage_limit_v: float = 1.2
    watchdog_s: float = 0.05

    def __post_init__(self) -> None:
        owner = "HardwareParams"
        if self.sensor not in SENSORS:
            raise ParameterError(f"{owner}: sensor={self.sensor!r} must be one of {SENSORS}")
        if self.motors not in MOTORS:
            raise ParameterError(f"{owner}: motors={self.motors!r} must be one of {MOTORS}")
        for name in ("gauge_range_v", "voltage_limit_v", "watchdog_s"):
            positive(owner, name, getattr(self, name))
        if not self.voltage_limit_v <= 10.0:
            raise ParameterError(f"{owner}: voltage_limit_v={self.voltage_limit_v!r} must be <= 10")
        if not 1e-3 <= self.watchdog_s <= 10.0:
            raise ParameterError(f"{owner}: watchdog_s={self.watchdog_s!r} must lie in [0.001, 10]")
        for name, lo, hi in (
            ("bias_samples", 1, 100_000),
            ("netft_rdt_port", 1, 65535),
            ("netft_http_port", 1, 65535),
            ("motor_port", 0, 65535),
            ("counts_per_rev", 1, 2**31 - 1),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise ParameterError(f"{owner}: {name}={v!r} must be an integer in [{lo}, {hi}]")
        if len(self.encoder_counters) != 2:
            raise ParameterError(f"{owner}: encoder_counters must name two counters")
        r = self.rotation
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
            raise ParameterError(
                f"{owner}: frame_rotation={list(self.frame_rotation)!r} must be 9 numbers, a "
                "rotation matrix row by row"
            )
        if not math.isclose(float(np.linalg.det(r)), 1.0, abs_tol=1e-6):
            raise ParameterError(f"{owner}: frame_rotation is a reflection, not a rotation")

    def check_complete(self, source: str = "") -> None:
        """Refuse a section that does not say enough to open its rig.

        Parameters
        ----------
        source : str
            Where it came from (for the message).
        """
        owner = f"{source} [hardware]".strip()
        if self.sensor == "daq" and not self.calibration_file:
            raise ParameterError(f"{owner}: sensor='daq' needs calibration_file (the .cal file)")
        if self.sensor == "netft" and not self.netft_host:
            raise ParameterError(f"{owner}: sensor='netft' needs netft_host")
        if self.motors == "udp" and not (self.motor_host and self.motor_port):
            raise ParameterError(f"{owner}: motors='udp' needs motor_host and motor_port")

    @property
    def rotation(self) -> np.ndarray:
        """``frame_rotation`` as a 3 x 3 matrix."""
        values = [float(v) for v in self.frame_rotation]
        return np.asarray(values).reshape(3, 3) if len(values) == 9 else np.zeros((1, 1))


def hardware_from_dict(
    section: Any, *, source: str, base_dir: Path | None = None
) -> HardwareParams:
    """Build :class:`HardwareParams` from the ``[hardware]`` table.

    Parameters
    ----------
    section : dict
        The table.
    source : str
        Where it came from (for messages).
    base_dir : Path, optional
        Directory a relative ``calibration_file`` is taken from.
    """
    if not isinstance(section, dict):
        raise ParameterError(f"{source}: [hardware] must be a table, not {section!r}")
    section = dict(section)
    cal = section.get("calibration_file")
    if base_dir is not None and isinstance(cal, str) and cal and not Path(cal).is_absolute():
        section["calibration_file"] = str(base_dir / cal)
    return build_dataclass(HardwareParams, section, f"{source} [hardware]")
