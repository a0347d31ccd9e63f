"""A DG5 glove over a serial port (pyserial): open, stream, survive.

The reader opens a port by name (or finds the glove among `serial.tools.list_ports`), starts
streaming in a chosen mode and hands out `GloveSample`s. It resynchronises after garbage, counts
CRC failures, frames dropped (gaps in the glove's millisecond clock against the measured period)
and frames that arrive late, measures the real sample rate from the glove clock, re-sends the
start command when a connected glove goes quiet, and reopens the port when it vanishes and comes
back (a USB replug, a Bluetooth drop, the emulator's pty link reappearing).

`poll(timeout)` never blocks longer than `timeout` and returns None while the glove is quiet or
away (a live loop holds its pose); `read()` raises GloveTimeoutError after `settings.timeout_s`
of silence. Timestamps are `time.monotonic()` (CLOCK_MONOTONIC: comparable across processes).
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import serial
import serial.tools.list_ports

from glovesim.errors import GloveError, GlovePortError, GloveTimeoutError
from glovesim.glove import dg5
from glovesim.joints import FINGERS
from glovesim.limits import MAX_TIMEOUT_S, check_count, check_number

__all__ = [
    "ChannelMap",
    "GloveReader",
    "GloveSample",
    "ReaderSettings",
    "ReaderStats",
    "candidate_ports",
    "find_glove",
    "open_glove",
]

HANDS = ("right", "left")
# Serial line rates a USB or Bluetooth serial adapter accepts (the DG5 uses 115200).
MIN_BAUD = 50
MAX_BAUD = 4_000_000


@dataclass(frozen=True)
class ChannelMap:
    """Which wire channel feeds which finger, and which hand the glove is for.

    `channels[i]` is the wire channel (0..4) of FINGERS[i] (thumb, index, middle, ring, little).
    The protocol does not document the order, so it is a per-glove setting; the default is the
    identity. Handedness is carried through to recordings and status lines; it does not reorder
    channels by itself (a left glove may or may not be wired mirrored: measure, then map)."""

    channels: tuple[int, ...] = (0, 1, 2, 3, 4)
    handedness: str = "right"

    def __post_init__(self) -> None:
        if sorted(self.channels) != list(range(len(FINGERS))):
            raise GloveError(
                f"channel map must be a permutation of 0..4, got {list(self.channels)}"
            )
        if self.handedness not in HANDS:
            raise GloveError(f"handedness must be right or left, not {self.handedness!r}")
        object.__setattr__(self, "_index", np.asarray(self.channels, dtype=np.intp))

    @classmethod
    def parse(cls, text: str | None, handedness: str = "right") -> ChannelMap:
        """'0,1,2,3,4' (channels in finger order) or 'thumb=4,index=3,middle=2,ring=1,little=0'."""
        if not text:
            return cls(handedness=handedness)
        parts = [p.strip() for p in text.split(",") if p.strip()]
        try:
            if all("=" in p for p in parts):
                named = {k.strip(): int(v) for k, v in (p.split("=", 1) for p in parts)}
                unknown = sorted(set(named) - set(FINGERS))
                if unknown or len(named) != len(FINGERS):
                    raise GloveError(
                        f"channel map {text!r}: name each of {', '.join(FINGERS)} once"
                    )
                channels = tuple(named[f] for f in FINGERS)
            else:
                channels = tuple(int(p) for p in parts)
        except ValueError:
            raise GloveError(f"channel map {text!r}: channels are integers 0..4") from None
        return cls(channels=channels, handedness=handedness)

    def apply(self, wire: Sequence[int]) -> np.ndarray:
        """Wire-order finger values -> (5,) floats in FINGERS order."""
        return np.asarray(wire, dtype=float)[self._index]  # type: ignore[attr-defined]

    def to_dict(self) -> dict[str, Any]:
        return {"channels": list(self.channels), "handedness": self.handedness}


@dataclass(frozen=True)
class ReaderSettings:
    """How to talk to one glove.

    timeout_s: `read()` gives up after this much silence (GloveTimeoutError).
    restart_after_s: a connected glove quiet this long gets the start command again.
    reconnect: reopen a vanished port when it returns (else GlovePortError at once).
    reconnect_interval_s: how often to look for the port while it is away.
    late_after_s: a frame arriving this much later than its clock says is late (None: one
    measured period). keepalive_s: while not streaming, ask for the id this often so the glove
    does not power off (None: never). exclusive: lock the port against other programs."""

    baudrate: int = 115200
    mode: int = 5
    timeout_s: float = 2.0
    restart_after_s: float = 0.5
    reconnect: bool = True
    reconnect_interval_s: float = 0.02
    late_after_s: float | None = None
    keepalive_s: float | None = 5.0
    exclusive: bool = True
    channel_map: ChannelMap = field(default_factory=ChannelMap)

    def __post_init__(self) -> None:
        if self.mode not in dg5.MODES:
            raise GloveError(f"streaming mode must be 0..5, not {self.mode}")
        if not self.timeout_s > 0:
            raise GloveError(f"timeout must be positive, got {self.timeout_s}")
        check_number(self.timeout_s, "--timeout", low=0.0, low_open=True, high=MAX_TIMEOUT_S)
        check_count(self.baudrate, "--baud", low=MIN_BAUD, high=MAX_BAUD)


@dataclass(frozen=True, slots=True)
class GloveSample:
    """One frame as delivered: the decoded packet, its fingers in FINGERS order (channel map
    applied; None in modes without fingers), the glove time in seconds (monotonic across clock
    wraps and resets) and the host time it was read (time.monotonic())."""

    frame: dg5.Frame
    fingers: np.ndarray | None
    glove_time: float
    host_time: float


@dataclass
class ReaderStats:
    frames: int = 0
    crc_errors: int = 0
    skipped_bytes: int = 0
    dropped: int = 0  # gaps in the glove clock while connected
    wrong_mode: int = 0  # frames of a streaming mode other than the one asked for, dropped
    missed_while_away: int = 0  # clock gaps across a reconnect
    late: int = 0
    reconnects: int = 0
    restarts: int = 0
    period_s: float | None = None

    @property
    def rate_hz(self) -> float | None:
        """The glove's real sample rate, from its clock."""
        return None if not self.period_s else 1.0 / self.period_s

    def as_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "crc_errors": self.crc_errors,
            "skipped_bytes": self.skipped_bytes,
            "dropped": self.dropped,
            "wrong_mode": self.wrong_mode,
            "missed_while_away": self.missed_while_away,
            "late": self.late,
            "reconnects": self.reconnects,
            "restarts": self.restarts,
            "rate_hz": None if self.rate_hz is None else round(self.rate_hz, 3),
        }


