"""Shared fixtures: calibration sets built from known formulas, so tests can check recovery."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from glovesim.data import Recording
from glovesim.joints import FINGERS, JOINT_NAMES, abduction_joint, flexion_joints

# Per pattern: the closed-hand sensor vector its trials move towards.
FINAL_SENSORS = {
    "cylindrical": np.array([300.0, 700.0, 750.0, 720.0, 680.0]),
    "spherical": np.array([500.0, 500.0, 520.0, 480.0, 450.0]),
    "tip": np.array([650.0, 420.0, 200.0, 150.0, 120.0]),
}


def true_j2(pattern_index: int, sensor: np.ndarray) -> np.ndarray:
    """A known cubic per pattern (eq. 2)."""
    return 1e-7 * (pattern_index + 1) * sensor**3 - 1e-4 * sensor**2 + 0.1 * sensor + 2.0


def true_linear(pattern_index: int, finger_index: int, sensors: np.ndarray) -> np.ndarray:
    """A known regression on all five sensors per pattern (eq. 8)."""
    weights = 0.01 * (pattern_index + 1) * np.roll(np.arange(1.0, 6.0), finger_index)
    return sensors @ weights + 5.0 - finger_index


def make_calibration_set(
    patterns: tuple[str, ...] = ("cylindrical", "spherical", "tip"),
    trials: int = 8,
    samples: int = 60,
    seed: int = 0,
    noise: float = 3.0,
) -> Recording:
    """Open-to-close trials whose angles follow true_j2 / 2/3 / true_linear exactly."""
    rng = np.random.default_rng(seed)
    trial_names, pattern_names, times, sensor_rows = [], [], [], []
    angles: dict[str, list[np.ndarray]] = {j: [] for j in JOINT_NAMES}
    for p, pattern in enumerate(patterns):
        final = FINAL_SENSORS[pattern]
        for k in range(trials):
            t = np.linspace(0.0, 1.2 + 0.1 * k, samples)
            tau = t / t[-1]
            sensors = np.outer(tau, final * (1 + 0.05 * rng.standard_normal(5)))
            sensors += rng.normal(0.0, noise, sensors.shape) + 20.0
            for i, finger in enumerate(FINGERS):
                j1, j2, j3 = flexion_joints(finger)
                angles[j2].append(true_j2(p, sensors[:, i]))
                angles[j1].append(2.0 / 3.0 * angles[j2][-1])
                angles[j3].append(true_linear(p, i, sensors))
                angles[abduction_joint(finger)].append(0.02 * sensors[:, 0] - 3.0 * i)
            trial_names += [f"{pattern}_{k}"] * samples
            pattern_names += [pattern] * samples
            times.append(t)
            sensor_rows.append(sensors)
    return Recording(
        trial=np.array(trial_names, dtype=object),
        pattern=np.array(pattern_names, dtype=object),
        t=np.concatenate(times),
        sensors=np.vstack(sensor_rows),
        angles={j: np.concatenate(v) for j, v in angles.items()},
        source="<known formulas>",
    )


@pytest.fixture
def calibration_set() -> Recording:
    return make_calibration_set()


def collect(reader: Any, seconds: float) -> list:
    """Every sample a glove reader delivers within `seconds` (polling every 20 ms)."""
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        sample = reader.poll(0.02)
        if sample is not None:
            out.append(sample)
    return out
