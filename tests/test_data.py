"""The interchange CSV: round trips, validation messages that name file, row and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import make_calibration_set

from glovesim import data
from glovesim.data import (
    normalised_time,
    read_recording,
    validate_recording,
    write_recording,
    write_recording_blocks,
)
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
        # Values must be finite and physical; the file's span and layout are bounded too.
        ("a,tip,0.0,1,2,3,4,1e308,10\n", 2, "s_little", "outside -1000..2000"),
        ("a,tip,0.0,1,2,3,4,5,1e308\n", 2, "index_pip", "outside -360..360"),
        ("a,tip,0.0,1,2,3,4,5,-361\n", 2, "index_pip", "outside"),
        ("a,tip,0.0,1,2,3,4,1e309,10\n", 2, "s_little", "finite"),
        ("a,tip,0.0,1,2,3,4,5,inf\n", 2, "index_pip", "finite"),
        ("a,tip,0.0,1,2,3,4,5,nan\n", 2, "index_pip", "finite"),
        ("a,tip,1e308,1,2,3,4,5,10\n", 2, "t", "outside"),
        ("a,tip,0,1,2,3,4,5,10\na,tip,1e5,1,2,3,4,5,10\n", 3, "t", "span at most 36000 s"),
        ("a,tip,0,1,2,3,4,5,10\n\na,tip,1,1,2,3,4,5,10\n", 3, None, "blank line"),
        ("a,tip,0,1,2,3,4,5,10\n,tip,1,1,2,3,4,5,10\n", 3, "trial", "empty trial"),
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
    assert "\n" not in str(error)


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


# --- numeric validation, limits, precision (issue 11) ---------------------------------------


def test_spans_add_up_over_trials(tmp_path):
    rows = "".join(f"tr{k},tip,0,1,2,3,4,5,10\ntr{k},tip,9000,1,2,3,4,5,10\n" for k in range(5))
    with pytest.raises(DataFormatError, match="span.*36000") as info:
        read_recording(write(tmp_path, HEADER + "\n" + rows))
    assert info.value.row == 11  # the fifth trial's last row: 5 x 9000 s > 36000 s


def test_limits_on_rows_and_bytes(tmp_path, monkeypatch):
    path = write(tmp_path, HEADER + "\n" + "a,tip,0,1,2,3,4,5,10\n" * 5)
    monkeypatch.setattr(data, "MAX_ROWS", 3)
    with pytest.raises(DataFormatError, match="more than 3 data rows") as info:
        read_recording(path)
    assert info.value.row == 5
    monkeypatch.setattr(data, "MAX_ROWS", 100)
    monkeypatch.setattr(data, "MAX_FILE_BYTES", 50)
    with pytest.raises(DataFormatError, match="the limit is 50"):
        read_recording(path)


def test_layout_variants_read_alike(tmp_path):
    """Quotes, CRLF, a byte-order mark, padded cells and trailing blank lines: the same data."""
    plain = read_recording(write(tmp_path, HEADER + "\na,tip,0,1,2,3,4,5,10\n", "plain.csv"))
    variants = [
        HEADER.replace("\n", "") + "\r\na,tip,0,1,2,3,4,5,10\r\n",
        "\ufeff" + HEADER + "\na,tip,0,1,2,3,4,5,10\n\n\n",
        HEADER + '\n"a",tip,0, 1 ,2,3,4,5,10\n',
        HEADER + "\n a ,tip ,0,1,2,3,4,5,10",
    ]
    for k, text in enumerate(variants):
        again = read_recording(write(tmp_path, text, f"v{k}.csv"))
        np.testing.assert_array_equal(again.sensors, plain.sensors)
        assert again.trial.tolist() == ["a"] and again.pattern.tolist() == ["tip"]
        assert again.angles["index_pip"].tolist() == [10.0]


def test_text_needing_quotes_round_trips(tmp_path):
    recording = make_calibration_set(patterns=("tip",), trials=1, samples=5)
    recording.extra["note"] = np.array(['a, "b"', "line\nbreak", "", "x", "y"], dtype=object)
    write_recording(tmp_path / "q.csv", recording)
    again = read_recording(tmp_path / "q.csv")
    assert again.extra["note"].tolist() == recording.extra["note"].tolist()
    np.testing.assert_array_equal(again.sensors, recording.sensors)


def test_decimals_round_angles_and_ratios_only(tmp_path):
    recording = make_calibration_set(patterns=("tip",), trials=1, samples=20)
    recording.ratios["tip"] = np.linspace(0, 1, 20) / 3
    recording.t = recording.t / 3  # times with many digits
    write_recording(tmp_path / "e.csv", recording, decimals=4)
    again = read_recording(tmp_path / "e.csv")
    np.testing.assert_array_equal(again.t, recording.t)  # time: exact
    np.testing.assert_array_equal(again.sensors, recording.sensors)  # sensors: as they come
    for name in recording.angle_names:
        np.testing.assert_allclose(again.angles[name], recording.angles[name], atol=5e-5, rtol=0)
    np.testing.assert_array_equal(again.ratios["tip"], np.round(recording.ratios["tip"], 4))
    lines = (tmp_path / "e.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[1].split(",")
    assert all(len(cells[header.index(j)].partition(".")[2]) <= 4 for j in recording.angle_names)


def test_blocks_write_what_one_call_writes(tmp_path):
    recording = make_calibration_set(trials=3)
    write_recording(tmp_path / "one.csv", recording, decimals=4)
    blocks = [recording.select(slice(k, k + 50)) for k in range(0, len(recording), 50)]
    write_recording_blocks(tmp_path / "blocks.csv", blocks, decimals=4)
    assert (tmp_path / "one.csv").read_bytes() == (tmp_path / "blocks.csv").read_bytes()


def test_columns_reads_only_those(tmp_path):
    path = write(tmp_path, HEADER + "\na,tip,0,1,2,3,4,5,not-read\n")
    recording = read_recording(path, columns=("trial", "t", *SENSOR_COLUMNS))
    assert recording.angle_names == () and recording.pattern.tolist() == [""]
    assert recording.sensors.tolist() == [[1, 2, 3, 4, 5]]


def test_npz_values_and_size_are_bounded(tmp_path, monkeypatch):
    recording = make_calibration_set(trials=1)
    recording.angles["index_pip"][3] = 1e308
    write_recording(tmp_path / "r.npz", recording)
    with pytest.raises(DataFormatError, match="sample 3: 1e\\+308 is outside") as info:
        read_recording(tmp_path / "r.npz")
    assert info.value.column == "index_pip"
    monkeypatch.setattr(data, "MAX_FILE_BYTES", 100)
    with pytest.raises(DataFormatError, match="bytes of arrays; the limit is 100"):
        read_recording(tmp_path / "r.npz")


def test_validate_recording_names_source_and_sample():
    recording = make_calibration_set(trials=1)
    validate_recording(recording, "mem")
    recording.angles["thumb_cmc"][7] = 400.0
    with pytest.raises(DataFormatError, match="sample 7: 400 is outside") as info:
        validate_recording(recording, "glove.mat", rows=False)
    assert (info.value.path, info.value.row, info.value.column) == ("glove.mat", None, "thumb_cmc")


def test_estimate_file_writes_fixed_precision(tmp_path):
    from glovesim.calibration import (
        estimate_file,
        fit_estimator,
        load_calibration,
        save_calibration,
    )

    save_calibration(fit_estimator(make_calibration_set()), tmp_path / "c.json")
    test = make_calibration_set(seed=3, trials=2)
    write_recording(tmp_path / "test.csv", test)
    estimate_file(tmp_path / "c.json", tmp_path / "test.csv", tmp_path / "e.csv")
    written = read_recording(tmp_path / "e.csv")
    exact = load_calibration(tmp_path / "c.json").estimate(test.sensors)
    for j, name in enumerate(exact.joint_names):
        np.testing.assert_allclose(written.angles[name], exact.angles[:, j], atol=5e-5, rtol=0)
    np.testing.assert_array_equal(written.t, test.t)
