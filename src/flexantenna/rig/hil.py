"""A robot over the network: motors on the project's motor link, the F/T sensor a Net F/T
box.  Against ``flexantenna twin serve`` this is hardware in the loop.

The served plant is the clock (as a DAQ's sample clock is): :meth:`HilBackend.step` sends
the voltages and waits for the plant's next state, then pairs it with the newest Net F/T
record.  A controller that falls behind gets the newest state; the states it missed are
counted as late ticks, the plant holding the last voltages meanwhile.  A sensor fault, a
sensor that stops, or a record that is not the plant's current sample is not hidden:
the F/T reading becomes NaN (the safety layer trips ``invalid_sensor``) or repeats (it
trips ``sensor_stale``).

A plant that sends no state for ``STATE_TIMEOUT_S`` in the middle of a run is lost
(:class:`~flexantenna.backend.LinkLostError`: the run ends ``link_lost``, the motors commanded
to zero); a Net F/T box that sends no new record, or only faults, for more than
``max_sensor_silent_ticks`` ticks is a lost sensor link (:attr:`HilBackend.link_fault`: the
safety layer's stop on the encoders runs, and the run ends ``link_lost``).
"""

from __future__ import annotations

import io
import math
import socket
import time
from typing import Any

import numpy as np

from ..backend import Backend, LinkLostError, Sample
from ..errors import UserError
from . import motorlink as ml
from .netft import NetFTClient, NetFTConfig, NetFTError
from .rtloop import LoopStats

__all__ = ["HilBackend", "HilError"]

STATE_TIMEOUT_S = 0.05
"""No state from the plant for this long: it is gone (the run stops)."""
PAIR_WAIT_S = 1e-3
"""How long to wait for the F/T record of the plant's current sample."""

NAN6 = (math.nan,) * 6


class HilError(UserError):
    """The served robot cannot be reached or stopped answering."""


