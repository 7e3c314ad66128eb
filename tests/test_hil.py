"""Issue F's acceptance on loopback: ``flexantenna twin serve`` in one process, the
controller in another, over the real protocols; scored on the served twin's ground truth."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from flexantenna.experiments.scoring import meets_acceptance

TIMING_KEYS = ("loop_period_p50_us", "loop_period_p99_us", "loop_period_max_us", "late_ticks",
               "sensor_records_lost", "sensor_age_p99_ms")  # fmt: skip
CLI = [sys.executable, "-m", "flexantenna.cli"]


@contextmanager
def served(*args: str) -> Iterator[dict[str, Any]]:
    """A served twin for one run; yields its ports and makes sure it is gone after."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.Popen(
        [*CLI, "twin", "serve", "--runs", "1", *(["--rt-priority", "20"] if FIFO else []), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line, proc.stderr.read() if proc.stderr else ""
        ports = json.loads(line)
        assert ports["host"] == "127.0.0.1"
        yield ports
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def _fifo_allowed() -> bool:
    """Whether this machine lets a process ask for SCHED_FIFO (tried in a child)."""
    code = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


FIFO = _fifo_allowed()
RT_ARGS = ["--rt-priority", "10"] if FIFO else []
LOOSE_LATE_TICKS = 10
"""The suite's own processes on two cores stall the controller for 4-5 ms now and then, and
about one run in ten stops ``late_loop`` (safely) at the default ``max_late_ticks = 3``;
with SCHED_FIFO (``--rt-priority``, the plant above the controller) it happens more rarely
but does (one run in about 50 here, on a virtual machine whose cores are shared).  The tests
run with 10 and say so, since what they check is the path, not the machine's real-time
quality (``docs/hardware.md``)."""
LOOSE_STALE_SAMPLES = 10
"""The same for the Net F/T record of a sample that does not arrive within the pairing wait
(1 ms): under the suite's load, three in a row now and then, and the run stops
``sensor_stale`` (safely) at the default ``max_stale_samples = 2``."""
LOOSE_SETTINGS = f"max_late_ticks = {LOOSE_LATE_TICKS}\nmax_stale_samples = {LOOSE_STALE_SAMPLES}\n"

# The served twins run in real time: one at a time (in one worker of a parallel run), so
# that two plant-controller pairs do not take each other's cores.
pytestmark = pytest.mark.xdist_group("test_hil.real_time")


def run_hil_cli(ports: dict[str, Any], out: Path) -> tuple[int, dict[str, Any]]:
    out.mkdir(parents=True, exist_ok=True)
    settings = out / "settings.toml"
    settings.write_text(LOOSE_SETTINGS)
    cmd = [*CLI, "run", "--hil", "127.0.0.1", "--out", str(out), "--json", *RT_ARGS]
    cmd += ["--settings", str(settings)]
    for name in ("rdt", "http", "motor"):
        cmd += [f"--{name}-port", str(ports[f"{name}_port"])]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.stdout, done.stderr
    return done.returncode, json.loads(done.stdout)


def _accepted(s: dict[str, Any]) -> bool:
    from flexantenna.experiments.results import RunMetrics

    names = set(RunMetrics.__dataclass_fields__) - {"measured"}
    values = {k: v for k, v in s.items() if k in names}
    values["contact_candidates_mm"] = tuple(values["contact_candidates_mm"])
    metrics = RunMetrics(**values)
    return meets_acceptance(metrics)


@pytest.mark.parametrize(
    "world", [(), ("--axis", "elevation", "--contact", "0.3")], ids=["default", "el-0.3"]
)
def test_served_twin_completes_the_experiment_over_the_wire(
    tmp_path: Path, world: tuple[str, ...]
) -> None:
    with served(*world) as ports:
        code, s = run_hil_cli(ports, tmp_path / "run")
    assert s["backend"] == "hil 127.0.0.1"
    assert code == 0 and s["final_state"] == "completed", {
        k: s[k]
        for k in ("final_state", "trip_time_s", "trip_value", "late_ticks", "samples_missed")
    }
    assert _accepted(s), s
    for key in TIMING_KEYS:
        assert key in s
    assert s["loop_period_p50_us"] == pytest.approx(1000, rel=0.1)
    assert (tmp_path / "run" / "raw.parquet").exists()


def _safe_end(s: dict[str, Any]) -> bool:
    return s["final_state"] == "completed" or (s["ended_out_of_contact"] and s["ended_at_rest"])


def _end(s: dict[str, Any]) -> dict[str, Any]:
    """What a failed safe-end check needs to be read (the summary is long)."""
    keys = ("final_state", "reaction", "trip_time_s", "trip_value", "trip_limit",
            "ended_out_of_contact", "ended_at_rest", "samples_missed", "late_ticks")  # fmt: skip
    return {k: s.get(k) for k in keys}


def test_dropped_records_are_counted_and_the_run_ends_safely(tmp_path: Path) -> None:
    """1 % of the Net F/T records and 2 % of the motor commands lost on the way."""
    with served("--drop", "0.01", "--drop-commands", "0.02") as ports:
        _, s = run_hil_cli(ports, tmp_path / "run")
    assert s["sensor_records_lost"] > 0
    assert _safe_end(s), _end(s)


def test_controller_stalls_are_reported_and_the_run_ends_safely(tmp_path: Path) -> None:
    from flexantenna.experiments.hil_run import run_hil
    from flexantenna.params import SystemParams

    with served() as ports:
        result = run_hil(
            SystemParams(),
            "127.0.0.1",
            motor_port=ports["motor_port"],
            rdt_port=ports["rdt_port"],
            http_port=ports["http_port"],
            stall=(0.4, 0.0025),  # 2.5 ms every 0.4 s: two samples lost each time
        )
    s = result.summary
    assert s["samples_missed"] >= 2 and s["late_ticks"] >= 1
    assert _safe_end(s), _end(s)


def test_calibrate_over_the_wire_then_run_the_served_twin_as_a_rig(tmp_path: Path) -> None:
    """A rig file (``sensor = "netft"``, ``motors = "udp"``) pointing at a served twin: the
    threshold calibrated on free sweeps of it (``twin serve --no-object``), then the run,
    whose summary says it has no ground truth."""
    params = tmp_path / "params.toml"
    with served("--no-object", "--runs", "2") as ports:
        cmd = ["calibrate", "--hil", "127.0.0.1", "--out", str(params), "--json", *RT_ARGS]
        cmd += ["--sweeps", "2"]
        for name in ("rdt", "http", "motor"):
            cmd += [f"--{name}-port", str(ports[f"{name}_port"])]
        done = subprocess.run([*CLI, *cmd], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    cal = json.loads(done.stdout)
    assert cal["sweeps"] == 2 and cal["threshold_nm_s"] > cal["max_free_rate_nm_s"] > 0
    with served() as ports:
        rig = tmp_path / "rig.toml"
        rig.write_text(
            '[hardware]\nsensor = "netft"\nmotors = "udp"\nnetft_host = "127.0.0.1"\n'
            f"netft_rdt_port = {ports['rdt_port']}\nnetft_http_port = {ports['http_port']}\n"
            f'motor_host = "127.0.0.1"\nmotor_port = {ports["motor_port"]}\n'
        )
        settings = tmp_path / "settings.toml"
        settings.write_text(LOOSE_SETTINGS)
        cmd = ["run", "--hardware", str(rig), "--params", str(params), "--json", *RT_ARGS]
        cmd += ["--settings", str(settings), "--out", str(tmp_path / "run")]
        done = subprocess.run([*CLI, *cmd], capture_output=True, text=True, timeout=120)
    assert done.stdout, done.stderr
    s = json.loads(done.stdout)
    assert s["scored_on"].startswith("nothing: a real rig has no ground truth")
    assert s["impact_threshold_nm_s"] == pytest.approx(cal["threshold_nm_s"])
    assert s["final_state"] == "completed", s
    # The same typed metrics as a twin run's: what only a ground truth tells is empty.
    assert s["contact_error_mm"] is None and s["impact_delay_ms"] is None
    assert s["false_impacts"] == -1 and s["measured"]["force_error_pct"] is None
    assert abs(s["measured"]["force_mean_n"] / s["force_target_n"] - 1) < 0.05
    assert (tmp_path / "run" / "raw.parquet").exists()


def test_the_client_reads_what_the_twins_sensor_gives_in_si(tmp_path: Path) -> None:
    """The served twin and an in-process twin of the same parameters and seed, both at 0 V:
    the F/T the controller received over RDT (N and N mm at 1e6 counts, rotated by
    identity) is the in-process twin's sensor sample to a count."""
    from flexantenna.params import SystemParams
    from flexantenna.rig.hil import HilBackend
    from flexantenna.twin import DigitalTwin, place_cylinder

    params = SystemParams()
    with served("--seed", "7") as ports:
        backend = HilBackend(
            "127.0.0.1",
            motor_port=ports["motor_port"],
            rdt_port=ports["rdt_port"],
            http_port=ports["http_port"],
        )
        got = [backend.reset()] + [backend.step(0.0, 0.0) for _ in range(200)]
        backend.close()
    obj = place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.08)
    twin = DigitalTwin(params, [obj], seed=7)
    twin.reset()
    want = {}
    for _ in range(400):
        s = twin.step(0.0, 0.0)
        want[round(s.time_s * 1e3)] = s
    # Compare the samples whose F/T record is the plant's same sample (``paired``; under
    # load a record can trail its state by more than the wait, and the reading is then
    # the previous one, counted as unpaired).
    paired = backend.paired
    assert len(paired) == len(got) and sum(paired) >= 0.9 * len(got)
    compared = 0
    for g, ok in zip(got, paired, strict=True):
        w = want[round(g.time_s * 1e3)]
        assert g.encoder_counts == w.encoder_counts
        if not ok:
            continue
        assert g.ft[:3] == pytest.approx(w.ft[:3], abs=1e-6)  # 1e-6 N per count
        assert g.ft[3:] == pytest.approx(w.ft[3:], abs=1e-9)  # 1e-6 N mm per count
        compared += 1
    assert compared > 150


def test_the_server_counts_garbage_and_stops_on_sigterm(tmp_path: Path) -> None:
    import signal
    import socket
    import time

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [*CLI, "twin", "serve"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    assert proc.stdout is not None
    ports = json.loads(proc.stdout.readline())
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for port, junk in ((ports["motor_port"], b"FAC1short"), (ports["rdt_port"], b"\x12\x34")):
        for _ in range(3):
            sock.sendto(junk, ("127.0.0.1", port))
    sock.close()
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    stats = json.loads(out.strip().splitlines()[-1])
    assert stats["motor_malformed"] == 3 and stats["rdt_malformed"] == 3 and stats["runs"] == 0


def test_the_served_twins_watchdog_zeroes_the_drives_after_50_ms() -> None:
    import socket
    import time

    from flexantenna.rig import motorlink as ml

    with served() as ports:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.connect(("127.0.0.1", ports["motor_port"]))
        sock.settimeout(0.5)
        sock.send(ml.pack_hello())
        states: list[tuple[float, ml.State]] = []
        seq, t0 = 0, time.monotonic()
        sent: dict[int, float] = {}
        # Commands for 0.1 s, then silence; read on until a tripped state has come (this
        # process may lag the server's 1 kHz states on a loaded machine), within 0.9 s,
        # before the server ends a silent run.
        while time.monotonic() - t0 < 0.1 + 0.9:
            if time.monotonic() - t0 < 0.1:
                seq += 1
                sock.send(ml.pack_command(ml.Command(seq, 0.8, 0.0)))
                sent[seq] = time.monotonic()
            msg = ml.decode(sock.recv(65536))
            if msg is not None and msg[0] == "FAS1":
                assert isinstance(msg[1], ml.State)
                states.append((time.monotonic(), msg[1]))
                if msg[1].seq_applied == seq and msg[1].flags & ml.FLAG_WATCHDOG:
                    break
        sock.send(ml.pack_bye())
        sock.close()
    # The trip after the last command, timed so that neither process's lag can fail it: it
    # comes no sooner than the window after this process sent that command (receiving
    # late only adds to it), and no later than the window after the server applied it, on
    # the server's own clock (its samples, which a late tick only holds back).
    trip = next(
        ((t, s) for t, s in states if s.seq_applied == seq and s.flags & ml.FLAG_WATCHDOG), None
    )
    assert trip is not None, "the watchdog never tripped after the last command"
    received, tripped = trip
    applied = next(s for _, s in states if s.seq_applied == seq)
    assert received - sent[seq] >= ml.WATCHDOG_S - 0.005
    assert tripped.time_s - applied.time_s <= ml.WATCHDOG_S + 0.03
    # While commands came, it tripped only where this process left a gap of the window.
    for _, s in states:
        if s.flags & ml.FLAG_WATCHDOG and 0 < s.seq_applied < seq:
            assert sent[s.seq_applied + 1] - sent[s.seq_applied] >= ml.WATCHDOG_S - 0.005


HANG_GUARD_S = 20.0
"""Long enough for any machine: the test checks that the client ends by itself, in the
right state, with its files; how fast it ends is a benchmark's (``hil_link_lost``)."""


@pytest.mark.parametrize("how", ["kill", "stop"])
def test_a_plant_lost_mid_push_ends_the_run_link_lost_with_its_files(
    tmp_path: Path, how: str
) -> None:
    """``twin serve`` killed (SIGKILL), or stopped for 200 ms (SIGSTOP), 2 s into the run
    (stage 3): the client ends by itself with exit 3, ``link_lost`` (the plant link), its
    summary and raw log written."""
    import signal
    import threading
    import time

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    server = subprocess.Popen([*CLI, "twin", "serve", "--runs", "1", "-v"], env=env, **pipes)
    try:
        assert server.stdout is not None and server.stderr is not None
        ports = json.loads(server.stdout.readline())
        started = threading.Event()
        err = server.stderr

        def watch() -> None:
            for line in err:
                if "run started" in line:
                    started.set()

        threading.Thread(target=watch, daemon=True).start()
        out = tmp_path / "run"
        out.mkdir()
        (out / "settings.toml").write_text(LOOSE_SETTINGS)
        cmd = [*CLI, "run", "--hil", "127.0.0.1", "--out", str(out), "--json", *RT_ARGS]
        cmd += ["--settings", str(out / "settings.toml")]
        for name in ("rdt", "http", "motor"):
            cmd += [f"--{name}-port", str(ports[f"{name}_port"])]
        client = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert started.wait(60)
        time.sleep(2.0)
        if how == "kill":
            server.kill()
        else:
            server.send_signal(signal.SIGSTOP)
            time.sleep(0.2)
            server.send_signal(signal.SIGCONT)
        stdout, stderr = client.communicate(timeout=HANG_GUARD_S)
    finally:
        server.kill()
        server.wait(timeout=10)
    assert client.returncode == 3, stderr
    s = json.loads(stdout)
    assert s["final_state"] == "link_lost" and s["reaction"] == "power_off"
    assert s["link_lost"]["link"] == "plant", s["link_lost"]
    assert s["scored_on"].startswith("nothing: the link to the plant was lost")
    assert "the plant link was lost" in stderr
    for name in ("summary.json", "timeseries.parquet", "raw.parquet"):
        assert (out / name).exists()


def test_a_net_ft_box_that_goes_quiet_is_a_lost_sensor_link() -> None:
    """A served twin that loses 60 % of its RDT records: some run of ticks with no new
    record exceeds the limit, and the backend names the sensor link as lost."""
    from flexantenna.rig.hil import HilBackend

    with served("--drop", "0.6") as ports:
        backend = HilBackend(
            "127.0.0.1",
            motor_port=ports["motor_port"],
            rdt_port=ports["rdt_port"],
            http_port=ports["http_port"],
            max_sensor_silent_ticks=3,
        )
        backend.reset()
        for _ in range(500):
            backend.step(0.0, 0.0)
            if backend.link_fault is not None:
                break
        backend.close()
    assert backend.link_fault is not None and backend.link_fault[0] == "sensor"
    assert "ticks" in backend.link_fault[1]
