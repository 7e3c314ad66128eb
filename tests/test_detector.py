"""The CUSUM impact test: its thresholds against a simulation of its false alarms, its
reaction to a jump and to a slow rise, and its adaptation to the sensor's noise."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable

import numpy as np
import pytest

import flexantenna as fa
from flexantenna.control.impact import (
    CusumTest,
    ImpactDetector,
    cusum_run_length,
    impact_detector,
    noise_from_samples,
)
from flexantenna.control.settings import ExperimentSettings, SettingsError
from flexantenna.experiments.prepare import calibrated_params
from flexantenna.params import SystemParams


@pytest.fixture(scope="module")
def params() -> SystemParams:
    """The prototype with the paper's threshold calibrated for its own sensor."""
    p, _ = calibrated_params(SystemParams(), ExperimentSettings(detector="paper"))
    return p


def _alarms(test: CusumTest, x: np.ndarray, sigma: float) -> int:
    """Alarms over ``x`` (N m), the test restarted after each."""
    test.set_noise(sigma)
    count = 0
    for v in x:
        if test.update(float(v)):
            count += 1
            test.set_noise(sigma)
    return count


@pytest.mark.parametrize("drift, threshold", [(0.5, 3.0), (1.0, 2.5)])
def test_siegmund_run_length_matches_a_simulated_one_sided_cusum(
    drift: float, threshold: float
) -> None:
    """The approximation against the CUSUM itself on unit Gaussian increments (an
    independent route): the mean samples to the first alarm, over many restarts."""
    rng = np.random.default_rng(3)
    lengths = []
    for _ in range(400):
        g, n = 0.0, 0
        while True:
            n += 1
            g = max(0.0, g + rng.standard_normal() - drift)
            if g > threshold:
                break
        lengths.append(n)
    simulated = float(np.mean(lengths))
    assert cusum_run_length(threshold, drift) == pytest.approx(simulated, rel=0.15)


@pytest.mark.parametrize("rate_per_s", [2.0, 10.0])
def test_false_alarm_rate_on_white_noise_is_the_design_rate(rate_per_s: float) -> None:
    """Rates high enough to count in a simulated minute of free motion at 1 kHz; the
    baseline's own noise makes the real rate a little higher than the design, never
    more than twice it."""
    ts = 1e-3
    test = CusumTest.for_rate(rate_per_s, ts)
    sigma = 5e-4
    x = np.random.default_rng(0).normal(0.0, sigma, 60_000)
    rate = _alarms(test, x, sigma) / (x.size * ts)
    assert 0.5 * rate_per_s < rate < 2.0 * rate_per_s


def test_design_thresholds_grow_as_the_rate_falls() -> None:
    loose, strict = CusumTest.for_rate(1.0, 1e-3), CusumTest.for_rate(1e-6, 1e-3)
    assert strict.threshold > loose.threshold and strict.jump > loose.jump
    # The jump test's own share: a quarter of the per-sample budget in each tail.
    from scipy.stats import norm

    assert loose.jump == pytest.approx(norm.isf(1e-3 / 4))


def test_a_jump_fires_at_once_and_a_slow_rise_within_the_cusum_time() -> None:
    sigma = 1e-3
    test = CusumTest.for_rate(1e-4, 1e-3)
    test.set_noise(sigma)
    assert not any(test.update(0.0) for _ in range(50))
    assert test.update(1.2 * test.jump * sigma)  # one sample: the jump test
    # A ramp of 1.5 sigma per sample stays under the jump test for a while, and the sum
    # catches it: within the samples it needs to climb h at (1.5 k - nu) per sample.
    test.set_noise(sigma)
    k = 0
    while not test.update(1.5 * sigma * (k + 1)):
        k += 1
    bound = math.ceil(
        max(math.sqrt(2 * test.threshold / 1.5), test.jump / 1.5) + 2
    )  # sum_k (1.5 k - 1) > h
    assert k + 1 <= bound


def test_noise_estimate_ignores_a_slow_drift() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(300) * 1e-3
    sigma = 4e-4
    x = 0.01 * t + rng.normal(0.0, sigma, t.size)  # a 10 mN m/s drift under the noise
    assert noise_from_samples(x) == pytest.approx(sigma, rel=0.12)


def test_the_detector_needs_a_tare_long_enough_to_measure_the_noise(
    params: SystemParams,
) -> None:
    with pytest.raises(SettingsError, match=r"tare_s=0\.005 must hold at least 20 samples"):
        impact_detector(params.robot, ExperimentSettings(tare_s=0.005, detector="cusum"), 0)
    # The paper's test needs no noise estimate.
    det = impact_detector(params.robot, ExperimentSettings(tare_s=0.005, detector="paper"), 0)
    assert isinstance(det, ImpactDetector) and det.test is None


