"""The population prior's per-person normalisation (glovesim.estimators.prior)."""

from __future__ import annotations

import numpy as np

from glovesim.estimators.prior import (
    PERSONAL_OPTIONS,
    is_sensed,
    personalise,
    quadratic_features,
)
from glovesim.joints import JOINT_NAMES
from glovesim.subjects import REPRESENTATIVE_PATTERNS, make_subjects
from glovesim.synth import synthesize


def test_sensed_joints_are_those_under_and_beyond_the_strips() -> None:
    sensed = [j for j in JOINT_NAMES if is_sensed(j)]
    assert sensed == [
        "thumb_ip", "thumb_mcp", "index_dip", "index_pip", "middle_dip", "middle_pip",
        "ring_dip", "ring_pip", "little_dip", "little_pip",
    ]  # fmt: skip


def test_quadratic_features() -> None:
    z = np.array([[1.0, 2.0, 3.0, 4.0, 5.0]])
    g = quadratic_features(z)[0]
    assert g.shape == (21,) and g[0] == 1.0
    np.testing.assert_array_equal(g[1:6], z[0])
    assert g[6] == 1.0 and g[7] == 2.0 and g[-1] == 25.0  # z1 z1, z1 z2, ..., z5 z5


def test_a_person_is_normalised_by_their_calibration_set() -> None:
    recording = synthesize(make_subjects(1, 4), REPRESENTATIVE_PATTERNS, 3, 4)
    angles = recording.angle_matrix(JOINT_NAMES)
    personal = personalise(
        recording.sensors, angles, JOINT_NAMES, np.full(5, 0.1), PERSONAL_OPTIONS
    )
    normalised = personal.normalise_angles(angles)
    np.testing.assert_allclose(normalised.mean(axis=0), 0.0, atol=1e-9)
    assert np.all(normalised.std(axis=0) < 1.0)  # the floor widens every scale
    z = personal.features(recording.sensors)
    assert np.all(np.abs(z.mean(axis=0)) < 0.2)
    # Far outside the calibrated range the bends are clamped, then clipped.
    far = personal.features(np.array([[1e6] * 5, [-1e6] * 5]))
    assert np.all(np.abs(far) <= PERSONAL_OPTIONS["feature_limit"])
