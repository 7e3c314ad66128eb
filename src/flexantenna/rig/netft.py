"""ATI Net F/T: the RDT protocol over UDP and the box's ``netftapi2.xml``, and a client with
latest-sample semantics for a control loop.

The wire format (ATI's Net F/T manual, "Raw Data Transfer"): every number is big-endian.

* A request to UDP port 49152 is 8 bytes: ``uint16 0x1234, uint16 command, uint32
  sample_count`` (0: stream until told to stop).  Commands: stop ``0x0000``, real-time
  streaming ``0x0002``, buffered streaming ``0x0003``, software bias ``0x0042``.
* A record is 36 bytes: ``uint32 rdt_sequence, uint32 ft_sequence, uint32 status`` and six
  ``int32`` counts ``Fx, Fy, Fz, Tx, Ty, Tz``.  Force = counts / counts-per-force, torque =
  counts / counts-per-torque, in the units the box is configured for.
* ``http://HOST/netftapi2.xml`` gives ``cfgcpf`` and ``cfgcpt`` (counts per unit) and the
  units, as text (``scfgfu``, ``scfgtu``: "N", "N-mm", ...) or as ATI's codes
  (``cfgfu``, ``cfgtu``).

The protocol is implemented here rather than through ``pynetft``: a control loop needs each
record's age, the sequence gaps and the status word, which that package does not expose,
and the format is 44 bytes of ``struct`` (``docs/hardware.md``).
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
import urllib.request
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import UserError

__all__ = [
    "CMD_BIAS",
    "CMD_BUFFERED",
    "CMD_REALTIME",
    "CMD_STOP",
    "FORCE_UNITS_N",
    "RDT_PORT",
    "RECORD_BYTES",
    "TORQUE_UNITS_NM",
    "NetFTClient",
    "NetFTConfig",
    "NetFTError",
    "RdtRecord",
    "Reading",
    "pack_record",
    "pack_request",
    "unpack_record",
    "unpack_request",
]

RDT_PORT = 49152
HEADER = 0x1234
CMD_STOP, CMD_REALTIME, CMD_BUFFERED, CMD_BIAS = 0x0000, 0x0002, 0x0003, 0x0042
_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">IIIiiiiii")
RECORD_BYTES = _RECORD.size  # 36

FORCE_UNITS_N = {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605, "lb": 4.4482216152605,
                 "klbf": 4448.2216152605, "klb": 4448.2216152605, "kgf": 9.80665,
                 "kg": 9.80665, "gf": 9.80665e-3, "g": 9.80665e-3}  # fmt: skip
"""Newtons per unit of force, by the names a Net F/T box or a ``.cal`` file uses."""
TORQUE_UNITS_NM = {"N-m": 1.0, "Nm": 1.0, "N-mm": 1e-3, "Nmm": 1e-3, "kN-m": 1e3,
                   "kNm": 1e3, "lbf-in": 0.1129848290276167, "in-lb": 0.1129848290276167,
                   "lb-in": 0.1129848290276167, "in-lbf": 0.1129848290276167,
                   "lbf-ft": 1.3558179483314, "ft-lb": 1.3558179483314, "lb-ft": 1.3558179483314,
                   "kgf-cm": 0.0980665, "kg-cm": 0.0980665, "kgcm": 0.0980665}  # fmt: skip
"""Newton metres per unit of torque."""
_FORCE_CODES = {1: "lbf", 2: "N", 3: "klbf", 4: "kN", 5: "kgf", 6: "gf"}
_TORQUE_CODES = {1: "lbf-in", 2: "lbf-ft", 3: "N-m", 4: "N-mm", 5: "kgf-cm", 6: "kN-m"}


class NetFTError(UserError):
    """The Net F/T box cannot be used: unreachable, silent, misconfigured or faulted."""


def pack_request(command: int, sample_count: int = 0) -> bytes:
    """The 8-byte RDT request.

    Parameters
    ----------
    command : int
        ``CMD_*``.
    sample_count : int
        Records to stream (0: until stopped).
    """
    return _REQUEST.pack(HEADER, command, sample_count)


def unpack_request(data: bytes) -> tuple[int, int] | None:
    """``(command, sample_count)`` of a request, or None if it is not one."""
    if len(data) != _REQUEST.size:
        return None
    header, command, count = _REQUEST.unpack(data)
    return (command, count) if header == HEADER else None


@dataclass(frozen=True, slots=True)
class RdtRecord:
    """One RDT record as received (counts)."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def pack_record(record: RdtRecord) -> bytes:
    """The 36-byte RDT record."""
    return _RECORD.pack(record.rdt_sequence, record.ft_sequence, record.status, *record.counts)


