"""Calibration files: exact round trips, validation, and the paper's separate-session protocol."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import make_calibration_set

from glovesim.calibration import (
    align_by_normalised_time,
    estimate_recording,
    fit_estimator,
    load_calibration,
    parse_dip_ratio,
    save_calibration,
)
from glovesim.data import Recording
from glovesim.errors import CalibrationError, DataFormatError
from glovesim.estimators import FitSettings


def test_round_trip_bit_for_bit(tmp_path, calibration_set):
    estimator = fit_estimator(calibration_set, settings=FitSettings(points=20, ridge=0.5))
    first = tmp_path / "a.json"
    second = tmp_path / "b.json"
    save_calibration(estimator, first)
    loaded = load_calibration(first)
    save_calibration(loaded, second)
    assert first.read_bytes() == second.read_bytes()
    for a, b in zip(estimator.models, loaded.models, strict=True):
        np.testing.assert_array_equal(a.precision, b.precision)
        for finger, coef in a.cubic.items():
            np.testing.assert_array_equal(coef, b.cubic[finger])
    before = estimator.estimate(calibration_set.sensors)
    after = loaded.estimate(calibration_set.sensors)
    np.testing.assert_array_equal(before.angles, after.angles)
    np.testing.assert_array_equal(before.ratios, after.ratios)
    assert loaded.settings == estimator.settings


def test_file_is_versioned_and_names_what_it_holds(tmp_path, calibration_set):
    path = tmp_path / "c.json"
    save_calibration(fit_estimator(calibration_set), path)
    payload = json.loads(path.read_text())
    assert payload["format"] == "glovesim-calibration"
    assert payload["version"] == 1
    assert payload["method"] == "paper"
    assert payload["patterns"] == ["cylindrical", "spherical", "tip"]
    assert payload["settings"]["points"] == 50
    assert len(payload["sensor_range"]["min"]) == 5
    assert len(payload["joint_names"]) == 20


@pytest.mark.parametrize(
    ("mutate", "fragment"),
    [
        (lambda p: p.update(format="other"), "not a glovesim calibration"),
        (lambda p: p.update(version=99), "version 99"),
        (lambda p: p.update(method="nonsense"), "unknown estimator 'nonsense'"),
        (lambda p: p["parameters"]["patterns"].pop("tip"), "parameters"),
        (lambda p: p.update(joint_names=["index_pip", "elbow"]), "unknown joint"),
        (lambda p: p["sensor_range"].update(min=[0, 1]), "sensor_range"),
        (lambda p: p.pop("settings"), "settings"),
    ],
)
def test_bad_calibration_files(tmp_path, calibration_set, mutate, fragment):
    path = tmp_path / "c.json"
    save_calibration(fit_estimator(calibration_set, settings=FitSettings(points=5)), path)
    payload = json.loads(path.read_text())
    mutate(payload)
    path.write_text(json.dumps(payload))
    with pytest.raises(DataFormatError, match=fragment) as info:
        load_calibration(path)
    assert str(path) in str(info.value)


def test_non_json_and_nan(tmp_path, calibration_set):
    path = tmp_path / "c.json"
    path.write_text("{not json")
    with pytest.raises(DataFormatError, match="not a JSON calibration"):
        load_calibration(path)
    save_calibration(fit_estimator(calibration_set, settings=FitSettings(points=5)), path)
    path.write_text(path.read_text().replace('"ridge": 0.0', '"ridge": NaN'))
    with pytest.raises(DataFormatError, match="invalid number"):
        load_calibration(path)


def test_pattern_without_trials(calibration_set):
    with pytest.raises(CalibrationError, match="power.*no trials"):
        fit_estimator(calibration_set, patterns=["tip", "power"])


def test_pattern_with_one_trial(calibration_set):
    one = calibration_set.select(calibration_set.trial != "tip_1")
    keep = (one.pattern != "tip") | (one.trial == "tip_0")
    with pytest.raises(CalibrationError, match="'tip' has 1 trial"):
        fit_estimator(one.select(keep))


def test_unlabelled_trial(calibration_set):
    calibration_set.pattern[calibration_set.trial == "tip_3"] = ""
    with pytest.raises(CalibrationError, match="'tip_3' has an empty pattern"):
        fit_estimator(calibration_set)


def test_separate_recordings_aligned_by_normalised_time():
    together = make_calibration_set(trials=6)
    sensors = Recording(
        trial=together.trial, pattern=together.pattern, t=together.t, sensors=together.sensors
    )
    # The reference session: the same motions three times slower, its patterns in another order.
    pieces = []
    for trial in reversed(together.trials()):
        slow = 3.0 * together.t[trial.rows] + 7.0
        pieces.append(
            Recording(
                trial=np.array([f"ref_{trial.name}"] * len(slow), dtype=object),
                pattern=np.array([trial.pattern] * len(slow), dtype=object),
                t=slow,
                angles={j: together.angles[j][trial.rows] for j in together.angle_names},
            )
        )
    # Within a pattern, trials pair in file order: restore it after the reversal above.
    pieces = sorted(pieces, key=lambda r: (r.pattern[0], int(r.trial[0].rsplit("_", 1)[1])))
    reference = Recording.concatenate(pieces)
    aligned = align_by_normalised_time(sensors, reference)
    np.testing.assert_allclose(
        aligned.angle_matrix(), together.angle_matrix(aligned.angle_names), atol=1e-9
    )
    direct = fit_estimator(together)
    paired = fit_estimator(aligned)
    np.testing.assert_allclose(
        direct.estimate(together.sensors).angles,
        paired.estimate(together.sensors).angles,
        atol=1e-6,
    )


def test_estimate_recording_carries_ratios(calibration_set):
    estimator = fit_estimator(calibration_set)
    estimate = estimate_recording(estimator, calibration_set)
    assert set(estimate.ratios) == {"cylindrical", "spherical", "tip"}
    total = sum(estimate.ratios.values())
    np.testing.assert_allclose(total, 1.0)
    assert estimate.angle_names == estimator.joint_names


def test_parse_dip_ratio():
    assert parse_dip_ratio("fit") == "fit"
    assert parse_dip_ratio("0.5") == 0.5
    with pytest.raises(CalibrationError):
        parse_dip_ratio("lots")
    with pytest.raises(CalibrationError):
        parse_dip_ratio("-1")


def _ramp_trial(name: str, rest: float, hold: float, rate: float = 100.0):
    t = np.arange(0.0, rest + 1.0 + hold, 1.0 / rate)
    progress = np.clip((t - rest) / 1.0, 0.0, 1.0)
    progress = progress * progress * (3 - 2 * progress)  # smooth start and stop
    return t, progress


def test_motion_alignment_lines_up_onset_and_closure():
    # Sensor session: short rest, long hold. Reference session: long rest, short hold.
    t, progress = _ramp_trial("s", rest=0.3, hold=1.0)
    t_ref, progress_ref = _ramp_trial("r", rest=1.2, hold=0.2)
    sensors = Recording(
        trial=np.array(["s"] * len(t), dtype=object),
        pattern=np.array(["tip"] * len(t), dtype=object),
        t=t,
        sensors=np.outer(progress, [100.0, 600.0, 500.0, 400.0, 300.0]) + 20.0,
    )
    reference = Recording(
        trial=np.array(["r"] * len(t_ref), dtype=object),
        pattern=np.array(["tip"] * len(t_ref), dtype=object),
        t=t_ref,
        angles={"index_pip": 90.0 * progress_ref},
    )
    truth = 90.0 * progress
    by_trial = align_by_normalised_time(sensors, reference, "trial").angles["index_pip"]
    by_motion = align_by_normalised_time(sensors, reference, "motion").angles["index_pip"]
    assert np.abs(by_motion - truth).max() < 6.0
    assert np.abs(by_trial - truth).max() > 30.0
    with pytest.raises(CalibrationError, match="alignment must be one of"):
        align_by_normalised_time(sensors, reference, "elastic")
