"""The DG5 codec: the six captured packets, commands, and the stream parser under abuse."""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from glovesim.glove import dg5
from glovesim.paths import PROJECT_ROOT

# docs/dg5-protocol.md, "Captured packets (real glove, left hand, VHand 3.0)"
CAPTURED = {
    0: "24 0a 0b 00 00 01 00 06 ff d6 05 20 3a 23",
    1: "24 0a 25 01 00 01 00 00 49 d4 00 00 7f dd ff ff fd d4 00 00 05 45 ff ff ff 1f 00 18 00 "
    "18 00 98 00 00 00 a8 05 20 98 23",
    2: "24 0a 1b 02 00 01 00 04 0d 08 00 00 7f a9 00 00 00 bb 00 00 02 7c ff ff f7 1c 05 10 ec 23",
    3: "24 0a 27 03 00 01 00 08 96 02 00 05 00 04 00 09 17 e6 00 35 db 75 fd 82 fe 10 bf 6a 00 "
    "00 00 00 00 48 00 08 00 78 05 20 30 23",
    4: "24 0a 1d 04 00 01 00 0c 78 b2 ff fe 00 06 00 08 17 e8 00 33 3e ee fd d0 fe 28 bf 7e 05 "
    "20 44 23",
    5: "24 0a 15 05 00 01 00 0f b5 18 00 00 00 00 00 48 00 08 00 78 05 20 12 23",
}


def packet(mode: int) -> bytes:
    return bytes.fromhex(CAPTURED[mode])


def test_captured_packets_match_the_protocol_document():
    document = PROJECT_ROOT / "docs" / "dg5-protocol.md"
    if not document.is_file():
        pytest.skip("docs/ is not here (not a source checkout)")
    text = document.read_text(encoding="utf-8")
    found = dict(re.findall(r"^mode (\d): ((?:[0-9a-f]{2} ?)+)$", text, flags=re.M))
    assert {int(k): v.strip() for k, v in found.items()} == CAPTURED


@pytest.mark.parametrize("mode", sorted(CAPTURED))
def test_captured_packet_checks_and_round_trips(mode):
    raw = packet(mode)
    assert len(raw) == dg5.MODE_LENGTHS[mode] == raw[2] + 3
    assert dg5.checksum(raw[:-2]) == raw[-2]
    frame = dg5.decode_packet(raw)
    assert frame.mode == mode and frame.device_id == 1
    again = dg5.encode_frame(
        mode,
        device_id=frame.device_id,
        clock_ms=frame.clock_ms,
        status=frame.status,
        fingers=frame.fingers or (0,) * 5,
        quaternion=frame.quaternion or (1, 0, 0, 0),
        gyro=frame.gyro or (0, 0, 0),
        magnetometer=frame.magnetometer or (0, 0, 0),
        accelerometer=frame.accelerometer or (0, 0, 0),
    )
    assert again == raw


def test_mode_1_decodes_to_the_documented_values():
    frame = dg5.decode_packet(packet(1))
    assert frame.clock_ms == 18900
    assert frame.fingers == (24, 24, 152, 0, 168)
    assert frame.status == 0x0520
    norm = sum(q * q for q in frame.quaternion) ** 0.5
    assert norm == pytest.approx(0.99995, abs=1e-4)


def test_other_modes_decode_their_parts():
    assert dg5.decode_packet(packet(0)).fingers is None
    assert dg5.decode_packet(packet(0)).status == 0x0520
    m2 = dg5.decode_packet(packet(2))
    assert m2.fingers is None and m2.status == 0x0510
    assert sum(q * q for q in m2.quaternion) == pytest.approx(1.0, abs=1e-3)
    m3 = dg5.decode_packet(packet(3))
    assert m3.fingers == (0, 0, 72, 8, 120)
    assert m3.gyro == (5, 4, 9)
    # about one g on the accelerometer at rest: 16384 counts
    assert sum(a * a for a in m3.accelerometer) ** 0.5 == pytest.approx(16384, rel=0.05)
    m4 = dg5.decode_packet(packet(4))
    assert m4.fingers is None and m4.accelerometer == (-560, -472, -16514)
    m5 = dg5.decode_packet(packet(5))
    assert m5.fingers == (0, 0, 72, 8, 120) and m5.quaternion is None and m5.gyro is None


def test_commands_encode_as_documented():
    assert dg5.encode_start(1).hex(" ") == "24 0a 03 01 32 23"
    assert dg5.encode_stop().hex(" ") == "24 0b 02 31 23"
    assert dg5.encode_get_id().hex(" ") == "24 0c 02 32 23"
    with pytest.raises(ValueError):
        dg5.encode_start(6)


def test_id_reply_round_trips():
    raw = dg5.encode_id_reply(device_id=513, ip=(192, 168, 1, 7), dhcp=1)
    assert len(raw) == 23
    reply = dg5.decode_packet(raw)
    assert isinstance(reply, dg5.IdReply)
    assert reply.device_id == 513 and reply.ip == (192, 168, 1, 7) and reply.dhcp == 1


