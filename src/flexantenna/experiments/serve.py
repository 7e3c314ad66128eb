"""``flexantenna twin serve``: the twin as hardware, in its own process, in real time.

Every sample time (absolute deadlines, :class:`~flexantenna.rig.rtloop.DeadlineTimer`) the
server reads the motor link, steps the twin with the newest voltages when a run is on,
sends the motor state to the controller and the F/T sample to the Net F/T client.  At rest
(no run) the twin is not stepped but its sensor keeps streaming, as a box does.  A hello
starts a run at time 0 (the twin reset); a bye, or the watchdog (no command for 50 ms:
zero volts, and the run ends after a second of silence), ends it; the ground truth of the
last run is then served in chunks on request (simulation only).
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import signal
import socket
import threading
from dataclasses import asdict
from typing import Any

import numpy as np

from ..control.settings import Axis
from ..params import SystemParams
from ..rig import motorlink as ml
from ..rig.netft import NetFTConfig
from ..rig.netft_box import NetFTBox
from ..rig.rtloop import DeadlineTimer, realtime
from ..twin import DigitalTwin, GroundTruth, place_cylinder
from .scenario import Scenario

__all__ = ["SERVED_NETFT", "TwinServer", "truth_from_arrays", "truth_to_bytes"]

logger = logging.getLogger(__name__)

SERVED_NETFT = NetFTConfig(counts_per_force=1e6, counts_per_torque=1e6, force_units="N",
                           torque_units="N-mm")  # fmt: skip
"""The served box reports in N and N mm (as many boxes are set up), 1e6 counts per unit."""
SILENT_END_S = 1.0
"""A run whose controller has been silent this long is over."""


def truth_to_bytes(truth: GroundTruth) -> bytes:
    """The ground truth as one ``.npz`` (``first_contact_s`` NaN where there was none)."""
    arrays = {k: np.asarray(v) for k, v in asdict(truth).items() if k != "first_contact_s"}
    first = [math.nan if t is None else t for t in truth.first_contact_s]
    buf = io.BytesIO()
    arrays["first_contact_s"] = np.asarray(first)
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def truth_from_arrays(a: dict[str, np.ndarray]) -> GroundTruth:
    """The inverse of :func:`truth_to_bytes` (after :meth:`HilBackend.fetch_truth`)."""
    first = tuple(None if not math.isfinite(t) else float(t) for t in a["first_contact_s"])
    return GroundTruth(
        time_s=a["time_s"],
        motor_angle_rad=a["motor_angle_rad"],
        in_contact=a["in_contact"].astype(bool),
        contact_force_n=a["contact_force_n"],
        contact_force_mean_n=a["contact_force_mean_n"],
        contact_point_m=a["contact_point_m"],
        tip_deflection_m=a["tip_deflection_m"],
        coupling_torque_nm=a["coupling_torque_nm"],
        first_contact_s=(first[0], first[1]),
    )


class TwinServer:
    """The twin behind a Net F/T box and the motor link.

    Parameters
    ----------
    params : SystemParams
        The robot and its twin.
    scenario : Scenario
        Where the object stands (as ``run`` places it) and the sensor's seed.
    host : str
        Address to bind (loopback by default).
    rdt_port, http_port, motor_port : int
        Ports; 0 picks free ones.
    with_object : bool
        Place the scenario's object (False: free sweeps, for calibration).

    Attributes
    ----------
    drop_commands : float
        Fault injection: the fraction of motor commands ignored (a lossy motor link; the
        plant holds the last voltages it got, and its watchdog zeroes them after 50 ms
        without one).
    """

    def __init__(
        self,
        params: SystemParams,
        scenario: Scenario,
        *,
        host: str = "127.0.0.1",
        rdt_port: int = 0,
        http_port: int = 0,
        motor_port: int = 0,
        with_object: bool = True,
    ) -> None:
        self.params = params
        self.scenario = scenario
        axis: Axis = scenario.axis
        obj = place_cylinder(params, axis, scenario.contact_nd, theta_e_rad=scenario.theta_e_rad)
        # Every mode computed now: a sample that enters a new one (an impact) would build
        # its matrix exponentials inside the real-time loop.
        self.twin = DigitalTwin(
            params, [obj] if with_object else [], seed=scenario.seed, precompute_modes=True
        )
        self.with_object = with_object
        self.box = NetFTBox(SERVED_NETFT, host=host, rdt_port=rdt_port, http_port=http_port)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, motor_port))
        self._sock.setblocking(False)
        self.host = host
        self.motor_port = int(self._sock.getsockname()[1])
        self.malformed = 0
        self.drop_commands = 0.0
        self.commands_dropped = 0
        self._drop_rng = np.random.default_rng(scenario.seed)
        self.runs = 0
        self.stop = threading.Event()
        self._client: tuple[str, int] | None = None
        self._volts = (0.0, 0.0)
        self._seq = 0
        self._last_command = 0.0
        self._watchdog = False
        self._sample = self.twin.reset()
        self._truth: bytes | None = None
        self.timer = DeadlineTimer(params.control.sample_time_s, realign=True)

    def ports(self) -> dict[str, Any]:
        """The bound ports (the first line ``twin serve`` prints)."""
        return {
            "host": self.host,
            "rdt_port": self.box.rdt_port,
            "http_port": self.box.http_port,
            "motor_port": self.motor_port,
            "sample_time_s": self.params.control.sample_time_s,
        }

    def _info(self) -> dict[str, Any]:
        return {
            "sample_time_s": self.params.control.sample_time_s,
            "counts_per_rev": self.twin.counts_per_rev,
            "scenario": dataclasses.asdict(self.scenario) if self.with_object else None,
            "twin": True,
        }

    def _poll(self, now: float) -> None:
        while True:
            try:
                data, address = self._sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            msg = ml.decode(data)
            if msg is None:
                self.malformed += 1
                continue
            tag, body = msg
            if tag == "FAH1":
                if self._client != address:  # a new run (a repeated hello is the same one)
                    self._sample = self.twin.reset()
                    self._client, self._seq, self._volts = address, 0, (0.0, 0.0)
                    self._last_command, self._watchdog, self._truth = now, False, None
                    logger.info("run started by %s:%d", *address)
                self._sock.sendto(ml.pack_info(self._info()), address)
            elif tag == "FAQ1":
                self._sock.sendto(ml.pack_info(self._info()), address)
            elif tag == "FAC1" and address == self._client:
                assert isinstance(body, ml.Command)
                if self.drop_commands and self._drop_rng.random() < self.drop_commands:
                    self.commands_dropped += 1  # (fault injection: a lossy motor link)
                    continue
                if body.seq > self._seq and math.isfinite(body.volts_az + body.volts_el):
                    self._seq, self._volts = body.seq, (body.volts_az, body.volts_el)
                    self._last_command, self._watchdog = now, False
                elif not math.isfinite(body.volts_az + body.volts_el):
                    self.malformed += 1
            elif tag == "FAB1" and address == self._client:
                self._end_run("bye")
            elif tag == "FAT1" and self._truth is not None:
                assert isinstance(body, int)
                n = max(1, math.ceil(len(self._truth) / ml.CHUNK_BYTES))
                if 0 <= body < n:
                    part = self._truth[body * ml.CHUNK_BYTES : (body + 1) * ml.CHUNK_BYTES]
                    self._sock.sendto(ml.pack_truth_chunk(body, n, part), address)
            elif tag not in ("FAC1", "FAB1", "FAT1", "FAQ1"):
                self.malformed += 1

    def _end_run(self, why: str) -> None:
        self._client, self._volts = None, (0.0, 0.0)
        self._truth = truth_to_bytes(self.twin.ground_truth())
        self.runs += 1
        logger.info("run %d ended (%s) at t = %.3f s", self.runs, why, self._sample.time_s)

    def stats(self) -> dict[str, Any]:
        """What the server did (the last line ``twin serve`` prints)."""
        return {
            "runs": self.runs,
            "motor_malformed": self.malformed,
            "motor_commands_dropped": self.commands_dropped,
            "rdt_malformed": self.box.malformed,
            "rdt_records_sent": self.box.sent,
            "plant_late_ticks": self.timer.stats.late_ticks,
        }

    def serve(
        self,
        *,
        max_runs: int | None = None,
        linger_s: float = 10.0,
        priority: int | None = None,
        lock_memory: bool = False,
    ) -> None:
        """Serve until :attr:`stop` is set, or ``max_runs`` runs are over and their truth has
        been left ``linger_s`` seconds to be fetched.

        Parameters
        ----------
        max_runs : int or None
            Exit after this many runs (None: until stopped).
        linger_s : float
            How long the last truth stays served (s).
        priority : int, optional
            ``SCHED_FIFO`` priority to ask for (:func:`~flexantenna.rig.rtloop.realtime`).
        lock_memory : bool
            Ask for ``mlockall``.
        """
        tick = 0
        ended_at: float | None = None
        with realtime(priority=priority, lock_memory=lock_memory) as notes:
            for note in notes:
                logger.warning("real time: %s", note)
            while not self.stop.is_set():
                now = self.timer.wait()
                self._poll(now)
                if self._client is not None:
                    if now - self._last_command > ml.WATCHDOG_S and not self._watchdog:
                        self._volts, self._watchdog = (0.0, 0.0), True
                        logger.warning("watchdog: no command for %g ms, 0 V", ml.WATCHDOG_S * 1e3)
                    if now - self._last_command > SILENT_END_S:
                        self._end_run("controller silent")
                if self._client is not None:
                    self._sample = self.twin.step(*self._volts)
                # The F/T record goes first, so that it is there when the state arrives.
                self.box.publish(self._sample.ft, tick)
                if self._client is not None:
                    k = round(self._sample.time_s / self.twin.sample_time_s)
                    flags = ml.FLAG_WATCHDOG if self._watchdog else 0
                    counts = self._sample.encoder_counts
                    state = ml.State(k, tick, self._seq, counts, self._sample.time_s, flags)
                    try:
                        self._sock.sendto(ml.pack_state(state), self._client)
                    except OSError:
                        pass
                tick += 1
                if max_runs is not None and self.runs >= max_runs:
                    ended_at = now if ended_at is None else ended_at
                    if now - ended_at > linger_s:
                        break

    def close(self) -> None:
        """Release the sockets."""
        self.box.close()
        self._sock.close()


def install_stop_signals(server: TwinServer) -> None:
    """SIGINT and SIGTERM end :meth:`TwinServer.serve` cleanly."""

    def handler(signum: int, frame: object) -> None:
        server.stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def serve_until_done(server: TwinServer, max_runs: int | None, **realtime: Any) -> None:
    """Serve, then close (used by the command line).

    Parameters
    ----------
    server : TwinServer
        The server.
    max_runs : int or None
        Exit after this many runs.
    **realtime
        ``priority`` and ``lock_memory`` for :meth:`TwinServer.serve`.
    """
    install_stop_signals(server)
    try:
        server.serve(max_runs=max_runs, **realtime)
    finally:
        server.close()
