"""A Net F/T box on this machine: the RDT server and the ``netftapi2.xml`` page, fed one
F/T sample at a time (by the served twin, ``flexantenna twin serve``).

It speaks the protocol of :mod:`.netft` as a box does: a real-time streaming request from
a client starts a stream of records to that client's address (``sample_count`` records, or
until a stop; 0 is endless), the software-bias command zeroes the readings at the sample it
arrives, and every request that is not 8 bytes with the ``0x1234`` header is ignored and
counted.  Buffered streaming sends ``buffer_records`` records per datagram.  Records count
``rdt_sequence`` from 1 per stream; ``ft_sequence`` is the sample.
"""

from __future__ import annotations

import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
from numpy.typing import NDArray

from .netft import (
    CMD_BIAS,
    CMD_BUFFERED,
    CMD_REALTIME,
    CMD_STOP,
    NetFTConfig,
    RdtRecord,
    pack_record,
    unpack_request,
)

__all__ = ["NetFTBox"]

_INT32 = (-(2**31), 2**31 - 1)


class NetFTBox:
    """The RDT and HTTP sides of a served Net F/T box.

    Parameters
    ----------
    config : NetFTConfig
        Counts per unit and the units it reports in.
    host : str
        Address to bind (loopback unless told otherwise).
    rdt_port, http_port : int
        Ports to bind; 0 picks free ones (see :attr:`rdt_port`, :attr:`http_port`).
    buffer_records : int
        Records per datagram in buffered streaming (``0x0003``; a box's ``comrdtbsiz``).
    """

    def __init__(
        self,
        config: NetFTConfig,
        *,
        host: str = "127.0.0.1",
        rdt_port: int = 0,
        http_port: int = 0,
        buffer_records: int = 10,
    ) -> None:
        self.config = config
        self.buffer_records = buffer_records
        self._buffered = False
        self._batch: list[bytes] = []
        self._per_count = config.si_per_count()
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._udp.bind((host, rdt_port))
        self._udp.setblocking(False)
        self.rdt_port = int(self._udp.getsockname()[1])
        xml = config.to_xml().encode()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                if self.path.split("?")[0] != "/netftapi2.xml":
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "text/xml")
                self.send_header("Content-Length", str(len(xml)))
                self.end_headers()
                self.wfile.write(xml)

            def log_message(self, format: str, *args: object) -> None:
                return

        self._http = ThreadingHTTPServer((host, http_port), Handler)
        self._http.daemon_threads = True
        self.http_port = int(self._http.server_address[1])
        self._http_thread = threading.Thread(
            target=self._http.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )
        self._http_thread.start()
        self._client: tuple[str, int] | None = None
        self._remaining = 0  # records left in the stream; -1: endless
        self._rdt_sequence = 0
        self._bias_counts = np.zeros(6)
        self._bias_pending = False
        self.malformed = 0
        self.sent = 0
        self.drop: float = 0.0  # fraction of records not sent (fault injection)
        self._rng = np.random.default_rng(0)

    def _poll_requests(self) -> None:
        while True:
            try:
                data, address = self._udp.recvfrom(64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            request = unpack_request(data)
            if request is None:
                self.malformed += 1
                continue
            command, count = request
            if command in (CMD_REALTIME, CMD_BUFFERED):
                self._client, self._remaining, self._rdt_sequence = address, count or -1, 0
                self._buffered, self._batch = command == CMD_BUFFERED, []
            elif command == CMD_STOP:
                self._client, self._remaining = None, 0
            elif command == CMD_BIAS:
                self._bias_pending = True
            else:
                self.malformed += 1

    def publish(self, ft_si: NDArray[np.float64] | tuple[float, ...], ft_sequence: int) -> None:
        """Take one sample (N, N m) and send it to the streaming client, if any.

        Parameters
        ----------
        ft_si : array_like, shape (6,)
            Fx, Fy, Fz (N), Tx, Ty, Tz (N m).
        ft_sequence : int
            The sample's number (the record's ``ft_sequence``).
        """
        self._poll_requests()
        counts = np.asarray(ft_si, dtype=float) / self._per_count
        if self._bias_pending:
            self._bias_counts = counts.copy()
            self._bias_pending = False
        if self._client is None or self._remaining == 0:
            return
        raw = np.clip(np.rint(counts - self._bias_counts), *_INT32).astype(np.int64)
        self._rdt_sequence += 1
        if self._remaining > 0:
            self._remaining -= 1
        if self.drop > 0 and self._rng.random() < self.drop:
            return  # lost on the wire: the client sees a gap in rdt_sequence
        c = tuple(int(v) for v in raw)
        record = RdtRecord(self._rdt_sequence, ft_sequence & 0xFFFFFFFF, 0, c)  # type: ignore[arg-type]
        self._batch.append(pack_record(record))
        if self._buffered and len(self._batch) < self.buffer_records and self._remaining != 0:
            return
        try:
            self._udp.sendto(b"".join(self._batch), self._client)
            self.sent += len(self._batch)
        except OSError:
            pass  # the client went away; a real box does not notice either
        self._batch = []

    def close(self) -> None:
        """Stop both servers; idempotent."""
        if self._udp.fileno() >= 0:
            self._http.shutdown()
            self._http.server_close()
            self._udp.close()
