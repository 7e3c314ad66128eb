"""The path to the rig: the Net F/T protocol against a served box on loopback, ATI
calibration files written in ATI's format, the deadline timer with an injected stall."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from flexantenna.rig import motorlink as ml
from flexantenna.rig.atical import CalibrationError, read_calibration
from flexantenna.rig.netft import (
    CMD_REALTIME,
    NetFTClient,
    NetFTConfig,
    NetFTError,
    RdtRecord,
    pack_record,
    pack_request,
    unpack_record,
    unpack_request,
)
from flexantenna.rig.netft_box import NetFTBox
from flexantenna.rig.rtloop import DeadlineTimer


# ------------------------------------------------------------------------ the wire format
def test_rdt_request_and_record_are_big_endian_and_round_trip() -> None:
    assert pack_request(CMD_REALTIME, 0) == bytes([0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0])
    assert unpack_request(pack_request(0x42, 7)) == (0x42, 7)
    assert unpack_request(b"\x00\x00\x00\x02\x00\x00\x00\x00") is None  # wrong header
    rec = RdtRecord(1, 2, 0, (1, -2, 3, -4, 5, -(2**31)))
    data = pack_record(rec)
    assert len(data) == 36 and data[:4] == b"\x00\x00\x00\x01"
    assert unpack_record(data) == rec
    assert unpack_record(data[:-1]) is None


def test_netftapi2_xml_units_as_text_or_code_and_clear_errors() -> None:
    c = NetFTConfig.from_xml("<netft><cfgcpf>1000</cfgcpf><cfgcpt>10</cfgcpt>"
                             "<scfgfu>kN</scfgfu><scfgtu>N-mm</scfgtu></netft>")  # fmt: skip
    assert c.si_per_count() == pytest.approx([1.0, 1.0, 1.0, 1e-4, 1e-4, 1e-4])
    coded = NetFTConfig.from_xml(
        "<netft><cfgcpf>1e6</cfgcpf><cfgcpt>1e6</cfgcpt><cfgfu>1</cfgfu><cfgtu>1</cfgtu></netft>"
    )
    assert (coded.force_units, coded.torque_units) == ("lbf", "lbf-in")
    assert coded.si_per_count()[0] == pytest.approx(4.4482216152605e-6)
    assert NetFTConfig.from_xml(c.to_xml()) == c
    with pytest.raises(NetFTError, match="cfgcpt"):
        NetFTConfig.from_xml("<netft><cfgcpf>1</cfgcpf></netft>")
    with pytest.raises(NetFTError, match="not XML"):
        NetFTConfig.from_xml("<netft>")
    with pytest.raises(NetFTError, match="furlongs"):
        NetFTConfig(1.0, 1.0, "furlongs")


# -------------------------------------------------------------- a served box on loopback
@pytest.fixture
def box() -> NetFTBox:
    b = NetFTBox(NetFTConfig(1e6, 1e3, "N", "N-mm"))
    yield b  # type: ignore[misc]
    b.close()


def _publish_until(box: NetFTBox, client: NetFTClient, ft: np.ndarray, seq: int) -> None:
    for _ in range(200):
        box.publish(ft, seq)
        time.sleep(0.001)
        if client.newest_ft_sequence() == seq:
            return
    raise AssertionError("the record never arrived")


def _start(box: NetFTBox, client: NetFTClient) -> None:
    """Start the client while the box streams zeros (as a box at rest does)."""
    stop = threading.Event()

    def stream() -> None:
        k = 0
        while not stop.is_set():
            box.publish(np.zeros(6), k)
            k += 1
            time.sleep(0.001)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    try:
        client.start()
    finally:
        stop.set()
        th.join()


def test_client_reads_the_box_in_si_rotated_with_age_and_bias(box: NetFTBox) -> None:
    config = NetFTConfig.fetch("127.0.0.1", box.http_port)  # over HTTP, as from a box
    assert config == box.config
    # The box's x axis is the project's y axis (a 90 degree turn about z).
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    client = NetFTClient("127.0.0.1", config, rdt_port=box.rdt_port, rotation=rot)
    _start(box, client)
    ft = np.array([0.5, -0.25, 1.0, 0.012, -0.003, 0.0005])  # N, N m
    _publish_until(box, client, ft, 10_000)
    r = client.read()
    # Torque went over the wire in N mm (1e3 counts per N mm): 1 count = 1e-6 N m.
    assert r.counts[3] == round(0.012 / 1e-3 * 1e3)
    expected = np.concatenate([rot @ ft[:3], rot @ ft[3:]])
    assert r.ft == pytest.approx(expected, abs=1e-6)
    assert r.fresh and 0 <= r.age_s < 0.1
    assert not client.read().fresh and client.stale == 1  # the same record again
    client.bias()
    _publish_until(box, client, ft, 10_001)  # the bias takes this sample as zero
    _publish_until(box, client, ft * 2, 10_002)
    assert client.read().ft == pytest.approx(expected, abs=1e-6)
    assert client.lost == 0
    client.close()


def test_client_counts_losses_refuses_faults_and_times_out(box: NetFTBox) -> None:
    client = NetFTClient("127.0.0.1", box.config, rdt_port=box.rdt_port, timeout_s=0.05)
    _start(box, client)
    raw = box._udp  # records must come from the box's address (the client is connected)
    assert client._sock is not None
    me = client._sock.getsockname()
    base = client.read().rdt_sequence
    for seq in (base + 3, base + 2, base + 4):  # two lost, one late (dropped)
        raw.sendto(pack_record(RdtRecord(seq, seq, 0, (1, 2, 3, 4, 5, 6))), me)
    raw.sendto(b"garbage", me)
    deadline = time.monotonic() + 2
    while client.newest_ft_sequence() != base + 4 or client.malformed < 1:
        assert time.monotonic() < deadline
        time.sleep(0.001)
    assert (client.lost, client.out_of_order, client.malformed) == (2, 1, 1)
    raw.sendto(pack_record(RdtRecord(base + 5, base + 5, 0x8000_0001, (0,) * 6)), me)
    while client.newest_ft_sequence() != base + 5:
        time.sleep(0.001)
    with pytest.raises(NetFTError, match="status word 0x80000001"):
        client.read()
    time.sleep(0.1)
    with pytest.raises(NetFTError, match=r"no record for 0\.05 s"):
        client.read()
    client.close()
    with pytest.raises(NetFTError, match="no RDT record"):
        NetFTClient("127.0.0.1", box.config, rdt_port=_free_udp_port()).start()


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def test_motor_link_messages_round_trip_and_refuse_garbage() -> None:
    s = ml.State(7, 2**32 + 5, 3, (-12, 40_000), 0.007, ml.FLAG_WATCHDOG)
    tag, body = ml.decode(ml.pack_state(s))  # type: ignore[misc]
    assert tag == "FAS1" and body == ml.State(7, 5, 3, (-12, 40_000), 0.007, 1)
    assert ml.decode(ml.pack_command(ml.Command(9, 0.5, -1.2))) == (
        "FAC1",
        ml.Command(9, 0.5, -1.2),
    )
    assert ml.decode(ml.pack_truth_chunk(1, 3, b"abc")) == ("FAD1", (1, 3, b"abc"))
    for junk in (b"", b"FAC1", b"FAS1" + b"\0" * 3, b"FAI1not json", b"XXXX"):
        assert ml.decode(junk) is None


# ---------------------------------------------------------------- ATI calibration files
def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    """ATI's rotation written out (its DAQ F/T library's TTM), to check ours against."""
    sx, cx, sy, cy, sz, cz = (math.sin(rx), math.cos(rx), math.sin(ry), math.cos(ry),
                              math.sin(rz), math.cos(rz))  # fmt: skip
    return np.array([
        [cy * cz, sx * sy * cz + cx * sz, sx * sz - cx * sy * cz],
        [-cy * sz, -sx * sy * sz + cx * cz, sx * cz + cx * sy * sz],
        [sy, -sx * cy, cx * cy],
    ])  # fmt: skip


def _write_cal(path: Path, *, force: str, torque: str, dist: str, f_si: float, t_si: float,
               d_si: float, with_axis: bool = True, with_user: bool = True,
               user_offset: float = 0.0) -> np.ndarray:  # fmt: skip
    """A six-gauge file in ATI's layout; returns the SI matrix it describes."""
    rng = np.random.default_rng(3)
    basic_si = rng.normal(size=(6, 6)) * np.array([[20.0]] * 3 + [[0.5]] * 3)
    scales = np.array([2.3, 2.3, 0.75, 44.8, 44.8, 43.1])
    d = np.array([0.001, -0.002, 0.012])  # m
    angles = np.radians([10.0, -20.0, 30.0])
    R = _rot(*angles)
    F, T = basic_si[:3], basic_si[3:]
    Fd = np.stack([F[1] * d[2] - F[2] * d[1], F[2] * d[0] - F[0] * d[2], F[0] * d[1] - F[1] * d[0]])
    working = np.vstack([R @ F, R @ (T + Fd)])
    unit = np.array([f_si] * 3 + [t_si] * 3)[:, None]
    rows = []
    names = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
    if with_axis:
        for i, n in enumerate(names):
            v = " ".join(f"{x:.10f}" for x in basic_si[i] / unit[i] * scales[i])
            rows.append(
                f'<Axis Name="{n}" values=" {v} " max="10" scale="{float(scales[i]):.12g}"/>'
            )
        dx, dy, dz = (f"{float(v):.12g}" for v in d / d_si)
        rows.append(f'<BasicTransform Dx="{dx}" Dy="{dy}" Dz="{dz}" Rx="10" Ry="-20" Rz="30"/>')
    if with_user:
        for i, n in enumerate(names):
            v = " ".join(f"{x:.10f}" for x in working[i] / unit[i] * (1 + user_offset))
            rows.append(f'<UserAxis Name="{n}" values=" {v} " max="10"/>')
    body = "\n".join(rows)
    path.write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n'
        '<FTSensor Serial="FT99999" BodyStyle="Mini40" Family="DAQ" NumGages="6" '
        'CalFileVersion="1.1">\n'
        f'<Calibration PartNumber="SI-40-2" CalDate="1/2/2024" ForceUnits="{force}" '
        f'TorqueUnits="{torque}" DistUnits="{dist}">\n{body}\n</Calibration>\n</FTSensor>\n'
    )
    return working


