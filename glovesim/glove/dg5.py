"""The DG5 VHand 3.0 wire protocol (docs/dg5-protocol.md): a pure codec, no I/O.

Every packet, in both directions, is `'$'` type LEN payload CRC `'#'`, with LEN = payload
length + 2 and CRC = the sum of every byte from `'$'` through the payload, modulo 256.

`StreamParser` turns a byte stream into packets. It never raises: it resynchronises after
garbage (a failed candidate costs only its `'$'` byte, so a real packet that starts inside a
false candidate is still found), counts CRC failures and skipped bytes, and only waits for
more bytes when a candidate's header is plausible for its direction.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "CMD_FIRMWARE",
    "CMD_GET_ID",
    "CMD_GET_LABEL",
    "CMD_IMU_CALIBRATION",
    "CMD_SET_ID",
    "CMD_SET_LABEL",
    "CMD_START",
    "CMD_STOP",
    "END",
    "FINGER_MAX",
    "MODES",
    "MODE_LENGTHS",
    "START",
    "Command",
    "DG5DecodeError",
    "Frame",
    "IdReply",
    "Packet",
    "Reply",
    "StreamParser",
    "checksum",
    "decode_command",
    "decode_packet",
    "encode_firmware_request",
    "encode_frame",
    "encode_get_id",
    "encode_id_reply",
    "encode_packet",
    "encode_start",
    "encode_stop",
]

START = 0x24  # '$'
END = 0x23  # '#'

CMD_START = 0x0A
CMD_STOP = 0x0B
CMD_GET_ID = 0x0C
CMD_SET_ID = 0x0D
CMD_SET_LABEL = 0x10
CMD_GET_LABEL = 0x11
CMD_FIRMWARE = 0x13
CMD_IMU_CALIBRATION = 0x31

DATA = 0x0A  # data packets from the glove reuse the start command's type byte

MODES: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
# Whole-packet length of each streaming mode ('$' through '#').
MODE_LENGTHS: dict[int, int] = {0: 14, 1: 40, 2: 30, 3: 42, 4: 32, 5: 24}
MODE_HAS_FINGERS: dict[int, bool] = {0: False, 1: True, 2: False, 3: True, 4: False, 5: True}
FINGER_MAX = 1000
QUATERNION_SCALE = 32768.0

ID_REPLY_PAYLOAD = 18
FIRMWARE_REPLY_PAYLOAD = 3

# Whole-packet lengths the glove sends for each reply type; None = not fixed by the protocol.
_GLOVE_LENGTHS: dict[int, tuple[int, ...] | None] = {
    CMD_GET_ID: (ID_REPLY_PAYLOAD + 5,),
    CMD_FIRMWARE: (FIRMWARE_REPLY_PAYLOAD + 5,),
    CMD_IMU_CALIBRATION: (6,),
    CMD_GET_LABEL: None,
    CMD_SET_LABEL: None,
    CMD_SET_ID: None,
    CMD_STOP: None,
}
# Whole-packet lengths of each command the host sends.
_HOST_LENGTHS: dict[int, tuple[int, ...] | None] = {
    CMD_START: (6,),
    CMD_STOP: (5,),
    CMD_GET_ID: (5,),
    CMD_SET_ID: None,
    CMD_SET_LABEL: None,
    CMD_GET_LABEL: (5,),
    CMD_FIRMWARE: (5,),
    CMD_IMU_CALIBRATION: (5,),
}
# Variable-length packets (labels) are bounded so a garbage '$' cannot hold the parser long.
MAX_VARIABLE_LENGTH = 40
MAX_LENGTH = max(max(MODE_LENGTHS.values()), MAX_VARIABLE_LENGTH)


class DG5DecodeError(ValueError):
    """A byte string is not a well-formed DG5 packet of the expected kind."""


@dataclass(frozen=True, slots=True)
class Frame:
    """One streaming packet. Absent parts (by mode) are None; values are as the glove sent them.

    fingers: channel order as on the wire, 0 (straight) .. 1000 (bent); the channel-to-finger
    map is a per-glove setting applied by the reader. quaternion: int32 / 32768, wire order."""

    mode: int
    device_id: int
    clock_ms: int
    status: int
    fingers: tuple[int, int, int, int, int] | None = None
    quaternion: tuple[float, float, float, float] | None = None
    gyro: tuple[int, int, int] | None = None
    magnetometer: tuple[int, int, int] | None = None
    accelerometer: tuple[int, int, int] | None = None


@dataclass(frozen=True, slots=True)
class IdReply:
    """The glove's answer to get id (18 payload bytes)."""

    device_type: int  # 1 = USB, 2 = WiFi
    micro_type: int
    device_id: int
    ip: tuple[int, int, int, int]
    netmask: tuple[int, int, int, int]
    gateway: tuple[int, int, int, int]
    dhcp: int
    extra: int