def unpack_record(data: bytes) -> RdtRecord | None:
    """The record in ``data``, or None if it is not 36 bytes."""
    if len(data) != RECORD_BYTES:
        return None
    v = _RECORD.unpack(data)
    return RdtRecord(v[0], v[1], v[2], (v[3], v[4], v[5], v[6], v[7], v[8]))


@dataclass(frozen=True)
class NetFTConfig:
    """What a box's ``netftapi2.xml`` says: counts per unit and the units.

    Attributes
    ----------
    counts_per_force, counts_per_torque : float
        Counts per unit of force and of torque (``cfgcpf``, ``cfgcpt``).
    force_units, torque_units : str
        Their units (keys of :data:`FORCE_UNITS_N`, :data:`TORQUE_UNITS_NM`).
    """

    counts_per_force: float
    counts_per_torque: float
    force_units: str = "N"
    torque_units: str = "N-m"

    def __post_init__(self) -> None:
        for name in ("counts_per_force", "counts_per_torque"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise NetFTError(f"netftapi2.xml: {name}={value!r} must be a number > 0")
        if self.force_units not in FORCE_UNITS_N:
            raise NetFTError(
                f"netftapi2.xml: force units {self.force_units!r} unknown "
                f"(one of {', '.join(FORCE_UNITS_N)})"
            )
        if self.torque_units not in TORQUE_UNITS_NM:
            raise NetFTError(
                f"netftapi2.xml: torque units {self.torque_units!r} unknown "
                f"(one of {', '.join(TORQUE_UNITS_NM)})"
            )

    def si_per_count(self) -> NDArray[np.float64]:
        """N (three forces) and N m (three torques) per count."""
        f = FORCE_UNITS_N[self.force_units] / self.counts_per_force
        t = TORQUE_UNITS_NM[self.torque_units] / self.counts_per_torque
        return np.array([f, f, f, t, t, t])

    def to_xml(self) -> str:
        """The document a box serves (the fields this project reads, in ATI's names)."""
        f_code = {v: k for k, v in _FORCE_CODES.items()}.get(self.force_units, 2)
        t_code = {v: k for k, v in _TORQUE_CODES.items()}.get(self.torque_units, 3)
        return (
            '<?xml version="1.0" encoding="utf-8"?>\n<netft>\n'
            f"<cfgcpf>{self.counts_per_force:g}</cfgcpf>\n"
            f"<cfgcpt>{self.counts_per_torque:g}</cfgcpt>\n"
            f"<cfgfu>{f_code}</cfgfu>\n<cfgtu>{t_code}</cfgtu>\n"
            f"<scfgfu>{self.force_units}</scfgfu>\n<scfgtu>{self.torque_units}</scfgtu>\n"
            "<comrdte>Enabled</comrdte>\n<comrdtrate>1000</comrdtrate>\n</netft>\n"
        )

    @classmethod
    def from_xml(cls, text: str | bytes, *, source: str = "netftapi2.xml") -> NetFTConfig:
        """Read the document; the message names ``source`` and the field that is wrong.

        Parameters
        ----------
        text : str or bytes
            The XML.
        source : str
            Where it came from (for messages).
        """
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            raise NetFTError(f"{source}: not XML ({exc})") from None
        fields = {el.tag.rsplit("}", 1)[-1].lower(): (el.text or "").strip() for el in root.iter()}

        def number(name: str) -> float:
            if name not in fields:
                raise NetFTError(f"{source}: no <{name}> (counts per unit)")
            try:
                return float(fields[name])
            except ValueError:
                raise NetFTError(
                    f"{source}: <{name}>{fields[name]}</{name}> is not a number"
                ) from None

        def units(text_key: str, code_key: str, codes: dict[int, str], default: str) -> str:
            if fields.get(text_key):
                return fields[text_key]
            if fields.get(code_key, "").isdigit() and int(fields[code_key]) in codes:
                return codes[int(fields[code_key])]
            return default

        return cls(
            number("cfgcpf"),
            number("cfgcpt"),
            units("scfgfu", "cfgfu", _FORCE_CODES, "N"),
            units("scfgtu", "cfgtu", _TORQUE_CODES, "N-m"),
        )

    @classmethod
    def fetch(cls, host: str, port: int = 80, *, timeout_s: float = 2.0) -> NetFTConfig:
        """Read ``http://host:port/netftapi2.xml``.

        Parameters
        ----------
        host : str
            The box.
        port : int
            Its HTTP port.
        timeout_s : float
            Give up after this long (s).
        """
        url = f"http://{host}:{port}/netftapi2.xml"
        try:
            with urllib.request.urlopen(url, timeout=timeout_s) as response:
                return cls.from_xml(response.read(), source=url)
        except OSError as exc:
            raise NetFTError(f"{url}: cannot read the Net F/T configuration ({exc})") from None


@dataclass(frozen=True, slots=True)
class Reading:
    """The newest record, in SI and in the project's sensor frame.

    Attributes
    ----------
    ft : ndarray, shape (6,)
        Fx, Fy, Fz (N), Tx, Ty, Tz (N m).
    counts : tuple of int
        The six channels as received.
    rdt_sequence, ft_sequence, status : int
        As received.
    age_s : float
        Time since it arrived (s).
    fresh : bool
        False if no new record arrived since the previous read (the same record again).
    """

    ft: NDArray[np.float64]
    counts: tuple[int, int, int, int, int, int]
    rdt_sequence: int
    ft_sequence: int
    status: int
    age_s: float
    fresh: bool


class NetFTClient:
    """Stream a Net F/T box and give a control loop its newest record.

    A receive thread takes every record as it arrives and keeps the newest (by
    ``rdt_sequence``), with its arrival time; :meth:`read` returns it with its age.  The
    client counts records lost (gaps in ``rdt_sequence``), out of order (older than the
    newest, dropped) and stale reads (no new record since the last read), and malformed
    datagrams.  A nonzero status word is a sensor fault, not a number: :meth:`read` raises.

    Parameters
    ----------
    host : str
        The box (or a served twin).
    config : NetFTConfig
        Counts per unit and units (:meth:`NetFTConfig.fetch`).
    rdt_port : int
        Its RDT port (49152 on a box).
    rotation : array_like, shape (3, 3), optional
        From the box's frame to the project's sensor frame (applied to force and torque).
    timeout_s : float
        :meth:`start` and :meth:`read` give up when no record has come for this long.
    """

    def __init__(
        self,
        host: str,
        config: NetFTConfig,
        *,
        rdt_port: int = RDT_PORT,
        rotation: NDArray[np.float64] | None = None,
        timeout_s: float = 0.1,
    ) -> None:
        self.address = (host, rdt_port)
        self.config = config
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
            raise NetFTError(f"Net F/T rotation must be a 3 x 3 rotation matrix, not {rot!r}")
        self._transform = np.zeros((6, 6))
        self._transform[:3, :3] = rot
        self._transform[3:, 3:] = rot
        self._scale = config.si_per_count()
        self.timeout_s = timeout_s
        self.lost = self.out_of_order = self.stale = self.malformed = self.received = 0
        self._lock = threading.Lock()
        self._latest: RdtRecord | None = None
        self._arrived = 0.0
        self._read_seq: int | None = None
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def start(self, *, buffered: bool = False) -> None:
        """Ask for streaming and wait for the first record.

        Parameters
        ----------
        buffered : bool
            Buffered streaming (several records per datagram: for logging) instead of
            real-time (one per datagram: for a control loop).
        """
        if self._sock is not None:
            return
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._sock.settimeout(0.05)
        self._sock.connect(self.address)
        self._stop.clear()
        self._thread = threading.Thread(target=self._receive, name="netft-rdt", daemon=True)
        self._thread.start()
        self._send(CMD_BUFFERED if buffered else CMD_REALTIME, 0)
        deadline = time.monotonic() + max(self.timeout_s, 1.0)
        while self._latest is None:
            if time.monotonic() > deadline:
                self.close()
                raise NetFTError(
                    f"Net F/T at {self.address[0]}:{self.address[1]}: no RDT record within "
                    f"{max(self.timeout_s, 1.0):g} s of asking for streaming"
                )
            time.sleep(0.001)

    def bias(self) -> None:
        """Send the software bias command (the box zeroes its readings)."""
        self._send(CMD_BIAS, 0)

    def _send(self, command: int, count: int) -> None:
        assert self._sock is not None
        try:
            self._sock.send(pack_request(command, count))
        except OSError as exc:
            raise NetFTError(f"Net F/T at {self.address[0]}: cannot send ({exc})") from None

    def _receive(self) -> None:
        sock = self._sock
        assert sock is not None
        while not self._stop.is_set():
            try:
                data = sock.recv(2048)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.001)  # ICMP port unreachable until the box answers
                continue
            now = time.monotonic()
            n = len(data) // RECORD_BYTES if len(data) % RECORD_BYTES == 0 else 0
            with self._lock:
                if n == 0:
                    self.malformed += 1
                    continue
                for i in range(n):  # one record, or a buffered stream's several
                    self._take(unpack_record(data[i * RECORD_BYTES : (i + 1) * RECORD_BYTES]), now)

    def _take(self, record: RdtRecord | None, now: float) -> None:
        assert record is not None
        self.received += 1
        latest = self._latest
        if latest is not None:
            gap = (record.rdt_sequence - latest.rdt_sequence) & 0xFFFFFFFF
            if gap == 0 or gap >= 0x80000000:  # repeated or older: out of order
                self.out_of_order += 1
                return
            self.lost += gap - 1
        self._latest, self._arrived = record, now

    def newest_ft_sequence(self) -> int | None:
        """``ft_sequence`` of the newest record (None before the first), without reading it."""
        with self._lock:
            return None if self._latest is None else self._latest.ft_sequence

    def read(self) -> Reading:
        """The newest record; raises :class:`NetFTError` on a timeout or a fault status."""
        with self._lock:
            record, arrived = self._latest, self._arrived
        now = time.monotonic()
        if record is None or now - arrived > self.timeout_s:
            raise NetFTError(
                f"Net F/T at {self.address[0]}: no record for {self.timeout_s:g} s "
                "(cable, box or network down)"
            )
        if record.status != 0:
            raise NetFTError(
                f"Net F/T at {self.address[0]}: status word 0x{record.status:08x} "
                "(a fault of the box or the transducer)"
            )
        fresh = record.rdt_sequence != self._read_seq
        if not fresh:
            self.stale += 1
        self._read_seq = record.rdt_sequence
        ft = self._transform @ (np.asarray(record.counts, dtype=float) * self._scale)
        return Reading(
            ft, record.counts, record.rdt_sequence, record.ft_sequence, 0, now - arrived, fresh
        )

    def close(self) -> None:
        """Stop the stream and the thread; idempotent."""
        if self._sock is None:
            return
        try:
            self._sock.send(pack_request(CMD_STOP, 0))
        except OSError:
            pass
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._sock.close()
        self._sock = None
        self._thread = None
