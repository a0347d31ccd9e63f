"""The paper's estimation step written straight from the equations, one sample at a time.

Loops over patterns and points, eq. 4-7 as printed (in the log domain, as method.md asks),
with each of the clamp modes of `FitSettings`.
It is the yardstick the fast form in `paper.py` is tested and benchmarked against; nothing
else should call it."""

from __future__ import annotations

import numpy as np

from glovesim.estimators.paper import PaperEstimator
from glovesim.joints import FINGERS, finger_of, flexion_joints

__all__ = ["plain_estimate"]


def plain_estimate(estimator: PaperEstimator, sensors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(angles (N, J), ratios (N, P)) for a batch, computed sample by sample."""
    mode, margin = estimator.settings.clamp, estimator.settings.clamp_margin
    low, high = estimator.sensor_range.clamp_low, estimator.sensor_range.clamp_high
    all_angles, all_ratios = [], []
    for sample in np.asarray(sensors, dtype=float):
        s = sample if mode == "none" else np.clip(sample, low, high)
        log_l = []
        for model in estimator.models:
            best = -np.inf
            for n in range(len(model.mean)):
                d = s - model.mean[n]
                best = max(best, -0.5 * float(d @ model.precision[n] @ d))  # eq. 4, 5
            log_l.append(best)
        top = max(log_l)
        weights = [np.exp(v - top) for v in log_l]
        ratios = [w / sum(weights) for w in weights]  # eq. 6
        angles = np.zeros(len(estimator.joint_names))
        for r, model in zip(ratios, estimator.models, strict=True):
            if mode == "pattern":
                span = model.sensor_high - model.sensor_low
                s = np.clip(
                    sample, model.sensor_low - margin * span, model.sensor_high + margin * span
                )
            for j, joint in enumerate(estimator.joint_names):
                finger = finger_of(joint)
                i = FINGERS.index(finger)
                j1, j2, _ = flexion_joints(finger)
                if joint in (j1, j2):
                    e, f, g, h = model.cubic[finger]
                    value = e * s[i] ** 3 + f * s[i] ** 2 + g * s[i] + h  # eq. 2
                    if joint == j1:
                        value *= model.dip_ratio[finger]  # eq. 1
                else:
                    c = model.linear[joint]
                    value = float(c[:5] @ s) + c[5]  # eq. 8
                angles[j] += r * value  # eq. 7
        all_angles.append(angles)
        all_ratios.append(ratios)
    return np.array(all_angles), np.array(all_ratios)