def _port_error(port: str, error: BaseException) -> GlovePortError:
    code = getattr(error, "errno", None)
    text = str(error)
    if code == errno.ENOENT or "No such file" in text:
        available = ", ".join(p.device for p in serial.tools.list_ports.comports()) or "none found"
        return GlovePortError(f"no serial port '{port}' (available: {available})")
    if code == errno.EACCES or "Permission denied" in text:
        return GlovePortError(
            f"permission denied on '{port}' (on Linux, add yourself to the 'dialout' group)"
        )
    if code == errno.EBUSY or "exclusively lock" in text or "Resource busy" in text:
        return GlovePortError(f"port '{port}' is busy: another program has it open")
    if "Could not configure port" in text or code == errno.ENOTTY:
        return GlovePortError(f"'{port}' is not a serial port")
    return GlovePortError(f"cannot open '{port}': {text}")


def candidate_ports() -> list[str]:
    """Serial ports that could be a DG5 (USB serial and Bluetooth ports first)."""
    ports = serial.tools.list_ports.comports()
    real = [p for p in ports if p.hwid and p.hwid != "n/a"]
    other = [p for p in ports if p not in real]
    return [p.device for p in real] + [p.device for p in other if "rfcomm" in p.device]


def find_glove(
    candidates: Sequence[str] | None = None,
    *,
    baudrate: int = 115200,
    probe_s: float = 0.4,
) -> str:
    """The first port that answers a DG5 get-id (or streams DG5 packets). GlovePortError when
    none does. `candidates` defaults to `candidate_ports()`."""
    ports = list(candidate_ports() if candidates is None else candidates)
    tried: list[str] = []
    for port in ports:
        try:
            link = serial.Serial(port, baudrate=baudrate, timeout=0, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as error:
            tried.append(f"{port} ({_port_error(port, error)})")
            continue
        try:
            link.write(dg5.encode_get_id())
            parser = dg5.StreamParser("from_glove")
            deadline = time.monotonic() + probe_s
            while time.monotonic() < deadline:
                ready, _, _ = select.select([link.fileno()], [], [], 0.02)
                if ready and parser.feed(link.read(4096)):
                    return port
            tried.append(f"{port} (no DG5 answer)")
        except (serial.SerialException, OSError) as error:
            tried.append(f"{port} ({error})")
        finally:
            link.close()
    if not ports:
        raise GlovePortError("no serial ports found: is the glove plugged in or paired?")
    raise GlovePortError("no DG5 glove found; tried " + "; ".join(tried))


class GloveReader:
    """One glove on one serial port. Use as a context manager, or open() / close()."""

    def __init__(self, port: str | None = None, settings: ReaderSettings | None = None) -> None:
        self.settings = settings or ReaderSettings()
        self.requested_port = port
        self.port: str | None = port if port not in (None, "", "auto") else None
        self.stats = ReaderStats()
        self.last_id: dg5.IdReply | None = None
        self.replies: deque[dg5.Reply] = deque(maxlen=16)
        self._serial: serial.Serial | None = None
        self._parser = dg5.StreamParser("from_glove")
        self._pending: deque[GloveSample] = deque()
        self._streaming = False
        self._mode = self.settings.mode
        self._connected = False
        self._away_since: float | None = None
        self._last_frame_host = 0.0
        self._last_restart = 0.0
        self._last_keepalive = 0.0
        self._next_reconnect = 0.0
        # glove clock bookkeeping
        self._last_clock: int | None = None
        self._prev_clock: int | None = None
        self._glove_ms = 0.0
        self._diffs: deque[int] = deque(maxlen=64)
        self._since_period = 0
        self._min_delay: float | None = None
        self._min_delay_at = 0.0

    # --- lifecycle ------------------------------------------------------------------------

    def open(self) -> GloveReader:
        if self.port is None:
            self.port = find_glove(baudrate=self.settings.baudrate)
        self._open_port()
        self.start(self.settings.mode)
        return self

    def close(self) -> None:
        if self._serial is not None:
            if self._connected and self._streaming:
                # no flush(): tcdrain can block forever on a port nobody drains
                with contextlib.suppress(serial.SerialException, OSError):
                    self._serial.write(dg5.encode_stop())
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()
        self._serial = None
        self._connected = False
        self._streaming = False

    def __enter__(self) -> GloveReader:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def streaming(self) -> bool:
        return self._streaming

    def _open_port(self) -> None:
        assert self.port is not None
        link = serial.Serial(
            baudrate=self.settings.baudrate,
            timeout=0,
            write_timeout=0.5,
            exclusive=self.settings.exclusive,
        )
        link.port = self.port
        try:
            link.open()
        except (serial.SerialException, OSError, ValueError) as error:
            raise _port_error(self.port, error) from None
        self._serial = link
        self._connected = True
        self._away_since = None
        self._parser.reset()
        self._last_clock = None
        self._min_delay = None
        now = time.monotonic()
        self._last_frame_host = now
        self._last_restart = now

    def _lost(self, now: float) -> None:
        """The port vanished under us."""
        if self._serial is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                self._serial.close()
        self._serial = None
        self._connected = False
        self._away_since = now
        self._next_reconnect = now
        if not self.settings.reconnect:
            raise GlovePortError(f"port '{self.port}' vanished (unplugged or out of range)")

    def _try_reconnect(self, now: float) -> bool:
        if now < self._next_reconnect:
            return False
        self._next_reconnect = now + self.settings.reconnect_interval_s
        if self.port is None or not os.path.exists(self.port):
            return False
        try:
            self._open_port()
        except GlovePortError:
            return False
        self.stats.reconnects += 1
        if self._streaming:
            self._write(dg5.encode_start(self._mode))
        return self._connected

    def _write(self, data: bytes) -> None:
        if self._serial is None:
            return
        try:
            self._serial.write(data)
        except (serial.SerialException, OSError):
            self._lost(time.monotonic())

    # --- commands -------------------------------------------------------------------------

    def start(self, mode: int | None = None) -> None:
        """Start streaming (mode 0..5; default the settings' mode)."""
        mode = self.settings.mode if mode is None else mode
        if mode not in dg5.MODES:
            raise GloveError(f"streaming mode must be 0..5, not {mode}")
        self._mode = mode
        self._streaming = True
        self._last_restart = time.monotonic()
        self._write(dg5.encode_start(mode))

    def stop(self) -> None:
        self._streaming = False
        self._write(dg5.encode_stop())
        self._pending.clear()

    def request_id(self, timeout: float = 0.5) -> dg5.IdReply:
        """Ask the glove for its id and wait for the reply (frames keep queueing meanwhile)."""
        self.last_id = None
        self._write(dg5.encode_get_id())
        deadline = time.monotonic() + timeout
        while self.last_id is None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise GloveTimeoutError(f"no id reply from '{self.port}' within {timeout:g} s")
            self._fill(min(left, 0.05))
        return self.last_id

    # --- reading --------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> GloveSample | None:
        """The next sample, waiting at most `timeout` seconds; None if none came."""
        if self._pending:
            return self._pending.popleft()
        deadline = time.monotonic() + timeout
        while True:
            self._fill(max(0.0, deadline - time.monotonic()))
            if self._pending:
                return self._pending.popleft()
            if time.monotonic() >= deadline:
                return None

    def read(self, timeout: float | None = None) -> GloveSample:
        """The next sample; GloveTimeoutError after `timeout` (default settings.timeout_s) of
        silence, while reconnect attempts go on."""
        limit = self.settings.timeout_s if timeout is None else timeout
        start = time.monotonic()
        while True:
            sample = self.poll(min(0.05, max(0.0, start + limit - time.monotonic())))
            if sample is not None:
                return sample
            if time.monotonic() - start >= limit:
                if not self._connected:
                    raise GloveTimeoutError(
                        f"port '{self.port}' vanished and did not come back within {limit:g} s"
                    )
                raise GloveTimeoutError(
                    f"the glove on '{self.port}' sent nothing for {limit:g} s "
                    f"(is it switched on and streaming?)"
                )

    def samples(self, timeout: float | None = None) -> Iterator[GloveSample]:
        while True:
            yield self.read(timeout)

    def _fill(self, timeout: float) -> None:
        """Read what the port has (waiting up to `timeout`) and queue decoded samples."""
        now = time.monotonic()
        if not self._connected and not self._try_reconnect(now):
            time.sleep(min(timeout, self.settings.reconnect_interval_s))
            return
        assert self._serial is not None
        if self._streaming and now - self._last_frame_host > self.settings.restart_after_s:
            if now - self._last_restart > self.settings.restart_after_s:
                self._last_restart = now
                self.stats.restarts += 1
                self._write(dg5.encode_start(self._mode))
                if not self._connected:
                    return
        elif (
            not self._streaming
            and self.settings.keepalive_s is not None
            and now - self._last_keepalive > self.settings.keepalive_s
        ):
            self._last_keepalive = now
            self._write(dg5.encode_get_id())
            if not self._connected:
                return
        try:
            ready, _, _ = select.select([self._serial.fileno()], [], [], timeout)
            if not ready:
                return
            data = self._serial.read(4096)
        except (serial.SerialException, OSError, ValueError):
            self._lost(time.monotonic())
            return
        host = time.monotonic()
        if not data:
            return
        for packet in self._parser.feed(data):
            if isinstance(packet, dg5.Frame):
                if not self._streaming:
                    continue
                if packet.mode != self._mode:
                    # Another session's mode still in flight, or a glove that ignored the
                    # start command: its rows would not fit the caller's columns.
                    self.stats.wrong_mode += 1
                    continue
                self._pending.append(self._sample(packet, host))
            elif isinstance(packet, dg5.IdReply):
                self.last_id = packet
            else:
                self.replies.append(packet)  # type: ignore[arg-type]
        self.stats.crc_errors = self._parser.crc_errors
        self.stats.skipped_bytes = self._parser.skipped_bytes

    def _sample(self, frame: dg5.Frame, host: float) -> GloveSample:
        stats = self.stats
        clock = frame.clock_ms
        period_ms = stats.period_s * 1000.0 if stats.period_s else None
        if self._last_clock is None:
            # First frame after (re)opening the port: glove time goes on from where it was.
            if self._prev_clock is not None:
                d = (clock - self._prev_clock) & 0xFFFFFFFF
                if 0 < d < 600_000:  # the glove kept its clock: count what went by
                    self._glove_ms += d
                    if period_ms:
                        stats.missed_while_away += max(0, round(d / period_ms) - 1)
                else:  # the glove restarted
                    self._glove_ms += period_ms or 0.0
        else:
            d = (clock - self._last_clock) & 0xFFFFFFFF
            if d > 0x7FFFFFFF or d == 0:
                # the clock went back (the glove restarted) or repeated: a new segment
                self._glove_ms += period_ms or 0.0
                self._min_delay = None
            else:
                if period_ms:
                    missing = round(d / period_ms) - 1
                    if missing > 0:
                        stats.dropped += missing
                if len(self._diffs) < 8 or period_ms is None or d <= 1.5 * period_ms:
                    self._diffs.append(d)
                self._since_period += 1
                if (period_ms is None and len(self._diffs) >= 8) or self._since_period >= 16:
                    self._since_period = 0
                    stats.period_s = float(np.median(self._diffs)) / 1000.0
                self._glove_ms += d
        self._last_clock = clock
        self._prev_clock = clock
        glove_time = self._glove_ms / 1000.0
        # Lateness: delay against the smallest delay seen (which leaks upward slowly so the
        # two clocks' drift does not pile up).
        delay = host - glove_time
        if self._min_delay is None:
            self._min_delay = delay
        else:
            self._min_delay = min(self._min_delay + 1e-3 * (host - self._min_delay_at), delay)
            late_after = self.settings.late_after_s or stats.period_s
            if late_after and delay - self._min_delay > late_after:
                stats.late += 1
        self._min_delay_at = host
        stats.frames += 1
        self._last_frame_host = host
        fingers = None if frame.fingers is None else self.settings.channel_map.apply(frame.fingers)
        return GloveSample(frame=frame, fingers=fingers, glove_time=glove_time, host_time=host)


def open_glove(port: str | None, settings: ReaderSettings | None = None) -> GloveReader:
    """Open and start a reader (port None or 'auto': find the glove)."""
    return GloveReader(port, settings).open()
