from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from flexantenna.params import (
    BeamParams,
    ControlParams,
    LumpedLayout,
    MotorParams,
    ParameterError,
    SystemParams,
    load_params,
    params_from_dict,
    save_params,
)


def test_defaults_are_the_paper_tables() -> None:
    p = SystemParams()
    assert p.beam.length_m == 0.475
    assert p.beam.flexural_rigidity_nm2 == pytest.approx(0.08671, rel=1e-4)  # Table 2
    assert p.azimuth.inertia_kg_m2 == 6.18e-7 and p.elevation.inertia_kg_m2 == 1.85e-7
    assert p.azimuth.viscous_friction_nm_s == 3.04e-6
    assert p.elevation.viscous_friction_nm_s == 2.85e-6
    assert (p.azimuth.dead_zone_v, p.elevation.dead_zone_v) == (0.40, 0.45)
    assert p.azimuth.saturation_v == p.elevation.saturation_v == 1.2
    assert p.azimuth.gear_ratio == 100.0
    assert p.control.inner_pole_rad_s == -60.0 and p.control.outer_pole_rad_s == -40.0
    assert p.control.impact_threshold_nm_s == 5.0 and p.control.window_s == 0.7
    assert p.control.sample_time_s == 1e-3
    assert p.layout.masses == (0.49, 0.41, 0.10) and p.layout.positions == (0.26, 0.70, 1.0)
    assert p.control.inner_time_constant_s == pytest.approx(1 / 60)


def test_motor_output_side_values() -> None:
    m = MotorParams()
    assert m.inertia_output_kg_m2 == pytest.approx(6.18e-3)
    assert m.viscous_friction_output_nm_s == pytest.approx(3.04e-2)
    assert m.torque_constant_output_nm_per_v == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("factory", "pattern"),
    [
        (lambda: BeamParams(length_m=0.0), r"length_m=0\.0 must be > 0"),
        (lambda: BeamParams(length_m=-0.3), r"length_m=-0\.3"),
        (lambda: BeamParams(youngs_modulus_pa=math.nan), r"youngs_modulus_pa=nan must be finite"),
        (lambda: BeamParams(diameter_m="1"), r"diameter_m='1' must be a number"),  # type: ignore[arg-type]
        (lambda: MotorParams(inertia_kg_m2=-1e-7), r"inertia_kg_m2=-1e-07"),
        (lambda: MotorParams(dead_zone_v=1.5), r"dead_zone_v=1\.5 must be below saturation_v"),
        (lambda: ControlParams(inner_pole_rad_s=60.0), r"inner_pole_rad_s=60\.0 must be < 0"),
        (lambda: ControlParams(window_s=0.002), r"window_s=0\.002"),
        (lambda: LumpedLayout((0.5, 0.4), (0.5, 1.0)), r"sum to 0\.9, not 1"),
        (lambda: LumpedLayout((0.5, 0.5), (0.7, 0.7)), r"strictly increasing"),
        (lambda: LumpedLayout((0.5, 0.5), (0.7, 0.3)), r"strictly increasing"),
        (lambda: LumpedLayout((0.5, 0.5), (0.3, 0.9)), r"positions\[-1\]=0\.9 must be 1"),
        (lambda: LumpedLayout((0.5, 0.5), (0.0, 1.0)), r"positions\[0\]=0\.0 must lie in \(0, 1\]"),
        (lambda: LumpedLayout((1.2, -0.2), (0.5, 1.0)), r"masses\[1\]=-0\.2 must be > 0"),
        (lambda: LumpedLayout((0.5,), (0.5, 1.0)), r"same length"),
        (lambda: LumpedLayout((), ()), r"at least one mass"),
        (lambda: LumpedLayout((0.5, math.nan), (0.5, 1.0)), r"masses\[1\]=nan"),
        (lambda: SystemParams(gravity_m_s2=-9.81), r"gravity_m_s2=-9\.81"),
        (lambda: BeamParams(tip_mass_kg=-1e-4), r"tip_mass_kg=-0\.0001"),
        (lambda: BeamParams(tip_mass_kg=math.inf), r"tip_mass_kg=inf must be finite"),
        (lambda: BeamParams(clamp_stiffness_nm_per_rad=0.0), r"clamp_stiffness_nm_per_rad=0\.0"),
        (lambda: BeamParams(clamp_stiffness_nm_per_rad=math.nan), r"clamp_stiffness_nm_per_rad"),
    ],
)
def test_bad_values_are_refused_with_field_and_value(factory: object, pattern: str) -> None:
    with pytest.raises(ParameterError, match=pattern):
        factory()  # type: ignore[operator]


