"""Self-calibration of the rod (issue I, item 4): free sweeps on twins whose rod is unlike
the controller's model."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from flexantenna.beam.lumped import uniform_free_model
from flexantenna.cli import main
from flexantenna.control.background import BACKGROUND_SAMPLES
from flexantenna.control.free_rod import _prediction, _Sweep
from flexantenna.control.identify import RodIdentification
from flexantenna.control.impact import DiscreteFreeRod
from flexantenna.control.settings import ExperimentSettings, SettingsError
from flexantenna.experiments import Scenario, calibrated_params, run_scenario
from flexantenna.experiments.identify import identified_params, identify_on
from flexantenna.params import SystemParams, load_params

BASE = SystemParams()

ATOL_ROUTES_OF_MAX = 1e-6
"""Two routes to the free rod's torque (60 modes), compared to this fraction of the
signal's largest value: both go through the stiffness matrix, whose condition number is
6e7, so each carries ``eps * cond(K)`` ~ 1e-8 of that scale (measured: 1.8e-8 with the
Haswell kernels, 1.0e-8 with Sandybridge's; the samples near zero are off by 4e-6 of
themselves, which is why the comparison is not pointwise relative).  A 0.1 % error in
the damping gives 4e-4, one of 0.01 % in the time scale 1.4e-3: far above it."""


def _rod(**kw: float) -> SystemParams:
    return dataclasses.replace(
        BASE, twin=dataclasses.replace(BASE.twin, rod=dataclasses.replace(BASE.twin.rod, **kw))
    )


@pytest.mark.parametrize(("tip", "clamp"), [(0.0, 0.0), (0.1, 0.01)])
def test_the_modal_filters_predict_what_the_full_model_does(tip: float, clamp: float) -> None:
    """Two routes to the free rod's torque: one IIR filter per mode (identify) and the
    full state-space recurrence (the impact detector's), with and without a tip mass and
    a compliant clamp."""
    from flexantenna.control.free_rod import _rod_modes

    T, zeta, ts = BASE.beam.scales.time_s * 0.93, 0.03, 1e-3
    rho_l3 = BASE.beam.linear_density_kg_m * BASE.beam.length_m**3
    rng = np.random.default_rng(2)
    angles = np.cumsum(rng.normal(0, 1e-3, 300)) + 0.2
    sweep = _Sweep(angles, np.zeros(300), np.zeros(300), np.arange(300) * ts)
    fast = _prediction([sweep], T, zeta, rho_l3, ts, _rod_modes(tip, clamp))[0]
    model = uniform_free_model(60, tip_mass_nd=tip, clamp_compliance_nd=clamp)
    full = DiscreteFreeRod.of(model, ts / T, rho_l3 / T**2, zeta)
    slow = full.torque_nm(angles) - full.torque_nm(np.full(300, angles[0]))
    assert fast == pytest.approx(slow, rel=0, abs=ATOL_ROUTES_OF_MAX * np.abs(slow).max())


def _assert_identifies(params: SystemParams, ident: RodIdentification) -> None:
    """Measured: T within 0.06 % of the truth (its standard deviation: 0.06-0.07 %), the
    density within 1.4 %, the damping within 0.002, the residual at the sensor's noise (the
    model explains the sweep)."""
    truth = params.twin_beam
    assert ident.time_scale_s == pytest.approx(truth.scales.time_s, rel=1.5e-3)
    assert ident.density_kg_m == pytest.approx(truth.linear_density_kg_m, rel=2e-2)
    # Within three of its reported deviations, which carry the damping's and T's spreads
    # (over seeds the error spreads 0.8-1.2 %; at fixed T and damping it would read 0.55 %).
    assert abs(ident.density_kg_m - truth.linear_density_kg_m) <= 3 * ident.density_std_kg_m
    assert 0.006 < ident.density_std_kg_m / ident.density_kg_m < 0.02
    assert ident.residual_nm == pytest.approx(params.twin.sensor.noise_torque_nm, rel=0.15)
    assert 0.01 < ident.damping_ratio < 0.03  # the twin's rod: 0.02
    ident_params = identified_params(params, ident)
    assert ident_params.twin_beam.flexural_rigidity_nm2 == pytest.approx(
        truth.flexural_rigidity_nm2
    )
    assert ident_params.twin_beam.linear_density_kg_m == pytest.approx(truth.linear_density_kg_m)
    assert ident_params.beam.flexural_rigidity_nm2 == pytest.approx(ident.flexural_rigidity_n_m2)
    # Its uncertainty goes with it (the static probe's compliance carries it).
    # (EI = rho L^4 / T^2: the density's deviation and twice the time scale's.)
    assert ident_params.beam.flexural_rigidity_rel_std == pytest.approx(
        math.hypot(
            ident.density_std_kg_m / ident.density_kg_m,
            2 * ident.time_scale_std_s / ident.time_scale_s,
        )
    )
    assert ident_params.beam.tip_mass_kg == params.beam.tip_mass_kg
    assert ident_params.beam.clamp_stiffness_nm_per_rad == params.beam.clamp_stiffness_nm_per_rad


STIFF_ROD = {"flexural_rigidity_n_m2": 1.15 * 0.08671}
LIGHT_ROD = {"linear_density_kg_m": 0.85 * 0.005}


@pytest.mark.parametrize(
    ("axis", "rod"),
    [("elevation", STIFF_ROD), ("azimuth", LIGHT_ROD), ("elevation", LIGHT_ROD)],
    ids=["stiff-elevation", "light-azimuth", "light-elevation"],
)
def test_identify_finds_the_twins_rod(axis: str, rod: dict[str, float]) -> None:
    """Both axes, on a rod stiffer or lighter than the model (the stiff rod on the azimuth
    is identified through the command line, in the next test)."""
    params = _rod(**rod)
    _assert_identifies(params, identify_on(params, axis=axis))  # type: ignore[arg-type]


def test_identify_takes_a_declared_tip_mass_and_clamp(
    declared_and_hidden: Callable[..., tuple[SystemParams, SystemParams]],
) -> None:
    """A rod 15 % stiffer than the model, with a tip mass of 10 % of its own and a clamp of
    kL/EI = 100 that the model declares: identified as the other rods are.  Without them in
    the model the same sweeps are fitted as well (to the sensor's noise) by a uniform rod
    whose EI is several per cent off: the free sweeps do not tell them apart, so they must
    be declared (docs/estimation.md)."""
    declared, hidden = declared_and_hidden(_rod(**STIFF_ROD))
    _assert_identifies(declared, identify_on(declared, axis="azimuth"))
    blind = identify_on(hidden, axis="azimuth")
    truth = hidden.twin_beam.flexural_rigidity_nm2
    assert abs(blind.flexural_rigidity_n_m2 / truth - 1) > 0.03
    assert blind.residual_nm == pytest.approx(hidden.twin.sensor.noise_torque_nm, rel=0.15)


def test_a_model_that_knows_its_rod_finds_the_contact(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The rod 15 % stiffer than the model, identified on the azimuth through the command
    line (as well as the other rods and axes are); then 11 mm off at lc 0.5 with the model,
    within 2 mm (issue I's goal on a rod unlike the model) with the identified rod's file."""
    (tmp_path / "stiff.toml").write_text("[twin.rod]\nflexural_rigidity_n_m2 = 0.0997165\n")
    out = tmp_path / "rod.toml"
    assert (
        main(["identify", "--params", str(tmp_path / "stiff.toml"), "--out", str(out), "--json"])
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["rod_identified"] is True
    stiff, known = load_params(tmp_path / "stiff.toml"), load_params(out)
    same = _rod(**STIFF_ROD).twin_beam  # the rod of the other rods' test
    assert stiff.twin_beam.flexural_rigidity_nm2 == pytest.approx(same.flexural_rigidity_nm2)
    assert stiff.twin_beam.linear_density_kg_m == same.linear_density_kg_m
    fields = {f.name for f in dataclasses.fields(RodIdentification)}
    _assert_identifies(stiff, RodIdentification(**{k: summary[k] for k in fields}))
    assert known.twin_beam.flexural_rigidity_nm2 == pytest.approx(
        stiff.twin_beam.flexural_rigidity_nm2
    )
    errors = {}
    for name, p in (("model", stiff), ("identified", known)):
        calibrated, _ = calibrated_params(p)
        r = run_scenario(
            calibrated, Scenario(contact_nd=0.5, seed=1), settings=ExperimentSettings(force_n=0.1)
        )
        assert r.metrics.final_state == "completed"
        assert r.metrics.rod_identified is (name == "identified")
        # Stage 3 starts at the end of the hold window (0.7 s after the impact), once the
        # estimate and then the force law, each computed beside the loop, are taken.
        beside = 2 * BACKGROUND_SAMPLES * p.control.sample_time_s
        assert r.metrics.estimation_window_s == pytest.approx(p.control.window_s + beside, abs=2e-3)
        errors[name] = abs(r.metrics.contact_error_mm)
    assert errors["identified"] < 2.0 < 8.0 < errors["model"]
    assert not math.isnan(summary["time_scale_std_s"])


def test_the_batched_modal_filters_are_each_modes_exact_discretisation() -> None:
    """All modes in one batch of exponentials, each transfer function from its trace and
    determinant, against one mode at a time through ``DiscreteFreeRod.from_matrices`` and
    scipy's ``ss2tf`` (an independent route), at two time scales and dampings, with and
    without a tip mass and a clamp."""
    import scipy.signal

    from flexantenna.control import free_rod as ident

    cases = ((0.012, 0.02, 0.05, 0.0, 0.0), (0.03, 0.005, 0.3, 0.1, 0.01))
    for T, zeta, rho_l3, tip, clamp in cases:
        modes = ident._rod_modes(tip, clamp)
        got = ident._modal_filters(T, zeta, rho_l3, 1e-3, modes)
        d = modes.d * (rho_l3 / T**2)
        assert len(got) == modes.w2.size
        for (num, den), wi2, bi, di in zip(got, modes.w2, modes.b, d, strict=True):
            rod = DiscreteFreeRod.from_matrices(
                np.array([[wi2]]), np.array([bi]), np.array([di]), 0.0, 1e-3 / T, 1.0, zeta
            )
            P, g0, g1, c = rod.phi, rod.g0, rod.g1, rod.c
            D = np.array([[float(c @ g1)]])
            ref_num, ref_den = scipy.signal.ss2tf(P, (P @ g1 + g0)[:, None], c[None, :], D)
            # Coefficients of order one; the eigenvalue route of ss2tf rounds to ~1e-15.
            np.testing.assert_allclose(den, ref_den, rtol=0, atol=1e-12)
            scale = max(1.0, float(np.max(np.abs(ref_num))))
            np.testing.assert_allclose(num, ref_num[0], rtol=0, atol=1e-12 * scale)


def test_the_static_fit_recovers_ei_and_the_clamp_within_its_deviations() -> None:
    """Presses drawn from ``C = lc / (3 EI) + c`` with errors on both the lever arm and the
    compliance, over 300 seeds: EI and the clamp's compliance come within their reported
    deviations (the errors over them spread about 1); a known clamp is taken as given."""
    from flexantenna.control.rod_statics import fit_static_rod

    ei, c = 0.09, 0.05
    lc = np.array([0.19, 0.30, 0.45])
    lc_sd, comp_sd = np.full(3, 1.5e-3), 1e-3 * (lc / (3 * ei) + c)
    rng = np.random.default_rng(5)
    z_ei, z_c = [], []
    for _ in range(300):
        true_c = lc / (3 * ei) + c
        fit = fit_static_rod(
            lc + rng.normal(0, lc_sd), lc_sd, true_c + rng.normal(0, comp_sd), comp_sd
        )
        z_ei.append((fit.flexural_rigidity_n_m2 - ei) / fit.flexural_rigidity_std_n_m2)
        z_c.append((fit.clamp_compliance_rad_per_nm - c) / fit.clamp_compliance_std_rad_per_nm)
        assert fit.presses == 3
    for z in (np.array(z_ei), np.array(z_c)):
        assert abs(np.mean(z)) < 0.25 and 0.8 < np.std(z) < 1.25
    known = fit_static_rod(lc, lc_sd, lc / (3 * ei) + c, comp_sd, clamp_compliance_rad_per_nm=c)
    assert known.flexural_rigidity_n_m2 == pytest.approx(ei, rel=1e-12)
    assert known.clamp_compliance_rad_per_nm == c and math.isnan(
        known.clamp_compliance_std_rad_per_nm
    )
    with pytest.raises(SettingsError, match="two contact points"):
        fit_static_rod([0.3], [1e-3], [3.0], [1e-3])
    with pytest.raises(SettingsError, match="no lever arm"):
        fit_static_rod([0.3, math.nan], [1e-3] * 2, [3.0, 4.0], [1e-3] * 2)


@pytest.mark.parametrize(
    "rod",
    [{"clamp_stiffness_nm_per_rad": 18.25}, {"tip_mass_kg": 0.0002375}, {}],
    ids=["clamp", "tip-mass", "nominal"],
)
def test_presses_give_ei_and_the_clamp_that_sweeps_cannot(rod: dict[str, float]) -> None:
    """Two presses on rigid objects of the twin (lc 0.4 and 0.95): EI within three of its
    deviations whatever the tip mass, and a clamp of kL/EI 100 resolved and within three
    of its deviations; a rigid clamp is found rigid, and the identified model says so.
    With that EI the sweeps see a tip mass of 10 % of the rod's (to about a fifth of it)
    and none on the other rods."""
    from flexantenna.experiments.identify import presses_on_twin

    params = _rod(**rod)
    truth = params.twin_beam
    ident = identify_on(params, presses=presses_on_twin(params, (0.4, 0.95)))
    st = ident.static
    assert st is not None and st.presses == 2
    ei = truth.flexural_rigidity_nm2
    assert abs(ident.flexural_rigidity_n_m2 - ei) <= 3 * st.flexural_rigidity_std_n_m2
    assert st.flexural_rigidity_std_n_m2 / ei < 0.02
    after = identified_params(params, ident)
    known = after.beam
    # The twin keeps its own rod, whatever the model now says of the clamp.
    assert after.twin_beam.clamp_stiffness_nm_per_rad == truth.clamp_stiffness_nm_per_rad
    assert after.twin_beam.tip_mass_kg == truth.tip_mass_kg
    assert after.twin_beam.flexural_rigidity_nm2 == pytest.approx(ei, rel=1e-12)
    c = truth.clamp_compliance_rad_per_nm
    if c:
        assert st.clamp_resolved
        assert abs(st.clamp_compliance_rad_per_nm - c) <= 3 * st.clamp_compliance_std_rad_per_nm
        assert known.clamp_stiffness_nm_per_rad == pytest.approx(1 / st.clamp_compliance_rad_per_nm)
    else:
        assert st.clamp_compliance_rad_per_nm == 0.0
        assert math.isinf(known.clamp_stiffness_nm_per_rad)
    # The sweeps, with the presses' EI, see the tip mass (reported, not written).
    tip = ident.tip_mass
    assert tip is not None and known.tip_mass_kg == 0.0
    mu = truth.tip_mass_nd
    assert tip.resolved is (mu > 0)
    assert abs(tip.tip_mass_nd - mu) <= 3 * tip.tip_mass_std_nd
    # The model's EI carries the presses' deviation (the time scale's enters the density).
    assert known.flexural_rigidity_rel_std == pytest.approx(
        st.flexural_rigidity_std_n_m2 / st.flexural_rigidity_n_m2
    )


def test_identify_press_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``identify --press`` on the twin writes the clamp it found; on a rig it is refused in
    one line, and a contact point off the rod is refused by name."""
    (tmp_path / "clamp.toml").write_text("[twin.rod]\nclamp_stiffness_nm_per_rad = 18.25\n")
    out = tmp_path / "rod.toml"
    args = ["identify", "--params", str(tmp_path / "clamp.toml"), "--out", str(out)]
    assert main([*args, "--press", "0.4", "0.95"]) == 0
    printed = capsys.readouterr().out
    assert "EI from 2 presses" in printed and "a clamp of" in printed
    assert math.isfinite(load_params(out).beam.clamp_stiffness_nm_per_rad)
    assert main([*args, "--press", "0.4", "--hil", "127.0.0.1"]) != 0
    assert "twin only" in capsys.readouterr().err
    assert main([*args, "--press", "0.4", "1.2"]) != 0
    assert "must lie in (0, 1]" in capsys.readouterr().err


def test_a_press_that_never_completes_is_tried_again_then_refused() -> None:
    """Fault injection: a sweep that times out before it reaches the object, each time; the
    press is tried on new twins, then refused with what each try ended in."""
    from flexantenna.experiments.identify import PRESS_SETTINGS, PRESS_TRIES, presses_on_twin

    short = dataclasses.replace(PRESS_SETTINGS, sweep_timeout_s=0.05)
    with pytest.raises(SettingsError, match=f"no_contact in {PRESS_TRIES} tries"):
        presses_on_twin(BASE, (0.9,), settings=short)


def test_identify_reads_presses_from_earlier_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two runs with the static probe on rigid objects of a rod in a compliant clamp
    (``flexantenna run --probe``, as on a rig), then ``identify --press-runs``: the clamp
    resolved and EI within three of its deviations.  A run without the probe and a file
    that is no summary are refused by name."""
    (tmp_path / "clamp.toml").write_text("[twin.rod]\nclamp_stiffness_nm_per_rad = 18.25\n")
    params = str(tmp_path / "clamp.toml")
    runs = []
    for lc in ("0.4", "0.95"):
        out = tmp_path / f"run_{lc}"
        run = ["run", "--params", params, "--contact", lc, "--probe", "0.6", "--force", "0.1"]
        assert main([*run, "--out", str(out)]) == 0
        runs.append(str(out))
    capsys.readouterr()
    rod = tmp_path / "rod.toml"
    args = ["identify", "--params", params, "--out", str(rod), "--json"]
    assert main([*args, "--press-runs", *runs]) == 0
    summary = json.loads(capsys.readouterr().out)
    st = summary["static"]
    truth = load_params(tmp_path / "clamp.toml").twin_beam
    assert st["presses"] == 2
    assert st["clamp_compliance_rad_per_nm"] > 3 * st["clamp_compliance_std_rad_per_nm"]
    ei = truth.flexural_rigidity_nm2
    assert abs(st["flexural_rigidity_n_m2"] - ei) <= 3 * st["flexural_rigidity_std_n_m2"]
    assert math.isfinite(load_params(rod).beam.clamp_stiffness_nm_per_rad)
    plain = tmp_path / "plain"
    assert main(["run", "--params", params, "--contact", "0.5", "--out", str(plain)]) == 0
    capsys.readouterr()
    assert main([*args, "--press-runs", str(plain)]) != 0
    assert "no press" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("[1, 2]")
    assert main([*args, "--press-runs", str(tmp_path / "bad.json")]) != 0
    assert "cannot read the run summary" in capsys.readouterr().err