class HilBackend(Backend):
    """A :class:`~flexantenna.backend.Backend` over UDP (motor link + Net F/T RDT).

    Parameters
    ----------
    host : str
        The plant (a served twin, or a rig speaking the same protocols).
    motor_port, rdt_port, http_port : int
        Its ports.
    rotation : array_like, shape (3, 3), optional
        From the Net F/T frame to the project's sensor frame.
    stall : tuple of float, optional
        Fault injection: ``(every_s, for_s)``, the controller stalls (sleeps) for ``for_s``
        seconds once every ``every_s`` seconds of the plant's time.
    max_sensor_silent_ticks : int
        Ticks in a row without a new, fault-free Net F/T record beyond which the sensor's
        link counts as lost (the run's ``max_late_ticks``).

    Attributes
    ----------
    link_fault : tuple of str or None
        ``(link, what was seen)`` once a link was lost in this run (None: none was).
    """

    def __init__(
        self,
        host: str,
        *,
        motor_port: int,
        rdt_port: int,
        http_port: int,
        rotation: Any = None,
        stall: tuple[float, float] | None = None,
        max_sensor_silent_ticks: int = 3,
    ) -> None:
        self._stall = stall
        self._max_silent = max_sensor_silent_ticks
        self._silent = 0
        self.link_fault: tuple[str, str] | None = None
        self._next_stall = stall[0] if stall else math.inf
        self.host = host
        self.motor_address = (host, motor_port)
        self._config = NetFTConfig.fetch(host, http_port)
        self.sensor = NetFTClient(host, self._config, rdt_port=rdt_port, rotation=rotation)
        self._sock: socket.socket | None = None
        self.info: dict[str, Any] = {}
        self.stats = LoopStats()
        self.compute_s: list[float] = []
        self.sensor_age_s: list[float] = []
        self.raw: list[tuple[float, ...]] = []
        self.sensor_faults = 0
        self.unpaired = 0
        self.paired: list[bool] = []  # per sample: its F/T record is the plant's same sample
        self._seq = 0
        self._last: ml.State | None = None
        self._last_wall: float | None = None
        self._got_wall = 0.0
        self._t0 = 0.0

    @property
    def sample_time_s(self) -> float:
        return float(self.info.get("sample_time_s", 1e-3))

    @property
    def counts_per_rev(self) -> int:
        return int(self.info.get("counts_per_rev", 1))

    def query(self, *, timeout_s: float = 2.0) -> dict[str, Any]:
        """What the plant says it is (sample time, counts per revolution, its scenario)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect(self.motor_address)
        sock.settimeout(0.2)
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                sock.send(ml.pack_query())
                try:
                    msg = ml.decode(sock.recv(65536))
                except (TimeoutError, ConnectionRefusedError):
                    continue
                if msg is not None and msg[0] == "FAI1":
                    assert isinstance(msg[1], dict)
                    return msg[1]
        finally:
            sock.close()
        raise HilError(f"the plant at {self.host}:{self.motor_address[1]} does not answer")

    def reset(self) -> Sample:
        """Start streaming, say hello (the plant starts a run at 0) and return sample 0."""
        self.close()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._sock.connect(self.motor_address)
        self.sensor.start()
        deadline = time.monotonic() + 2.0
        self._sock.settimeout(0.2)
        self.info = {}  # every run starts with a hello
        while not self.info:
            if time.monotonic() > deadline:
                raise HilError(f"the plant at {self.host}:{self.motor_address[1]} does not answer")
            self._sock.send(ml.pack_hello())
            try:
                msg = ml.decode(self._sock.recv(65536))
            except (TimeoutError, ConnectionRefusedError):
                continue
            if msg is not None and msg[0] == "FAI1":
                self.info = msg[1]  # type: ignore[assignment]
        self._last = None
        self._silent, self.link_fault = 0, None
        self._t0 = time.monotonic()
        return self._next_sample()

    def step(self, voltage_azimuth_v: float, voltage_elevation_v: float) -> Sample:
        """Send the voltages; return the plant's next sample.

        Parameters
        ----------
        voltage_azimuth_v, voltage_elevation_v : float
            The two motor voltages (V).
        """
        if self._sock is None:
            raise HilError("step() on a closed HilBackend (reset() first)")
        if self._last is not None and self._last.time_s >= self._next_stall:
            assert self._stall is not None
            time.sleep(self._stall[1])
            self._next_stall += self._stall[0]
        now = time.monotonic()
        self.compute_s.append(now - self._got_wall)
        self._seq += 1
        self._sock.send(
            ml.pack_command(ml.Command(self._seq, voltage_azimuth_v, voltage_elevation_v))
        )
        return self._next_sample()

    def _next_sample(self) -> Sample:
        assert self._sock is not None
        state: ml.State | None = None
        while True:
            # Wait for a state, then take whatever else is queued without waiting (a socket
            # with a timeout polls even with MSG_DONTWAIT: drain it in non-blocking mode).
            self._sock.settimeout(STATE_TIMEOUT_S if state is None else 0.0)
            try:
                data = self._sock.recv(65536)
            except (TimeoutError, BlockingIOError):
                if state is not None:
                    break
                return self._lost(f"sent no state for {STATE_TIMEOUT_S * 1e3:g} ms")
            except ConnectionRefusedError:  # the plant's port is closed: it is gone
                return self._lost("refuses (its port is closed)")
            msg = ml.decode(data)
            if msg is None or msg[0] != "FAS1":
                continue
            s = msg[1]
            assert isinstance(s, ml.State)
            if self._last is not None and s.sample <= self._last.sample:
                continue
            state = s
        wall = time.monotonic()
        if self._last is not None and self._last_wall is not None:
            self.stats.add(wall - self._last_wall, state.sample - self._last.sample > 1)
        self._last, self._last_wall, self._got_wall = state, wall, wall
        ft = self._pair(state)
        counts = (int(state.counts[0]), int(state.counts[1]))
        return Sample(state.time_s, counts, ft)

    def _lost(self, seen: str) -> Sample:
        t = self._last.time_s if self._last is not None else 0.0
        why = f"the plant at {self.host} {seen} (at t = {t:.3f} s)"
        self.link_fault = ("plant", why)
        raise LinkLostError("plant", why)

    def _sensor_health(self, fresh: bool, state: ml.State, seen: str) -> None:
        """Count the ticks without a new, fault-free record; past the limit the sensor's
        link is lost (noted once, for the run's end)."""
        self._silent = 0 if fresh else self._silent + 1
        if self._silent > self._max_silent and self.link_fault is None:
            self.link_fault = (
                "sensor",
                f"the Net F/T at {self.host}: {seen} for {self._silent} ticks "
                f"(at t = {state.time_s:.3f} s; at most {self._max_silent} allowed)",
            )

    def _tick_head(self, state: ml.State) -> tuple[float, ...]:
        last = self.compute_s[-1] if self.compute_s else math.nan
        return (state.time_s, state.sample, *state.counts, self._got_wall - self._t0, last)

    def _pair(self, state: ml.State) -> tuple[float, float, float, float, float, float]:
        end = time.monotonic() + PAIR_WAIT_S
        while True:  # the F/T record of this sample may trail its state by a little
            newest = self.sensor.newest_ft_sequence()
            ahead = None if newest is None else (newest - state.tick) & 0xFFFFFFFF
            if (ahead is not None and ahead < 0x80000000) or time.monotonic() > end:
                break
            time.sleep(2e-5)  # let the receive thread have the interpreter (and the CPU)
        if ahead is None or ahead >= 0x80000000:
            self.unpaired += 1
        self.paired.append(ahead == 0)
        try:
            r = self.sensor.read()
        except NetFTError as exc:
            self.sensor_faults += 1
            self._sensor_health(False, state, str(exc).split(": ", 1)[-1])
            self.raw.append((*self._tick_head(state), math.nan, *NAN6))
            return NAN6
        self._sensor_health(r.fresh, state, "no new record")
        self.sensor_age_s.append(r.age_s)
        self.raw.append((*self._tick_head(state), r.rdt_sequence, *r.counts))
        f = r.ft
        return (float(f[0]), float(f[1]), float(f[2]), float(f[3]), float(f[4]), float(f[5]))

    def timing(self) -> dict[str, float | int]:
        """The loop's timing and the sensor's losses, for the run summary."""
        out: dict[str, float | int] = dict(self.stats.summary())
        age = np.asarray(self.sensor_age_s) * 1e3
        out.update(
            sensor_records_lost=self.sensor.lost,
            sensor_records_out_of_order=self.sensor.out_of_order,
            sensor_reads_stale=self.sensor.stale,
            sensor_faults=self.sensor_faults,
            sensor_unpaired=self.unpaired,
            sensor_age_p99_ms=float(np.percentile(age, 99)) if age.size else math.nan,
            compute_p99_us=float(np.percentile(np.asarray(self.compute_s) * 1e6, 99))
            if self.compute_s
            else math.nan,
        )
        return out

    def close(self) -> None:
        """Both motors at 0 V (bye, and the plant's watchdog if it is lost), stop streaming."""
        if self._sock is not None:
            for _ in range(3):
                try:
                    self._sock.send(ml.pack_command(ml.Command(self._seq + 1, 0.0, 0.0)))
                    self._sock.send(ml.pack_bye())
                except OSError:
                    break
            self._sock.close()
            self._sock = None
        self.sensor.close()

    def fetch_truth(self, *, timeout_s: float = 5.0) -> dict[str, np.ndarray]:
        """Simulation only: the served twin's ground truth of the last run (arrays by name)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect(self.motor_address)
        sock.settimeout(0.2)
        chunks: dict[int, bytes] = {}
        total: int | None = None
        deadline = time.monotonic() + timeout_s
        try:
            while total is None or len(chunks) < total:
                if time.monotonic() > deadline:
                    raise HilError(f"the plant at {self.host} did not send its ground truth")
                want = next(i for i in range(total or 1) if i not in chunks)
                sock.send(ml.pack_truth_request(want))
                try:
                    msg = ml.decode(sock.recv(65536))
                except TimeoutError:
                    continue
                if msg is not None and msg[0] == "FAD1" and isinstance(msg[1], tuple):
                    chunk, n, payload = msg[1]
                    total = int(n)
                    chunks[int(chunk)] = bytes(payload)
        finally:
            sock.close()
        with np.load(io.BytesIO(b"".join(chunks[i] for i in range(total)))) as npz:
            return {k: npz[k] for k in npz.files}
