"""The paper's rig through an NI DAQ card (NI-DAQmx, the optional ``hw`` extra).

Hardware-timed single point at ``1 / Ts``: one sample clock (the gauge inputs', or the
analog outputs' when the F/T sensor is a Net F/T box) paces everything.  Each step writes
the two amplifier voltages (analog outputs, clipped to ``voltage_limit_v``), waits for the
next sample clock, and reads the two encoder counters (X4 quadrature) and the six gauge
voltages, converted by the sensor's ATI calibration file less the bias taken at rest.  The
DAQmx watchdog, reset every step, drives the outputs to 0 V and the amplifier-enable line
low if the process stops for ``watchdog_s``.

Written against NI's documented ``nidaqmx`` Python API.  No NI driver or card is on the
development machine: this module is not run there beyond the check below, which turns a
missing package or driver into one line naming NI-DAQmx (exit 2).
"""

from __future__ import annotations

import contextlib
import importlib
import math
from typing import Any

import numpy as np

from ..backend import Backend, LinkLostError, Sample
from ..errors import UserError
from ..params.hardware import HardwareParams
from .atical import SensorCalibration, read_calibration
from .netft import NetFTClient, NetFTConfig, NetFTError
from .rtloop import LoopStats

__all__ = ["DaqBackend", "HardwareError", "require_nidaqmx"]


class HardwareError(UserError):
    """The rig's hardware or its driver cannot be used."""


def require_nidaqmx() -> Any:
    """The ``nidaqmx`` module with a working driver, or :class:`HardwareError` in one line."""
    try:
        nidaqmx = importlib.import_module("nidaqmx")
        importlib.import_module("nidaqmx.system")
    except ImportError:
        raise HardwareError(
            "NI-DAQmx is not available: the nidaqmx package is not installed "
            "(pip install 'flexantenna[hw]', and NI's NI-DAQmx driver)"
        ) from None
    try:
        version = nidaqmx.system.System.local().driver_version
    except Exception as exc:  # the package raises its own DaqNotFoundError and friends
        raise HardwareError(
            f"NI-DAQmx is not available: the NI-DAQmx driver does not answer ({exc})".replace(
                "\n", " "
            )
        ) from None
    if version is None:
        raise HardwareError("NI-DAQmx is not available: no driver version")
    return nidaqmx


def _device(channel: str) -> str:
    return channel.strip("/").split("/")[0]


