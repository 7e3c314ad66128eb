"""Issue G: bad input is a clear error (a UserError naming the key and its range), never a
crash and never accepted; property tests over the settings, parameter and campaign
validators with hypothesis."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexantenna.control.settings import SETTING_RANGES, ExperimentSettings, SettingsError
from flexantenna.errors import UserError
from flexantenna.experiments.campaign import CampaignError, campaign_from_dict
from flexantenna.params import BeamParams, ParameterError, SystemParams, params_from_dict

ANY_VALUE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
)


@pytest.mark.parametrize("name", sorted(SETTING_RANGES))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=ANY_VALUE)
def test_every_setting_is_in_its_range_or_refused_by_name(name: str, value: object) -> None:
    lo, hi, kind = SETTING_RANGES[name]
    try:
        s = ExperimentSettings(**{name: value})  # type: ignore[arg-type]
    except SettingsError as exc:
        assert name in str(exc)
        return
    accepted = getattr(s, name)
    assert not isinstance(accepted, bool)
    assert (lo <= accepted <= hi) if kind == "int" else (lo < accepted <= hi)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"retract_rad": -0.05}, "retract_rad=-0.05 must lie in (0, 1.5708]"),
        ({"limit_samples": 0}, "limit_samples=0 must be an integer in [1, 100]"),
        ({"limit_samples": 2.5}, "limit_samples=2.5 must be an integer"),
        ({"contact_lost_samples": -1}, "contact_lost_samples=-1"),
        ({"push_rad": -0.01}, "push_rad=-0.01"),
        ({"contact_lost_fraction": 1.5}, "contact_lost_fraction=1.5 must lie in (0, 1]"),
        ({"force_n": 0.0}, "force_n=0.0"),
        ({"force_n": 2.0}, "must be below force_limit_n=1.5"),
        ({"force_s": "long"}, "force_s='long' must be a number"),
        ({"direction": True}, "direction=True"),
        ({"consistency_fraction": "x"}, "consistency_fraction='x'"),
        ({"force_check_n": 0.0}, "force_check_n=0.0 must be a number > 0"),
        ({"force_check_n": -0.01}, "force_check_n=-0.01"),
        ({"force_check_n": True}, "force_check_n=True"),
        ({"force_check_n": math.nan}, "force_check_n=nan"),
        ({"probe_return_average_s": -0.1}, "probe_return_average_s=-0.1 must be 0"),
        ({"probe_return_average_s": math.inf}, "probe_return_average_s=inf must be 0"),
        ({"probe_return_average_s": True}, "probe_return_average_s=True must be a number"),
        ({"probe_speed_rad_s": 3.0}, "probe_speed_rad_s=3.0 must be 0 (the sweep's) or lie in"),
        ({"probe_speed_rad_s": -1.0}, "probe_speed_rad_s=-1.0"),
        ({"probe_ramp": 1}, "probe_ramp=1 must be a bool"),
        ({"release_at_end": "yes"}, "release_at_end='yes' must be a bool"),
        ({"drift_budget_pct": 0.0}, "drift_budget_pct=0.0 must lie in (0, 100]"),
        ({"drift_budget_pct": math.nan}, "drift_budget_pct=nan"),
    ],
)
def test_unsafe_settings_are_refused_with_their_range(
    changes: dict[str, object], message: str
) -> None:
    with pytest.raises(SettingsError) as info:
        ExperimentSettings(**changes)  # type: ignore[arg-type]
    assert message in str(info.value)


@settings(max_examples=80, deadline=None)
@given(
    field=st.sampled_from([f.name for f in dataclasses.fields(BeamParams)]),
    value=ANY_VALUE,
)
def test_beam_parameters_are_valid_or_refused_by_name(field: str, value: object) -> None:
    try:
        beam = BeamParams(**{field: value})  # type: ignore[arg-type]
    except ParameterError as exc:
        assert field in str(exc)
        return
    if field == "identified":  # a flag, not a quantity: only true or false get through
        assert isinstance(value, bool)
        return
    if field == "flexural_rigidity_rel_std":  # an uncertainty: 0 (exact) is allowed
        assert 0 <= getattr(beam, field) < 0.5
        return
    if field == "tip_mass_kg":  # none (0) is allowed
        assert math.isfinite(beam.tip_mass_kg) and beam.tip_mass_kg >= 0
        return
    if field == "clamp_stiffness_nm_per_rad":  # a rigid clamp (inf) is allowed
        assert beam.clamp_stiffness_nm_per_rad > 0 and not isinstance(value, bool)
        return
    assert math.isfinite(getattr(beam, field)) and getattr(beam, field) > 0


@settings(max_examples=60, deadline=None)
@given(
    section=st.sampled_from(["beam", "control", "azimuth", "layout", "twin"]),
    key=st.text(min_size=1, max_size=12),
    value=ANY_VALUE,
)
def test_parameter_files_are_valid_or_a_user_error(section: str, key: str, value: object) -> None:
    try:
        params_from_dict({section: {key: value}}, source="p.toml")
    except UserError as exc:
        assert "p.toml" in str(exc)


GRID_VALUES = st.one_of(ANY_VALUE, st.lists(ANY_VALUE, max_size=3))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    key=st.sampled_from(["axes", "contact", "force_n", "touch_angle_rad", "repetitions", "seed"]),
    value=GRID_VALUES,
)
def test_campaign_grids_are_valid_or_refused_by_name(key: str, value: object) -> None:
    try:
        campaign = campaign_from_dict({"name": "c", "grid": [{key: value}]}, source="c.toml")
    except CampaignError as exc:
        assert "c.toml" in str(exc)
        return
    grid = campaign.grids[0]
    assert grid.size >= 1
    if grid.size <= 1000:  # a million accepted repetitions would take minutes to list
        assert 1 <= len(campaign.experiments()) <= grid.size


def test_an_absurd_repetition_count_is_refused_before_anything_is_built() -> None:
    with pytest.raises(CampaignError, match="at most"):
        campaign_from_dict({"grid": [{"repetitions": 10**8}]}, source="c.toml")


def test_a_params_file_that_is_not_a_name_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CampaignError, match="params_file=5"):
        campaign_from_dict({"params_file": 5, "grid": [{}]}, source="c.toml", base_dir=tmp_path)


def test_system_params_validate_the_twin() -> None:
    with pytest.raises(ParameterError, match="twin"):
        SystemParams(twin="no")  # type: ignore[arg-type]


# ------------------------------------------------- defect 6: crashes and misreports
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["modes", "--params", "{beam_huge}"], "length_m=1e+300 must lie in [0.001, 10]"),
        (["modes", "--params", "{beam_tiny}"], "length_m=5e-324"),
        (["modes", "--params", "{binary}"], "not a TOML parameter file"),
        (["fit", "--masses", "40"], "must be an integer in [1, 12]"),
        (["run", "--settings", "{long}", "--out", "{tmp}"], "force_s='long'"),
        (["campaign", "{escape}", "--out", "{tmp}"], "must be a plain name"),
        (["modes", "--params", "{fast}"], "sample_time_s=0.5 must lie in"),
        (["modes", "--params", "{counts}"], "counts_per_rev=10 must be an integer in"),
        (["modes", "--params", "{late}"], "latency_samples=1000"),
        (["run", "--settings", "{deep}", "--out", "{tmp}"], "its values nest too deep"),
        (["run", "--settings", "{mixed}", "--out", "{tmp}"], "either at the top or all in"),
        (["run", "--settings", "{huge}", "--out", "{tmp}"], "characters ...]"),
        (["run", "--kick", "1e300", "--out", "{tmp}"], "must lie within +-0.1 N s"),
        (["run", "--settings", "", "--out", "{tmp}"], "--settings needs a file"),
        (
            [
                "run",
                "--kick",
                "6e-5",
                "--hil",
                "127.0.0.1",
                "--rdt-port",
                "1",
                "--http-port",
                "1",
                "--motor-port",
                "1",
                "--out",
                "{tmp}",
            ],
            "cannot strike a robot",
        ),
    ],
)
def test_bad_input_is_one_line_naming_the_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    from flexantenna.cli import main

    files = {
        "beam_huge": "[beam]\nlength_m = 1e300\n",
        "beam_tiny": "[beam]\nlength_m = 5e-324\n",
        "long": "[settings]\nforce_s = 'long'\n",
        "escape": "name = '../../escaped'\n[[grid]]\n",
        "fast": "[control]\nsample_time_s = 0.5\n",
        "counts": "[twin]\ncounts_per_rev = 10\n",
        "late": "[twin.sensor]\nlatency_samples = 1000\n",
        "deep": "drift_budget_pct = " + "[" * 500 + "]" * 500 + "\n",
        "mixed": "release_at_end = true\n[settings]\ndrift_budget_pct = 5\n",
        "huge": "release_at_end = '" + "y" * 200_000 + "'\n",
    }
    paths = {"tmp": str(tmp_path)}
    for key, text in files.items():
        (tmp_path / f"{key}.toml").write_text(text)
        paths[key] = str(tmp_path / f"{key}.toml")
    (tmp_path / "binary.toml").write_bytes(b"\x00\x01\xff\xfe")
    paths["binary"] = str(tmp_path / "binary.toml")
    argv = [a.format(**paths) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexantenna: error:") and err.count("\n") == 1
    assert message in err and len(err) < 500
    file_args = [a for a in argv if a.endswith(".toml")]
    if file_args:
        assert file_args[0] in err  # the message names the file
    assert not (tmp_path.parent / "escaped").exists()


def test_a_negative_seed_is_refused_before_anything_runs(
    capsys: pytest.CaptureFixture[str],
) -> None:
    import time

    from flexantenna.cli import main

    start = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        main(["run", "--seed", "-1"])
    assert exc.value.code == 2 and time.perf_counter() - start < 1.0  # no calibration first
    assert "--seed" in capsys.readouterr().err


def test_a_clamp_or_a_tip_mass_beyond_what_holds_a_rod_is_refused() -> None:
    """A clamp softer than a hundredth of ``EI / L`` (once ``5e-324`` ran the twin until
    its state diverged) and a tip mass over ten rod masses are refused with their bounds,
    in ``[beam]`` and in ``[twin.rod]`` alike; the bounds themselves are accepted."""
    from flexantenna.params import SystemParams
    from flexantenna.params.robot import CLAMP_MIN_ND, TIP_MASS_MAX_ND
    from flexantenna.params.twin import RodParams, TwinParams

    beam = BeamParams()
    least = CLAMP_MIN_ND * beam.flexural_rigidity_nm2 / beam.length_m
    assert BeamParams(clamp_stiffness_nm_per_rad=least).clamp_stiffness_nd == pytest.approx(
        CLAMP_MIN_ND
    )
    with pytest.raises(ParameterError, match="does not hold the rod"):
        BeamParams(clamp_stiffness_nm_per_rad=5e-324)
    with pytest.raises(ParameterError, match="times the rod's own mass"):
        BeamParams(tip_mass_kg=1.01 * TIP_MASS_MAX_ND * beam.mass_kg)
    for rod in (RodParams(clamp_stiffness_nm_per_rad=5e-324), RodParams(tip_mass_kg=1e3)):
        with pytest.raises(ParameterError, match=r"\[twin.rod\]"):
            SystemParams(twin=TwinParams(rod=rod))


@pytest.mark.parametrize("angle", [1e300, -0.05, 0.0, 2 * math.pi, math.pi / 2, math.nan])
def test_a_touch_angle_outside_the_workspace_is_refused(angle: float) -> None:
    """The object's touch angle lies ahead of the rod's start, within a quarter turn: 1e300
    once gave a 1497 N run, -0.05 an object inside the rod, 2 pi a wrapped 'completed'."""
    from flexantenna.experiments.scenario import Scenario, ScenarioError

    with pytest.raises(ScenarioError, match="touch angle"):
        Scenario(theta_e_rad=angle)
    assert Scenario(theta_e_rad=0.08).theta_e_rad == 0.08


def test_the_probes_own_settings_check_its_force() -> None:
    """``ProbeSettings`` made directly refuses a press at or over its force limit (a check
    once left unreachable behind a property)."""
    from flexantenna.control.stage_settings import ProbeSettings

    kw = dict(direction=1, probe_move_s=0.05, probe_settle_s=0.05, probe_average_s=0.3,
              sweep_speed_rad_s=1.0, force_limit_n=1.0, estimator="exact")  # fmt: skip
    with pytest.raises(SettingsError, match=r"probe_force_n=5\.0"):
        ProbeSettings(probe_force_n=5.0, **kw)  # type: ignore[arg-type]
    assert ProbeSettings(probe_force_n=0.5, **kw).top_speed_rad_s == 1.0  # type: ignore[arg-type]


def test_an_output_directory_that_cannot_be_one_is_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--out`` naming a file (or a path under one) is refused at once by every command
    that writes a directory, before a campaign or a run is computed."""
    from flexantenna.cli import main

    file = tmp_path / "regular"
    file.write_text("x")
    commands = (
        ["faults", "--quick", "--out", str(file)],
        ["run", "--out", str(file / "sub")],
        ["campaign", "c.toml", "--out", str(file)],
        ["report", "--out", str(file)],
    )
    for argv in commands:
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert "is a file, not a directory" in capsys.readouterr().err
