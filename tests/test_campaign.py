"""Campaigns: the file format, the results store, the executors, a real Dask cluster,
and a campaign killed part way and run again."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pytest
from threadpoolctl import threadpool_info

from flexantenna.cli import main
from flexantenna.experiments.campaign import (
    PLACE_COLUMNS,
    ROW_SCHEMA,
    CampaignError,
    DaskExecutor,
    Executor,
    PoolExecutor,
    ResultStore,
    SerialExecutor,
    StoreLockedError,
    load_campaign,
    run_campaign,
)
from flexantenna.params import SystemParams

SMALL = """
name = "small"
# The paper's impact test: these campaigns calibrate its threshold once and share it.
[settings]
detector = "paper"
[[grid]]
name = "az"
axes = "azimuth"
contact = [0.4, 0.8]
force_n = [0.05, 0.15]
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _comparable(table: pa.Table) -> list[dict[str, object]]:
    rows = table.drop(list(PLACE_COLUMNS)).to_pylist()
    return sorted(rows, key=lambda r: str(r["key"]))


# -- the file format -----------------------------------------------------------------------


def test_grid_expands_to_the_product_with_distinct_seeds(tmp_path: Path) -> None:
    c = load_campaign(
        _write(
            tmp_path,
            """
name = "g"
[[grid]]
axes = ["azimuth", "elevation"]
contact = [0.3, 0.6, 0.9]
force_n = [0.05, 0.1]
repetitions = 2
""",
        )
    )
    exps = c.experiments()
    assert len(exps) == 2 * 3 * 2 * 2
    assert len({e.key for e in exps}) == len(exps)
    # Every cell and repetition has its own sensor noise.
    assert len({e.scenario.seed for e in exps}) == len(exps)
    # The same file read twice gives the same keys and seeds (they are hashes, not counters).
    again = load_campaign(tmp_path / "c.toml").experiments()
    assert [(e.key, e.scenario.seed) for e in again] == [(e.key, e.scenario.seed) for e in exps]
    assert c.with_repetitions(1).experiments()[0].key == exps[0].key
    assert len(c.with_repetitions(3).experiments()) == 36


def test_overrides_reach_the_experiment_and_change_its_key(tmp_path: Path) -> None:
    (tmp_path / "robot.toml").write_text("[twin.rod]\ndamping_ratio = 0.03\n")
    c = load_campaign(
        _write(
            tmp_path,
            """
params_file = "robot.toml"
[settings]
force_s = 1.2
detector = "paper"
[[grid]]
name = "base"
contact = 0.5
[[grid]]
name = "soft"
contact = 0.5
[grid.params.twin.contact]
stiffness_n_m = 2e5
[grid.settings]
force_s = 1.0
consistency_fraction = inf
""",
        )
    )
    base, soft = c.experiments()
    assert base.params().twin.rod.damping_ratio == 0.03
    assert soft.params().twin.rod.damping_ratio == 0.03
    assert soft.params().twin.contact.stiffness_n_m == 2e5
    assert base.params().twin.contact.stiffness_n_m == SystemParams().twin.contact.stiffness_n_m
    assert base.settings().force_s == 1.2 and soft.settings().force_s == 1.0
    assert base.settings().consistency_fraction == 0.2
    assert soft.settings().consistency_fraction == math.inf  # the paper's procedure
    assert base.key != soft.key
    assert base.calibration() is not None and base.calibration() != soft.calibration()


