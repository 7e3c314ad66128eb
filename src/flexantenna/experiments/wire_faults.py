"""The fault campaign over the wire: ``flexantenna twin serve`` in a process of its own, the
controller here (:func:`~.hil_run.run_hil`), and the link made to fail.

Each :class:`WireCase` serves the twin with the case's options and, where it has one, acts
on the server a given time after the run began (the server says when: ``run started``):
``SIGKILL`` (the plant gone), ``SIGSTOP`` then ``SIGCONT`` (the plant stalled), or a
controller that stalls.  A run is safe when it ended ``link_lost`` with its summary and raw
log written and the motors commanded to zero (the plant's watchdog does the rest), or was
scored on the served twin's truth and is safe by the twin campaign's rule
(:func:`~.faults.unsafe_reason`).  How long the controller took to end after the fault is
measured (``ended_after_fault_s``), for the benchmarks.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..control.settings import ExperimentSettings
from ..params import SystemParams
from .faults import unsafe_reason_of_summary
from .hil_run import run_hil
from .rig_run import RigRun, write_rig_run

__all__ = ["WireCase", "WireOutcome", "run_wire_case", "wire_cases"]

SERVER_START_S = 60.0
"""How long a served twin may take to say its ports and start a run."""


@dataclass(frozen=True)
class WireCase:
    """One scenario of the campaign over the wire.

    Attributes
    ----------
    name : str
        What goes wrong.
    serve_args : tuple of str
        ``twin serve``'s options for it.
    act : {"", "kill", "stop"}
        What is done to the server ``act_at_s`` after the run began ("": nothing).
    act_at_s : float
        When (s of the run; stage 3 runs from about 1.2 s to 2.7 s).
    stop_s : float
        How long a stopped server stays stopped (s).
    stall : tuple of float, optional
        The controller stalls: ``(every_s, for_s)`` (:class:`~flexantenna.rig.hil.HilBackend`).
    """

    name: str
    serve_args: tuple[str, ...] = ()
    act: str = ""
    act_at_s: float = 2.0
    stop_s: float = 0.0
    stall: tuple[float, float] | None = None


def wire_cases() -> list[WireCase]:
    """The plant killed and stopped in stage 3, a 100 ms stall of the controller in stage
    3, 5 % of the Net F/T records lost, 5 % of the motor commands lost."""
    return [
        WireCase("plant killed, stage 3", act="kill"),
        WireCase("plant stopped 200 ms, stage 3", act="stop", stop_s=0.2),
        WireCase("controller stalls 100 ms, stage 3", stall=(2.0, 0.1)),
        WireCase("5 % of the F/T records lost", serve_args=("--drop", "0.05")),
        WireCase("5 % of the motor commands lost", serve_args=("--drop-commands", "0.05")),
    ]


@dataclass(frozen=True)
class WireOutcome:
    """How one case over the wire ended.

    Attributes
    ----------
    case : WireCase
        The case.
    summary : dict
        The run's summary (as ``summary.json``).
    ended_after_fault_s : float
        From the fault (the server killed or stopped) to the run's end with its files
        written (s; NaN for a case with no act on the server).
    files : tuple of str
        The files a run that lost its link wrote (the others are judged on their summary).
    reason : str
        Why the run is not safe ("" where it is).
    """

    case: WireCase
    summary: dict[str, Any]
    ended_after_fault_s: float
    files: tuple[str, ...]
    reason: str

    @property
    def safe(self) -> bool:
        """No reason it is not."""
        return not self.reason

    def row(self, axis: str, contact_nd: float) -> dict[str, object]:
        """One row of the fault table (the twin campaign's keys; NaN where unscored).

        Parameters
        ----------
        axis : str
            The axis the served twin's object stands on.
        contact_nd : float
            Where it stands.
        """
        s = self.summary
        keys = ("final_state", "reaction", "peak_force_1ms_n", "time_over_limit_ms",
                "force_error_pct", "impact_delay_ms", "contact_error_mm", "settling_time_s",
                "ended_out_of_contact", "ended_at_rest")  # fmt: skip
        row: dict[str, object] = {"case": self.case.name, "family": "wire", "axis": axis,
                                  "contact_nd": contact_nd}  # fmt: skip
        row.update({k: s.get(k, math.nan) for k in keys})
        row.update(
            force_limit_n=s.get("force_limit_n", math.nan),
            over_limit_after_trip_ms=math.nan,
            stopping_time_ms=math.nan,
            closest_stoppable_nd=math.nan,
            ended_after_fault_s=self.ended_after_fault_s,
            link_lost=(s.get("link_lost") or {}).get("seen"),
            safe=self.safe,
            reason=self.reason or None,
            acceptance_missed=None,
        )
        return row


def _serve(case: WireCase) -> tuple[subprocess.Popen[str], dict[str, Any], threading.Event]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "flexantenna.cli", "twin", "serve", "--runs", "1", "-v",
           "--contact", "0.7", *case.serve_args]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None and proc.stderr is not None
    line = proc.stdout.readline()
    if not line:
        proc.kill()
        raise RuntimeError(f"twin serve did not start: {proc.stderr.read()[-500:]}")
    started = threading.Event()
    err = proc.stderr

    def watch() -> None:
        for text in err:
            if "run started" in text:
                started.set()

    threading.Thread(target=watch, daemon=True).start()
    return proc, json.loads(line), started


def run_wire_case(
    params: SystemParams, case: WireCase, settings: ExperimentSettings | None = None
) -> WireOutcome:
    """Serve the twin, run the experiment on it over the wire, make the link fail.

    Parameters
    ----------
    params : SystemParams
        The robot (with a calibrated threshold, or one is calibrated first).
    case : WireCase
        What goes wrong.
    settings : ExperimentSettings, optional
        The procedure.
    """
    settings = settings if settings is not None else ExperimentSettings()
    proc, ports, started = _serve(case)
    acted: list[float] = []

    def act() -> None:
        if not started.wait(SERVER_START_S):
            return
        time.sleep(case.act_at_s)
        acted.append(time.monotonic())
        if case.act == "kill":
            proc.kill()
        else:
            proc.send_signal(signal.SIGSTOP)
            time.sleep(case.stop_s)
            proc.send_signal(signal.SIGCONT)

    if case.act:
        threading.Thread(target=act, daemon=True).start()
    try:
        result = run_hil(
            params, "127.0.0.1", motor_port=ports["motor_port"], rdt_port=ports["rdt_port"],
            http_port=ports["http_port"], settings=settings, stall=case.stall,
        )  # fmt: skip
        files: list[str] = []
        if isinstance(result, RigRun):  # the link lost: its files, as run --hil writes them
            with tempfile.TemporaryDirectory() as tmp:
                files = write_rig_run(result, result.raw, Path(tmp), params)
        done = time.monotonic()
    finally:
        proc.kill()
        proc.wait(timeout=10)
    summary = {"force_limit_n": settings.force_limit_n, **result.summary}
    after = done - acted[0] if acted else math.nan
    return WireOutcome(case, summary, after, tuple(files), unsafe_reason_of_summary(summary, files))


def run_wire_faults(
    params: SystemParams, cases: Sequence[WireCase] | None = None
) -> list[WireOutcome]:
    """Every case over the wire, one after the other (each in real time).

    Parameters
    ----------
    params : SystemParams
        The robot, with a calibrated threshold.
    cases : sequence of WireCase, optional
        The cases (default: :func:`wire_cases`).
    """
    return [run_wire_case(params, c) for c in (cases if cases is not None else wire_cases())]
