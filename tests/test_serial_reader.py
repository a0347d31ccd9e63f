"""The pyserial glove reader against an emulated DG5 on a real pseudo-terminal (no mocks)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from conftest import collect

from glovesim.errors import GloveError, GlovePortError, GloveTimeoutError
from glovesim.glove import dg5
from glovesim.glove.emulator import Emulator, FaultSpec
from glovesim.glove.serial_reader import (
    ChannelMap,
    GloveReader,
    ReaderSettings,
    find_glove,
)

RATE = 200.0


def ramp(n: int = 400) -> np.ndarray:
    """Distinct, known values per finger: row k finger i = 100 * i + k % 100."""
    k = np.arange(n)[:, None]
    return 100 * np.arange(5)[None, :] + (k % 100)


@pytest.fixture
def emulator(request):
    kwargs = getattr(request, "param", {})
    emu = Emulator(ramp(), rate_hz=RATE, log_frames=True, **kwargs).start()
    yield emu
    emu.close()
    emu.check()


def test_streams_known_values_and_measures_the_rate(emulator):
    with GloveReader(emulator.port, ReaderSettings(mode=5)) as reader:
        samples = collect(reader, 5.0, count=100)
        stats = reader.stats
    assert len(samples) == 100
    emulator.close()  # its thread logs a frame just after writing it: let it finish
    source = ramp()
    row_of = {f.clock_ms: f.index for f in emulator.log}
    for s in samples:
        assert np.array_equal(s.fingers, source[row_of[s.frame.clock_ms] % len(source)])
    assert stats.rate_hz == pytest.approx(RATE, rel=0.02)
    assert stats.dropped == 0 and stats.crc_errors == 0 and stats.skipped_bytes == 0
    glove_t = np.array([s.glove_time for s in samples])
    assert np.allclose(np.diff(glove_t), 1 / RATE, atol=1.5e-3)


@pytest.mark.parametrize("mode", [1, 3, 5, 0])
def test_each_streaming_mode(emulator, mode):
    with GloveReader(emulator.port, ReaderSettings(mode=mode)) as reader:
        sample = reader.read(timeout=1.0)
    assert sample.frame.mode == mode
    assert (sample.fingers is None) == (mode in (0, 2, 4))
    if mode == 1:
        assert sum(q * q for q in sample.frame.quaternion) == pytest.approx(1.0, abs=1e-3)
    if mode == 3:
        assert sample.frame.accelerometer is not None


@pytest.mark.parametrize("emulator", [{"channels": (4, 2, 0, 1, 3)}], indirect=True)
def test_channel_map_undoes_the_gloves_wiring(emulator):
    plain = GloveReader(emulator.port).open()
    wired = plain.read(timeout=1.0).fingers
    plain.close()
    mapped = ChannelMap(channels=(4, 2, 0, 1, 3), handedness="left")
    with GloveReader(emulator.port, ReaderSettings(channel_map=mapped)) as reader:
        fingers = reader.read(timeout=1.0).fingers
    assert np.all(np.diff(fingers) > 50)  # thumb..little back in order
    assert not np.all(np.diff(wired) > 50)


def test_channel_map_parsing():
    assert ChannelMap.parse("4,3,2,1,0").channels == (4, 3, 2, 1, 0)
    named = ChannelMap.parse("thumb=1,index=0,middle=2,ring=3,little=4", "left")
    assert named.channels == (1, 0, 2, 3, 4) and named.handedness == "left"
    assert ChannelMap.parse(None).channels == (0, 1, 2, 3, 4)
    assert list(ChannelMap.parse("4,3,2,1,0").apply([10, 11, 12, 13, 14])) == [14, 13, 12, 11, 10]
    for bad in ("0,1,2,3", "0,0,1,2,3", "a,b,c,d,e", "thumb=0,index=1"):
        with pytest.raises(GloveError):
            ChannelMap.parse(bad)


def test_id_request_while_streaming(emulator):
    with GloveReader(emulator.port) as reader:
        reader.read(timeout=1.0)
        reply = reader.request_id()
        assert reply.device_id == 1 and reply.device_type == 1
        assert reader.read(timeout=1.0).frame.mode == 5  # streaming goes on


def test_wrong_port_is_a_clear_error(tmp_path):
    with pytest.raises(GlovePortError, match="no serial port '/dev/does-not-exist'"):
        GloveReader("/dev/does-not-exist").open()
    regular = tmp_path / "not-a-port"
    regular.write_text("hello")
    with pytest.raises(GlovePortError, match="not a serial port"):
        GloveReader(str(regular)).open()


def test_busy_port_is_a_clear_error(emulator):
    with GloveReader(emulator.port), pytest.raises(GlovePortError, match="busy"):
        GloveReader(emulator.port).open()


def test_vanished_port_without_reconnect(emulator):
    reader = GloveReader(emulator.port, ReaderSettings(reconnect=False)).open()
    reader.read(timeout=1.0)
    emulator.close()
    with pytest.raises(GlovePortError, match="vanished"):
        for _ in range(100):
            reader.poll(0.02)
    reader.close()


def test_quiet_glove_times_out(emulator):
    with GloveReader(emulator.port, ReaderSettings(restart_after_s=10.0)) as reader:
        reader.read(timeout=1.0)
        emulator.mode = None  # the glove stops streaming on its own
        time.sleep(0.05)
        collect(reader, 0.05)
        started = time.monotonic()
        with pytest.raises(GloveTimeoutError, match="sent nothing for 0.3 s"):
            reader.read(timeout=0.3)
        assert time.monotonic() - started == pytest.approx(0.3, abs=0.15)


def test_quiet_glove_gets_the_start_command_again(emulator):
    with GloveReader(emulator.port, ReaderSettings(restart_after_s=0.1)) as reader:
        reader.read(timeout=1.0)
        emulator.mode = None
        time.sleep(0.05)
        collect(reader, 0.05)
        sample = reader.read(timeout=1.0)
        assert sample.frame.mode == 5
        assert reader.stats.restarts >= 1


def test_keepalive_while_idle(emulator):
    settings = ReaderSettings(keepalive_s=0.05)
    with GloveReader(emulator.port, settings) as reader:
        reader.read(timeout=1.0)
        reader.stop()
        before = emulator.stats.commands
        collect(reader, 0.3)
        assert emulator.stats.commands - before >= 3
        assert reader.last_id is not None


def test_dropped_frames_counted_from_clock_gaps():
    emu = Emulator(ramp(), rate_hz=RATE, log_frames=True, faults=FaultSpec(drop=0.05, seed=3))
    with emu.start(), GloveReader(emu.port) as reader:
        samples = collect(reader, 1.0)
    clocks = [s.frame.clock_ms for s in samples]
    kinds = {f.clock_ms: f.kind for f in emu.log}
    window = [k for c, k in kinds.items() if clocks[0] <= c <= clocks[-1]]
    assert window.count("drop") > 0
    assert reader.stats.dropped == window.count("drop")
    assert len(samples) == window.count("ok")


def test_late_frames_are_counted(emulator):
    with GloveReader(emulator.port) as reader:
        collect(reader, 0.3)
        # How many frames a busy test machine delays on its own is the scheduler's business;
        # the stall below must add late frames on top of them.
        before = reader.stats.late
        time.sleep(0.1)  # the host stalls: queued frames arrive late
        collect(reader, 0.1)
        assert reader.stats.late - before >= 0.05 * RATE


def test_find_glove_among_candidates(emulator, tmp_path):
    assert find_glove(["/dev/does-not-exist", emulator.port]) == emulator.port
    with pytest.raises(GlovePortError, match="no DG5 glove found"):
        find_glove(["/dev/does-not-exist"])


def test_reader_never_sends_a_wrong_checksum(emulator):
    with GloveReader(emulator.port) as reader:
        reader.read(timeout=1.0)
        reader.request_id()
        reader.stop()
        reader.start(3)
        reader.read(timeout=1.0)
    assert emulator.stats.commands >= 4
    assert emulator.stats.bad_crc_commands == 0


def test_emulator_obeys_a_wrong_checksum(emulator):
    import serial

    bad = bytearray(dg5.encode_start(5))
    bad[-2] ^= 0x0F
    link = serial.Serial(emulator.port, timeout=1.0)
    link.write(bytes(bad))
    data = link.read(48)
    link.close()
    assert dg5.StreamParser().feed(data)
    assert emulator.stats.bad_crc_commands == 1
    assert os.path.exists(emulator.port)


def test_frames_of_another_mode_are_dropped_and_counted():
    """A glove switched to mode 1 behind the reader's back (another program, an earlier
    session): its frames would not fit the caller's columns, so they are dropped and counted."""
    emu = Emulator(ramp(), rate_hz=RATE)
    with emu.start(), GloveReader(emu.port, ReaderSettings(mode=5, timeout_s=0.3)) as reader:
        assert collect(reader, 0.2)
        reader._write(dg5.encode_start(1))  # the glove now streams mode 1
        # Until the reader's restart (after 0.5 s without a frame) puts the glove back into
        # mode 5, every frame is of mode 1: none is delivered, all are counted.
        delivered = collect(reader, 1.0)
        assert {s.frame.mode for s in delivered} == {5}
        assert reader.stats.wrong_mode > 0.3 * RATE
    assert reader.stats.as_dict()["wrong_mode"] == reader.stats.wrong_mode
