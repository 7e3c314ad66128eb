"""The motor link of a served twin: voltages in, encoder counts out, over UDP.

A small protocol of this project's own (``docs/hardware.md``), network byte order, one
datagram per message, each starting with a 4-byte tag:

=========  ==========================  ===================================================
tag        from                        body
=========  ==========================  ===================================================
``FAQ1``   controller                  query: the reply ``FAI1`` carries a JSON object
                                       (sample time, counts per revolution, the scenario)
``FAH1``   controller                  hello: start a new run at time 0 and stream states
                                       to me; the reply is ``FAI1`` too
``FAC1``   controller                  command: ``uint32 seq, float64 volts_az, volts_el``
``FAS1``   twin                        state, every sample of a run: ``uint32 sample,
                                       uint32 tick, uint32 seq applied, int64 counts_az,
                                       int64 counts_el, float64 time_s, uint8 flags``
``FAB1``   controller                  bye: the run is over, both motors at 0 V
``FAT1``   controller                  simulation only: ``uint32 chunk`` of the run's
                                       ground truth; the reply ``FAD1`` carries ``uint32
                                       chunk, uint32 n_chunks`` and the bytes
=========  ==========================  ===================================================

``tick`` is the twin's free-running sample counter, the ``ft_sequence`` of its Net F/T
records, so a client can pair a state with its F/T sample.  ``flags`` bit 0: the watchdog
zeroed the voltages (no command for 50 ms).  A command older than the last one applied (by
``seq``) is ignored, as is any datagram that is not one of the above (counted).
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CHUNK_BYTES",
    "WATCHDOG_S",
    "Command",
    "State",
    "decode",
    "pack_bye",
    "pack_command",
    "pack_hello",
    "pack_info",
    "pack_query",
    "pack_state",
    "pack_truth_chunk",
    "pack_truth_request",
]

WATCHDOG_S = 0.05
"""No command for this long: the twin's drives go to 0 V."""
CHUNK_BYTES = 32_000
"""Ground-truth bytes per datagram."""

_COMMAND = struct.Struct("!4sIdd")
_STATE = struct.Struct("!4sIIIqqdB")
_CHUNK = struct.Struct("!4sII")
_TRUTH_REQ = struct.Struct("!4sI")
FLAG_WATCHDOG = 1


@dataclass(frozen=True, slots=True)
class Command:
    """Motor voltages from the controller."""

    seq: int
    volts_az: float
    volts_el: float


@dataclass(frozen=True, slots=True)
class State:
    """One sample of the twin's motors."""

    sample: int
    tick: int
    seq_applied: int
    counts: tuple[int, int]
    time_s: float
    flags: int


def pack_hello() -> bytes:
    """Start a run."""
    return b"FAH1"


def pack_query() -> bytes:
    """Ask what the plant is, without starting a run."""
    return b"FAQ1"


def pack_bye() -> bytes:
    """End the run."""
    return b"FAB1"


def pack_command(c: Command) -> bytes:
    """A command datagram."""
    return _COMMAND.pack(b"FAC1", c.seq & 0xFFFFFFFF, c.volts_az, c.volts_el)


def pack_state(s: State) -> bytes:
    """A state datagram."""
    return _STATE.pack(
        b"FAS1", s.sample, s.tick & 0xFFFFFFFF, s.seq_applied, *s.counts, s.time_s, s.flags
    )


def pack_info(info: dict[str, Any]) -> bytes:
    """The reply to a hello."""
    return b"FAI1" + json.dumps(info).encode()


def pack_truth_request(chunk: int) -> bytes:
    """Ask for one chunk of the ground truth."""
    return _TRUTH_REQ.pack(b"FAT1", chunk)


def pack_truth_chunk(chunk: int, n_chunks: int, payload: bytes) -> bytes:
    """One chunk of the ground truth.

    Parameters
    ----------
    chunk : int
        Its index.
    n_chunks : int
        How many there are.
    payload : bytes
        Its bytes.
    """
    return _CHUNK.pack(b"FAD1", chunk, n_chunks) + payload


Message = (
    tuple[str, None]
    | tuple[str, Command]
    | tuple[str, State]
    | tuple[str, dict[str, Any]]
    | tuple[str, tuple[int, int, bytes]]
    | tuple[str, int]
)


def decode(data: bytes) -> Message | None:
    """``(tag, body)`` of a datagram, or None if it is not a message of this protocol."""
    tag = data[:4]
    try:
        if tag in (b"FAH1", b"FAB1", b"FAQ1") and len(data) == 4:
            return tag.decode(), None
        if tag == b"FAC1" and len(data) == _COMMAND.size:
            _, seq, va, ve = _COMMAND.unpack(data)
            return "FAC1", Command(seq, va, ve)
        if tag == b"FAS1" and len(data) == _STATE.size:
            _, sample, tick, seq, ca, ce, t, flags = _STATE.unpack(data)
            return "FAS1", State(sample, tick, seq, (ca, ce), t, flags)
        if tag == b"FAI1":
            info = json.loads(data[4:])
            return ("FAI1", info) if isinstance(info, dict) else None
        if tag == b"FAT1" and len(data) == _TRUTH_REQ.size:
            return "FAT1", _TRUTH_REQ.unpack(data)[1]
        if tag == b"FAD1" and len(data) >= _CHUNK.size:
            _, chunk, n = _CHUNK.unpack(data[: _CHUNK.size])
            return "FAD1", (chunk, n, data[_CHUNK.size :])
    except (struct.error, ValueError, UnicodeDecodeError):
        return None
    return None
