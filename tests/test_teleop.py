"""Live teleoperation over a real pty: frames drive the MuJoCo hand; drop-outs hold the pose."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("mujoco")

from conftest import screenshot, skin_pixels

from glovesim.calibration import fit_estimator, load_calibration, save_calibration
from glovesim.glove.emulator import Emulator, FaultSpec, synthetic_source
from glovesim.glove.serial_reader import ReaderSettings
from glovesim.paths import SCENARIOS_DIR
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


def _teleop_command(link, calibration, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "glovesim",
        "teleop",
        "--port",
        str(link),
        "--calibration",
        str(calibration),
        *extra,
    ]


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
            _teleop_command(link, calibration, "--headless", "--duration", "1"),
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
        _teleop_command("/dev/nope", bad, "--headless"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert str(bad) in result.stderr


def test_record_video_headless(calibration, tmp_path):
    """Without a display, --record-video shows what the hand did: the fingers move in it."""
    link = tmp_path / "glove"
    video = tmp_path / "session.mp4"
    emu = Emulator(synthetic_source(100.0), rate_hz=100.0, link=link)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    with emu.start():
        result = subprocess.run(
            _teleop_command(
                link,
                calibration,
                "--scenario",
                str(SCENARIOS_DIR / "power.toml"),
                "--duration",
                "3",
                "--record-video",
                str(video),
            ),
            capture_output=True,
            text=True,
            timeout=180,
            env=env,
        )
    if result.returncode == 2 and "render" in result.stderr.lower():
        pytest.skip(f"offscreen rendering unavailable: {result.stderr.strip()}")
    assert result.returncode == 0, result.stderr
    assert "headless" in result.stdout and f"video {video}" in result.stdout
    assert not list(tmp_path.glob("*.tmp*"))  # written atomically: no temporary left
    import imageio.v3 as iio

    frames = iio.imread(video, plugin="pyav") if _has_pyav() else _ffmpeg_frames(video)
    assert len(frames) >= 60  # about 3 s at 30 frames per second
    assert frames[0].std() > 5.0
    assert skin_pixels(frames[-1]) > 500  # the hand is in the picture
    # The glove moved the hand: the first and the last picture differ.
    assert np.abs(frames[-1].astype(float) - frames[0]).mean() > 0.5


def test_record_video_needs_a_video_name(calibration, tmp_path):
    result = subprocess.run(
        _teleop_command("/dev/nope", calibration, "--headless", "--record-video", "x.txt"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert ".mp4 or .gif" in result.stderr


def test_teleop_opens_the_viewer_on_a_display(calibration, tmp_path, xvfb_display):
    """Under a virtual display the viewer opens on the scenario, and the screen shows the hand."""
    link = tmp_path / "glove"
    emu = Emulator(synthetic_source(100.0), rate_hz=100.0, link=link)
    env = {**os.environ, "DISPLAY": xvfb_display}
    env.pop("WAYLAND_DISPLAY", None)
    with emu.start():
        child = subprocess.Popen(
            _teleop_command(
                link,
                calibration,
                "--scenario",
                str(SCENARIOS_DIR / "precision.toml"),
                "--duration",
                "60",
            ),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            image, skin = None, 0
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and child.poll() is None:
                time.sleep(0.5)
                image = screenshot(xvfb_display)
                skin = skin_pixels(image)
                if skin > 2000:
                    break
            child.send_signal(signal.SIGINT)  # Ctrl-C: the session ends cleanly
            out, err = child.communicate(timeout=60)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
    assert child.returncode == 0, err
    assert "viewer" in out.split(";")[-1], out
    assert image is not None and image.std() > 10.0
    assert skin > 2000, "the hand is not on the virtual screen"


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path) -> list[np.ndarray]:
    """Decode an MP4 with imageio-ffmpeg (the encoder glovesim.sim.render writes with)."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]
