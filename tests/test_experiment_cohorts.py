"""The experiment's cohorts (glovesim.experiment_cohorts): synthetic and reference subjects."""

from __future__ import annotations

import pytest
from conftest import write_reference_file

from glovesim.experiment_cohorts import reference_cohort, synthetic_cohort
from glovesim.experiment_result import ExperimentError
from glovesim.joints import FINGERS, JOINT_NAMES
from glovesim.scoring import COLUMNS, PAPER_TABLE_I
from glovesim.subjects import ADL_GRASPS


def test_reference_recordings(tmp_path) -> None:
    files = [tmp_path / "ref_a.csv", tmp_path / "ref_b.csv"]
    for k, path in enumerate(files):
        write_reference_file(path, k)
    cohort = reference_cohort(
        files, ["cylindrical", "spherical", "tip", "power"], ["power", "precision"], seed=1
    )
    assert [s.name for s in cohort] == ["ref_a", "ref_b"]
    for subject in cohort:
        assert subject.calibration.sensors is not None
        # power is in both lists: its first trial calibrates, its second is tested.
        calib_trials = {t.name for t in subject.calibration.trials()}
        test_trials = {t.name for t in subject.test.trials()}
        assert f"{subject.name}/power_0" in calib_trials
        assert test_trials == {
            f"{subject.name}/power_1",
            *(f"{subject.name}/precision_{k}" for k in range(2)),
        }
    with pytest.raises(ExperimentError, match="no trials of pattern"):
        reference_cohort(files, ["scissors"], ["power"])


def test_every_joint_is_scored() -> None:
    cohort = synthetic_cohort(1, seed=0, trials=1)
    assert set(cohort[0].test.angle_names) == set(JOINT_NAMES)
    assert cohort[0].test.patterns() == list(ADL_GRASPS)
    assert len(FINGERS) + 1 == len(COLUMNS)
    assert set(PAPER_TABLE_I) == {*ADL_GRASPS, "average"}
