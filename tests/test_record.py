"""`glovesim record`: an interchange CSV flushed frame by frame, which survives SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from glovesim.data import read_recording
from glovesim.errors import GloveError, GlovesimError
from glovesim.glove.emulator import Emulator, FaultSpec
from glovesim.joints import SENSOR_COLUMNS
from glovesim.recorder import record_session

RATE = 200.0


def ramp(n: int = 500) -> np.ndarray:
    k = np.arange(n)[:, None]
    return 100 * np.arange(5)[None, :] + (k % 100)


def _lines(path) -> int:
    try:
        return path.read_text().count("\n")
    except FileNotFoundError:
        return 0


def test_recording_survives_sigkill(tmp_path):
    out = tmp_path / "session.csv"
    emu = Emulator(ramp(), rate_hz=RATE, log_frames=True, link=tmp_path / "glove")
    with emu.start():
        process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "glovesim",
                "record",
                "--port",
                str(emu.port),
                "-o",
                str(out),
                "--trial",
                "t1",
                "--pattern",
                "power",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 30
        while _lines(out) < 120 and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.02)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        time.sleep(0.05)
    assert process.returncode == -signal.SIGKILL
    recording = read_recording(out, require_sensors=True)
    assert len(recording) >= 119
    assert set(recording.trial) == {"t1"} and set(recording.pattern) == {"power"}
    assert recording.t[0] == 0.0 and np.all(np.diff(recording.t) > 0)
    row_of = {f.clock_ms: f.index for f in emu.log}
    clocks = recording.extra["clock_ms"].astype(int)
    expected = ramp()[[row_of[c] % 500 for c in clocks]]
    assert np.array_equal(recording.sensors, expected)
    # glove time is the glove's clock
    assert np.allclose(recording.t, (clocks - clocks[0]) / 1000.0)


def test_record_for_a_duration_with_faults(tmp_path):
    out = tmp_path / "s.csv"
    emu = Emulator(ramp(), rate_hz=RATE, faults=FaultSpec(garbage=0.05, crc=0.05, seed=1))
    with emu.start():
        summary = record_session(emu.port, out, mode=1, duration=0.5)
    recording = read_recording(out, require_sensors=True)
    assert summary.frames == len(recording) and summary.ended_by == "duration"
    assert recording.t[-1] <= 0.5
    assert len(recording) >= 0.5 * RATE * 0.8
    assert {"q0", "q1", "q2", "q3", "clock_ms", "status"} <= set(recording.extra)
    assert summary.stats["crc_errors"] > 0
    assert "frames" in summary.line()


def test_lost_glove_keeps_the_file(tmp_path):
    out = tmp_path / "s.csv"
    emu = Emulator(ramp(), rate_hz=RATE, faults=FaultSpec(stalls=((0.3, 10.0),)))
    from glovesim.glove.serial_reader import ReaderSettings

    with emu.start(), pytest.raises(GloveError, match="keeps the"):
        record_session(emu.port, out, settings=ReaderSettings(timeout_s=0.4))
    recording = read_recording(out)
    assert len(recording) == pytest.approx(0.3 * RATE, abs=10)


def test_refuses_to_overwrite_and_rejects_finger_less_modes(tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("precious")
    with pytest.raises(GlovesimError, match="exists"):
        record_session("/dev/null", out)
    with pytest.raises(GloveError, match="mode 2"):
        record_session("/dev/null", tmp_path / "x.csv", mode=2)
    assert out.read_text() == "precious"


def test_record_command_wrong_port(tmp_path):
    out = tmp_path / "s.csv"
    result = subprocess.run(
        [sys.executable, "-m", "glovesim", "record", "--port", "/dev/nope", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "no serial port '/dev/nope'" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_header_is_the_interchange_format(tmp_path):
    out = tmp_path / "s.csv"
    emu = Emulator(ramp(), rate_hz=RATE)
    with emu.start():
        record_session(emu.port, out, duration=0.1)
    header = out.read_text().splitlines()[0].split(",")
    assert header[:3] == ["trial", "pattern", "t"]
    assert tuple(header[3:8]) == SENSOR_COLUMNS


def test_recording_goes_on_across_a_disconnect(tmp_path):
    out = tmp_path / "s.csv"
    link = tmp_path / "glove"
    emu = Emulator(ramp(), rate_hz=RATE, link=link, faults=FaultSpec(disconnects=((0.3, 0.3),)))
    with emu.start():
        summary = record_session(str(link), out, duration=1.0)
    recording = read_recording(out, require_sensors=True)
    assert summary.stats["reconnects"] == 1
    assert np.all(np.diff(recording.t) > 0)
    gap = np.diff(recording.t).max()
    assert gap == pytest.approx(0.3, abs=0.1)  # glove time runs on through the gap
    assert len(recording) == pytest.approx(0.7 * RATE, abs=0.1 * RATE)


def _fake_glove(frames: list[bytes], delay_s: float = 0.05):
    """A pty that answers nothing and, after `delay_s`, sends `frames` once: a glove of the
    wrong mode, or (no frames) a silent one. Returns (port path, stop)."""
    import os
    import threading
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def serve() -> None:
        time.sleep(delay_s)
        for packet in frames:
            if stop.is_set():
                return
            os.write(master, packet)
            time.sleep(0.005)
        while not stop.is_set():
            try:
                os.read(master, 4096)  # swallow commands
            except OSError:
                return

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()

    def close() -> None:
        stop.set()
        os.close(master)
        os.close(slave)

    return os.ttyname(slave), close


def test_force_against_a_silent_glove_keeps_the_old_file(tmp_path):
    from glovesim.glove.serial_reader import ReaderSettings

    out = tmp_path / "s.csv"
    out.write_text("good recording\n")
    out.chmod(0o640)
    port, close = _fake_glove([])
    try:
        with pytest.raises(GloveError, match="left unchanged"):
            record_session(port, out, force=True, settings=ReaderSettings(timeout_s=0.3))
    finally:
        close()
    assert out.read_text() == "good recording\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


def test_force_replaces_at_the_first_frame_and_keeps_the_mode(tmp_path):
    out = tmp_path / "s.csv"
    out.write_text("old\n")
    out.chmod(0o640)
    emu = Emulator(ramp(), rate_hz=RATE)
    with emu.start():
        summary = record_session(emu.port, out, force=True, duration=0.1)
    assert summary.frames > 0 and summary.existed
    assert read_recording(out, require_sensors=True).sensors.shape[0] == summary.frames
    assert out.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv"]


def test_frames_of_another_mode_are_dropped_and_counted(tmp_path):
    from glovesim.glove import dg5
    from glovesim.glove.serial_reader import ReaderSettings

    wrong = [dg5.encode_frame(1, clock_ms=1000 + 10 * k, fingers=(1, 2, 3, 4, 5)) for k in range(5)]
    right = [dg5.encode_frame(5, clock_ms=2000 + 10 * k, fingers=(5, 4, 3, 2, 1)) for k in range(5)]
    port, close = _fake_glove(wrong + right)
    out = tmp_path / "s.csv"
    try:
        with pytest.raises(GloveError, match="keeps the 5 frames"):
            record_session(port, out, mode=5, settings=ReaderSettings(timeout_s=0.4))
    finally:
        close()
    recording = read_recording(out, require_sensors=True)
    assert len(recording) == 5
    assert np.all(recording.sensors == [5, 4, 3, 2, 1])