def test_cusum_detector_refuses_to_run_before_the_noise_is_known(params: SystemParams) -> None:
    det = impact_detector(params.robot, ExperimentSettings(detector="cusum"), 0)
    det.reset(0.0)
    with pytest.raises(RuntimeError, match="set_noise"):
        det.update(0.0, 0.0)


@pytest.mark.parametrize("noise", [2.0, 5.0])
def test_cusum_detector_adapts_to_a_noisier_sensor(params: SystemParams, noise: float) -> None:
    """Fault injection: the F/T noise multiplied after the threshold was calibrated.  The
    paper's test, calibrated for the prototype's sensor, fires in the air (a false
    impact); the CUSUM test measures the new noise during the tare, waits for the
    contact and the run completes."""
    sensor = params.twin.sensor
    noisy = dataclasses.replace(
        sensor,
        noise_force_n=tuple(noise * v for v in sensor.noise_force_n),
        noise_torque_nm=noise * sensor.noise_torque_nm,
    )
    p = dataclasses.replace(params, twin=dataclasses.replace(params.twin, sensor=noisy))
    paper = fa.run_scenario(p, fa.Scenario(seed=1), settings=ExperimentSettings(detector="paper"))
    assert paper.metrics.false_impacts == 1
    cusum = ExperimentSettings(detector="cusum")
    default = fa.run_scenario(p, fa.Scenario(seed=1), settings=cusum).metrics
    assert default.false_impacts == 0 and default.final_state == "completed"
    assert default.impact_delay_ms >= 0  # after the contact, not before


def test_model_error_calibration_is_zero_on_noise_and_covers_a_wrong_model() -> None:
    """Free sweeps of white noise need no model error; a residual that also oscillates
    slowly (a free model with the wrong first frequency) needs one, of the order of the
    oscillation, and with it the test keeps silent over those sweeps."""
    from flexantenna.control.impact import calibrate_model_error_nm

    rng = np.random.default_rng(11)
    sigma, n = 5e-4, 400
    t = np.arange(n) * 1e-3
    test = CusumTest.for_rate(1e-4, 1e-3)
    noise = [rng.normal(0, sigma, n) for _ in range(4)]
    assert calibrate_model_error_nm(noise, [sigma] * 4, test) == 0.0
    wrong = [x + 1.5e-3 * np.sin(2 * np.pi * 10.0 * t) for x in noise]  # 3 sigma at 10 Hz
    error = calibrate_model_error_nm(wrong, [sigma] * 4, test, margin=1.0)
    assert 0.2 * 1.5e-3 < error < 3 * 1.5e-3
    for x in wrong:
        test.set_noise(math.hypot(sigma, error))
        assert not any(test.update(float(v)) for v in x)


def test_the_cusum_is_scaled_by_the_tares_spread_when_the_rod_still_rings() -> None:
    """At rest the spread is the white noise (a drift taken out); a ring left from an earlier
    move widens it, as it will widen the sweep's residual; the first differences alone do
    not see it."""
    from flexantenna.control.cusum import noise_from_samples, rest_spread_nm

    rng = np.random.default_rng(3)
    t = np.arange(1000) * 1e-3
    rest = rng.normal(0, 5e-4, t.size) + 2e-3 * t  # a slow drift
    assert rest_spread_nm(rest) == pytest.approx(noise_from_samples(rest), rel=0.05)
    ringing = rest + 1e-3 * np.sin(2 * np.pi * 10.0 * t)
    assert noise_from_samples(ringing) == pytest.approx(noise_from_samples(rest), rel=0.05)
    assert rest_spread_nm(ringing) == pytest.approx(math.hypot(5e-4, 1e-3 / math.sqrt(2)), rel=0.05)


def test_the_batched_cusum_is_the_tests_own_recursion() -> None:
    """Two routes to how near the test comes to firing over a record: the batched
    recursion of the calibration and :meth:`CusumTest.update` sample by sample, on records
    of noise, of a slow oscillation, of a step that fires, with NaN samples, and each with
    its own noise."""
    from flexantenna.control.cusum import _peaks

    rng = np.random.default_rng(4)
    test = CusumTest.for_rate(1e-4, 1e-3)
    n, sigma = 500, 5e-4
    t = np.arange(n) * 1e-3
    records = np.stack([
        rng.normal(0, sigma, n),
        rng.normal(0, sigma, n) + 1.2e-3 * np.sin(2 * np.pi * 10.0 * t),
        rng.normal(0, sigma, n) + np.where(t > 0.3, 4e-3, 0.0),
        np.where(rng.random(n) < 0.1, np.nan, rng.normal(0, sigma, n)),
    ])  # fmt: skip
    noises = np.array([sigma, 0.8 * sigma, sigma, 1.3 * sigma])
    batched = _peaks(test, records, noises)
    for record, noise, got in zip(records, noises, batched, strict=True):
        test.set_noise(float(noise))
        peak = 0.0
        for v in record:
            if not math.isfinite(v):
                continue
            fired = test.update(float(v))
            peak = max(peak, test.statistic / test.threshold, abs(test.innovation) / test.jump)
            if fired:
                peak = max(peak, 1.0)
                break
        assert got == pytest.approx(peak, rel=1e-12, abs=1e-15)
    assert batched[2] >= 1.0 > batched[0]