@pytest.mark.parametrize(
    ("force", "torque", "dist", "f_si", "t_si", "d_si"),
    [("N", "N-m", "m", 1.0, 1.0, 1.0), ("N", "N-mm", "mm", 1.0, 1e-3, 1e-3),
     ("lbf", "lbf-in", "in", 4.4482216152605, 0.1129848290276167, 0.0254)],
)  # fmt: skip
def test_cal_file_matrix_in_si_by_both_routes(
    tmp_path: Path, force: str, torque: str, dist: str, f_si: float, t_si: float, d_si: float
) -> None:
    kw = dict(force=force, torque=torque, dist=dist, f_si=f_si, t_si=t_si, d_si=d_si)
    working = _write_cal(tmp_path / "a.cal", **kw)  # type: ignore[arg-type]
    cal = read_calibration(tmp_path / "a.cal")
    assert cal.source == "Axis" and cal.serial == "FT99999" and cal.body_style == "Mini40"
    assert cal.matrix_si == pytest.approx(working, rel=1e-7, abs=1e-9)
    _write_cal(tmp_path / "u.cal", with_axis=False, **kw)  # type: ignore[arg-type]
    user = read_calibration(tmp_path / "u.cal")
    assert user.source == "UserAxis" and user.matrix_si == pytest.approx(working, rel=1e-7)
    volts, bias = np.linspace(-1, 1, 6), np.full(6, 0.1)
    assert cal.convert(volts, bias) == pytest.approx(working @ (volts - bias))


