"""The task-trial correction and its settings (glovesim.estimators.task_correction)."""

from __future__ import annotations

import numpy as np

from glovesim.data import Recording
from glovesim.estimators.task_correction import (
    TASK_RIDGE_GRID,
    TASK_WEIGHT_GRID,
    TaskValidation,
    choose_task_settings,
    fit_task_correction,
    trial_turns,
)


def _recording(trials: list[tuple[str, str, int]]) -> Recording:
    names = np.concatenate([[name] * n for name, _, n in trials])
    patterns = np.concatenate([[pattern] * n for _, pattern, n in trials])
    return Recording(trial=names, pattern=patterns, t=np.zeros(len(names)), sensors=None, angles={})


def test_trial_turns_number_the_trials_of_each_task_pattern() -> None:
    recording = _recording(
        [
            ("c1", "tip", 2),
            ("a1", "power", 3),
            ("b1", "lateral", 2),
            ("a2", "power", 1),
            ("s1", "single", 2),
            ("b2", "lateral", 2),
        ]
    )
    turn = trial_turns(recording, ["tip"])
    # Calibration rows and a pattern with one trial (nothing left to score) take no turn.
    np.testing.assert_array_equal(turn, [-1, -1, 0, 0, 0, 0, 0, 1, -1, -1, 1, 1])


def test_fit_recovers_an_affine_residual_and_the_ridge_shrinks_it() -> None:
    rng = np.random.default_rng(0)
    z = rng.normal(size=(400, 5))
    truth = rng.normal(size=(6, 3))
    residual = np.column_stack([np.ones(len(z)), z]) @ truth
    task = np.arange(len(z)) >= 300
    exact = fit_task_correction(z, residual, task, 10.0, 1e-9)
    np.testing.assert_allclose(exact, truth, atol=1e-6)
    norms = [
        np.abs(fit_task_correction(z, residual, task, 10.0, r)).sum() for r in (0.1, 1.0, 10.0)
    ]
    assert norms[0] > norms[1] > norms[2] > 0


def test_the_task_weight_decides_whose_residual_is_followed() -> None:
    rng = np.random.default_rng(1)
    z = rng.normal(size=(300, 5))
    task = np.arange(len(z)) >= 200
    residual = np.where(task, 2.0, 0.0)[:, None]  # the task is offset by 2, calibration not
    light = fit_task_correction(z, residual, task, 0.01, 1e-6)[0, 0]
    heavy = fit_task_correction(z, residual, task, 1000.0, 1e-6)[0, 0]
    assert light < 0.1 and heavy > 1.9


def _person(rng: np.random.Generator, shared: float, own: float) -> TaskValidation:
    """Calibration rows with no residual, then two task patterns of three trials each whose
    residual is `shared` (the person's, the same in every trial) plus `own` per trial."""
    z, residual, calibration, pattern, turn = [], [], [], [], []
    for p in ("cal", "a", "b"):
        for t in range(1 if p == "cal" else 3):
            rows = 50
            z.append(rng.normal(size=(rows, 5)))
            offset = 0.0 if p == "cal" else shared + own * rng.normal()
            residual.append(np.full((rows, 2), offset) + 0.01 * rng.normal(size=(rows, 2)))
            calibration.append(np.full(rows, p == "cal"))
            pattern.append(np.full(rows, p))
            turn.append(np.full(rows, -1 if p == "cal" else t))
    return TaskValidation(
        np.vstack(z),
        np.vstack(residual),
        np.concatenate(calibration),
        np.concatenate(pattern),
        np.concatenate(turn),
        np.ones(2),
    )


def test_settings_follow_how_well_one_trial_predicts_the_others() -> None:
    rng = np.random.default_rng(2)
    consistent = [_person(rng, shared=3.0, own=0.0) for _ in range(3)]
    weight, ridge, scores = choose_task_settings(consistent)
    assert len(scores) == len(TASK_WEIGHT_GRID) * len(TASK_RIDGE_GRID)
    # A residual every trial shares: follow the task trial, shrink little.
    assert ridge == min(TASK_RIDGE_GRID) and weight == max(TASK_WEIGHT_GRID)
    noisy = [_person(rng, shared=0.0, own=3.0) for _ in range(3)]
    _, noisy_ridge, _ = choose_task_settings(noisy)
    # A residual each trial has its own: one trial says little about the next, shrink hard.
    assert noisy_ridge == max(TASK_RIDGE_GRID)


def _subset(person: TaskValidation, keep: np.ndarray, turn: np.ndarray) -> TaskValidation:
    return TaskValidation(
        person.z[keep],
        person.residual[keep],
        person.calibration[keep],
        person.pattern[keep],
        turn[keep],
        person.scale,
    )


def test_nothing_to_score_no_choice() -> None:
    person = _person(np.random.default_rng(3), 1.0, 0.0)
    everything = np.ones(len(person.z), dtype=bool)
    # No task pattern at all, or one trial per pattern (none left to score): nothing chosen.
    assert (
        choose_task_settings([_subset(person, everything, np.full_like(person.turn, -1))]) is None
    )
    assert choose_task_settings([_subset(person, person.turn < 1, person.turn)]) is None