def test_params_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        BeamParams().length_m = 1.0  # type: ignore[misc]


def test_toml_round_trip(tmp_path: Path) -> None:
    p = SystemParams(
        beam=BeamParams(length_m=0.6),
        layout=LumpedLayout((0.5, 0.3, 0.2), (0.3, 0.65, 1.0)),
        control=ControlParams(outer_pole_rad_s=-30.0),
        gravity_m_s2=1.62,
    )
    path = tmp_path / "p.toml"
    save_params(p, path)
    assert load_params(path) == p


def test_a_tip_mass_and_a_clamp_round_trip_and_reach_the_twin(tmp_path: Path) -> None:
    """Declared in the model's ``[beam]``, the twin's rod has them too unless its own
    ``[twin.rod]`` says otherwise; a rigid clamp (``inf``) survives the file."""
    from flexantenna.params import RodParams, TwinParams

    beam = BeamParams(tip_mass_kg=2e-4, clamp_stiffness_nm_per_rad=20.0)
    p = SystemParams(beam=beam)
    path = tmp_path / "p.toml"
    save_params(p, path)
    assert load_params(path) == p
    assert p.twin_beam.tip_mass_kg == 2e-4 and p.twin_beam.clamp_stiffness_nm_per_rad == 20.0
    assert beam.tip_mass_nd == pytest.approx(2e-4 / beam.mass_kg)
    assert beam.clamp_compliance_rad_per_nm == pytest.approx(0.05)
    assert beam.clamp_stiffness_nd * beam.clamp_compliance_nd == pytest.approx(1.0)
    own = TwinParams(rod=RodParams(tip_mass_kg=0.0, clamp_stiffness_nm_per_rad=math.inf))
    other = SystemParams(beam=beam, twin=own)
    assert other.twin_beam.tip_mass_kg == 0.0
    assert math.isinf(other.twin_beam.clamp_stiffness_nm_per_rad)
    save_params(other, path)
    assert load_params(path) == other
    assert BeamParams().clamp_compliance_rad_per_nm == 0.0 == BeamParams().tip_mass_nd


def test_partial_file_takes_defaults(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("[beam]\nlength_m = 0.3\n")
    p = load_params(path)
    assert p.beam.length_m == 0.3
    assert p.beam.diameter_m == BeamParams().diameter_m
    assert p.layout == LumpedLayout()


def test_unknown_keys_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("[beam]\nlenght_m = 0.3\n")
    with pytest.raises(ParameterError, match=r"unknown key\(s\) 'lenght_m'.*known keys: "):
        load_params(path)
    with pytest.raises(ParameterError, match=r"unknown key\(s\) 'colour'"):
        params_from_dict({"colour": "red"})


def test_bad_files_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="cannot read parameter file"):
        load_params(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_params(bad)
    bad.write_text("[layout]\nmasses = [0.5, 0.4]\npositions = [0.5, 1.0]\n")
    with pytest.raises(ParameterError, match=r"sum to 0\.9"):
        load_params(bad)
    bad.write_text("beam = 3\n")
    with pytest.raises(ParameterError, match="expected a table"):
        load_params(bad)


def test_gravity_nd(beam: BeamParams) -> None:
    p = SystemParams(beam=beam)
    T = beam.scales.time_s
    assert p.gravity_nd == pytest.approx(9.81 * T**2 / beam.length_m)