def test_grids_that_differ_only_after_the_impact_share_one_calibration(tmp_path: Path) -> None:
    """The calibration's key holds only what a free sweep reads: the force target, the
    estimator, the probe and the force controller do not make a new one; the sweep's speed
    and the safety limits do.  And the threshold is indeed the same, run both ways."""
    c = load_campaign(
        _write(
            tmp_path,
            """
[[grid]]
name = "paper"
contact = 0.5
force_n = [0.05, 0.15]
[grid.settings]
estimator = "paper"
[[grid]]
name = "after the impact"
contact = 0.5
[grid.settings]
controller = "fast"
probe_force_n = 0.6
force_s = 1.0
consistency_fraction = inf
[[grid]]
name = "slower"
contact = 0.5
[grid.settings]
sweep_speed_rad_s = 0.8
[[grid]]
name = "tighter"
contact = 0.5
force_n = 0.05
[grid.settings]
force_limit_n = 0.1
""",
        )
    )
    cals = [e.calibration() for e in c.experiments()]
    assert all(cal is not None for cal in cals)
    keys = [cal.key for cal in cals if cal is not None]
    assert len(keys) == 5 and keys[0] == keys[1] == keys[2]
    assert len({keys[0], keys[3], keys[4]}) == 3
    # Its settings are valid although the default force target is above this limit; a
    # force target that the grid's limit refuses is refused for the whole campaign.
    tighter = cals[4]
    assert tighter is not None and tighter.settings().force_limit_n == 0.1
    with pytest.raises(CampaignError, match=r"grid 'tighter'.*force_limit_n=0\.1"):
        c.with_forces([0.2])
    # The property the key relies on: the same free sweeps, the same threshold.
    from flexantenna.control.calibrate import calibrate_threshold
    from flexantenna.experiments.prepare import controller_config
    from flexantenna.twin import DigitalTwin

    params = SystemParams()
    config = controller_config(params)

    def twin(i: int) -> DigitalTwin:
        return DigitalTwin(params, seed=1000 + i)

    found = [
        calibrate_threshold(config, twin, e.settings(), axis="azimuth", sweeps=2, sweep_time_s=0.8)
        for e in c.experiments()[:3]
    ]
    assert found[0] == found[1] == found[2] and found[0].max_free_rate_nm_s > 0


def test_a_campaign_with_the_cusum_test_calibrates_its_model_error(tmp_path: Path) -> None:
    """The CUSUM impact test takes its thresholds from the noise of each run's tare and the
    free model's error from the campaign's one calibration (none on the nominal rod);
    every run completes after its contact."""
    campaign = load_campaign(
        _write(tmp_path, SMALL.replace('detector = "paper"', 'detector = "cusum"'))
    )
    result = run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    assert result.failed == {} and result.ran == 4
    (cal,) = ResultStore(tmp_path / "out").calibrations().values()
    assert cal["model_error_nm"] >= 0.0 and cal["threshold_nm_s"] > 0
    rows = ResultStore(tmp_path / "out").table().to_pylist()
    assert {r["final_state"] for r in rows} == {"completed"}
    assert all(r["false_impacts"] == 0 and r["impact_delay_ms"] >= 0 for r in rows)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[grid]]\ncontact = 0.5\ncolour = 1\n", "unknown key(s) 'colour'"),
        ("nmae = 'x'\n[[grid]]\n", "unknown key(s) 'nmae'"),
        ("name = 'x'\n", "at least one [[grid]]"),
        ("[[grid]]\nname = 'g'\ncontact = [0.5, 1.5]\n", "grid 1 ('g'): Scenario: contact_nd=1.5"),
        ("[[grid]]\naxes = 'roll'\n", "axis='roll'"),
        ("[[grid]]\nforce_n = [0.1, 0.1]\n", "repeats a value"),
        ("[[grid]]\ncontact = 'tip'\n", "contact holds 'tip'"),
        ("[[grid]]\nrepetitions = 0\n", "repetitions=0"),
        ("[[grid]]\n[grid.settings]\nforce_n = 0.1\n", "force_n comes from the grid"),
        ("[[grid]]\n[grid.settings]\naxis = 'elevation'\n", "unknown key(s) 'axis'"),
        ("[[grid]]\n[grid.settings]\nforce_sec = 1\n", "unknown key(s) 'force_sec'"),
        ("[[grid]]\n[grid.params.beam]\nlength_m = -1\n", "length_m"),
        ("[[grid]]\n[grid.params.twin.rod]\ndamping = 1\n", "unknown key(s) 'damping'"),
        ("[[grid]]\nname = 'a'\n[[grid]]\nname = 'a'\n", "used twice"),
        ("[[grid]\n", "not valid TOML"),
    ],
)
def test_bad_campaign_files_are_refused_with_where_and_why(
    tmp_path: Path, text: str, message: str
) -> None:
    with pytest.raises(CampaignError) as info:
        load_campaign(_write(tmp_path, text))
    assert message in str(info.value)
    assert "c.toml" in str(info.value)


