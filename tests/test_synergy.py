"""The synergy-based minimum-variance estimator (glovesim.estimators.synergy)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from glovesim.calibration import fit_estimator, load_calibration, save_calibration
from glovesim.data import Recording
from glovesim.errors import CalibrationError, DataFormatError
from glovesim.estimators import ESTIMATORS, FitSettings
from glovesim.estimators.synergy import SynergyEstimator, SynergyMixtureEstimator
from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints

SENSED = [flexion_joints(f)[1] for f in FINGERS]
PATTERNS = ("a", "b", "c")


def _linear_world(
    seed: int, trials: int = 4, samples: int = 60, dip_ratio: float = 0.3, noise: float = 0.0
) -> Recording:
    """Every joint a fixed linear function of the five sensed joints; sensors linear in those.

    Each pattern closes toward its own random final posture of the sensed joints, so the
    calibration set spans all five directions."""
    # The relation is the same for every seed; the seed draws the trials.
    mixing = np.random.default_rng(12345).normal(0.0, 0.3, (len(JOINT_NAMES), 5))
    rng = np.random.default_rng(seed)
    for i, joint in enumerate(SENSED):
        mixing[JOINT_NAMES.index(joint)] = np.eye(5)[i]
    for finger in FINGERS[1:]:
        j1, j2, _ = flexion_joints(finger)
        mixing[JOINT_NAMES.index(j1)] = dip_ratio * mixing[JOINT_NAMES.index(j2)]
    trial, pattern, t, sensed_rows = [], [], [], []
    for p in PATTERNS:
        final = rng.uniform(20.0, 90.0, 5)
        for k in range(trials):
            tau = np.linspace(0.0, 1.0, samples)
            profile = tau * tau * (3 - 2 * tau)
            target = final + rng.normal(0.0, 8.0, 5)
            sensed_rows.append(np.outer(profile, target) + rng.normal(0.0, 2.0, (samples, 5)))
            trial += [f"{p}{k}"] * samples
            pattern += [p] * samples
            t += list(tau)
    sensed = np.vstack(sensed_rows)
    angles = sensed @ mixing.T
    sensors = 50.0 + 6.0 * sensed + rng.normal(0.0, noise, sensed.shape)
    return Recording(
        trial=trial,
        pattern=pattern,
        t=t,
        sensors=sensors,
        angles={name: angles[:, j] for j, name in enumerate(JOINT_NAMES)},
    )


@pytest.fixture(scope="module")
def world() -> Recording:
    return _linear_world(0)


@pytest.fixture(scope="module")
def fitted(world: Recording) -> SynergyEstimator:
    return SynergyEstimator.fit(world, FitSettings())


def test_registered_and_reachable_by_name(world: Recording) -> None:
    assert ESTIMATORS["synergy"] is SynergyEstimator
    assert ESTIMATORS["synergy-mix"] is SynergyMixtureEstimator
    estimator = fit_estimator(world, "synergy")
    assert isinstance(estimator, SynergyEstimator)
    assert estimator.joint_names == JOINT_NAMES
    assert estimator.patterns == PATTERNS


def test_recovers_a_known_linear_relation(world: Recording, fitted: SynergyEstimator) -> None:
    fresh = _linear_world(1, trials=2)  # the same relation, other trials and postures
    unshrunk = SynergyEstimator.fit(
        world,
        FitSettings(),
        {
            "prior_shrinkage": 0.0,
            "finger_shrinkage": 0.0,
            "strip_ridge": 0.0,
            "prior_floor_deg": 0.0,
            "noise_floor_deg": 0.01,
        },
    )
    truth = fresh.angle_matrix(unshrunk.joint_names)
    # Without shrinkage the minimum-variance estimate is the exact linear relation.
    error = np.abs(unshrunk.estimate(fresh.sensors).angles - truth)
    assert error.max() < 0.05
    # The default shrinks couplings between fingers (they need not carry over to other
    # grasps) but keeps the sensed joints and the couplings within a finger (here DIP-PIP).
    default_error = np.abs(fitted.estimate(fresh.sensors).angles - truth)
    sensed = [fitted.joint_names.index(j) for j in SENSED]
    assert default_error[:, sensed].max() < 0.5
    distal = [fitted.joint_names.index(flexion_joints(f)[0]) for f in FINGERS[1:]]
    assert default_error[:, distal].mean() < 1.0


def test_dip_follows_the_data_not_two_thirds(fitted: SynergyEstimator) -> None:
    fresh = _linear_world(2, trials=1)
    estimate = fitted.estimate(fresh.sensors)
    pip = estimate.angle("index_pip")
    dip = estimate.angle("index_dip")
    closed = pip > 30
    ratio = float(np.median(dip[closed] / pip[closed]))
    assert ratio == pytest.approx(0.3, abs=0.05)


def test_streaming_equals_batch(fitted: SynergyEstimator, world: Recording) -> None:
    batch = fitted.estimate(world.sensors)
    for k in range(0, len(world), 37):
        frame = fitted.estimate_frame(world.sensors[k])
        assert np.array_equal(frame.angles, batch.angles[k])
        assert frame.clamped == batch.clamped[k]


@pytest.mark.parametrize("method", ["synergy", "synergy-mix"])
def test_parameters_round_trip_exactly(method: str, world: Recording, tmp_path) -> None:
    estimator = fit_estimator(world, method)
    path = tmp_path / "calib.json"
    save_calibration(estimator, path)
    loaded = load_calibration(path)
    assert type(loaded) is type(estimator)
    assert loaded.parameters() == estimator.parameters()
    probe = np.vstack([world.sensors, world.sensors[::5] * 1.7 - 40.0])
    assert np.array_equal(loaded.estimate(probe).angles, estimator.estimate(probe).angles)
    assert np.array_equal(loaded.estimate(probe).ratios, estimator.estimate(probe).ratios)
    # And the file is plain JSON that reads back to the same parameters.
    payload = json.loads(path.read_text())
    assert payload["method"] == method


def test_finite_and_bounded_far_away(fitted: SynergyEstimator) -> None:
    far = np.array(
        [
            [1e12, -1e12, 0.0, 5e5, -3.0],
            [-1e300, 1e300, 1e300, -1e300, 0.0],
            [-1e3, -1e3, -1e3, -1e3, -1e3],
        ]
    )
    estimate = fitted.estimate(far)
    assert np.all(np.isfinite(estimate.angles))
    assert np.all(estimate.clamped)
    # Clamped to half the calibrated range beyond it, continued linearly: bounded angles.
    assert np.abs(estimate.angles).max() < 400.0


def test_mixture_reports_pattern_weights(world: Recording) -> None:
    estimator = SynergyMixtureEstimator.fit(world, FitSettings())
    estimate = estimator.estimate(world.sensors)
    assert estimate.patterns == PATTERNS
    assert estimate.ratios.shape == (len(world), 3)
    assert np.allclose(estimate.ratios.sum(axis=1), 1.0)
    # Late in a trial (hand closed), the trial's own pattern should carry the most weight.
    closed = np.asarray(world.t) > 0.8
    labels = np.asarray(world.pattern)[closed]
    winner = np.asarray(PATTERNS)[estimate.ratios[closed].argmax(axis=1)]
    assert np.mean(winner == labels) > 0.75  # chance: 1/3


def test_pooled_estimator_has_no_ratios(fitted: SynergyEstimator, world: Recording) -> None:
    estimate = fitted.estimate(world.sensors[:4])
    assert estimate.ratios.shape == (4, 0)
    assert estimate.patterns == ()


def test_partial_angle_columns(world: Recording) -> None:
    keep = ["index_dip", "index_pip", "index_mcp", "thumb_mcp"]
    partial = Recording(
        trial=world.trial,
        pattern=world.pattern,
        t=world.t,
        sensors=world.sensors,
        angles={k: world.angles[k] for k in keep},
    )
    estimator = SynergyEstimator.fit(partial, FitSettings())
    assert estimator.joint_names == ("thumb_mcp", "index_dip", "index_pip", "index_mcp")
    notes = estimator.diagnostics()
    assert any("s_middle" in note for note in notes)
    estimate = estimator.estimate(world.sensors)
    assert np.all(np.isfinite(estimate.angles))


def test_bad_inputs_are_refused(world: Recording, tmp_path) -> None:
    no_sensors = Recording(trial=world.trial, pattern=world.pattern, t=world.t, angles=world.angles)
    with pytest.raises(CalibrationError):
        SynergyEstimator.fit(no_sensors, FitSettings())
    with pytest.raises(CalibrationError, match="unknown synergy option"):
        SynergyEstimator.fit(world, FitSettings(), {"nonsense": 1.0})
    estimator = SynergyEstimator.fit(world, FitSettings())
    path = tmp_path / "calib.json"
    save_calibration(estimator, path)
    payload = json.loads(path.read_text())
    payload["parameters"]["gains"] = [[1.0]]
    path.write_text(json.dumps(payload))
    with pytest.raises(DataFormatError, match="gains"):
        load_calibration(path)
    with pytest.raises(ValueError):
        estimator.estimate(np.zeros((3, 4)))