def test_the_model_error_certified_on_four_sweeps_holds_on_sweeps_not_run() -> None:
    """The free model's error repeats from sweep to sweep, the noise does not: certified
    on four sweeps and on synthetic ones made of their mean and fresh noise, the model
    error keeps 300 further sweeps (the same error, new noise) from firing more often than
    the four alone would."""
    from flexantenna.control.impact import calibrate_model_error_nm

    rng = np.random.default_rng(8)
    sigma, n = 5e-4, 700
    t = np.arange(n) * 1e-3
    error_shape = 1.0e-3 * np.sin(2 * np.pi * 9.0 * t) * np.exp(-t / 0.4)
    test = CusumTest.for_rate(1e-4, 1e-3)

    def sweeps(k: int) -> list[np.ndarray]:
        return [error_shape + rng.normal(0, sigma, n) for _ in range(k)]

    four = sweeps(4)
    real_only = calibrate_model_error_nm(four, [sigma] * 4, test, realizations=0)
    certified = calibrate_model_error_nm(four, [sigma] * 4, test)
    assert certified >= real_only
    fresh = sweeps(300)

    def fired(extra: float) -> int:
        count = 0
        for x in fresh:
            test.set_noise(math.hypot(sigma, extra))
            count += any(test.update(float(v)) for v in x)
        return count

    assert fired(certified) <= fired(real_only)
    assert fired(certified) <= 3  # (the test's own budget: 1e-4 /s over 0.7 s, 300 times)


def test_cusum_detector_calibrated_on_a_rod_with_a_tip_mass_stays_silent_in_free_air() -> None:
    """Fault injection: a tip mass of 10 % of the rod's that the controller's free model
    does not have.  Uncalibrated (no model error) the CUSUM test fires in free sweeps;
    calibrated on four free sweeps of that rod, it does not, and it still finds the object."""
    p = SystemParams()
    rod = dataclasses.replace(p.twin.rod, tip_mass_kg=0.1 * p.beam.mass_kg)
    p = dataclasses.replace(p, twin=dataclasses.replace(p.twin, rod=rod))
    cusum = ExperimentSettings(detector="cusum")
    calibrated, cal = calibrated_params(p, cusum)
    assert cal.model_error_nm > 0
    from flexantenna.experiments.detection import detection_study

    bare = detection_study(
        p.with_impact_threshold(calibrated.control.impact_threshold_nm_s, 0.0),
        cusum,
        contacts=(),
        free_runs=20,
    )
    study = detection_study(calibrated, cusum, contacts=(0.4, 0.8), seeds=1, free_runs=20)
    assert bare.false_in_free > 0
    assert study.false_in_free == 0 and study.false_in_grid == 0 and study.missed == 0


def test_model_error_calibration_refuses_sweeps_that_were_not_free() -> None:
    """Fault injection: an object in the way during the calibration (a 5 N m step in the
    residual): a clear error, not a model error that would blind the test."""
    from flexantenna.control.impact import calibrate_model_error_nm
    from flexantenna.errors import UserError

    rng = np.random.default_rng(2)
    x = rng.normal(0, 5e-4, 400)
    x[200:] += 5.0
    with pytest.raises(UserError, match="object in the way"):
        calibrate_model_error_nm([x], [5e-4], CusumTest.for_rate(1e-4, 1e-3))


# ------------------------------------------------------- the earliest an impact can be seen
def test_the_bound_is_the_matched_filters_median_detection() -> None:
    """``delay_bound_s`` against a simulation of the detector it bounds: the matched filter
    of a known signal in white noise fires with probability one half or more at the bound's
    sample, and with less than one half a sample before, on two signal shapes."""
    from scipy.special import ndtri

    from flexantenna.experiments.detection_bound import delay_bound_s

    rng = np.random.default_rng(3)
    ts, sigma, alpha = 1e-3, 0.5e-3, 1e-6
    z = -ndtri(alpha)
    t = ts * np.arange(1, 41)
    contact = 0.0104
    for shape in (lambda k: 3e-5 * k**2, lambda k: 1e-3 * (1 - np.exp(-k / 6.0))):
        k = np.clip((t - contact) / ts, 0, None)
        signal = np.where(t > contact, shape(np.ceil(k)), 0.0)
        bound = delay_bound_s(t, signal, contact, sigma, alpha)
        n = int(np.nonzero(np.isclose(t - contact, bound))[0][0])
        noise = rng.normal(0.0, sigma, size=(4000, t.size))

        def fired(at: int, signal: np.ndarray = signal, noise: np.ndarray = noise) -> float:
            s = signal[: at + 1]
            statistic = (noise[:, : at + 1] + s) @ s / (np.linalg.norm(s) * sigma)
            return float(np.mean(statistic >= z))

        assert fired(n) >= 0.5 - 0.03 and fired(n - 1) < 0.5 - 0.03
    with pytest.raises(ValueError, match="alpha"):
        delay_bound_s(t, t, contact, sigma, 0.7)
    assert delay_bound_s(t, 0 * t, contact, sigma, alpha) == math.inf


