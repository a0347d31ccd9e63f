"""The paper's estimator: recovery of known formulas, the pseudo-inverse, the blend."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_calibration_set, true_j2, true_linear

from glovesim.calibration import fit_estimator
from glovesim.estimators import FitSettings, PaperEstimator
from glovesim.estimators.paper import pattern_statistics
from glovesim.estimators.paper_reference import plain_estimate
from glovesim.joints import FINGERS, flexion_joints


def test_recovers_known_cubics_and_regressions(calibration_set):
    estimator = fit_estimator(calibration_set)
    assert isinstance(estimator, PaperEstimator)
    for p, model in enumerate(estimator.models):
        probe = np.linspace(50.0, 700.0, 7)
        for finger in FINGERS:
            e, f, g, h = model.cubic[finger]
            fitted = e * probe**3 + f * probe**2 + g * probe + h
            np.testing.assert_allclose(fitted, true_j2(p, probe), atol=1e-6)
            assert model.dip_ratio[finger] == 2.0 / 3.0
        for i, finger in enumerate(FINGERS):
            coef = model.linear[flexion_joints(finger)[2]]
            expected = true_linear(p, i, np.eye(5))  # the weights plus the intercept
            intercept = true_linear(p, i, np.zeros((1, 5)))[0]
            np.testing.assert_allclose(coef[:5], expected - intercept, atol=1e-8)
            assert coef[5] == pytest.approx(intercept, abs=1e-6)


def test_dip_ratio_fit_recovers_the_coupling():
    recording = make_calibration_set()
    for finger in FINGERS:
        j1, j2, _ = flexion_joints(finger)
        recording.angles[j1] = 0.4 * recording.angles[j2]
    estimator = fit_estimator(recording, settings=FitSettings(dip_ratio="fit"))
    for model in estimator.models:
        for finger in FINGERS:
            assert model.dip_ratio[finger] == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize("clamp", ["global", "pattern", "none"])
def test_fast_form_matches_the_equations(calibration_set, clamp):
    estimator = fit_estimator(calibration_set, settings=FitSettings(clamp=clamp))
    rng = np.random.default_rng(3)
    sensors = np.vstack([calibration_set.sensors[::37], rng.uniform(-100, 1100, (40, 5))])
    fast = estimator.estimate(sensors)
    angles, ratios = plain_estimate(estimator, sensors)
    np.testing.assert_allclose(fast.angles, angles, atol=1e-7)
    np.testing.assert_allclose(fast.ratios, ratios, atol=1e-9)


@pytest.mark.parametrize("clamp", ["global", "pattern", "none"])
def test_streaming_equals_batch(calibration_set, clamp):
    estimator = fit_estimator(calibration_set, settings=FitSettings(clamp=clamp))
    far = np.random.default_rng(5).uniform(-300, 1300, (20, 5))
    sensors = np.vstack([calibration_set.sensors[::11], far])
    batch = estimator.estimate(sensors)
    for k, row in enumerate(sensors):
        frame = estimator.estimate_frame(row)
        np.testing.assert_allclose(frame.angles, batch.angles[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(frame.ratios, batch.ratios[k], rtol=0, atol=1e-10)
        assert frame.clamped == batch.clamped[k]


def test_far_sample_gives_finite_angles_and_ratios_summing_to_one(calibration_set):
    estimator = fit_estimator(calibration_set)
    far = np.array([[1e6, -1e6, 5e5, 0.0, 1e9], [-1e3, -1e3, -1e3, -1e3, -1e3]])
    result = estimator.estimate(far)
    assert np.all(np.isfinite(result.angles))
    np.testing.assert_allclose(result.ratios.sum(axis=1), 1.0)
    assert result.clamped.tolist() == [True, True]
    # Clamped: the far sample is estimated as the nearest corner of the calibrated range.
    corner = np.clip(far[0], estimator.sensor_range.clamp_low, estimator.sensor_range.clamp_high)
    np.testing.assert_allclose(result.angles[0], estimator.estimate(corner[None]).angles[0])


def test_one_pattern_gives_that_patterns_formulas():
    recording = make_calibration_set(patterns=("spherical",))
    estimator = fit_estimator(recording)
    result = estimator.estimate(recording.sensors)
    assert result.patterns == ("spherical",)
    np.testing.assert_array_equal(result.ratios, 1.0)
    for i, finger in enumerate(FINGERS):
        j1, j2, j3 = flexion_joints(finger)
        np.testing.assert_allclose(result.angle(j2), true_j2(0, recording.sensors[:, i]), atol=1e-6)
        np.testing.assert_allclose(result.angle(j1), 2 / 3 * result.angle(j2), atol=1e-9)
        np.testing.assert_allclose(
            result.angle(j3), true_linear(0, i, recording.sensors), atol=1e-6
        )


def test_few_trials_give_singular_covariances_handled_by_the_pseudo_inverse():
    recording = make_calibration_set(trials=3)
    estimator = fit_estimator(recording)
    for model in estimator.models:
        assert model.rank.max() <= 2  # three trials span at most two directions
        # The pseudo-inverse's defining identity, Sigma Sigma^+ Sigma = Sigma.
        for n in (0, 25, 49):
            sigma, plus = model.covariance[n], model.precision[n]
            np.testing.assert_allclose(sigma @ plus @ sigma, sigma, atol=1e-6 * abs(sigma).max())
    assert any("singular covariance" in line for line in estimator.diagnostics())
    result = estimator.estimate(recording.sensors)
    assert np.all(np.isfinite(result.angles))
    np.testing.assert_allclose(result.ratios.sum(axis=1), 1.0)


def test_a_sensor_that_never_moves():
    recording = make_calibration_set()
    recording.sensors[:, 4] = 321.0
    estimator = fit_estimator(recording)
    for model in estimator.models:
        assert model.rank.max() == 4
        np.testing.assert_allclose(model.precision[:, 4, :], 0.0, atol=1e-12)
    result = estimator.estimate(recording.sensors)
    assert np.all(np.isfinite(result.angles))


def test_ridge_makes_every_point_full_rank():
    recording = make_calibration_set(trials=3)
    estimator = fit_estimator(recording, settings=FitSettings(ridge=1.0))
    assert all(model.rank.min() == 5 for model in estimator.models)
    assert estimator.diagnostics() == []


def test_statistics_are_the_per_point_mean_and_covariance():
    rng = np.random.default_rng(1)
    times = [np.linspace(0, 1, 11), np.linspace(0, 2, 21), np.linspace(0, 3, 31)]
    trials = [rng.normal(size=(len(t), 5)) for t in times]
    mean, cov, precision, rank = pattern_statistics(trials, times, FitSettings(points=5))
    at_end = np.stack([trial[-1] for trial in trials])
    np.testing.assert_allclose(mean[-1], at_end.mean(axis=0))
    np.testing.assert_allclose(cov[-1], np.cov(at_end.T, ddof=1), atol=1e-12)
    np.testing.assert_allclose(precision[-1], np.linalg.pinv(cov[-1], rcond=1e-6), atol=1e-8)
    assert rank.tolist() == [2] * 5


def test_ratios_pick_the_pattern_a_trial_comes_from(calibration_set):
    estimator = fit_estimator(calibration_set)
    result = estimator.estimate(calibration_set.sensors)
    for trial in calibration_set.trials():
        closed = trial.rows[-10:]
        p = estimator.patterns.index(trial.pattern)
        assert result.ratios[closed, p].mean() > 0.9


def test_clamp_modes_bound_the_cubics_differently(calibration_set):
    tip_rows = calibration_set.pattern == "tip"
    little_max_in_tip = calibration_set.sensors[tip_rows, 4].max()
    probe = np.array([[300.0, 400.0, 400.0, 400.0, 700.0]])  # little far above its tip range
    assert probe[0, 4] > little_max_in_tip * 1.1
    results = {}
    for mode in ("global", "pattern", "none"):
        estimator = fit_estimator(calibration_set, settings=FitSettings(clamp=mode))
        tip = estimator.models[estimator.patterns.index("tip")]
        span = tip.sensor_high[4] - tip.sensor_low[4]
        results[mode] = estimator.estimate(probe)
        if mode == "pattern":
            np.testing.assert_allclose(tip.sensor_high[4], little_max_in_tip)
            assert span > 0
    # In range of the whole set: global and none agree; per pattern differs.
    np.testing.assert_allclose(results["global"].angles, results["none"].angles)
    assert not np.allclose(results["global"].angles, results["pattern"].angles)
    far = np.array([[5000.0, 400.0, 400.0, 400.0, 400.0]])
    loose = fit_estimator(calibration_set, settings=FitSettings(clamp="none")).estimate(far)
    tight = fit_estimator(calibration_set).estimate(far)
    assert not loose.clamped[0] and tight.clamped[0]
    assert abs(loose.angle("thumb_mcp")[0]) > abs(tight.angle("thumb_mcp")[0])
