"""Bend-sensor linearisation shared by the estimators that linearise each sensor onto a joint.

A sensor value s is first normalised by the calibrated range, u = (s - low) / (high - low), so
u runs over [0, 1] on the calibration set. The map is a cubic in u (its degree lowered until
it is monotone over the range, so it never folds back), fitted by least squares; beyond the
calibrated range it continues as its tangent, the least presumptuous continuation (a tight
power grip bends the strips further than any calibration pattern did).
"""

from __future__ import annotations

import numpy as np

__all__ = ["cubic_design", "evaluate_linearisation", "fit_linearisation"]


def cubic_design(u: np.ndarray) -> np.ndarray:
    """Columns 1, u, u^2, u^3 of a normalised sensor value."""
    return np.stack([np.ones_like(u), u, u * u, u * u * u], axis=-1)


def fit_linearisation(u: np.ndarray, target: np.ndarray, ridge: float) -> np.ndarray:
    """(c0, c1, c2, c3): the cubic (degree lowered until monotone over [0, 1]) from u to target,
    least squares with a ridge on the non-constant coefficients relative to the data scale."""
    grid = np.linspace(-0.05, 1.05, 111)
    for degree in (3, 2, 1):
        design = cubic_design(u)[:, : degree + 1]
        scale = float(np.sum(design * design)) / design.shape[1]
        penalty = ridge * scale * np.eye(degree + 1)
        penalty[0, 0] = 0.0
        coef = np.linalg.solve(design.T @ design + penalty, design.T @ target)
        coef = np.concatenate([coef, np.zeros(3 - degree)])
        slope = coef[1] + 2 * coef[2] * grid + 3 * coef[3] * grid**2
        if np.all(slope >= 0) or np.all(slope <= 0):
            return coef
    return coef


def evaluate_linearisation(u: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """The linearised values of normalised sensors u (N, 5) under (5, 4) coefficients: the cubic
    inside [0, 1], its tangent outside. Elementwise (Horner), so a row's numbers do not depend
    on the batch it came in."""
    c = coefficients
    inside = np.clip(u, 0.0, 1.0)
    y = ((c[:, 3] * inside + c[:, 2]) * inside + c[:, 1]) * inside + c[:, 0]
    slope_low = c[:, 1]
    slope_high = c[:, 1] + 2.0 * c[:, 2] + 3.0 * c[:, 3]
    return y + slope_low * np.minimum(u, 0.0) + slope_high * np.maximum(u - 1.0, 0.0)
