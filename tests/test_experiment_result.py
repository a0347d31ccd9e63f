"""The scored cells and their Table I reduction (glovesim.experiment_result)."""

from __future__ import annotations

import numpy as np

from glovesim.scoring import COLUMNS
from glovesim.subjects import ADL_GRASPS


def test_table_is_mean_and_std_across_subjects(small_experiment) -> None:
    result, _ = small_experiment
    values = result.cells["paper"]["per-subject"]["held"]
    assert values.shape == (2, len(ADL_GRASPS), len(COLUMNS))
    mean, std = result.table("paper", "per-subject", "held")
    assert np.allclose(mean[:-1], values.mean(axis=0))
    assert np.allclose(std[:-1], values.std(axis=0, ddof=1))
    assert np.allclose(mean[-1], values.mean(axis=1).mean(axis=0))
    # The average column is the mean of the finger columns, as in the paper.
    assert np.allclose(values[..., -1], values[..., :-1].mean(axis=-1))