@dataclass(frozen=True, slots=True)
class Reply:
    """Any other glove-to-host packet (firmware version, label, IMU calibration progress)."""

    type: int
    payload: bytes


@dataclass(frozen=True, slots=True)
class Command:
    """A host-to-glove packet. `crc_ok` is False for a command with a wrong checksum, which the
    real glove obeys anyway (an emulator accepts it and counts it)."""

    type: int
    payload: bytes
    crc_ok: bool = True

    @property
    def mode(self) -> int | None:
        """The requested streaming mode of a start command."""
        if self.type == CMD_START and len(self.payload) == 1:
            return self.payload[0]
        return None


Packet = Frame | IdReply | Reply | Command


def checksum(data: bytes | bytearray | memoryview) -> int:
    """Sum of the bytes modulo 256 (not XOR)."""
    return sum(data) & 0xFF


def encode_packet(type_: int, payload: bytes = b"") -> bytes:
    """Frame a payload: '$' type LEN payload CRC '#'."""
    if not 0 <= type_ <= 0xFF:
        raise ValueError(f"type byte out of range: {type_}")
    if len(payload) > 0xFD:
        raise ValueError("payload longer than 253 bytes")
    body = bytes((START, type_, len(payload) + 2)) + bytes(payload)
    return body + bytes((checksum(body), END))


def encode_start(mode: int) -> bytes:
    """Start streaming in `mode` (0..5). Mode 1: `24 0A 03 01 32 23`."""
    if mode not in MODES:
        raise ValueError(f"streaming mode must be 0..5, not {mode}")
    return encode_packet(CMD_START, bytes((mode,)))


def encode_stop() -> bytes:
    """Stop streaming: `24 0B 02 31 23`."""
    return encode_packet(CMD_STOP)


def encode_get_id() -> bytes:
    """Ask for the id reply: `24 0C 02 32 23`."""
    return encode_packet(CMD_GET_ID)


def encode_firmware_request() -> bytes:
    return encode_packet(CMD_FIRMWARE)


def _clip_u16(value: int) -> int:
    return min(max(int(value), 0), 0xFFFF)


def _clip_i16(value: int) -> int:
    return min(max(int(value), -0x8000), 0x7FFF)


def encode_frame(
    mode: int,
    *,
    device_id: int = 1,
    clock_ms: int = 0,
    status: int = 0x0520,
    fingers: tuple[int, ...] | list[int] = (0, 0, 0, 0, 0),
    quaternion: tuple[float, ...] | list[float] = (1.0, 0.0, 0.0, 0.0),
    gyro: tuple[int, ...] | list[int] = (0, 0, 0),
    magnetometer: tuple[int, ...] | list[int] = (0, 0, 0),
    accelerometer: tuple[int, ...] | list[int] = (0, 0, 16384),
) -> bytes:
    """A glove-to-host streaming packet (what the emulator sends). Parts the mode lacks are
    ignored; values are clipped to their wire types."""
    if mode not in MODES:
        raise ValueError(f"streaming mode must be 0..5, not {mode}")
    head = struct.pack(">BHI", mode, _clip_u16(device_id), int(clock_ms) & 0xFFFFFFFF)
    if mode in (1, 2):
        quat = struct.pack(
            ">4i",
            *(min(max(round(q * QUATERNION_SCALE), -(2**31)), 2**31 - 1) for q in quaternion),
        )
    else:
        quat = b""
    imu = b""
    if mode in (3, 4):
        imu = struct.pack(">9h", *(_clip_i16(v) for v in (*gyro, *magnetometer, *accelerometer)))
    finger_bytes = b""
    if MODE_HAS_FINGERS[mode]:
        if len(fingers) != 5:
            raise ValueError("a DG5 frame carries five finger values")
        finger_bytes = struct.pack(">5H", *(_clip_u16(round(f)) for f in fingers))
    payload = head + quat + imu + finger_bytes + struct.pack(">H", _clip_u16(status))
    return encode_packet(DATA, payload)


