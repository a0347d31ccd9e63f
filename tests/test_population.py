"""The population estimator (glovesim.estimators.population)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from glovesim.calibration import (
    estimate_file,
    estimate_recording,
    fit_estimator,
    load_calibration,
    save_calibration,
)
from glovesim.data import Recording, read_recording, write_recording
from glovesim.errors import CalibrationError, DataFormatError
from glovesim.estimators import ESTIMATORS, FitSettings, PopulationEstimator
from glovesim.estimators.prior import is_sensed
from glovesim.joints import JOINT_NAMES
from glovesim.pretraining import PretrainOptions, pool_from_recordings, pretrain
from glovesim.scoring import score_recordings
from glovesim.subjects import REPRESENTATIVE_PATTERNS, make_subjects
from glovesim.synth import synthesize

FAST = PretrainOptions(components=3, mixture_samples=3000, iterations=20)
TESTS = ("power", "lateral", "extension")


@pytest.fixture(scope="module")
def prior():
    recording = synthesize(make_subjects(6, 21), (*REPRESENTATIVE_PATTERNS, *TESTS), 2, 21)
    pool = pool_from_recordings([recording], split_subjects=True)
    return pretrain(pool, REPRESENTATIVE_PATTERNS, seed=0, options=FAST)


@pytest.fixture(scope="module")
def user() -> Recording:
    # A person from another seed: not in the pool.
    return synthesize(make_subjects(1, 99), (*REPRESENTATIVE_PATTERNS, *TESTS), 4, 99)


@pytest.fixture(scope="module")
def calibration(user) -> Recording:
    return user.select(np.isin(user.pattern, REPRESENTATIVE_PATTERNS))


@pytest.fixture(scope="module")
def test_set(user) -> Recording:
    return user.select(np.isin(user.pattern, TESTS))


@pytest.fixture(scope="module")
def estimator(prior, calibration) -> PopulationEstimator:
    return fit_estimator(calibration, "population", prior=prior)


def _error(estimator, test: Recording, final: float | None = None) -> float:
    table = score_recordings(test, estimate_recording(estimator, test), final)
    return float(np.mean([row["average"] for row in table.rows.values()]))


def test_registered_beside_the_others() -> None:
    assert ESTIMATORS["population"] is PopulationEstimator
    assert "cubic" in ESTIMATORS


def test_estimates_every_joint_with_an_uncertainty(estimator, test_set) -> None:
    result = estimator.estimate(test_set.sensors)
    assert result.joint_names == JOINT_NAMES
    assert result.angles.shape == result.sd.shape == (len(test_set), 20)
    assert np.all(np.isfinite(result.angles)) and np.all(result.sd > 0)
    sd = dict(zip(JOINT_NAMES, result.sd.mean(axis=0), strict=True))
    # Guesses say they are guesses: every prior joint is less certain than the sensed PIPs.
    guessed = [sd[j] for j in JOINT_NAMES if not is_sensed(j) and not j.endswith("_abd")]
    sensed = [sd[j] for j in JOINT_NAMES if j.endswith("_pip")]
    assert min(guessed) > max(sensed)


def test_beats_the_paper_and_the_cubic_on_an_unseen_person(estimator, calibration, test_set):
    population = _error(estimator, test_set, 0.1)
    paper = _error(fit_estimator(calibration, "paper"), test_set, 0.1)
    cubic = _error(fit_estimator(calibration, "cubic"), test_set, 0.1)
    assert population < paper and population < cubic, (population, paper, cubic)


def test_streaming_equals_batch(estimator, test_set) -> None:
    sensors = test_set.sensors[::7].copy()
    # Far outside the calibrated range, too: clamped, then the tangent, then the z clip.
    sensors[:5] = [[-5000.0] * 5, [9000.0] * 5, [0.0] * 5, [1000.0] * 5, [500.0, -1, 2e4, 3, 7]]
    batch = estimator.estimate(sensors)
    for k, row in enumerate(sensors):
        frame = estimator.estimate_frame(row)
        np.testing.assert_allclose(frame.angles, batch.angles[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(frame.sd, batch.sd[k], rtol=0, atol=1e-9)
        assert bool(frame.clamped) == bool(batch.clamped[k])
    assert batch.clamped[:2].all()
    # A row's numbers do not depend on the batch it came in (up to BLAS summation order).
    single = estimator.estimate(sensors[7:8]).angles[0]
    np.testing.assert_allclose(single, batch.angles[7], rtol=0, atol=1e-9)


def test_calibration_file_round_trips_exactly(estimator, test_set, tmp_path: Path) -> None:
    path = tmp_path / "calib.json"
    save_calibration(estimator, path)
    loaded = load_calibration(path)
    assert isinstance(loaded, PopulationEstimator)
    a, b = estimator.estimate(test_set.sensors), loaded.estimate(test_set.sensors)
    np.testing.assert_array_equal(a.angles, b.angles)
    np.testing.assert_array_equal(a.sd, b.sd)


def test_tampered_calibration_is_rejected(estimator, tmp_path: Path) -> None:
    path = tmp_path / "calib.json"
    save_calibration(estimator, path)
    payload = json.loads(path.read_text())
    payload["parameters"]["prior"]["weights"][0] = -1.0
    path.write_text(json.dumps(payload))
    with pytest.raises(DataFormatError, match="weights"):
        load_calibration(path)
    save_calibration(estimator, path)
    payload = json.loads(path.read_text())
    del payload["parameters"]["cubics"]
    path.write_text(json.dumps(payload))
    with pytest.raises(DataFormatError, match="cubics"):
        load_calibration(path)


def test_fitting_is_deterministic(prior, calibration) -> None:
    a = fit_estimator(calibration, "population", prior=prior).parameters()
    b = fit_estimator(calibration, "population", prior=prior).parameters()
    assert json.dumps(a) == json.dumps(b)


def test_default_prior_is_the_shipped_one(calibration) -> None:
    estimator = fit_estimator(calibration, "population")
    assert estimator.prior.pool["sources"] == ["pool.csv"]
    assert estimator.prior.pool["subjects"] == 16


def test_a_different_joint_set_is_a_clear_error(prior, calibration) -> None:
    lacking = calibration.select(np.arange(len(calibration)))
    del lacking.angles["thumb_abd"]
    with pytest.raises(CalibrationError, match="lacks thumb_abd"):
        fit_estimator(lacking, "population", prior=prior)
    narrow = replace(
        prior,
        joint_names=prior.joint_names[:-1],
        ridge=prior.ridge[:, :-1],
        means=prior.means[:, :-1],
        covariances=prior.covariances[:, :-1, :-1],
        measurement=prior.measurement[:, :-1],
    )
    with pytest.raises(CalibrationError, match="has little_abd the prior does not estimate"):
        fit_estimator(calibration, "population", prior=narrow)


def test_a_calibration_without_a_prior_pattern_is_a_clear_error(prior, calibration) -> None:
    without_tip = calibration.select(calibration.pattern != "tip")
    with pytest.raises(CalibrationError, match=r"pattern\(s\) tip"):
        fit_estimator(without_tip, "population", prior=prior)


def test_task_trials_help_on_their_task(prior, calibration, user) -> None:
    power = user.select(user.pattern == "power")
    trials = power.trials()
    task = power.select(trials[0].rows)
    rest = power.select(np.concatenate([t.rows for t in trials[1:]]))
    plain = fit_estimator(calibration, "population", prior=prior)
    tasked = fit_estimator(calibration, "population", prior=prior, task_trials=task)
    assert tasked.task_samples == len(task)
    assert np.any(tasked.correction != 0)
    assert _error(tasked, rest, 0.1) < _error(plain, rest, 0.1)
    # The task trials pull the joints without a sensor (MCPs, thumb CMC, abductions) toward
    # the task's posture on the power trials they did not see.
    unobserved = [j for j, name in enumerate(JOINT_NAMES) if not is_sensed(name)]
    truth = rest.angle_matrix(JOINT_NAMES)[:, unobserved]
    before = plain.estimate(rest.sensors).angles[:, unobserved]
    after = tasked.estimate(rest.sensors).angles[:, unobserved]
    assert np.abs(after - truth).mean() < np.abs(before - truth).mean()
    assert (
        np.abs(after.mean(0) - truth.mean(0)).mean() < np.abs(before.mean(0) - truth.mean(0)).mean()
    )


def test_task_correction_reaches_the_sensed_joints_and_round_trips(
    prior, calibration, user, tmp_path: Path
) -> None:
    # Every joint is corrected (the sensed ones too, shrunk like the rest), and the correction
    # survives the calibration file: the batch and the frame path agree after a round trip.
    power = user.select(user.pattern == "power")
    task = power.select(power.trials()[0].rows)
    tasked = fit_estimator(calibration, "population", prior=prior, task_trials=task)
    sensed = [j for j, name in enumerate(JOINT_NAMES) if is_sensed(name)]
    assert np.any(tasked.correction[:, sensed] != 0)
    path = tmp_path / "tasked.json"
    save_calibration(tasked, path)
    loaded = load_calibration(path)
    np.testing.assert_array_equal(loaded.correction, tasked.correction)
    frame = power.sensors[len(power) // 2]
    np.testing.assert_allclose(
        loaded.estimate_frame(frame).angles, tasked.estimate(frame[None]).angles[0], atol=1e-9
    )


def test_task_settings_come_from_the_prior(prior, calibration, user) -> None:
    # The weight and ridge are the prior's (chosen when pretraining); a stiffer ridge shrinks
    # the correction toward none.
    power = user.select(user.pattern == "power")
    task = power.select(power.trials()[0].rows)
    options = prior.options
    stiff = replace(prior, options={**options, "task_ridge": 100 * options["task_ridge"]})
    loose = fit_estimator(calibration, "population", prior=prior, task_trials=task)
    shrunk = fit_estimator(calibration, "population", prior=stiff, task_trials=task)
    assert 0 < np.abs(shrunk.correction).sum() < 0.2 * np.abs(loose.correction).sum()


def test_estimate_file_writes_sd_columns(estimator, test_set, tmp_path: Path) -> None:
    calib, data, out = tmp_path / "c.json", tmp_path / "t.csv", tmp_path / "e.csv"
    save_calibration(estimator, calib)
    write_recording(data, test_set)
    estimate_file(calib, data, out)
    header = out.read_text().splitlines()[0].split(",")
    assert [c for c in header if c.startswith("sd_")] == [f"sd_{j}" for j in JOINT_NAMES]
    back = read_recording(out)
    expected = estimator.estimate(test_set.sensors).sd[:, JOINT_NAMES.index("thumb_cmc")]
    np.testing.assert_allclose(back.extra["sd_thumb_cmc"].astype(float), expected, atol=5e-4)


def test_other_methods_refuse_population_options(prior, calibration) -> None:
    with pytest.raises(CalibrationError, match="--method population"):
        fit_estimator(calibration, "paper", prior=prior)
    assert fit_estimator(calibration, "paper", FitSettings()).name == "paper"