class DaqBackend(Backend):
    """A :class:`~flexantenna.backend.Backend` on an NI DAQ card.

    Parameters
    ----------
    hw : HardwareParams
        The rig (``motors = "daq"``).
    sample_time_s : float
        The loop's period (s).
    """

    def __init__(self, hw: HardwareParams, sample_time_s: float) -> None:
        if hw.motors != "daq":
            raise HardwareError(f"DaqBackend: [hardware] motors={hw.motors!r}, not 'daq'")
        self.nidaqmx = require_nidaqmx()
        self.hw = hw
        self._ts = sample_time_s
        self.calibration: SensorCalibration | None = None
        self.netft: NetFTClient | None = None
        if hw.sensor == "daq":
            self.calibration = read_calibration(hw.calibration_file)
            if self.calibration.n_gauges != 6:
                raise HardwareError(f"{hw.calibration_file}: {self.calibration.n_gauges} gauges")
        else:
            config = NetFTConfig.fetch(hw.netft_host, hw.netft_http_port)
            self.netft = NetFTClient(
                hw.netft_host, config, rdt_port=hw.netft_rdt_port, rotation=hw.rotation
            )
        self._rotation6 = np.kron(np.eye(2), hw.rotation)
        self._tasks: list[Any] = []
        self._bias = np.zeros(6)
        self._volts = np.zeros(6)
        self.raw: list[tuple[float, ...]] = []
        self._k = 0
        self.stats = LoopStats()
        self.late = 0

    @property
    def sample_time_s(self) -> float:
        return self._ts

    @property
    def counts_per_rev(self) -> int:
        return self.hw.counts_per_rev

    def _open(self) -> None:
        ni = self.nidaqmx
        c = importlib.import_module("nidaqmx.constants")
        wd = importlib.import_module("nidaqmx.system.watchdog")
        hw, rate = self.hw, 1.0 / self._ts
        single = c.AcquisitionType.HW_TIMED_SINGLE_POINT
        self._ao = ni.Task()
        self._ao.ao_channels.add_ao_voltage_chan(
            hw.motor_channels, min_val=-hw.voltage_limit_v, max_val=hw.voltage_limit_v
        )
        self._tasks.append(self._ao)
        if self.calibration is not None:
            self._ai = ni.Task()
            self._ai.ai_channels.add_ai_voltage_chan(
                hw.gauge_channels,
                terminal_config=c.TerminalConfiguration.DIFF,
                min_val=-hw.gauge_range_v,
                max_val=hw.gauge_range_v,
            )
            self._ai.timing.cfg_samp_clk_timing(rate, sample_mode=single)
            self._tasks.append(self._ai)
            self._clock = self._ai
            source = f"/{_device(hw.gauge_channels)}/ai/SampleClock"
            self._ao.timing.cfg_samp_clk_timing(rate, source=source, sample_mode=single)
        else:
            self._ao.timing.cfg_samp_clk_timing(rate, sample_mode=single)
            self._clock = self._ao
            source = f"/{_device(hw.motor_channels)}/ao/SampleClock"
        self._ci = []
        for counter in hw.encoder_counters:
            task = ni.Task()
            task.ci_channels.add_ci_ang_encoder_chan(
                counter,
                decoding_type=c.EncoderType.X_4,
                units=c.AngleUnits.TICKS,
                pulses_per_rev=max(1, hw.counts_per_rev // 4),  # lines; X4 gives 4 ticks each
            )
            task.timing.cfg_samp_clk_timing(rate, source=source, sample_mode=single)
            self._tasks.append(task)
            self._ci.append(task)
        self._enable = None
        if hw.enable_line:
            self._enable = ni.Task()
            self._enable.do_channels.add_do_chan(hw.enable_line)
            self._tasks.append(self._enable)
        names = ni.utils.unflatten_channel_string(hw.motor_channels)
        self._watchdog = ni.system.WatchdogTask(_device(hw.motor_channels), timeout=hw.watchdog_s)
        self._watchdog.cfg_watchdog_ao_expir_states(
            [wd.AOExpirationState(physical_channel=n, expiration_state=0.0,
                                  output_type=c.WatchdogAOExpirState.VOLTAGE) for n in names]
        )  # fmt: skip
        if hw.enable_line:
            self._watchdog.cfg_watchdog_do_expir_states(
                [wd.DOExpirationState(physical_channel=hw.enable_line,
                                      expiration_state=c.Level.LOW)]
            )  # fmt: skip
        self._tasks.append(self._watchdog)

    def reset(self) -> Sample:
        """Open the tasks, enable the amplifiers at 0 V, take the gauge bias at rest."""
        self.close()
        try:
            self._open()
            self._ao.write([0.0, 0.0])
            for task in self._tasks:
                task.start()
            if self._enable is not None:
                self._enable.write(True)
            if self.netft is not None:
                self.netft.start()
                self.netft.bias()
            else:
                volts = [self._read_gauges() for _ in range(self.hw.bias_samples)]
                self._bias = np.mean(volts, axis=0)
                self._volts = self._read_gauges()
        except HardwareError:
            self.close()
            raise
        except Exception as exc:
            self.close()
            raise HardwareError(f"NI-DAQmx: {exc}".replace("\n", " ")) from None
        self._k = 0
        return self._sample()

    def _read_gauges(self) -> np.ndarray:
        late = self._clock.wait_for_next_sample_clock(timeout=10 * self._ts)
        self.late += int(bool(late))
        self._watchdog.reset_timer()
        return np.asarray(self._ai.read(), dtype=float)

    def _sample(self) -> Sample:
        counts = (round(float(self._ci[0].read())), round(float(self._ci[1].read())))
        if self.netft is not None:
            try:
                ft = self.netft.read().ft
            except NetFTError:
                ft = np.full(6, math.nan)  # a sensor fault: the safety layer trips
        else:
            assert self.calibration is not None
            ft = self._rotation6 @ self.calibration.convert(self._volts, self._bias)
        f = [float(v) for v in ft]
        self.raw.append((self._k * self._ts, self._k, *counts, math.nan, math.nan, math.nan,
                         *(float(v) for v in self._volts)))  # fmt: skip
        return Sample(self._k * self._ts, counts, (f[0], f[1], f[2], f[3], f[4], f[5]))

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Write the voltages, wait for the sample clock, read everything.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two amplifier commands (V), clipped to ``voltage_limit_v``.
        """
        lim = self.hw.voltage_limit_v
        try:
            self._ao.write([float(np.clip(voltage_azimuth_v, -lim, lim)),
                            float(np.clip(voltage_elevation_v, -lim, lim))])  # fmt: skip
            if self.calibration is not None:
                self._volts = self._read_gauges()
            else:
                late = self._clock.wait_for_next_sample_clock(timeout=10 * self._ts)
                self.late += int(bool(late))
                self._watchdog.reset_timer()
            self._k += 1
            return self._sample()
        except Exception as exc:  # the device gone, its clock stopped: the run cannot go on
            why = f"NI-DAQmx at sample {self._k}: {exc}".replace("\n", " ")
            raise LinkLostError("motors", why) from exc

    def close(self) -> None:
        """0 V, amplifiers disabled, tasks released; idempotent."""
        if not self._tasks:
            return
        with contextlib.suppress(Exception):
            self._ao.write([0.0, 0.0])
        enable = getattr(self, "_enable", None)
        if enable is not None:
            with contextlib.suppress(Exception):
                enable.write(False)
        for task in reversed(self._tasks):
            with contextlib.suppress(Exception):
                task.close()
        self._tasks = []
        if self.netft is not None:
            self.netft.close()
