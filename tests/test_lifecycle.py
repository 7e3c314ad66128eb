"""Issue R: the controller built like firmware (a ControllerConfig, saved and loaded), the
backend's lifecycle on every way out of the run loop, typed metrics as the one schema, and
the command line's error discipline."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import flexantenna as fa
from flexantenna.cli import main
from flexantenna.design import ControllerConfig, DesignTables
from flexantenna.experiments import MeasuredMetrics, RunMetrics, controller_config
from flexantenna.experiments.campaign import DEFINITION_COLUMNS, PLACE_COLUMNS, ROW_SCHEMA
from flexantenna.params import ParameterError, SystemParams


@pytest.fixture(scope="module")
def params() -> SystemParams:
    # A calibrated threshold (any value) so that no test here spends time calibrating.
    return SystemParams().with_impact_threshold(2.0)


@pytest.fixture(scope="module")
def config(params: SystemParams) -> ControllerConfig:
    return controller_config(params)


# -------------------------------------------------------------- ControllerConfig
def test_config_round_trips_through_its_file_and_drives_the_same_run(
    tmp_path: Path, params: SystemParams, config: ControllerConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = config.save(tmp_path / "controller.npz")
    assert path == tmp_path / "controller.npz" and path.is_file()

    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the tables were recomputed")

    monkeypatch.setattr(DesignTables, "compute", forbidden)
    loaded = ControllerConfig.load(path, expected=params)
    assert loaded.robot == params.robot and loaded.sensor_range == config.sensor_range
    assert np.array_equal(loaded.tables.kc_rad_per_nm, config.tables.kc_rad_per_nm)
    assert loaded.inner == config.inner
    # The same controller, designed or loaded, gives the same run, sample for sample.
    runs = []
    for c in (config, loaded):
        twin = fa.DigitalTwin(params, [fa.place_cylinder(params, "azimuth", 0.6)], seed=3)
        sup = fa.Supervisor(c, fa.ExperimentSettings(force_s=0.3), axis="azimuth")
        fa.run_on_backend(twin, sup, max_time_s=3.0)
        runs.append(sup.log.arrays())
    assert runs[0].keys() == runs[1].keys()
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k], err_msg=k)


def test_config_refuses_a_file_for_another_robot(tmp_path: Path, config: ControllerConfig) -> None:
    path = config.save(tmp_path / "c.npz")
    moon = dataclasses.replace(SystemParams(), gravity_m_s2=1.62)
    with pytest.raises(ParameterError, match="other parameters"):
        ControllerConfig.load(path, expected=moon)
    # Another impact threshold is the same design.
    ControllerConfig.load(path, expected=SystemParams().with_impact_threshold(7.0))


def test_tables_cli_writes_a_loadable_controller(tmp_path: Path) -> None:
    out = tmp_path / "controller"  # no suffix: written as given, not as controller.npz
    assert main(["tables", "--out", str(out), "-q"]) == 0
    assert out.is_file() and not (tmp_path / "controller.npz").exists()
    loaded = ControllerConfig.load(out, expected=SystemParams())
    assert loaded.sensor_range == SystemParams().twin.sensor.range_ft


def test_config_checks_its_sensor_range(config: ControllerConfig) -> None:
    with pytest.raises(ParameterError, match="sensor_range"):
        dataclasses.replace(config, sensor_range=(1.0, 1.0, 1.0, 1.0, 1.0, math.nan))


# --------------------------------------------------------- the backend's lifecycle
class InjectedError(RuntimeError):
    pass


@pytest.mark.parametrize("fault", [InjectedError, KeyboardInterrupt])
def test_every_way_out_of_the_loop_closes_the_backend(
    params: SystemParams, config: ControllerConfig, fault: type[BaseException]
) -> None:
    twin = fa.DigitalTwin(params, [fa.place_cylinder(params, "azimuth", 0.6)], seed=0)
    sup = fa.Supervisor(config, fa.ExperimentSettings(), axis="azimuth")
    ticks = 0

    def on_tick(_: fa.Sample) -> None:
        nonlocal ticks
        ticks += 1
        if ticks == 400:  # in the sweep, the motor moving
            raise fault("injected")

    with pytest.raises(fault):
        fa.run_on_backend(twin, sup, max_time_s=5.0, on_tick=on_tick)
    with pytest.raises(RuntimeError, match="closed"):
        twin.step(0.0, 0.0)  # closed: nothing more is commanded
    assert len(twin.ground_truth().time_s) == 400  # and nothing after the fault


def test_a_finished_run_and_a_with_block_close_the_backend(
    params: SystemParams, config: ControllerConfig
) -> None:
    twin = fa.DigitalTwin(params, seed=0)
    sup = fa.Supervisor(config, fa.ExperimentSettings(sweep_timeout_s=0.05), axis="azimuth")
    fa.run_on_backend(twin, sup, max_time_s=2.0)
    assert sup.final_state == "no_contact"
    with pytest.raises(RuntimeError, match="closed"):
        twin.step(0.0, 0.0)
    with twin:  # reset activates it again; the block closes it
        twin.reset()
        twin.step(0.0, 0.0)
    with pytest.raises(RuntimeError, match="closed"):
        twin.step(0.0, 0.0)
    assert isinstance(twin, fa.Backend)


# ------------------------------------------------------------- one schema, typed
def test_the_row_schema_is_the_metrics_fields() -> None:
    metrics = RunMetrics(
        final_state="completed",
        impact_threshold_nm_s=2.0,
        impact_threshold_calibrated_here=False,
        impact_delay_ms=1.0,
        false_impacts=0,
        contact_true_mm=400.0,
        contact_estimate_mm=401.0,
        contact_error_mm=1.0,
        frequency_hz=60.0,
        contact_candidates_mm=(300.0, 401.0),
        contact_static_mm=399.0,
        estimate_source="frequency",
        mode_frequency_hz=60.5,
        max_force_n=0.3,
        measured=MeasuredMetrics(force_mean_n=0.15),
    )
    row = metrics.to_row()
    names = list(DEFINITION_COLUMNS) + list(row) + ["version", *PLACE_COLUMNS]
    assert names == ROW_SCHEMA.names
    assert row["measured_force_mean_n"] == 0.15 and row["contact_candidates_mm"] == [300.0, 401.0]
    as_json = metrics.to_json()
    assert as_json["measured"]["force_mean_n"] == 0.15
    assert set(as_json) == {f.name for f in dataclasses.fields(RunMetrics)}


# --------------------------------------------------------------- the command line
def test_a_bug_shows_its_traceback_not_a_user_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr("flexantenna.beam.fit.score_layout", broken)
    with pytest.raises(ZeroDivisionError):
        main(["score", "--masses", "1", "--positions", "1"])


def test_scheduler_without_the_cluster_extra_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import importlib

    real = importlib.import_module

    def no_distributed(name: str, *args: object, **kwargs: object) -> object:
        if name == "distributed":
            raise ImportError("No module named 'distributed'")
        return real(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib, "import_module", no_distributed)
    camp = tmp_path / "c.toml"
    camp.write_text("[[grid]]\ncontact = 0.5\n")
    argv = ["campaign", str(camp), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:1"]
    assert main([*argv, "-q"]) == 2
    err = capsys.readouterr().err
    assert "flexantenna[cluster]" in err and err.count("\n") == 1


def test_a_run_written_over_an_older_one_leaves_none_of_its_figures(
    tmp_path: Path, params: SystemParams
) -> None:
    from flexantenna.reports.run import write_run

    out = tmp_path / "out"
    done = fa.run_scenario(params, fa.Scenario(contact_nd=0.7))
    assert "fig14_stage3_force_control.png" in write_run(done, out)
    aborted = fa.run_scenario(
        params, fa.Scenario(contact_nd=0.7), settings=fa.ExperimentSettings(sweep_timeout_s=0.05)
    )
    names = write_run(aborted, out)
    assert aborted.metrics.final_state == "no_contact"
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # no stage-3 figure left


def test_results_as_tables(params: SystemParams, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    result = fa.run_scenario(
        params, fa.Scenario(contact_nd=0.7), settings=fa.ExperimentSettings(sweep_timeout_s=0.05)
    )
    table = result.to_arrow()
    assert (
        table.column_names == list(result.series) and table.num_rows == result.series["time_s"].size
    )
    monkeypatch.setitem(sys.modules, "pandas", None)  # pandas not installed
    with pytest.raises(fa.UserError, match="pip install pandas"):
        result.to_pandas()
