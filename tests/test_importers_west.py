"""The West & Hogan importer: segmentation on made-up recordings, errors, and the published
CSVs reproduced from the raw .mat files (when ../shared holds them)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from glovesim.cli import main
from glovesim.data import read_recording
from glovesim.errors import DataFormatError
from glovesim.importers.west import OBJECTS, RAW_COLUMNS, import_west, segment_recording
from glovesim.paths import shared_dir

PIP = [RAW_COLUMNS.index(f"{f} PIP") for f in "IMRL"]


def reach(rate_hz: float = 33.0, close_deg: float = 80.0, start_s: float = 4.0) -> tuple:
    """One recording: hand open for 1 s, closes over 1 s (smoothly), holds for 2 s."""
    t = start_s + np.arange(0, 4.0, 1 / rate_hz)
    phase = np.clip(t - start_s - 1.0, 0, 1)
    flexion = 5 + (close_deg - 5) * (1 - np.cos(np.pi * phase)) / 2
    x = np.zeros((len(t), len(RAW_COLUMNS)))
    x[:, PIP] = -np.radians(flexion)[:, None]
    x[:, RAW_COLUMNS.index("T MCP")] = -np.radians(flexion / 2)
    x[:, RAW_COLUMNS.index("I ABD")] = np.radians(7.0)
    return t, x


def test_segmentation_finds_the_closure():
    t, x = reach()
    rows, why = segment_recording(t, x)
    assert why == ""
    flexion = -np.degrees(rows[:, PIP[0]])
    assert flexion[0] < 10 and flexion[-1] > 75  # open -> closed
    assert 1.0 < len(rows) / 100 < 2.5  # the closing second plus the 0.4 s settling window


def test_segmentation_drops_what_is_not_a_reach():
    t, x = reach(close_deg=12.0)
    assert segment_recording(t, x)[1].startswith("PIP range")
    t, x = reach()
    assert segment_recording(t[:1], x[:1])[0] is None


def save_cells(folder, recordings_per_cell: int = 2, subjects: int = 1):
    angles = np.empty((subjects, len(OBJECTS)), dtype=object)
    times = np.empty((subjects, len(OBJECTS)), dtype=object)
    for index in np.ndindex(angles.shape):
        parts = [reach(start_s=3.0 + k) for k in range(recordings_per_cell)]
        times[index] = np.concatenate([p[0] for p in parts])[:, None]
        angles[index] = np.concatenate([p[1] for p in parts])
    scipy.io.savemat(folder / "X_R2G_SUBJECTbyOBJECT_raw.mat", {"X_R2G_SUBJECTbyOBJECT": angles})
    scipy.io.savemat(folder / "t_R2G_SUBJECTbyOBJECT_raw.mat", {"t_R2G_SUBJECTbyOBJECT": times})


def test_import_west_end_to_end(tmp_path, capsys):
    save_cells(tmp_path, recordings_per_cell=2, subjects=2)
    assert main(["import", "west", str(tmp_path), "-o", str(tmp_path / "out")]) == 0
    assert "20 reach-to-grasp trials from 20 recordings" in capsys.readouterr().out
    recording = read_recording(tmp_path / "out" / "west_s2_angles.csv", require_angles=True)
    assert [tr.name for tr in recording.trials()][:3] == [
        "s2_scissors_r1_c1",
        "s2_scissors_r2_c1",
        "s2_ziptie_r1_c1",
    ]
    assert recording.patterns() == list(OBJECTS)
    np.testing.assert_allclose(recording.angles["index_abd"], 7.0)  # abduction: sign kept
    assert recording.angles["index_pip"].max() > 75  # flexion: made positive
    np.testing.assert_allclose(np.diff(recording.t[:5]), 0.01)


def test_import_west_errors(tmp_path, capsys):
    assert main(["import", "west", str(tmp_path), "-o", str(tmp_path / "o")]) == 2
    assert "no X_R2G_SUBJECTbyOBJECT*.mat" in capsys.readouterr().err
    save_cells(tmp_path)
    bad = {"t_R2G_SUBJECTbyOBJECT": np.zeros((1, 5))}
    scipy.io.savemat(tmp_path / "t_R2G_SUBJECTbyOBJECT_raw.mat", bad)
    with pytest.raises(DataFormatError, match="t_R2G_SUBJECTbyOBJECT_raw.mat: .*cell array"):
        import_west(tmp_path, tmp_path / "o")
    assert main(["import", "west", str(tmp_path / "none"), "-o", str(tmp_path / "o")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_import_west_bounds_a_recordings_span(tmp_path):
    save_cells(tmp_path)
    times = scipy.io.loadmat(tmp_path / "t_R2G_SUBJECTbyOBJECT_raw.mat")["t_R2G_SUBJECTbyOBJECT"]
    times[0, 2] = times[0, 2].copy()
    times[0, 2][-1] = 1e7  # one stamp far in the future: a 1e7 s recording at 100 Hz
    scipy.io.savemat(tmp_path / "t_R2G_SUBJECTbyOBJECT_raw.mat", {"t_R2G_SUBJECTbyOBJECT": times})
    with pytest.raises(DataFormatError, match=r"cell \(1, 3\), recording 2: spans .* at most"):
        import_west(tmp_path, tmp_path / "o")


def test_reproduces_the_published_csvs(tmp_path):
    shared = shared_dir()
    raw = None if shared is None else shared / "data" / "west" / "raw"
    if raw is None or not raw.is_dir():
        pytest.skip("needs ../shared/data/west (the West & Hogan files)")
    summary = import_west(raw, tmp_path)
    assert summary.trials == 80 and not summary.dropped
    for subject in range(1, 5):
        name = f"west_s{subject}_angles.csv"
        ours = read_recording(tmp_path / name)
        published = read_recording(raw.parent / name)
        assert [t.name for t in ours.trials()] == [t.name for t in published.trials()]
        assert [len(t.rows) for t in ours.trials()] == [len(t.rows) for t in published.trials()]
        np.testing.assert_allclose(ours.t, published.t, atol=5e-5)
        for joint in published.angle_names:
            # Both files hold 3 decimals: the same angles up to rounding.
            np.testing.assert_allclose(ours.angles[joint], published.angles[joint], atol=1.01e-3)