def test_cal_file_errors_name_the_file_and_the_element(tmp_path: Path) -> None:
    p = tmp_path / "bad.cal"
    kw = dict(force="N", torque="N-m", dist="m", f_si=1.0, t_si=1.0, d_si=1.0)
    _write_cal(p, user_offset=0.01, **kw)  # type: ignore[arg-type]
    with pytest.raises(CalibrationError, match=r"UserAxis.*differ"):
        read_calibration(p)
    _write_cal(p, force="furlong", torque="N-m", dist="m", f_si=1, t_si=1, d_si=1)
    with pytest.raises(CalibrationError, match=r"bad\.cal.*ForceUnits=.furlong."):
        read_calibration(p)
    p.write_text("<FTSensor NumGages='6'><Calibration ForceUnits='N' TorqueUnits='N-m'>"
                 "<UserAxis Name='Fx' values='1 2 3 4 5 6'/></Calibration></FTSensor>")  # fmt: skip
    with pytest.raises(CalibrationError, match="no <UserAxis> row for Fy, Fz, Tx, Ty, Tz"):
        read_calibration(p)
    p.write_bytes(b"\x00\x01binary")
    with pytest.raises(CalibrationError, match=r"bad\.cal: not an ATI calibration file"):
        read_calibration(p)
    with pytest.raises(CalibrationError, match="cannot read"):
        read_calibration(tmp_path / "missing.cal")


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        # Fz's row repeats Fy's: the gauges cannot tell those two loads apart.
        ([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0],
          [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1]], "singular"),
        ([[1e300 if i == j else 0 for j in range(6)] for i in range(6)], "rated load"),
    ],
)  # fmt: skip
def test_a_calibration_matrix_no_sensor_has_is_refused(
    tmp_path: Path, rows: list[list[float]], message: str
) -> None:
    """A singular matrix and one that turns 10 V into 1e301 N were once taken without a
    word; a matrix of the same layout that is a sensor's is taken."""

    def write(values: list[list[float]]) -> Path:
        names = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
        body = "".join(
            f"<UserAxis Name='{n}' values='{' '.join(str(v) for v in r)}' max='40'/>"
            for n, r in zip(names, values, strict=True)
        )
        p = tmp_path / "m.cal"
        p.write_text(
            "<FTSensor NumGages='6'><Calibration ForceUnits='N' TorqueUnits='N-m'>"
            f"{body}</Calibration></FTSensor>"
        )
        return p

    with pytest.raises(CalibrationError, match=message):
        read_calibration(write(rows))
    good = read_calibration(write([[5.0 if i == j else 0.1 for j in range(6)] for i in range(6)]))
    assert good.matrix_si.shape == (6, 6)


