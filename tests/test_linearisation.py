"""Bend-sensor linearisation (glovesim.estimators.linearisation)."""

from __future__ import annotations

import numpy as np

from glovesim.estimators.linearisation import evaluate_linearisation, fit_linearisation


def test_recovers_a_monotone_cubic() -> None:
    u = np.linspace(0.0, 1.0, 200)
    target = 5.0 + 40.0 * u + 30.0 * u**2 - 10.0 * u**3
    coef = fit_linearisation(u, target, ridge=0.0)
    np.testing.assert_allclose(coef, [5.0, 40.0, 30.0, -10.0], atol=1e-8)


def test_never_folds_back() -> None:
    u = np.linspace(0.0, 1.0, 200)
    # A target that rises then falls: a cubic through it would not be monotone.
    target = np.sin(np.pi * u) * 50.0 + 20.0 * u
    coef = fit_linearisation(u, target, ridge=1e-6)
    grid = np.linspace(-0.05, 1.05, 111)[:, None].repeat(5, axis=1)
    values = evaluate_linearisation(grid, np.tile(coef, (5, 1)))[:, 0]
    steps = np.diff(values)
    assert np.all(steps >= -1e-9) or np.all(steps <= 1e-9)


def test_continues_as_the_tangent_beyond_the_range() -> None:
    coef = np.tile([1.0, 2.0, 3.0, 4.0], (5, 1))
    u = np.array([[-1.0] * 5, [0.0] * 5, [1.0] * 5, [2.0] * 5])
    y = evaluate_linearisation(u, coef)[:, 0]
    # y(0) = 1, slope at 0 = 2; y(1) = 10, slope at 1 = 2 + 6 + 12 = 20.
    np.testing.assert_allclose(y, [1.0 - 2.0, 1.0, 10.0, 30.0])
