"""`calibrate --live`: guided trials from a (emulated) DG5, paired with reference trajectories."""

from __future__ import annotations

import io
import subprocess
import sys
import time

import numpy as np
import pytest

from glovesim.calibration import load_calibration
from glovesim.data import Recording, read_recording, write_recording
from glovesim.errors import CalibrationError
from glovesim.glove.emulator import Emulator, synthetic_source
from glovesim.glove.live_calibration import LiveTrial, reference_recording, run_live_calibration
from glovesim.subjects import average_subject

RATE = 200.0
PATTERNS = ["cylindrical", "tip"]


@pytest.fixture(scope="module")
def source():
    return synthetic_source(RATE)[::4]


def test_reference_from_the_average_subject():
    ref = reference_recording(PATTERNS, 2)
    assert [t.name for t in ref.trials()] == [
        "ref_cylindrical_1",
        "ref_cylindrical_2",
        "ref_tip_1",
        "ref_tip_2",
    ]
    assert ref.sensors is None and "index_pip" in ref.angles
    assert np.array_equal(ref.t, reference_recording(PATTERNS, 2).t)  # deterministic


def test_reference_file_is_reused_in_turn(tmp_path):
    t, angles = average_subject().motion("tip", np.random.default_rng(0), 100.0)
    path = tmp_path / "ref.csv"
    write_recording(
        path,
        Recording(
            trial=np.full(len(t), "cg1", dtype=object),
            pattern=np.full(len(t), "tip", dtype=object),
            t=t,
            angles=angles,
        ),
    )
    ref = reference_recording(["tip"], 3, path)
    assert len(ref.trials()) == 3 and len(ref) == 3 * len(t)
    with pytest.raises(CalibrationError, match="no reference trials for pattern"):
        reference_recording(["cylindrical"], 1, path)


def test_trial_problems():
    still = LiveTrial("tip", np.arange(50) / 100, np.full((50, 5), 300.0))
    assert "barely moved" in still.problem()
    assert "frames" in LiveTrial("tip", np.arange(3) / 100, np.zeros((3, 5))).problem()
    moving = LiveTrial("tip", np.arange(50) / 100, np.linspace(0, 400, 250).reshape(50, 5))
    assert moving.problem() is None


def test_timed_trials_make_an_ordinary_calibration(source, tmp_path):
    out = tmp_path / "calib.json"
    trials_csv = tmp_path / "trials.csv"
    log = io.StringIO()
    with Emulator(source, rate_hz=RATE).start() as emu:
        summary = run_live_calibration(
            emu.port,
            out,
            patterns=PATTERNS,
            trials=2,
            interactive=False,
            trial_seconds=0.6,
            open_seconds=0.05,
            save_trials=trials_csv,
            out=log,
        )
    estimator = load_calibration(out)
    assert estimator.patterns == tuple(PATTERNS)
    assert summary.patterns == {"cylindrical": 2, "tip": 2}
    paired = read_recording(trials_csv, require_sensors=True, require_angles=True)
    assert len(paired.trials()) == 4 and len(paired) >= 4 * 0.6 * RATE * 0.8
    frame = estimator.estimate_frame(paired.sensors[-1])
    assert np.all(np.isfinite(frame.angles))
    text = log.getvalue()
    assert "[4/4] tip trial 2/2" in text and "#" in text  # progress shown


def test_interactive_trial_can_be_redone(source, tmp_path):
    out = tmp_path / "calib.json"
    answers = iter(
        [
            "",
            "",
            "n",  # trial 1: recorded, then redone
            "",
            "",
            "",  # trial 1 again: kept
            "",
            "",
            "y",  # trial 2: kept
        ]
    )
    prompts = []

    def prompt(text: str) -> str:
        prompts.append(text)
        if "recording" in text:
            time.sleep(0.5)  # the user closes the hand
        return next(answers)

    with Emulator(source, rate_hz=RATE).start() as emu:
        summary = run_live_calibration(
            emu.port,
            out,
            patterns=["tip"],
            trials=2,
            interactive=True,
            prompt=prompt,
            out=io.StringIO(),
        )
    assert summary.patterns == {"tip": 2}
    assert sum("keep it" in p for p in prompts) == 3
    assert load_calibration(out).patterns == ("tip",)


def test_calibrate_live_command(tmp_path, source):
    out = tmp_path / "calib.json"
    with Emulator(source, rate_hz=RATE).start() as emu:
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "glovesim",
                "calibrate",
                "--live",
                "--port",
                emu.port,
                "-o",
                str(out),
                "--yes",
                "--trials",
                "2",
                "--trial-seconds",
                "0.4",
                "--patterns",
                "cylindrical,tip",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout
    assert load_calibration(out).patterns == ("cylindrical", "tip")


def test_calibrate_live_wrong_port(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "glovesim",
            "calibrate",
            "--live",
            "--port",
            "/dev/nope",
            "-o",
            str(tmp_path / "c.json"),
            "--yes",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "no serial port" in result.stderr
    assert not (tmp_path / "c.json").exists()
