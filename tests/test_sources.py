"""Glove sources of a scenario: frames, reference angles, and the calibrated estimator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glovesim.data import Recording, write_recording
from glovesim.errors import ScenarioError
from glovesim.joints import JOINT_NAMES, SENSOR_COLUMNS
from glovesim.sim.scenario import SourceSection
from glovesim.sources import calibrate_for_source, frame_angles, glove_frames, subject_for


def test_reference_and_synthetic_share_the_motion() -> None:
    reference = glove_frames(SourceSection(kind="reference", seed=3), "tripod")
    synthetic = glove_frames(SourceSection(kind="synthetic", seed=3), "tripod")
    assert reference.sensors is None
    assert synthetic.sensors is not None and synthetic.sensors.shape == (len(synthetic), 5)
    assert reference.reference.shape == (len(reference), len(JOINT_NAMES))
    np.testing.assert_array_equal(reference.t, synthetic.t)
    np.testing.assert_array_equal(reference.reference, synthetic.reference)
    assert reference.t[0] == 0.0 and np.all(np.diff(reference.t) > 0)
    assert reference.hand_length_mm == pytest.approx(185.0)


def test_same_seed_same_frames_other_seed_other_frames() -> None:
    a = glove_frames(SourceSection(kind="synthetic", seed=5), "power")
    b = glove_frames(SourceSection(kind="synthetic", seed=5), "power")
    c = glove_frames(SourceSection(kind="synthetic", seed=6), "power")
    np.testing.assert_array_equal(a.sensors, b.sensors)
    assert a.sensors.shape != c.sensors.shape or not np.array_equal(a.sensors, c.sensors)


def test_subjects_by_name() -> None:
    assert subject_for("average", 0).name == "avg"
    assert subject_for("s02", 7).name == "s02"
    assert subject_for("s02", 7) == subject_for("s02", 7)


def test_reference_angles_replay_without_estimator() -> None:
    frames = glove_frames(SourceSection(kind="reference", seed=1), "precision")
    np.testing.assert_array_equal(frame_angles(frames, None), frames.reference)


def test_estimated_angles_follow_the_reference() -> None:
    source = SourceSection(kind="synthetic", seed=2)
    estimator = calibrate_for_source(source, "paper", "synthetic", trials=6)
    frames = glove_frames(source, "tripod")
    angles = frame_angles(frames, estimator)
    assert angles.shape == frames.reference.shape
    assert np.all(np.isfinite(angles))
    # The paper's method is not exact, but it is an estimate, not noise: flexion of the
    # sensed joints ends within the paper's error scale.
    pip = JOINT_NAMES.index("index_pip")
    assert abs(angles[-1, pip] - frames.reference[-1, pip]) < 20.0


def _recording(path: Path, trials: tuple[str, ...], with_angles: bool) -> None:
    n = 50
    t = np.tile(np.arange(n) / 100.0, len(trials))
    rng = np.random.default_rng(0)
    sensors = rng.uniform(100, 900, (n * len(trials), len(SENSOR_COLUMNS)))
    angles = {j: rng.uniform(0, 40, n * len(trials)) for j in JOINT_NAMES} if with_angles else {}
    trial = np.repeat(np.array(trials, dtype=object), n)
    write_recording(
        path,
        Recording(
            trial=trial,
            pattern=np.full(len(t), "power", dtype=object),
            t=t,
            sensors=sensors,
            angles=angles,
        ),
    )


def test_recording_source_reads_one_trial(tmp_path: Path) -> None:
    path = tmp_path / "session.csv"
    _recording(path, ("a", "b"), with_angles=True)
    frames = glove_frames(SourceSection(kind="recording", file=path, trial="b"), "power")
    assert len(frames) == 50 and frames.sensors.shape == (50, 5)
    assert frames.reference is not None
    with pytest.raises(ScenarioError, match="holds 2 trials"):
        glove_frames(SourceSection(kind="recording", file=path), "power")
    with pytest.raises(ScenarioError, match="no trial 'c'"):
        glove_frames(SourceSection(kind="recording", file=path, trial="c"), "power")


def test_recording_without_angles_cannot_be_replayed(tmp_path: Path) -> None:
    path = tmp_path / "plain.csv"
    _recording(path, ("only",), with_angles=False)
    frames = glove_frames(SourceSection(kind="recording", file=path), "power")
    assert frames.reference is None
    with pytest.raises(ScenarioError, match="no reference angles"):
        frame_angles(frames, None)


def test_synthetic_calibration_needs_a_synthetic_source(tmp_path: Path) -> None:
    source = SourceSection(kind="recording", file=tmp_path / "x.csv")
    with pytest.raises(ScenarioError, match="needs a synthetic source"):
        calibrate_for_source(source, "paper", "synthetic")


def test_a_scenario_can_ask_for_the_population_method() -> None:
    from glovesim.estimators import PopulationEstimator

    source = SourceSection(kind="synthetic", seed=2)
    estimator = calibrate_for_source(source, "population", "synthetic", trials=4)
    assert isinstance(estimator, PopulationEstimator)  # the shipped prior, by default
    frames = glove_frames(source, "power")
    angles = frame_angles(frames, estimator)
    assert np.all(np.isfinite(angles))
    pip = JOINT_NAMES.index("index_pip")
    assert abs(angles[-1, pip] - frames.reference[-1, pip]) < 15.0


def test_synthetic_calibration_runs_on_one_blas_thread(monkeypatch) -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    import glovesim.calibration as calibration

    seen = []
    real = calibration.fit_estimator

    def spy(*args, **kwargs):
        seen.append(
            [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
        )
        return real(*args, **kwargs)

    monkeypatch.setattr(calibration, "fit_estimator", spy)
    # A seed no other test uses: the calibration is cached per (subject, seed, rate, method).
    source = SourceSection(kind="synthetic", seed=4242)
    calibrate_for_source(source, "paper", "synthetic", trials=2)
    assert len(seen) == 1 and all(n == 1 for n in seen[0])
