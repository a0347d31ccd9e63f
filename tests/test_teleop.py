"""Live teleoperation over a real pty: frames drive the MuJoCo hand; drop-outs hold the pose."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")

from glovesim.calibration import fit_estimator, load_calibration, save_calibration
from glovesim.glove.emulator import Emulator, FaultSpec, synthetic_source
from glovesim.glove.serial_reader import ReaderSettings
from glovesim.subjects import REPRESENTATIVE_PATTERNS, average_subject
from glovesim.synth import synthesize
from glovesim.teleop import display_available, run_teleop

RATE = 200.0


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    path = tmp_path_factory.mktemp("teleop") / "calib.json"
    recording = synthesize([average_subject()], REPRESENTATIVE_PATTERNS, 2, seed=0)
    save_calibration(fit_estimator(recording), path)
    return path


@pytest.fixture(scope="module")
def source():
    return synthetic_source(RATE)[::5]  # a fast loop: the hand opens and closes within a test


def test_frames_drive_the_hand(calibration, source, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not display_available()
    seen = []
    emu = Emulator(source, rate_hz=RATE, log_frames=True)
    with emu.start():
        # headless=False, but there is no display: the loop must not touch the viewer
        summary = run_teleop(
            emu.port, calibration, duration=1.0, on_ctrl=lambda s, t: seen.append(s)
        )
    assert not summary.viewer
    assert summary.frames == len(seen) >= 0.8 * RATE
    assert summary.sim_steps >= 400  # 2 ms steps in real time
    assert summary.reader["dropped"] == 0 and summary.reader["crc_errors"] == 0
    assert summary.latency_ms(0.5) < 5.0
    # the last frame's targets are what the actuators hold
    from glovesim.sim.hand import HandActuators, build_scene

    estimator = load_calibration(calibration)
    actuators = HandActuators(build_scene(), estimator.joint_names)
    expected = actuators.ctrl_vector(estimator.estimate_frame(seen[-1].fingers).angles)
    assert np.array_equal(summary.final_ctrl[actuators.ids], expected)
    assert np.all(np.isfinite(summary.final_qpos))
    assert "read->actuator" in summary.line()


def test_dropout_holds_the_pose_and_resumes(calibration, source, tmp_path):
    link = tmp_path / "glove"
    emu = Emulator(source, rate_hz=RATE, link=link, faults=FaultSpec(disconnects=((0.4, 0.5),)))
    times = []
    status = []
    with emu.start():
        summary = run_teleop(
            str(link),
            calibration,
            headless=True,
            duration=1.6,
            settings=ReaderSettings(timeout_s=0.2),
            on_ctrl=lambda s, t: times.append(t),
            status=status.append,
        )
    back = emu.reconnected_at[0]
    gap = np.diff(times).max()
    assert gap == pytest.approx(0.5, abs=0.15)  # no targets while away: the pose is held
    assert any(t > back for t in times)
    assert min(t for t in times if t > back) - back < 1.0
    assert summary.dropouts == 1 and summary.reader["reconnects"] == 1
    assert any("holding pose" in line for line in status)


def test_teleop_command_headless(calibration, tmp_path):
    link = tmp_path / "glove"
    emu = Emulator(synthetic_source(100.0), rate_hz=100.0, link=link)
    with emu.start():
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "glovesim",
                "teleop",
                "--port",
                str(link),
                "--calibration",
                str(calibration),
                "--headless",
                "--duration",
                "1",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("teleop: ") and "headless" in result.stdout
    assert "Hz | latency" in result.stderr


def test_teleop_command_bad_calibration(tmp_path):
    bad = tmp_path / "calib.json"
    bad.write_text("{not json")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "glovesim",
            "teleop",
            "--port",
            "/dev/nope",
            "--calibration",
            str(bad),
            "--headless",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert str(bad) in result.stderr
