"""The interchange CSV: round trips, validation messages that name file, row and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import make_calibration_set

from glovesim.data import normalised_time, read_recording, write_recording
from glovesim.errors import DataFormatError
from glovesim.joints import SENSOR_COLUMNS

HEADER = "trial,pattern,t,s_thumb,s_index,s_middle,s_ring,s_little,index_pip"


def write(tmp_path: Path, text: str, name: str = "bad.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_is_exact(tmp_path):
    recording = make_calibration_set(trials=2)
    recording.extra["subject"] = np.array(["s1"] * len(recording), dtype=object)
    path = tmp_path / "cal.csv"
    write_recording(path, recording)
    again = read_recording(path)
    np.testing.assert_array_equal(again.sensors, recording.sensors)
    for name in recording.angle_names:
        np.testing.assert_array_equal(again.angles[name], recording.angles[name])
    np.testing.assert_array_equal(again.t, recording.t)
    assert again.extra["subject"].tolist() == ["s1"] * len(recording)
    assert [t.name for t in again.trials()] == [t.name for t in recording.trials()]
    assert again.patterns() == ["cylindrical", "spherical", "tip"]


def test_column_order_is_free_and_extra_columns_pass_through(tmp_path):
    path = write(
        tmp_path,
        "note,s_little,s_ring,s_middle,s_index,s_thumb,t,trial,pattern\n"
        "hello,5,4,3,2,1,0.0,a,tip\n",
    )
    recording = read_recording(path)
    assert recording.sensors.tolist() == [[1, 2, 3, 4, 5]]
    assert recording.extra["note"].tolist() == ["hello"]


@pytest.mark.parametrize(
    ("body", "row", "column", "fragment"),
    [
        ("a,tip,0.0,1,2,3,4,x,10\n", 2, "s_little", "not a number"),
        ("a,tip,0.0,1,2,3,4,5,10\na,tip,0.01,1,2,nan,4,5,10\n", 3, "s_middle", "finite"),
        ("a,tip,0.0,1,2,3,4,inf,10\n", 2, "s_little", "finite"),
        ("a,tip,0.0,1,2,3,4,,10\n", 2, "s_little", "empty cell"),
        ("a,tip,0.0,1,2,3,4,5,ten\n", 2, "index_pip", "not a number"),
        ("a,tip,0.0,1,2,3,4,5\n", 2, None, "has 8 cells"),
        ("a,tip,1.0,1,2,3,4,5,10\na,tip,0.5,1,2,3,4,5,10\n", 3, "t", "backwards"),
    ],
)
def test_bad_cells_name_file_row_and_column(tmp_path, body, row, column, fragment):
    path = write(tmp_path, HEADER + "\n" + body)
    with pytest.raises(DataFormatError) as info:
        read_recording(path)
    error = info.value
    assert error.path == str(path)
    assert error.row == row
    assert error.column == column
    assert fragment in str(error)
    assert str(path) in str(error)


def test_missing_sensor_column(tmp_path):
    path = write(tmp_path, "trial,pattern,t,s_thumb,s_index\na,tip,0,1,2\n")
    with pytest.raises(DataFormatError, match="missing sensor column.*s_middle"):
        read_recording(path)


def test_empty_files(tmp_path):
    with pytest.raises(DataFormatError, match="empty file"):
        read_recording(write(tmp_path, ""))
    with pytest.raises(DataFormatError, match="no data rows"):
        read_recording(write(tmp_path, HEADER + "\n"))
    with pytest.raises(DataFormatError, match="no such file"):
        read_recording(tmp_path / "absent.csv")


def test_requirements(tmp_path):
    path = write(tmp_path, "trial,pattern,t,index_pip\na,tip,0,10\n")
    with pytest.raises(DataFormatError, match="missing sensor columns"):
        read_recording(path, require_sensors=True)
    only_sensors = write(
        tmp_path, "trial,t,s_thumb,s_index,s_middle,s_ring,s_little\na,0,1,2,3,4,5\n"
    )
    with pytest.raises(DataFormatError, match="no angle columns"):
        read_recording(only_sensors, require_angles=True)
    with pytest.raises(DataFormatError, match="missing column 'pattern'"):
        read_recording(only_sensors, require_patterns=True)


def test_empty_angle_cell_is_missing_not_zero(tmp_path):
    recording = read_recording(write(tmp_path, HEADER + "\na,tip,0,1,2,3,4,5,\n"))
    assert np.isnan(recording.angles["index_pip"][0])


def test_writes_are_atomic(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old\n")
    recording = make_calibration_set(trials=2)
    recording.trial[3] = object()  # str() still works; make writing fail another way:

    class Boom:
        def __str__(self) -> str:
            raise RuntimeError("disk on fire")

    recording.extra["bad"] = np.array([Boom()] * len(recording), dtype=object)
    with pytest.raises(RuntimeError):
        write_recording(path, recording)
    assert path.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [path]


def test_normalised_time():
    np.testing.assert_allclose(normalised_time(np.array([2.0, 3.0, 4.0])), [0, 0.5, 1])
    assert normalised_time(np.array([5.0])).tolist() == [0.0]


def test_npz_twin_round_trips_and_validates(tmp_path):
    recording = make_calibration_set(trials=2)
    recording.ratios["tip"] = np.linspace(0, 1, len(recording))
    write_recording(tmp_path / "r.npz", recording)
    again = read_recording(tmp_path / "r.npz")
    np.testing.assert_array_equal(again.sensors, recording.sensors)
    np.testing.assert_array_equal(again.angles["index_pip"], recording.angles["index_pip"])
    np.testing.assert_array_equal(again.ratios["tip"], recording.ratios["tip"])
    assert again.trial.tolist() == recording.trial.tolist()
    sensors = {name: recording.sensors[:, j] for j, name in enumerate(SENSOR_COLUMNS)}
    sensors["s_ring"] = sensors["s_ring"].copy()
    sensors["s_ring"][7] = np.nan
    np.savez(tmp_path / "bad.npz", t=recording.t, **sensors)
    with pytest.raises(DataFormatError, match="sample 7: not a finite number") as info:
        read_recording(tmp_path / "bad.npz")
    assert info.value.column == "s_ring"
    np.savez(tmp_path / "obj.npz", t=np.array([object()], dtype=object))
    with pytest.raises(DataFormatError, match="unsupported array"):
        read_recording(tmp_path / "obj.npz")