@pytest.mark.parametrize(
    ("length_m", "axis", "lc"),
    [(0.475, "azimuth", 0.9), (0.475, "elevation", 0.5), (0.3, "azimuth", 0.6)],
)
def test_the_impact_replayed_without_noise_is_the_runs(
    length_m: float, axis: str, lc: float, caplog: pytest.LogCaptureFixture
) -> None:
    """The bound's two replays reproduce the run (the same first contact; no signal before
    it, one after), and the sensor's latency delays the bound by exactly its samples."""
    from flexantenna.experiments.detection_bound import impact_delay_bound_ms, impact_signal_nm
    from flexantenna.twin import place_cylinder

    base = SystemParams()
    params = dataclasses.replace(base, beam=dataclasses.replace(base.beam, length_m=length_m))
    params, _ = calibrated_params(params, axis=axis)  # type: ignore[arg-type]
    result = fa.run_scenario(params, fa.Scenario(axis=axis, contact_nd=lc))  # type: ignore[arg-type]
    k = 0 if axis == "azimuth" else 1
    contact = result.truth.first_contact_s[k]
    assert contact is not None
    obj = place_cylinder(params, axis, lc, theta_e_rad=result.scenario.theta_e_rad)  # type: ignore[arg-type]
    log = result.series
    volts = list(zip(log["voltage_azimuth_v"], log["voltage_elevation_v"], strict=True))
    t, signal, replayed = impact_signal_nm(params, obj, axis, volts[: int(contact / 1e-3) + 30])  # type: ignore[arg-type]
    assert replayed == pytest.approx(contact, abs=1e-12)
    scale = float(np.max(np.abs(signal)))
    assert scale > 10 * params.twin.sensor.noise_torque_nm
    # Before the contact the two replays differ by round-off only (their event substeps).
    assert np.max(np.abs(signal[t < contact])) <= 1e-6 * params.twin.sensor.noise_torque_nm
    bound = result.metrics.impact_delay_bound_ms
    assert 0 < bound < 10
    late = dataclasses.replace(
        params,
        twin=dataclasses.replace(
            params.twin, sensor=dataclasses.replace(params.twin.sensor, latency_samples=2)
        ),
    )
    rate = result.settings.false_alarm_rate_per_s
    later = impact_delay_bound_ms(late, obj, axis, log, rate, contact)  # type: ignore[arg-type]
    assert later == pytest.approx(bound + 2.0, abs=1e-6)
    # A replay that does not touch when the run did gives no bound, and says so.
    with caplog.at_level(logging.WARNING, logger="flexantenna.experiments.detection_bound"):
        off = impact_delay_bound_ms(params, obj, axis, log, rate, contact + 0.01)  # type: ignore[arg-type]
    assert math.isnan(off) and "no detection bound" in caplog.text


def test_a_declared_tip_mass_and_clamp_enter_the_detectors_free_model(
    declared_and_hidden: Callable[..., tuple[SystemParams, SystemParams]],
) -> None:
    """A rod with a tip mass of 10 % of its own and a clamp of kL/EI = 100: declared in the
    model, the detector's free model has them and the CUSUM test's calibrated model error
    is a fraction of what it is when only the twin has them; with neither, the free model
    is the paper's, unchanged."""
    from flexantenna.beam.lumped import LumpedBeam

    declared, hidden = declared_and_hidden(SystemParams())
    cusum = ExperimentSettings(detector="cusum")
    _, known = calibrated_params(declared, cusum)
    _, blind = calibrated_params(hidden, cusum)
    assert known.model_error_nm < 0.5 * blind.model_error_nm
    paper = LumpedBeam()
    np.testing.assert_array_equal(paper.free().K, paper.free(0.0, 0.0).K)
    heavier = paper.free(declared.beam.tip_mass_nd, declared.beam.clamp_compliance_nd)
    assert np.all(heavier.frequencies_nd < paper.free().frequencies_nd)