# -------------------------------------------------------------------- the deadline timer
def test_deadline_timer_counts_an_injected_stall_and_realigns() -> None:
    timer = DeadlineTimer(1e-3)
    for k in range(30):
        timer.wait()
        if k == 10:
            time.sleep(0.006)  # a 6 ms stall
    assert timer.stats.late_ticks >= 1
    assert max(timer.stats.periods_s) > 5e-3
    plant = DeadlineTimer(1e-3, realign=True)
    woke = [plant.wait()]
    time.sleep(0.004)  # the plant's step overran
    woke += [plant.wait(), plant.wait()]
    # The overrun is counted; a loaded machine may wake the next tick late too (more than
    # half a period), which counts as well.
    assert plant.stats.late_ticks >= 1
    # No burst after the stall: a burst would wake twice at once (a gap near 0); the gap is
    # a period less the second wake-up's own lateness (0.1-0.3 ms on a loaded machine).
    assert woke[2] - woke[1] >= 0.5e-3


# --------------------------------------------------------------------- the [hardware] section
def test_hardware_section_is_validated_in_a_parameter_file_and_alone(tmp_path: Path) -> None:
    from flexantenna.params import ParameterError, load_params
    from flexantenna.params.hardware import HardwareParams
    from flexantenna.params.toml_io import load_hardware

    cal = tmp_path / "mini40.cal"
    _write_cal(cal, force="N", torque="N-mm", dist="mm", f_si=1.0, t_si=1e-3, d_si=1e-3)
    f = tmp_path / "rig.toml"
    f.write_text('[hardware]\nsensor = "daq"\ncalibration_file = "mini40.cal"\n')
    hw = load_hardware(f)
    assert Path(hw.calibration_file) == cal  # relative to the file
    load_params(f)  # a parameter file may carry the section
    bad = {
        'sensor = "usb"': "sensor='usb' must be one of",
        "motor_port = 70000": r"motor_port=70000 must be an integer in \[0, 65535\]",
        "voltage_limit_v = 24.0": "voltage_limit_v=24.0 must be <= 10",
        "frame_rotation = [1, 0, 0, 0, 1, 0, 0, 0, -1]": "a reflection",
        "frame_rotation = [1, 2, 3]": "rotation matrix row by row",
        "watchdog_s = 0.0": "watchdog_s",
        "colour = 3": "colour",
    }
    for line, message in bad.items():
        f.write_text(f"[hardware]\n{line}\n")
        for load in (load_hardware, load_params):
            with pytest.raises(ParameterError, match=message):
                load(f)
    f.write_text('[hardware]\nsensor = "netft"\nmotors = "udp"\n')
    with pytest.raises(ParameterError, match=r"rig\.toml \[hardware\]: sensor='netft' needs"):
        load_hardware(f)
    f.write_text("[beam]\nlength_m = 0.5\n")
    with pytest.raises(ParameterError, match="no \\[hardware\\] section"):
        load_hardware(f)
    assert HardwareParams().rotation == pytest.approx(np.eye(3))


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "flexantenna.cli", *args], capture_output=True, text=True
    )