def encode_id_reply(
    *,
    device_type: int = 1,
    micro_type: int = 0,
    device_id: int = 1,
    ip: tuple[int, int, int, int] = (0, 0, 0, 0),
    netmask: tuple[int, int, int, int] = (0, 0, 0, 0),
    gateway: tuple[int, int, int, int] = (0, 0, 0, 0),
    dhcp: int = 0,
    extra: int = 0,
) -> bytes:
    payload = struct.pack(
        ">BBH4B4B4BBB", device_type, micro_type, device_id, *ip, *netmask, *gateway, dhcp, extra
    )
    return encode_packet(CMD_GET_ID, payload)


def _split(packet: bytes | bytearray | memoryview) -> tuple[int, bytes, bool]:
    """(type, payload, crc_ok) of a framed packet; DG5DecodeError when the framing is wrong."""
    data = bytes(packet)
    if len(data) < 5:
        raise DG5DecodeError(f"a packet has at least 5 bytes, got {len(data)}")
    if data[0] != START:
        raise DG5DecodeError(f"a packet starts with '$' (0x24), not 0x{data[0]:02x}")
    if data[2] + 3 != len(data):
        raise DG5DecodeError(f"LEN byte {data[2]} says {data[2] + 3} bytes, got {len(data)}")
    if data[-1] != END:
        raise DG5DecodeError(f"a packet ends with '#' (0x23), not 0x{data[-1]:02x}")
    return data[1], data[3:-2], checksum(data[:-2]) == data[-2]


def _decode_data(payload: bytes) -> Frame:
    mode = payload[0]
    if mode not in MODE_LENGTHS or len(payload) + 5 != MODE_LENGTHS[mode]:
        raise DG5DecodeError(f"data packet of {len(payload) + 5} bytes in mode {mode}")
    _, device_id, clock_ms = struct.unpack_from(">BHI", payload, 0)
    offset = 7  # payload offset = packet offset - 3
    quaternion = gyro = magnetometer = accelerometer = fingers = None
    if mode in (1, 2):
        raw = struct.unpack_from(">4i", payload, offset)
        quaternion = tuple(q / QUATERNION_SCALE for q in raw)
        offset += 16
    if mode in (3, 4):
        imu = struct.unpack_from(">9h", payload, offset)
        gyro, magnetometer, accelerometer = imu[0:3], imu[3:6], imu[6:9]
        offset += 18
    if MODE_HAS_FINGERS[mode]:
        fingers = struct.unpack_from(">5H", payload, offset)
        offset += 10
    (status,) = struct.unpack_from(">H", payload, offset)
    return Frame(
        mode=mode,
        device_id=device_id,
        clock_ms=clock_ms,
        status=status,
        fingers=fingers,  # type: ignore[arg-type]
        quaternion=quaternion,  # type: ignore[arg-type]
        gyro=gyro,  # type: ignore[arg-type]
        magnetometer=magnetometer,  # type: ignore[arg-type]
        accelerometer=accelerometer,  # type: ignore[arg-type]
    )


def _decode_id(payload: bytes) -> IdReply:
    if len(payload) != ID_REPLY_PAYLOAD:
        raise DG5DecodeError(f"id reply payload is 18 bytes, got {len(payload)}")
    v = struct.unpack(">BBH4B4B4BBB", payload)
    return IdReply(
        device_type=v[0],
        micro_type=v[1],
        device_id=v[2],
        ip=tuple(v[3:7]),  # type: ignore[arg-type]
        netmask=tuple(v[7:11]),  # type: ignore[arg-type]
        gateway=tuple(v[11:15]),  # type: ignore[arg-type]
        dhcp=v[15],
        extra=v[16],
    )


def decode_packet(packet: bytes | bytearray | memoryview) -> Frame | IdReply | Reply:
    """Decode one whole glove-to-host packet; DG5DecodeError on bad framing or CRC."""
    type_, payload, crc_ok = _split(packet)
    if not crc_ok:
        raise DG5DecodeError("CRC mismatch")
    return _decode_body(type_, payload)


