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


def test_version(capsys):
    import glovesim

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"glovesim {glovesim.__version__}"


def test_scenarios_lists_the_packaged_ones(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "grasp", "source", "description"]
    power = next(line for line in lines if line.startswith("power "))
    assert power.split()[1:3] == ["power", "reference"]
    paper = next(line for line in lines if line.startswith("paper/power "))
    assert "synthetic average, paper estimator" in paper and "drink can" in paper
    assert main(["scenarios", "--json"]) == 0
    entries = json.loads(capsys.readouterr().out)
    assert len(entries) == 10 and {"name", "grasp", "source", "description", "path"} <= set(
        entries[0]
    )


def test_run_a_packaged_scenario_by_name_from_anywhere(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "precision", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["scenario"] == "precision" and result["success"] is True
    assert main(["run", "pwer"]) == 2
    assert "nor a packaged scenario" in capsys.readouterr().err


def test_run_refuses_an_object_outside_unless_allowed(tmp_path, capsys):
    from glovesim.paths import MJCF_DIR, SCENARIOS_DIR

    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "small_ball.xml").write_bytes(
        (MJCF_DIR / "objects" / "small_ball.xml").read_bytes()
    )
    (tmp_path / "mine").mkdir()
    scenario = tmp_path / "mine" / "precision.toml"
    text = (SCENARIOS_DIR / "precision.toml").read_text(encoding="utf-8")
    scenario.write_text(
        text.replace('name = "small_ball"', 'name = "../elsewhere/small_ball.xml"', 1)
    )
    assert main(["run", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert (
        "precision.toml: [object].name: '../elsewhere/small_ball.xml'" in err and "outside" in err
    )
    assert err.count("\n") == 1
    assert main(["run", str(scenario), "--allow-outside"]) == 0