def test_a_daq_rig_without_the_ni_driver_is_one_line_naming_ni_daqmx(tmp_path: Path) -> None:
    try:
        import nidaqmx  # type: ignore[import-not-found]  # noqa: F401

        pytest.skip("the nidaqmx package is installed here")
    except ImportError:
        pass
    cal = tmp_path / "mini40.cal"
    _write_cal(cal, force="N", torque="N-m", dist="m", f_si=1.0, t_si=1.0, d_si=1.0)
    rig = tmp_path / "rig.toml"
    rig.write_text(f'[hardware]\nsensor = "daq"\ncalibration_file = "{cal}"\n')
    done = _cli("run", "--hardware", str(rig), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexantenna: error: NI-DAQmx")
    assert not (tmp_path / "out").exists()


def test_hardware_calibration_command_prints_what_was_read(tmp_path: Path) -> None:
    cal = tmp_path / "mini40.cal"
    working = _write_cal(cal, force="N", torque="N-mm", dist="mm", f_si=1, t_si=1e-3, d_si=1e-3)
    done = _cli("hardware", "calibration", str(cal), "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert (out["serial"], out["body_style"], out["torque_units"]) == ("FT99999", "Mini40", "N-mm")
    assert np.asarray(out["matrix_si"]) == pytest.approx(working, rel=1e-7, abs=1e-9)
    text = _cli("hardware", "calibration", str(cal))
    assert "FT99999" in text.stdout and "Tz" in text.stdout
    bad = _cli("hardware", "calibration", str(tmp_path / "none.cal"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_buffered_streaming_sends_several_records_per_datagram(box: NetFTBox) -> None:
    box.buffer_records = 5
    client = NetFTClient("127.0.0.1", box.config, rdt_port=box.rdt_port)
    stop = threading.Event()

    def stream() -> None:
        k = 0
        while not stop.is_set():
            box.publish(np.full(6, 1e-3 * k), k)
            k += 1
            time.sleep(0.0005)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    try:
        client.start(buffered=True)
        deadline = time.monotonic() + 2
        while client.received < 50:
            assert time.monotonic() < deadline
            time.sleep(0.01)
    finally:
        stop.set()
        th.join()
    r = client.read()
    assert r.rdt_sequence % 5 == 0  # the newest is the last of a batch (counted from 1)
    assert client.lost == 0 and client.malformed == 0 and box.sent % 5 == 0
    client.close()
