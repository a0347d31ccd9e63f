"""The own-sensor cubic baseline (glovesim.estimators.cubic)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from glovesim.calibration import fit_estimator, load_calibration, save_calibration
from glovesim.data import Recording
from glovesim.errors import DataFormatError
from glovesim.estimators import ESTIMATORS, CubicEstimator
from glovesim.joints import FINGERS, JOINT_NAMES, finger_of


def _cubic_world(seed: int) -> Recording:
    """Every joint an exact, different cubic of its own finger's sensor."""
    rng = np.random.default_rng(seed)
    n = 400
    sensors = rng.uniform(100.0, 900.0, (n, 5))
    coefficients = np.random.default_rng(7).normal(0.0, 1.0, (len(JOINT_NAMES), 4))
    angles = {}
    for j, name in enumerate(JOINT_NAMES):
        x = sensors[:, FINGERS.index(finger_of(name))] / 1000.0
        angles[name] = 10 * (coefficients[j] @ np.stack([np.ones(n), x, x**2, x**3]))
    return Recording(
        trial=np.repeat(["a", "b"], n // 2),
        pattern=np.repeat(["p", "q"], n // 2),
        t=np.tile(np.arange(n // 2) / 100.0, 2),
        sensors=sensors,
        angles=angles,
    )


def test_recovers_cubics_in_the_own_sensor() -> None:
    world = _cubic_world(0)
    estimator = fit_estimator(world, "cubic")
    assert ESTIMATORS["cubic"] is CubicEstimator
    test = _cubic_world(1)
    inside = np.all(
        (test.sensors >= world.sensors.min(axis=0)) & (test.sensors <= world.sensors.max(axis=0)),
        axis=1,
    )
    result = estimator.estimate(test.sensors[inside])
    np.testing.assert_allclose(result.angles, test.angle_matrix()[inside], atol=1e-6)
    assert result.ratios.shape == (inside.sum(), 0) and result.sd is None


def test_clamps_outside_the_calibrated_range() -> None:
    estimator = fit_estimator(_cubic_world(0), "cubic")
    far = estimator.estimate(np.array([[1e5] * 5, [-1e5] * 5]))
    edge = estimator.estimate(np.vstack([estimator._clamp_high, estimator._clamp_low]))
    np.testing.assert_allclose(far.angles, edge.angles)
    assert far.clamped.all()


def test_round_trip_and_streaming(tmp_path: Path) -> None:
    estimator = fit_estimator(_cubic_world(0), "cubic")
    path = tmp_path / "c.json"
    save_calibration(estimator, path)
    loaded = load_calibration(path)
    sensors = _cubic_world(2).sensors
    np.testing.assert_array_equal(
        loaded.estimate(sensors).angles, estimator.estimate(sensors).angles
    )
    np.testing.assert_allclose(
        estimator.estimate_frame(sensors[3]).angles, estimator.estimate(sensors).angles[3]
    )
    text = path.read_text().replace('"coefficients": [', '"coefficients": [[1, 2], ', 1)
    path.write_text(text)
    with pytest.raises(DataFormatError, match="coefficients"):
        load_calibration(path)