def _decode_body(type_: int, payload: bytes) -> Frame | IdReply | Reply:
    if type_ == DATA:
        if not payload:
            raise DG5DecodeError("data packet without a mode byte")
        return _decode_data(payload)
    if type_ == CMD_GET_ID:
        return _decode_id(payload)
    return Reply(type=type_, payload=payload)


def decode_command(packet: bytes | bytearray | memoryview) -> Command:
    """Decode one host-to-glove packet. A wrong CRC is reported in `crc_ok`, not raised."""
    type_, payload, crc_ok = _split(packet)
    return Command(type=type_, payload=payload, crc_ok=crc_ok)


Direction = Literal["from_glove", "to_glove"]


class StreamParser:
    """Incremental parser: `feed(bytes)` returns the packets completed by those bytes.

    direction "from_glove" (a reader): decodes Frame / IdReply / Reply, drops packets whose
    CRC fails. direction "to_glove" (an emulator): decodes Command; a command with a wrong CRC
    is delivered with crc_ok=False when `accept_bad_crc` (the real glove obeys it).

    Counters: packets, crc_errors (well-framed candidates with a wrong CRC), skipped_bytes
    (bytes that belonged to no delivered packet)."""

    def __init__(self, direction: Direction = "from_glove", *, accept_bad_crc: bool = False):
        if direction not in ("from_glove", "to_glove"):
            raise ValueError(f"direction must be from_glove or to_glove, not {direction!r}")
        self.direction = direction
        self.accept_bad_crc = accept_bad_crc
        self._buffer = bytearray()
        self.packets = 0
        self.crc_errors = 0
        self.skipped_bytes = 0

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect); counters are kept."""
        self.skipped_bytes += len(self._buffer)
        self._buffer.clear()

    @property
    def buffered(self) -> int:
        return len(self._buffer)

    def _expected_length(self, buf: bytearray, at: int) -> int | None:
        """Whole length of the candidate at `at`, 0 when it is impossible, None when more bytes
        are needed to tell."""
        available = len(buf) - at
        if available < 2:
            return None
        type_ = buf[at + 1]
        if self.direction == "from_glove" and type_ == DATA:
            if available < 4:
                return None
            mode = buf[at + 3]
            length = MODE_LENGTHS.get(mode)
            if length is None or buf[at + 2] + 3 != length:
                return 0
            return length
        table = _GLOVE_LENGTHS if self.direction == "from_glove" else _HOST_LENGTHS
        if type_ not in table:
            return 0
        if available < 3:
            return None
        length = buf[at + 2] + 3
        allowed = table[type_]
        if length < 5:
            return 0
        if allowed is None:
            return length if length <= MAX_VARIABLE_LENGTH else 0
        return length if length in allowed else 0

    def feed(self, data: bytes | bytearray | memoryview) -> list[Packet]:
        buf = self._buffer
        buf += data
        out: list[Packet] = []
        pos = 0
        n = len(buf)
        while pos < n:
            if buf[pos] != START:
                nxt = buf.find(START, pos)
                if nxt < 0:
                    self.skipped_bytes += n - pos
                    pos = n
                    break
                self.skipped_bytes += nxt - pos
                pos = nxt
            length = self._expected_length(buf, pos)
            if length is None or (length and pos + length > n):
                break  # wait for more bytes
            if length == 0 or buf[pos + length - 1] != END:
                self.skipped_bytes += 1
                pos += 1
                continue
            end = pos + length
            crc_ok = (sum(buf[pos : end - 2]) & 0xFF) == buf[end - 2]
            packet: Packet | None = None
            if crc_ok or (self.accept_bad_crc and self.direction == "to_glove"):
                payload = bytes(buf[pos + 3 : end - 2])
                if self.direction == "from_glove":
                    try:  # framing and CRC are checked: decode the body only
                        packet = _decode_body(buf[pos + 1], payload)
                    except (DG5DecodeError, struct.error):
                        packet = None
                else:
                    packet = Command(type=buf[pos + 1], payload=payload, crc_ok=crc_ok)
            if not crc_ok:
                self.crc_errors += 1
            if packet is None:
                # A failed candidate costs only its '$': a real packet may start inside it.
                self.skipped_bytes += 1
                pos += 1
                continue
            out.append(packet)
            self.packets += 1
            pos = end
        del buf[:pos]
        if len(buf) > 4 * MAX_LENGTH:  # unreachable by construction; a guard all the same
            self.skipped_bytes += len(buf)
            buf.clear()
        return out
