"""Table I: cells, windows, averages, and how rows are matched."""

from __future__ import annotations

import json

import numpy as np
import pytest

from glovesim.data import Recording, write_recording
from glovesim.errors import DataFormatError, GlovesimError
from glovesim.joints import FINGERS, flexion_joints
from glovesim.scoring import PAPER_TABLE_I, score_files, score_recordings


def recording(
    errors_by_finger: dict[str, float], pattern: str = "power"
) -> tuple[Recording, Recording]:
    t = np.linspace(0.0, 1.0, 11)
    names = np.array(["a"] * 11, dtype=object)
    patterns = np.array([pattern] * 11, dtype=object)
    reference = Recording(
        trial=names,
        pattern=patterns,
        t=t,
        angles={j: 10.0 * t for f in FINGERS for j in flexion_joints(f)},
    )
    estimate = Recording(
        trial=names,
        pattern=patterns,
        t=t,
        angles={
            j: 10.0 * t + errors_by_finger[f] * (1 if k % 2 else -1)
            for f in FINGERS
            for k, j in enumerate(flexion_joints(f))
        },
    )
    return reference, estimate


def test_cells_are_mean_absolute_errors_over_three_joints():
    errors = {"thumb": 1.0, "index": 2.0, "middle": 3.0, "ring": 4.0, "little": 5.0}
    table = score_recordings(*recording(errors))
    row = table.rows["power"]
    for finger, value in errors.items():
        assert row[finger] == pytest.approx(value)
    assert row["average"] == pytest.approx(3.0)
    assert table.samples["power"] == 11


def test_final_window_scores_only_the_held_grasp():
    reference, estimate = recording(dict.fromkeys(FINGERS, 0.0))
    estimate.angles["index_pip"][-2:] += 6.0  # the last 10 % + one sample
    whole = score_recordings(reference, estimate)
    held = score_recordings(reference, estimate, final=0.1)
    assert held.samples["power"] == 2
    assert held.rows["power"]["index"] == pytest.approx(6.0 / 3)
    assert whole.rows["power"]["index"] == pytest.approx(12.0 / 33)


def test_rows_matched_by_trial_and_time_not_order():
    reference, estimate = recording(
        {"thumb": 1.0, "index": 2.0, "middle": 3.0, "ring": 4.0, "little": 5.0}
    )
    shuffled = estimate.select(np.random.default_rng(0).permutation(len(estimate)))
    assert score_recordings(reference, shuffled).rows == score_recordings(reference, estimate).rows
    with pytest.raises(DataFormatError, match="no row for trial 'a'"):
        score_recordings(reference, estimate.select(np.arange(5)))


def test_average_row_and_json(tmp_path):
    ref1, est1 = recording(dict.fromkeys(FINGERS, 2.0), "power")
    ref2, est2 = recording(dict.fromkeys(FINGERS, 4.0), "tripod")
    ref2.trial[:] = "b"
    est2.trial[:] = "b"
    write_recording(tmp_path / "ref.csv", Recording.concatenate([ref1, ref2]))
    write_recording(tmp_path / "est.csv", Recording.concatenate([est1, est2]))
    table = score_files(tmp_path / "ref.csv", tmp_path / "est.csv")
    assert list(table.rows) == ["power", "tripod"]
    assert table.average["average"] == pytest.approx(3.0)
    payload = json.loads(json.dumps(table.to_dict()))
    assert payload["rows"]["tripod"]["ring"] == 4.0
    text = table.format()
    assert "tripod" in text and "average" in text and "4.0" in text


def test_bad_final_and_nothing_in_common():
    reference, estimate = recording(dict.fromkeys(FINGERS, 0.0))
    with pytest.raises(GlovesimError, match="--final"):
        score_recordings(reference, estimate, final=1.5)
    estimate.angles = {"thumb_abd": np.zeros(11)}
    with pytest.raises(DataFormatError, match="no angle column in common"):
        score_recordings(reference, estimate)


def test_paper_table_is_consistent():
    rows = [v for k, v in PAPER_TABLE_I.items() if k != "average"]
    for column in range(6):
        assert np.mean([r[column] for r in rows]) == pytest.approx(
            PAPER_TABLE_I["average"][column], abs=0.07
        )