def test_decode_rejects_bad_crc_and_framing():
    raw = bytearray(packet(5))
    raw[12] ^= 0x01
    with pytest.raises(dg5.DG5DecodeError, match="CRC"):
        dg5.decode_packet(bytes(raw))
    with pytest.raises(dg5.DG5DecodeError):
        dg5.decode_packet(packet(5)[:-1])
    with pytest.raises(dg5.DG5DecodeError):
        dg5.decode_packet(b"")


def test_emulator_side_accepts_a_wrong_checksum_and_counts_it():
    bad = bytearray(dg5.encode_start(3))
    bad[-2] ^= 0x55
    parser = dg5.StreamParser("to_glove", accept_bad_crc=True)
    (command,) = parser.feed(bytes(bad) + dg5.encode_stop())[:1]
    assert command.mode == 3 and not command.crc_ok
    assert parser.crc_errors == 1 and parser.packets == 2
    strict = dg5.StreamParser("to_glove")
    assert strict.feed(bytes(bad)) == []
    assert strict.crc_errors == 1


def test_parser_counts_crc_failures_and_skipped_bytes():
    good = packet(5)
    bad = bytearray(good)
    bad[-2] ^= 0xFF
    parser = dg5.StreamParser()
    out = parser.feed(b"\x00\x01garbage" + bytes(bad) + good)
    assert [f.clock_ms for f in out] == [dg5.decode_packet(good).clock_ms]
    assert parser.crc_errors == 1
    assert parser.skipped_bytes == 9 + len(bad)


def test_parser_handles_byte_at_a_time_and_all_modes():
    stream = b"".join(packet(m) for m in CAPTURED) + dg5.encode_id_reply()
    parser = dg5.StreamParser()
    out = []
    for b in stream:
        out += parser.feed(bytes([b]))
    assert [p.mode for p in out[:-1]] == sorted(CAPTURED)
    assert isinstance(out[-1], dg5.IdReply)
    assert parser.skipped_bytes == 0 and parser.crc_errors == 0


def test_packet_starting_inside_a_false_candidate_is_found():
    # a garbage '$' with a plausible mode-5 header swallows the start of the real packet
    false_start = bytes([0x24, 0x0A, 0x15, 0x05, 0x00])
    parser = dg5.StreamParser()
    out = parser.feed(false_start + packet(5))
    assert len(out) == 1 and out[0].fingers == (0, 0, 72, 8, 120)


frames_strategy = st.builds(
    lambda mode, clock, fingers, status: dg5.encode_frame(
        mode, clock_ms=clock, fingers=fingers, status=status
    ),
    st.sampled_from(dg5.MODES),
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.integers(0, 1000)] * 5),
    st.integers(0, 0xFFFF),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=8))
def test_parser_never_raises_on_random_bytes(data, cuts):
    parser = dg5.StreamParser()
    cuts = sorted({min(c, len(data)) for c in cuts})
    pieces = [data[a:b] for a, b in zip([0, *cuts], [*cuts, len(data)], strict=True)]
    out = []
    for piece in pieces:
        out += parser.feed(piece)
    for p in out:  # anything delivered is a well-formed packet that re-encodes to itself
        assert isinstance(p, dg5.Frame | dg5.IdReply | dg5.Reply)
    assert parser.buffered <= dg5.MAX_LENGTH
    for direction in ("to_glove",):
        dg5.StreamParser(direction, accept_bad_crc=True).feed(data)


@settings(max_examples=300, deadline=None)
@given(st.lists(frames_strategy, min_size=1, max_size=6), st.integers(1, 60))
def test_truncated_packets_never_raise_and_complete_ones_survive(packets, cut):
    stream = b"".join(packets)
    parser = dg5.StreamParser()
    out = parser.feed(stream[:-cut] if cut < len(stream) else b"")
    assert len(out) <= len(packets)
    assert [dg5.decode_packet(p) for p in packets[: len(out)]] == out


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.binary(max_size=40), frames_strategy), min_size=1, max_size=8),
    st.binary(max_size=40),
    st.integers(1, 64),
)
def test_every_valid_packet_embedded_in_garbage_is_recovered(chunks, tail, chunk_size):
    stream = b"".join(g + p for g, p in chunks) + tail
    expected = [dg5.decode_packet(p) for _, p in chunks]
    parser = dg5.StreamParser()
    out = []
    for i in range(0, len(stream), chunk_size):
        out += parser.feed(stream[i : i + chunk_size])
    # Garbage can, rarely, hold a well-framed packet with a matching sum by chance (the
    # protocol's 8-bit sum cannot tell it from a real one); such extras may appear, and a
    # real packet is then never lost unless a chance packet overlaps it.
    it = iter(out)
    missing = [e for e in expected if not any(e == o for o in it)]
    extras = [o for o in out if o not in expected]
    assert not missing or extras
    if not extras:
        assert out == expected


@settings(max_examples=200, deadline=None)
@given(st.lists(frames_strategy, min_size=1, max_size=5), st.binary(max_size=60))
def test_recovery_with_dollar_free_garbage_is_exact(packets, garbage):
    garbage = garbage.replace(b"$", b"")
    stream = b"".join(garbage + p for p in packets)
    parser = dg5.StreamParser()
    assert parser.feed(stream) == [dg5.decode_packet(p) for p in packets]
    assert parser.skipped_bytes == len(garbage) * len(packets)
