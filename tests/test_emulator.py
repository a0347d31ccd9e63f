"""The emulated DG5: its fault classes seen through the real reader, the `emulate` command, and
the whole path emulator -> pty -> reader -> estimator -> simulated hand."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import collect

from glovesim.errors import GloveError, GloveTimeoutError
from glovesim.glove.emulator import Emulator, FaultSpec, file_source, synthetic_source
from glovesim.glove.serial_reader import GloveReader, ReaderSettings

RATE = 200.0


@pytest.fixture(scope="module")
def source() -> np.ndarray:
    return synthetic_source(RATE)


def delivered_vs_valid(emu, samples, until):
    """(valid frames the emulator sent intact before `until`, those the reader delivered)."""
    got = {s.frame.clock_ms for s in samples}
    ok = {f.clock_ms for f in emu.log if f.kind == "ok" and f.sent_at < until}
    return ok, got & ok


def test_fault_spec_parsing():
    spec = FaultSpec.parse(
        "garbage=0.01, crc=0.02,drop=0.001,stall=5@2.0,disconnect=10@1.5,disconnect=3@0.5,seed=7"
    )
    assert (spec.garbage, spec.crc, spec.drop, spec.seed) == (0.01, 0.02, 0.001, 7)
    assert spec.stalls == ((5.0, 2.0),)
    assert spec.disconnects == ((3.0, 0.5), (10.0, 1.5))
    assert FaultSpec.parse("") == FaultSpec()
    for bad, match in [
        ("garbage=2", "probability"),
        ("crc", "key=value"),
        ("stall=5", "T@D"),
        ("stall=a@1", "T@D"),
        ("noise=0.1", "unknown fault 'noise'"),
    ]:
        with pytest.raises(GloveError, match=match):
            FaultSpec.parse(bad)


def test_disconnect_needs_a_link(source):
    with pytest.raises(GloveError, match="--link"):
        Emulator(source, faults=FaultSpec(disconnects=((1.0, 1.0),)))


def test_synthetic_source_is_deterministic_and_in_range(source):
    assert source.shape[1] == 5 and len(source) > 10 * RATE
    assert source.min() >= 0 and source.max() <= 1000
    assert np.array_equal(source, synthetic_source(RATE))
    assert np.ptp(source, axis=0).min() > 50  # every finger moves


def test_file_source(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("t,s_thumb,s_index,s_middle,s_ring,s_little\n0,1,2,3,4,5\n0.01,6,7,8,9,10.4\n")
    assert file_source(path).tolist() == [[1, 2, 3, 4, 5], [6, 7, 8, 9, 10]]


def test_garbage_is_skipped_and_every_valid_frame_delivered(source):
    emu = Emulator(source, rate_hz=RATE, log_frames=True, faults=FaultSpec(garbage=0.2, seed=1))
    with emu.start(), GloveReader(emu.port) as reader:
        samples = collect(reader, 0.8)
        until = time.monotonic()
    ok, got = delivered_vs_valid(emu, samples, until - 0.02)
    assert emu.stats.garbage_bursts > 10
    assert reader.stats.skipped_bytes >= emu.stats.garbage_bytes * 0.9
    assert got == ok


def test_crc_errors_are_counted_and_dropped(source):
    emu = Emulator(source, rate_hz=RATE, log_frames=True, faults=FaultSpec(crc=0.1, seed=2))
    with emu.start(), GloveReader(emu.port) as reader:
        samples = collect(reader, 0.8)
        until = time.monotonic()
    ok, got = delivered_vs_valid(emu, samples, until - 0.02)
    bad = {f.clock_ms for f in emu.log if f.kind == "crc"}
    assert bad and not bad & {s.frame.clock_ms for s in samples}
    assert reader.stats.crc_errors == emu.stats.crc_corrupted
    assert got == ok


def test_stall_shows_as_a_clock_gap(source):
    emu = Emulator(source, rate_hz=RATE, log_frames=True, faults=FaultSpec(stalls=((0.2, 0.3),)))
    with emu.start(), GloveReader(emu.port, ReaderSettings(restart_after_s=1.0)) as reader:
        samples = collect(reader, 0.8)
    assert emu.stats.stalled == pytest.approx(0.3 * RATE, abs=2)
    assert reader.stats.dropped == emu.stats.stalled
    gaps = np.diff([s.glove_time for s in samples])
    assert gaps.max() == pytest.approx(0.3 + 1 / RATE, abs=0.01)


def test_stall_longer_than_the_timeout(source):
    emu = Emulator(source, rate_hz=RATE, faults=FaultSpec(stalls=((0.1, 5.0),)))
    with emu.start(), GloveReader(emu.port) as reader:
        reader.read(timeout=1.0)
        with pytest.raises(GloveTimeoutError):
            for _ in range(100):
                reader.read(timeout=0.4)


def test_disconnect_and_reconnect_without_restarting(source, tmp_path):
    link = tmp_path / "glove"
    faults = FaultSpec(garbage=0.01, crc=0.01, disconnects=((0.3, 0.3),), seed=4)
    emu = Emulator(source, rate_hz=RATE, log_frames=True, faults=faults, link=link)
    with emu.start(), GloveReader(str(link)) as reader:
        first_path = emu.path
        samples = collect(reader, 1.0)
        until = time.monotonic()
    assert emu.stats.disconnects == 1 and reader.stats.reconnects == 1
    assert len(emu.reconnected_at) == 1
    after = [s.host_time for s in samples if s.host_time > emu.reconnected_at[0]]
    assert after and after[0] - emu.reconnected_at[0] < 1.0  # the target: within 1 s
    ok, got = delivered_vs_valid(emu, samples, until - 0.02)
    assert got == ok  # every valid frame after resynchronisation
    assert reader.stats.missed_while_away == pytest.approx(0.3 * RATE, abs=0.05 * RATE)
    assert first_path is not None


def test_emulate_command_prints_its_port_and_answers(tmp_path):
    link = tmp_path / "glove"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "glovesim",
            "emulate",
            "--rate",
            "200",
            "--link",
            str(link),
            "--duration",
            "5",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        path = process.stdout.readline().strip()
        assert path.startswith("/dev/")
        assert process.stdout.readline().startswith(f"link {link}")
        with GloveReader(str(link)) as reader:
            assert reader.request_id().device_id == 1
            assert reader.read(timeout=1.0).frame.mode == 5
    finally:
        process.terminate()
        _, err = process.communicate(timeout=10)
    assert process.returncode == 0
    assert "emulator: sent" in err
    assert not link.exists()


def test_emulate_command_rejects_a_bad_spec():
    result = subprocess.run(
        [sys.executable, "-m", "glovesim", "emulate", "--faults", "crc=lots"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "fault 'crc=lots'" in result.stderr and "Traceback" not in result.stderr


def test_emulator_reader_estimator_hand(source, tmp_path):
    """The whole live path: DG5 bytes on a pty drive the MuJoCo hand's actuators."""
    mujoco = pytest.importorskip("mujoco")
    from glovesim.calibration import fit_estimator
    from glovesim.sim.hand import HandActuators, build_scene
    from glovesim.subjects import REPRESENTATIVE_PATTERNS, average_subject
    from glovesim.synth import synthesize

    calibration = synthesize([average_subject()], REPRESENTATIVE_PATTERNS, 2, seed=0)
    estimator = fit_estimator(calibration)
    model = build_scene()
    data = mujoco.MjData(model)
    actuators = HandActuators(model, estimator.joint_names)
    emu = Emulator(source[::10], rate_hz=RATE)  # the loop ten times faster: the hand closes
    targets = []
    with emu.start(), GloveReader(emu.port) as reader:
        for sample in (reader.read(timeout=1.0) for _ in range(100)):
            estimate = estimator.estimate_frame(sample.fingers)
            actuators.apply_vector(data, estimate.angles)
            mujoco.mj_step(model, data)
            targets.append(data.ctrl[actuators.ids].copy())
            assert np.array_equal(targets[-1], actuators.ctrl_vector(estimate.angles))
    targets = np.array(targets)
    assert np.all(np.isfinite(targets)) and np.all(np.isfinite(data.qpos))
    assert np.ptp(targets, axis=0).max() > 0.3  # the hand moves with the glove
    pip = actuators.joint_names.index("index_pip")
    assert targets[:, pip].max() > 0