def test_workers_and_scheduler_together_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, SMALL)
    argv = ["campaign", str(path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"]
    assert main(argv) == 2
    assert "not both" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_missing_file_is_a_one_line_cli_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexantenna: error: cannot read campaign file") and "none.toml" in err


# -- the store -----------------------------------------------------------------------------


def test_store_round_trip_nan_as_null_and_no_temporary_left(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    row = {name: None for name in ROW_SCHEMA.names}
    row.update(key="k1", axis="azimuth", contact_nd=0.5, impact_delay_ms=math.nan, settled=True)
    row["contact_candidates_mm"] = [120.0, 310.5]
    store.append(row)
    store.append({**row, "key": "k2", "impact_delay_ms": 1.5})
    assert store.keys() == {"k1", "k2"}
    assert not list(store.results.glob(".*"))
    table = store.table(["k2", "k1"])
    assert table.schema.equals(ROW_SCHEMA)
    assert table.column("key").to_pylist() == ["k2", "k1"]
    assert table.column("impact_delay_ms").to_pylist() == [1.5, None]
    assert table.column("contact_candidates_mm").to_pylist()[1] == [120.0, 310.5]
    csv = store.write_csv(tmp_path / "r.csv", ["k1"]).read_text().splitlines()
    assert len(csv) == 2 and '"120.000;310.500"' in csv[1]


def test_one_campaign_at_a_time_per_directory(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    (store.results / ".x.parquet.123.tmp").write_bytes(b"half a row")
    with store.locked():
        # A temporary left by a killed writer is swept; a second writer is refused.
        assert not list(store.results.glob(".*.tmp"))
        with (
            pytest.raises(StoreLockedError, match="another campaign"),
            ResultStore(tmp_path).locked(),
        ):
            pass
    with ResultStore(tmp_path).locked():
        pass


# -- executors ------------------------------------------------------------------------------


@pytest.mark.parametrize("executor", [SerialExecutor(), PoolExecutor(2)], ids=["serial", "pool"])
def test_executors_return_every_result_and_every_error(executor: object) -> None:
    args = [(4.0,), (-1.0,), (9.0,)]
    try:
        out = {a[0]: (res, err) for a, res, err in executor.map(math.sqrt, args)}  # type: ignore[attr-defined]
    finally:
        executor.close()  # type: ignore[attr-defined]
    assert out[4.0] == (2.0, None) and out[9.0] == (3.0, None)
    assert out[-1.0][0] is None and "ValueError: math domain error" in out[-1.0][1]


def _blas_threads_in_tasks(executor: Executor) -> set[int]:
    """The thread counts of every BLAS library, as a task run by ``executor`` sees them."""
    try:
        out = list(executor.map(threadpool_info, [(), ()]))
    finally:
        executor.close()
    assert all(err is None for _, _, err in out), out
    return {lib["num_threads"] for _, libs, _ in out for lib in libs}


@pytest.mark.parametrize("executor", [SerialExecutor(), PoolExecutor(2)], ids=["serial", "pool"])
def test_executors_run_every_task_on_one_blas_thread(
    executor: Executor, machine_blas_threads: None
) -> None:
    """Whatever this process's BLAS threads (no environment variable set): one in each
    task, and this process's own setting back after."""
    before = threadpool_info()
    assert _blas_threads_in_tasks(executor) == {1}
    assert threadpool_info() == before


def test_an_unreachable_scheduler_is_a_clear_error() -> None:
    with pytest.raises(
        CampaignError, match=re.escape("cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'")
    ):
        DaskExecutor("tcp://127.0.0.1:9", connect_timeout_s=1.0).start()


# -- a real Dask cluster on loopback ---------------------------------------------------------


def _dask_cli() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "dask"]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A scheduler and a worker process with two single-threaded workers, on 127.0.0.1."""
    from distributed import Client

    tmp = tmp_path_factory.mktemp("dask")
    file = tmp / "scheduler.json"
    logs = [open(tmp / "scheduler.log", "w"), open(tmp / "worker.log", "w")]
    procs = [
        subprocess.Popen(
            [
                *_dask_cli(),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(file),
            ],
            stdout=logs[0],
            stderr=subprocess.STDOUT,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() or not file.read_text().strip():
            assert time.monotonic() < deadline, (tmp / "scheduler.log").read_text()
            assert procs[0].poll() is None, (tmp / "scheduler.log").read_text()
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        procs.append(
            subprocess.Popen(
                [
                    *_dask_cli(),
                    "worker",
                    address,
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--local-directory",
                    str(tmp / "work"),
                ],
                stdout=logs[1],
                stderr=subprocess.STDOUT,
            )
        )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        # SIGTERM closes each gracefully: the workers first, while their scheduler still
        # answers (after the scheduler, a worker process hangs on until its nanny kills it
        # 8 s later).
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in logs:
            f.close()


def test_same_campaign_gives_identical_results_on_dask_and_locally(
    tmp_path: Path, dask_cluster: str, machine_blas_threads: None
) -> None:
    """Bit for bit, with this machine's default BLAS threads in this process (the serial
    run's) and no thread variable set by the tests: each executor pins BLAS itself."""
    assert _blas_threads_in_tasks(DaskExecutor(dask_cluster)) == {1}
    # Two experiments on two workers (lc 0.8 measures its frequency beside the peak of
    # w1(lc), where the estimate is most sensitive to round-off).
    text = SMALL.replace("force_n = [0.05, 0.15]", "force_n = 0.15")
    campaign = load_campaign(_write(tmp_path, text))
    on_dask = run_campaign(campaign, tmp_path / "dask", scheduler=dask_cluster, progress=False)
    assert on_dask.failed == {} and on_dask.ran == 2
    assert "dask scheduler" in on_dask.executor and "2 workers" in on_dask.executor
    local = run_campaign(campaign, tmp_path / "local", workers=2, progress=False)
    serial = run_campaign(campaign, tmp_path / "serial", workers=1, progress=False)
    tables = [ResultStore(tmp_path / d).table() for d in ("dask", "local", "serial")]
    assert all(t.num_rows == 2 for t in tables)
    assert _comparable(tables[0]) == _comparable(tables[1]) == _comparable(tables[2])
    # The rows are real experiments, not placeholders.
    rows = tables[0].to_pylist()
    assert {r["final_state"] for r in rows} == {"completed"}
    assert all(0 < r["impact_delay_ms"] < 5 and abs(r["contact_error_mm"]) < 10 for r in rows)
    workers = {r["worker"] for r in tables[0].to_pylist()}
    assert workers and not workers & {r["worker"] for r in tables[1].to_pylist()}
    assert local.executor.startswith("local process pool") and serial.executor == "in this process"
    # Calibrated once, with the same threshold everywhere.
    cal = [ResultStore(tmp_path / d).calibrations() for d in ("dask", "local")]
    assert len(cal[0]) == 1 and cal[0] == cal[1]
    # Run again on the cluster: nothing to do.
    again = run_campaign(campaign, tmp_path / "dask", scheduler=dask_cluster, progress=False)
    assert (again.done_before, again.ran) == (2, 0)


def test_a_campaign_killed_part_way_finishes_every_experiment_exactly_once(
    tmp_path: Path,
) -> None:
    text = """
name = "killed"
[[grid]]
axes = "azimuth"
contact = [0.3, 0.6, 0.9]
force_n = [0.05, 0.15]
[grid.params.control]
impact_threshold_nm_s = 2.0
impact_threshold_calibrated = true
"""
    path = _write(tmp_path, text)
    out = tmp_path / "out"
    total = len(load_campaign(path).experiments())
    cmd = [
        sys.executable,
        "-m",
        "flexantenna.cli",
        "campaign",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--json",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    results = out / "results"
    deadline = time.monotonic() + 120
    try:
        while not (results.exists() and len(list(results.glob("*.parquet"))) >= 2):
            assert proc.poll() is None, "the campaign ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool, mid-flight
        proc.wait()
    survived = {p.name: p.read_bytes() for p in results.glob("*.parquet")}
    assert 2 <= len(survived) < total, "kill it part way"
    # Every file left is a whole row.
    assert ResultStore(out).table().num_rows == len(survived)
    report = run_campaign(load_campaign(path), out, workers=2, progress=False)
    assert report.failed == {}
    assert report.done_before == len(survived) and report.ran == total - len(survived)
    table = ResultStore(out).table()
    keys = table.column("key").to_pylist()
    assert sorted(keys) == sorted(e.key for e in load_campaign(path).experiments())
    assert len(keys) == len(set(keys)) == total
    # What survived the kill was kept as it was, not run again.
    assert all((results / name).read_bytes() == data for name, data in survived.items())
    assert not list(results.glob(".*"))


def test_cli_campaign_reports_and_writes_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = SMALL.replace("contact = [0.4, 0.8]", "contact = 0.6").replace(
        "force_n = [0.05, 0.15]", "force_n = 0.1"
    )
    path = _write(tmp_path, text)
    assert (
        main(["campaign", str(path), "--out", str(tmp_path / "o"), "--workers", "1", "--json"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["total"] == 1 and out["ran"] == 1 and out["failed"] == {}
    lines = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert len(lines) == 2 and lines[0].startswith('"key","campaign","grid","axis"')


# -- data that is damaged, foreign or orphaned (issue G, defect 7) --------------------------
def test_corrupt_foreign_rows_and_calibrations_are_set_aside_and_run_again(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    import pyarrow.parquet as pq

    text = SMALL.replace("contact = [0.4, 0.8]", "contact = 0.6").replace(
        "force_n = [0.05, 0.15]", "force_n = [0.05, 0.1]"
    )
    campaign = load_campaign(_write(tmp_path, text))
    out = tmp_path / "out"
    run_campaign(campaign, out, workers=1, progress=False)
    results = out / "results"
    rows = sorted(results.glob("*.parquet"))
    assert len(rows) == 2
    truncated, _ = rows
    truncated.write_bytes(truncated.read_bytes()[:100])  # a crash or a full disk
    pq.write_table(pa.table({"colour": ["red"]}), results / "foreign.parquet")
    (out / "calibrations.json").write_text('{"abc": {"threshold')  # cut short
    with caplog.at_level("WARNING"):
        report = run_campaign(campaign, out, workers=1, progress=False)
    assert report.failed == {} and report.ran == 1 and report.done_before == 1
    quarantine = results / "_quarantine"
    assert {p.name for p in quarantine.iterdir()} >= {truncated.name, "foreign.parquet"}
    assert any(p.name.startswith("calibrations.") for p in quarantine.iterdir())
    assert "runs again" in caplog.text
    table = ResultStore(out).table()
    assert table.num_rows == 2 and None not in table.column("final_state").to_pylist()
    # The dataset stays readable: discovery skips the quarantine.
    import pyarrow.dataset as ds

    assert ds.dataset(results, format="parquet").to_table().num_rows == 2


def test_pool_workers_exit_when_their_parent_is_killed(tmp_path: Path) -> None:
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, sys, time\n"
        "from flexantenna.experiments.campaign import PoolExecutor\n"
        "if __name__ == '__main__':\n"
        "    ex = PoolExecutor(2)\n"
        "    ex.start()\n"
        "    list(ex.map(time.sleep, [(0.01,), (0.01,)]))\n"
        "    print(' '.join(map(str, ex._pool._processes)), flush=True)\n"  # type: ignore
        "    list(ex.map(time.sleep, [(60,), (60,)]))\n"
    )
    proc = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        assert proc.stdout is not None
        pids = [int(p) for p in proc.stdout.readline().split()]
        assert len(pids) == 2
        os.kill(proc.pid, signal.SIGKILL)  # the parent only, not its group
        proc.wait(timeout=10)

        def alive(pid: int) -> bool:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return False
            # A zombie (exited, not yet reaped by init) is gone for our purpose.
            try:
                with open(f"/proc/{pid}/stat") as f:
                    return f.read().split()[2] != "Z"
            except OSError:
                return False

        deadline = time.monotonic() + 10
        while any(alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(alive(p) for p in pids), "workers outlived their parent"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_a_grid_can_run_its_own_robot_file(tmp_path: Path) -> None:
    """A grid's ``params_file`` (the output of ``flexantenna identify``, say) replaces the
    campaign's robot for that grid; the campaign's [params] still apply on top."""
    (tmp_path / "rod.toml").write_text("[beam]\nlinear_density_kg_m = 0.0055\n")
    c = load_campaign(
        _write(
            tmp_path,
            """
[params.twin.rod]
damping_ratio = 0.03
[[grid]]
name = "nominal"
[[grid]]
name = "identified"
params_file = "rod.toml"
""",
        )
    )
    nominal, identified = c.experiments()
    assert nominal.params().beam.linear_density_kg_m == SystemParams().beam.linear_density_kg_m
    assert identified.params().beam.linear_density_kg_m == 0.0055
    assert (
        identified.params().twin.rod.damping_ratio
        == 0.03
        == nominal.params().twin.rod.damping_ratio
    )
    with pytest.raises(CampaignError, match=r"grid 1 \('a'\)|grid 1.*params_file=5"):
        load_campaign(_write(tmp_path, '[[grid]]\nname = "a"\nparams_file = 5\n', "bad.toml"))


def test_contact_error_statistics_per_grid() -> None:
    """A second route to contact_errors.json's numbers, on hand-made rows: an estimate with
    no uncertainty (a tip clipped to the table's end, 0 mm) is covered when exact; a run
    without an estimate is left out, its window too."""
    from flexantenna.experiments.procedures import contact_errors_by_grid

    def row(grid: str, err: float | None, unc: float | None, win: float | None) -> dict:
        return {
            "grid": grid,
            "contact_error_mm": err,
            "contact_uncertainty_mm": unc,
            "estimation_window_s": win,
        }

    rows = [
        row("a", 0.5, 1.0, 0.7),
        row("a", -3.0, 1.0, 0.7),
        row("a", 0.0, 0.0, 0.7),
        row("a", None, None, None),
        row("b", 1.5, 2.0, 0.5),
    ]
    stats = contact_errors_by_grid(rows)
    a = stats["a"]
    assert a["estimates"] == 3 and a["mean_abs_error_mm"] == pytest.approx(3.5 / 3)
    assert a["max_abs_error_mm"] == 3.0 and a["within_1mm"] == pytest.approx(2 / 3)
    assert a["within_2mm"] == pytest.approx(2 / 3)
    assert a["covered_by_uncertainty"] == pytest.approx(2 / 3)
    assert a["estimation_window_s"] == pytest.approx(0.7)
    assert stats["b"]["within_1mm"] == 0.0 and stats["b"]["covered_by_uncertainty"] == 1.0
