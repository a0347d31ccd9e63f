"""The command line: calibrate -> estimate -> score end to end, and user errors exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import make_calibration_set

from glovesim.cli import main
from glovesim.data import read_recording, write_recording


@pytest.fixture
def files(tmp_path):
    calibration = tmp_path / "cal.csv"
    test = tmp_path / "test.csv"
    write_recording(calibration, make_calibration_set(seed=1))
    write_recording(test, make_calibration_set(seed=2, trials=3))
    return tmp_path, calibration, test


def test_calibrate_estimate_score(files, capsys):
    tmp, calibration, test = files
    assert main(["calibrate", str(calibration), "-o", str(tmp / "c.json"), "--points", "30"]) == 0
    assert "calibrated 'paper'" in capsys.readouterr().out
    assert main(["estimate", str(tmp / "c.json"), str(test), "-o", str(tmp / "e.csv")]) == 0
    estimate = read_recording(tmp / "e.csv")
    assert set(estimate.ratios) == {"cylindrical", "spherical", "tip"}
    assert len(estimate.angle_names) == 20
    capsys.readouterr()
    assert main(["score", str(test), str(tmp / "e.csv"), "--final", "0.1", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert list(table["rows"]) == ["cylindrical", "spherical", "tip"]
    # Known formulas, the test trials' own patterns: the held grasp is estimated closely.
    assert table["average"]["average"] < 1.0
    assert main(["score", str(test), str(tmp / "e.csv")]) == 0
    assert "Mean absolute joint-angle error" in capsys.readouterr().out


def test_calibrate_options(files, capsys):
    tmp, calibration, _ = files
    assert (
        main(
            [
                "calibrate",
                str(calibration),
                "-o",
                str(tmp / "c.json"),
                "--dip-ratio",
                "fit",
                "--ridge",
                "0.1",
                "--patterns",
                "tip,spherical",
            ]
        )
        == 0
    )
    payload = json.loads((tmp / "c.json").read_text())
    assert payload["patterns"] == ["spherical", "tip"]
    assert payload["settings"]["dip_ratio"] == "fit"


def test_separate_angle_recording(files):
    tmp, calibration, _ = files
    full = read_recording(calibration)
    sensors_only = full.select(np.arange(len(full)))
    sensors_only.angles = {}
    angles_only = full.select(np.arange(len(full)))
    angles_only.sensors = None
    write_recording(tmp / "s.csv", sensors_only)
    write_recording(tmp / "a.csv", angles_only)
    assert (
        main(
            [
                "calibrate",
                str(tmp / "s.csv"),
                "--angles",
                str(tmp / "a.csv"),
                "-o",
                str(tmp / "c.json"),
            ]
        )
        == 0
    )


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["calibrate", "{tmp}/absent.csv", "-o", "{tmp}/c.json"], "absent.csv: no such file"),
        (["calibrate", "{cal}", "-o", "{tmp}/c.json", "--method", "magic"], "unknown estimator"),
        (["calibrate", "{cal}", "-o", "{tmp}/c.json", "--patterns", "hook"], "hook have no trials"),
        (["calibrate", "{cal}", "-o", "{tmp}/c.json", "--dip-ratio", "x"], "--dip-ratio"),
        (["calibrate", "{cal}", "-o", "{tmp}/c.json", "--points", "1"], "--points"),
        (["estimate", "{tmp}/absent.json", "{test}", "-o", "{tmp}/e.csv"], "no such calibration"),
        (["estimate", "{cal}", "{test}", "-o", "{tmp}/e.csv"], "not a JSON calibration"),
        (["score", "{test}", "{tmp}/absent.csv"], "no such file"),
        (["score", "{test}", "{test}", "--final", "2"], "--final"),
    ],
)
def test_user_errors_exit_2_with_one_line(files, capsys, argv, fragment):
    tmp, calibration, test = files
    argv = [a.format(tmp=tmp, cal=calibration, test=test) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp / "c.json").exists() and not (tmp / "e.csv").exists()


def test_malformed_csv_names_row_and_column(files, capsys):
    tmp, calibration, _ = files
    lines = calibration.read_text().splitlines()
    cells = lines[5].split(",")
    cells[4] = "NaN"
    lines[5] = ",".join(cells)
    bad = tmp / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["calibrate", str(bad), "-o", str(tmp / "c.json")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}, row 6, column 's_index'" in err


def test_python_dash_m_and_help():
    result = subprocess.run(
        [sys.executable, "-m", "glovesim", "--help"], capture_output=True, text=True, check=True
    )
    for command in ("calibrate", "estimate", "score"):
        assert command in result.stdout
    result = subprocess.run(
        [sys.executable, "-m", "glovesim", "calibrate", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "paper" in result.stdout and "--dip-ratio" in result.stdout
