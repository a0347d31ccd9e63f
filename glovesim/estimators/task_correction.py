"""Task trials: a user's few trials of their own target task, weighted into the personal model.

`calibrate --method population --task-trials FILE.csv` fits an affine correction in the
normalised bends, residual(z) = C^T [1, z], of the personal estimate of every joint (the
prior's joints and the sensed ones alike), on the calibration samples and the task samples,
each task sample weighted `task_weight` against a calibration sample, the correction shrunk
toward none by a ridge of `task_ridge` per unit of weight. The same correction fit serves the
estimator (glovesim.estimators.population) and pretraining (glovesim.pretraining), which
chooses the two settings the way a user will meet them: for each person left out of the pool,
the prior fitted without them, one trial of each of their patterns outside the calibration
patterns is the task trial and their other trials of those patterns are scored, every trial
taking its turn (`choose_task_settings`). Nothing is chosen on the user.

Why all the joints: a sensed joint's personal cubic is fitted on three calibration patterns
and its residual in a new grasp is as much the person's as an MCP's; shrunk as the rest, the
correction does not simply refit the cubic on one trial.

This module imports neither MuJoCo nor pyserial.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from glovesim.data import Recording
from glovesim.estimators.prior import PopulationPrior, is_sensed, population_normalised
from glovesim.joints import FINGERS

__all__ = [
    "TASK_RIDGE_GRID",
    "TASK_WEIGHT_GRID",
    "TaskValidation",
    "choose_task_settings",
    "fit_task_correction",
    "personal_normalised",
    "trial_turns",
]

_N = len(FINGERS)
# The settings pretraining chooses from (the weight of a task sample against a calibration
# sample; the ridge per unit of weight, in normalised units).
TASK_WEIGHT_GRID = (10.0, 30.0, 100.0, 300.0, 1000.0)
TASK_RIDGE_GRID = (0.03, 0.1, 0.3, 1.0, 3.0)
# At most this many turns per left-out person (each trial of a pattern is the task trial once).
_MAX_TURNS = 8


def personal_normalised(prior: PopulationPrior, z: np.ndarray, cubic: np.ndarray) -> np.ndarray:
    """The personal estimate (N, J) in normalised units, before any task correction: the
    person's own cubic (`cubic`, normalised) for the sensed joints, (1 - p) prior + p cubic
    for the others (p: the prior's personal weight)."""
    p = prior.personal_weight
    sensed = np.array([is_sensed(j) for j in prior.joint_names])
    return np.where(sensed, cubic, (1.0 - p) * population_normalised(prior, z) + p * cubic)


def fit_task_correction(
    z: np.ndarray, residual: np.ndarray, task: np.ndarray, weight: float, ridge: float
) -> np.ndarray:
    """(6, J): the ridge-shrunk affine correction in [1, z] of `residual` (N, J; normalised
    angle minus the personal estimate) on calibration and task samples (`task`, (N,) bool),
    a task sample weighted `weight` against a calibration sample."""
    design = np.column_stack([np.ones(len(z)), z])
    weights = np.where(task, weight, 1.0)
    weighted = design * weights[:, None]
    penalty = ridge * weights.sum() * np.eye(1 + _N)
    return np.linalg.solve(weighted.T @ design + penalty, weighted.T @ residual)


def trial_turns(recording: Recording, calibration_patterns: Sequence[str]) -> np.ndarray:
    """(N,) int: per row, the index of its trial among its pattern's trials, for the patterns
    outside the calibration patterns with at least two trials (one to take, one to score);
    -1 elsewhere."""
    turn = np.full(len(recording), -1)
    trials = [t for t in recording.trials() if t.pattern not in calibration_patterns]
    counts: dict[str, int] = {}
    for trial in trials:
        counts[trial.pattern] = counts.get(trial.pattern, 0) + 1
    seen: dict[str, int] = {}
    for trial in trials:
        if counts[trial.pattern] >= 2:
            turn[trial.rows] = seen.get(trial.pattern, 0)
            seen[trial.pattern] = seen.get(trial.pattern, 0) + 1
    return turn


@dataclass(frozen=True)
class TaskValidation:
    """One person left out of the pool, seen through the prior fitted without them.

    z (N, 5): normalised bends of all their rows. residual (N, J): normalised angles minus the
    personal estimate. calibration (N,) bool: rows of the calibration patterns. pattern (N,):
    the rows' patterns. turn (N,): trial_turns of the rows. scale (J,): degrees per
    normalised unit of each angle (the person's angle_sd)."""

    z: np.ndarray
    residual: np.ndarray
    calibration: np.ndarray
    pattern: np.ndarray
    turn: np.ndarray
    scale: np.ndarray


def choose_task_settings(
    people: Sequence[TaskValidation],
) -> tuple[float, float, dict[str, float]] | None:
    """(task weight, task ridge, scores): the pair on the grids with the least mean absolute
    error (degrees, every joint) on the left-out people's scored trials, each of their
    trials of a pattern outside the calibration taking its turn as the task trial (together
    with the same turn of their other such patterns). None if no person has such a pattern."""
    grid = [(w, r) for w in TASK_WEIGHT_GRID for r in TASK_RIDGE_GRID]
    errors = dict.fromkeys(grid, 0.0)
    count = 0
    for person in people:
        for turn in range(min(int(person.turn.max()) + 1, _MAX_TURNS)):
            task = person.turn == turn
            if not task.any():
                continue
            # Scored: the other trials of the patterns that have a task trial in this turn.
            scored = np.isin(person.pattern, np.unique(person.pattern[task])) & ~task
            scored &= person.turn >= 0
            fit_rows = person.calibration | task
            z_fit, r_fit, t_fit = person.z[fit_rows], person.residual[fit_rows], task[fit_rows]
            design = np.column_stack([np.ones(int(scored.sum())), person.z[scored]])
            truth = person.residual[scored]
            for weight, ridge in grid:
                correction = fit_task_correction(z_fit, r_fit, t_fit, weight, ridge)
                error = np.abs(truth - design @ correction) * person.scale
                errors[(weight, ridge)] += float(error.sum())
            count += truth.size
    if not count:
        return None
    best = min(grid, key=lambda key: errors[key])
    scores = {f"weight {w:g}, ridge {r:g}": e / count for (w, r), e in errors.items()}
    return best[0], best[1], scores
