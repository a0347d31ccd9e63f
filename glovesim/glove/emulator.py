"""An emulated DG5 on a pseudo-terminal: the whole serial path, exercised for real.

`Emulator` opens a pty (os.openpty, raw mode), answers the DG5 commands of
docs/dg5-protocol.md (start in any mode 0..5, stop, get id, set id, firmware version,
label, IMU calibration; a command with a wrong checksum is obeyed and counted, as the real glove
does) and streams a source's sensor values at a fixed rate with a millisecond clock.

Fault injection (`FaultSpec.parse`), a comma-separated list of `key=value`:

    garbage=P        before each packet, with probability P, a burst of 1..16 random bytes
    crc=P            each packet, with probability P, is sent with a wrong CRC byte
    drop=P           each packet, with probability P, is not sent (its clock tick is skipped)
    stall=T@D        T seconds after streaming starts, send nothing for D seconds
    disconnect=T@D   T seconds after streaming starts, the port vanishes for D seconds, then a
                     new pty appears behind the same --link path (the glove must be restarted)
    seed=N           seed of the fault draws (default 0)

`stall` and `disconnect` may be repeated ("stall=1@0.2,stall=3@0.2"). Probabilities are per
packet; times are seconds of streaming. A disconnect needs a link path, since a new pty gets a
new name.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import secrets
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glovesim.errors import GloveError
from glovesim.glove import dg5
from glovesim.limits import MAX_DURATION_S, check_count, check_number, check_seed
from glovesim.outputs import os_error_text

__all__ = [
    "Emulator",
    "EmulatorStats",
    "FaultSpec",
    "SentFrame",
    "file_source",
    "run_emulator",
    "synthetic_source",
]


class FaultSpecError(GloveError):
    """A --faults SPEC that does not parse."""


@dataclass(frozen=True)
class FaultSpec:
    garbage: float = 0.0
    crc: float = 0.0
    drop: float = 0.0
    stalls: tuple[tuple[float, float], ...] = ()
    disconnects: tuple[tuple[float, float], ...] = ()
    seed: int = 0
    garbage_max: int = 16

    @classmethod
    def parse(cls, text: str | None) -> FaultSpec:
        if not text or not text.strip():
            return cls()
        values: dict[str, object] = {}
        stalls: list[tuple[float, float]] = []
        disconnects: list[tuple[float, float]] = []
        for item in text.split(","):
            item = item.strip()
            if not item:
                continue
            if "=" not in item:
                raise FaultSpecError(f"fault '{item}': write key=value (see glovesim emulate -h)")
            key, value = (part.strip() for part in item.split("=", 1))
            try:
                if key in ("garbage", "crc", "drop"):
                    p = float(value)
                    if not 0.0 <= p <= 1.0:
                        raise ValueError
                    values[key] = p
                elif key in ("stall", "disconnect"):
                    at, _, length = value.partition("@")
                    pair = (float(at), float(length))
                    if pair[0] < 0 or pair[1] <= 0 or not length:
                        raise ValueError
                    (stalls if key == "stall" else disconnects).append(pair)
                elif key == "seed":
                    values["seed"] = int(value)
                else:
                    raise FaultSpecError(
                        f"unknown fault '{key}' (known: garbage, crc, drop, stall, disconnect, "
                        "seed)"
                    )
            except ValueError:
                hint = "T@D seconds" if key in ("stall", "disconnect") else "a probability 0..1"
                raise FaultSpecError(f"fault '{item}': the value must be {hint}") from None
        return cls(stalls=tuple(sorted(stalls)), disconnects=tuple(sorted(disconnects)), **values)  # type: ignore[arg-type]


@dataclass
class EmulatorStats:
    sent: int = 0  # packets written intact
    crc_corrupted: int = 0
    dropped: int = 0
    garbage_bursts: int = 0
    garbage_bytes: int = 0
    stalled: int = 0  # ticks not sent during stalls
    away: int = 0  # ticks while the port was gone
    overflowed: int = 0  # writes refused because nobody reads the port
    commands: int = 0
    bad_crc_commands: int = 0
    disconnects: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass(frozen=True, slots=True)
class SentFrame:
    """One clock tick of the emulator: what happened to it, when it left (time.monotonic())."""

    clock_ms: int
    sent_at: float
    kind: str  # ok | crc | drop | stall | away | overflow
    index: int  # source row


def synthetic_source(rate_hz: float = 100.0, seed: int = 0) -> np.ndarray:
    """(N, 5) DG5 values of an average synthetic subject closing into, and opening from, each
    pattern in turn (the loop the emulator plays)."""
    from glovesim.glove.sensor_model import DG5SensorModel
    from glovesim.subjects import ADL_GRASPS, REPRESENTATIVE_PATTERNS, average_subject

    subject = average_subject()
    rng = np.random.default_rng(seed)
    model = DG5SensorModel(seed=seed)
    chunks = []
    for pattern in (*REPRESENTATIVE_PATTERNS, *ADL_GRASPS):
        t, angles = subject.motion(pattern, rng, rate_hz)
        # close, then open along the same path: the loop has no jumps
        angles = {k: np.concatenate([v, v[::-1]]) for k, v in angles.items()}
        t = np.arange(2 * len(t)) / rate_hz
        _, sensors = model.sense(t, angles, resample=False)
        chunks.append(sensors)
    return np.clip(np.rint(np.concatenate(chunks)), 0, 0xFFFF).astype(np.int64)


def file_source(path: str | Path) -> np.ndarray:
    """(N, 5) sensor values of an interchange recording, rows in file order."""
    from glovesim.data import read_recording

    recording = read_recording(path, require_sensors=True)
    assert recording.sensors is not None
    return np.clip(np.rint(recording.sensors), 0, 0xFFFF).astype(np.int64)


# What `--link` may replace: a symlink to a terminal device, the kind emulate makes (a stale
# one from an emulator that was killed, or another emulator's).
_TERMINAL_PREFIXES = ("/dev/pts/", "/dev/tty")


def _points_to(link: Path, target: str) -> bool:
    try:
        return os.readlink(link) == target
    except OSError:
        return False


def _make_link(link: Path, target: str) -> None:
    """Make `link` a symlink to the pty `target`, atomically; refuse to replace anything but
    an emulator's link (a regular file, a folder, a link elsewhere are someone else's)."""
    if os.path.lexists(link):
        if not link.is_symlink():
            raise GloveError(
                f"--link {link}: exists and is not a symlink; emulate replaces only a link "
                "to a pseudo-terminal (remove it or choose another path)"
            )
        current = os.readlink(link)
        if not current.startswith(_TERMINAL_PREFIXES):
            raise GloveError(
                f"--link {link}: is a symlink to {current}, not to a pseudo-terminal; emulate "
                "replaces only such links (remove it or choose another path)"
            )
    try:
        for _ in range(100):
            tmp = link.with_name(f".{link.name[:40]}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
            try:
                os.symlink(target, tmp)
                break
            except FileExistsError:
                continue
        else:
            raise FileExistsError(f"no free temporary name beside {link}")
        os.replace(tmp, link)
    except OSError as error:
        raise GloveError(f"--link {link}: cannot make the link: {os_error_text(error)}") from None


def _quaternion(t: float) -> tuple[float, float, float, float]:
    # a slow wobble about a tilted axis: plausible, unit norm
    angle = 0.3 * np.sin(0.5 * t)
    axis = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    s = np.sin(angle / 2)
    return (float(np.cos(angle / 2)), *(float(a * s) for a in axis))  # type: ignore[return-value]


class Emulator:
    """A DG5 on a pty. `start()` runs it in a thread (tests); `serve()` in the caller (CLI)."""

    def __init__(
        self,
        source: np.ndarray,
        *,
        rate_hz: float = 100.0,
        faults: FaultSpec | None = None,
        link: str | Path | None = None,
        device_id: int = 1,
        channels: Sequence[int] = (0, 1, 2, 3, 4),
        clock_start_ms: int = 1000,
        log_frames: bool = False,
    ) -> None:
        source = np.asarray(source)
        if source.ndim != 2 or source.shape[1] != 5 or len(source) == 0:
            raise GloveError("emulator source must be a non-empty (N, 5) array of sensor values")
        if not rate_hz > 0 or rate_hz > 1000:
            raise GloveError(f"rate must be in (0, 1000] Hz, got {rate_hz}")
        self.faults = faults or FaultSpec()
        if self.faults.disconnects and link is None:
            raise GloveError("a disconnect fault needs a link path (--link) to reconnect through")
        if sorted(channels) != [0, 1, 2, 3, 4]:
            raise GloveError(f"channels must be a permutation of 0..4, got {list(channels)}")
        # wire[channels[i]] = finger i: the emulated glove's wiring
        self._wire = np.empty(5, dtype=np.intp)
        self._wire[np.asarray(channels)] = np.arange(5)
        self.source = source
        self.rate_hz = float(rate_hz)
        self.link = None if link is None else Path(link)
        self.device_id = device_id
        self.clock_start_ms = clock_start_ms
        self.stats = EmulatorStats()
        self.log: list[SentFrame] | None = [] if log_frames else None
        self.reconnected_at: list[float] = []  # time.monotonic() when the port came back
        self.path: str | None = None
        self.mode: int | None = None
        self._master = -1
        self._slave = -1
        self._rng = np.random.default_rng(self.faults.seed)
        self._parser = dg5.StreamParser("to_glove", accept_bad_crc=True)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._boot = time.monotonic()
        self._stream_t0: float | None = None
        self._tick = 0
        self._row = 0
        self._events: list[tuple[float, float, str]] = sorted(
            [(a, d, "stall") for a, d in self.faults.stalls]
            + [(a, d, "disconnect") for a, d in self.faults.disconnects]
        )
        self._error: BaseException | None = None

    # --- the pty --------------------------------------------------------------------------

    def open(self) -> str:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.path = os.ttyname(slave)
        if self.link is not None:
            try:
                _make_link(self.link, self.path)
            except GloveError:
                self._vanish()
                raise
        return self.port

    @property
    def port(self) -> str:
        """The name a reader should open: the link when there is one."""
        if self.link is not None:
            return str(self.link)
        assert self.path is not None
        return self.path

    def _vanish(self) -> None:
        if self.link is not None and self.path is not None and _points_to(self.link, self.path):
            # Only the link this emulator made: a path someone reused meanwhile stays.
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        self._parser.reset()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
            self._thread = None
        if self._slave >= 0:
            self._drain()
        self._vanish()

    def __enter__(self) -> Emulator:
        if self.path is None:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> Emulator:
        """Open the pty and serve it from a background thread."""
        if self.path is None:
            self.open()
        self._thread = threading.Thread(target=self._serve_safely, name="dg5-emulator", daemon=True)
        self._thread.start()
        return self

    def _serve_safely(self) -> None:
        try:
            self.serve()
        except BaseException as error:  # surfaced by check()
            self._error = error

    def check(self) -> None:
        """Re-raise an error the background thread died of."""
        if self._error is not None:
            raise self._error

    # --- protocol -------------------------------------------------------------------------

    def _write(self, data: bytes) -> bool:
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            self.stats.overflowed += 1
            return False
        except OSError:
            return False
        if written < len(data):
            self.stats.overflowed += 1
        return True

    def _handle(self, command: dg5.Command, now: float) -> None:
        self.stats.commands += 1
        if not command.crc_ok:
            self.stats.bad_crc_commands += 1
        kind = command.type
        if kind == dg5.CMD_START and command.mode in dg5.MODES:
            if self.mode is None:
                self._next = now
                if self._stream_t0 is None:
                    self._stream_t0 = now
            self.mode = command.mode
        elif kind == dg5.CMD_STOP:
            self.mode = None
        elif kind == dg5.CMD_GET_ID:
            self._write(dg5.encode_id_reply(device_id=self.device_id))
        elif kind == dg5.CMD_SET_ID and len(command.payload) == 2:
            self.device_id = int.from_bytes(command.payload, "big")
        elif kind == dg5.CMD_FIRMWARE:
            self._write(dg5.encode_packet(dg5.CMD_FIRMWARE, bytes((3, 0, 0))))
        elif kind == dg5.CMD_GET_LABEL:
            self._write(dg5.encode_packet(dg5.CMD_GET_LABEL, b"glovesim DG5 emulator"))
        elif kind == dg5.CMD_IMU_CALIBRATION:
            self._write(dg5.encode_packet(dg5.CMD_IMU_CALIBRATION, bytes((100,))))

    def _packet(self, mode: int, clock_ms: int) -> bytes:
        values = self.source[self._row % len(self.source)]
        t = clock_ms / 1000.0
        return dg5.encode_frame(
            mode,
            device_id=self.device_id,
            clock_ms=clock_ms,
            fingers=tuple(int(v) for v in values[self._wire]),
            quaternion=_quaternion(t),
            gyro=(int(30 * np.sin(t)), int(20 * np.cos(t)), 0),
            magnetometer=(6120, 51, -9355),
            accelerometer=(-560, -472, -16514),
        )

    def _emit(self, now: float, tick_time: float) -> None:
        assert self.mode is not None
        clock_ms = self.clock_start_ms + round((tick_time - self._boot) * 1000.0)
        kind = "ok"
        stream_t = tick_time - (self._stream_t0 or tick_time)
        stalled = any(a <= stream_t < a + d for a, d, k in self._events if k == "stall")
        if stalled:
            kind = "stall"
            self.stats.stalled += 1
        else:
            f = self.faults
            packet = self._packet(self.mode, clock_ms)
            if f.garbage and self._rng.random() < f.garbage:
                burst = self._rng.integers(0, 256, int(self._rng.integers(1, f.garbage_max + 1)))
                self._write(bytes(burst.astype(np.uint8)))
                self.stats.garbage_bursts += 1
                self.stats.garbage_bytes += len(burst)
            if f.drop and self._rng.random() < f.drop:
                kind = "drop"
                self.stats.dropped += 1
            else:
                if f.crc and self._rng.random() < f.crc:
                    kind = "crc"
                    packet = packet[:-2] + bytes(((packet[-2] + 1) & 0xFF,)) + packet[-1:]
                    self.stats.crc_corrupted += 1
                if self._write(packet):
                    if kind == "ok":
                        self.stats.sent += 1
                else:
                    kind = "overflow"
        self._row += 1
        if self.log is not None:
            self.log.append(SentFrame(clock_ms, time.monotonic(), kind, self._row - 1))

    def _drain(self, limit_s: float = 0.05) -> None:
        # Let the reader take what is already queued, so that the frames a disconnect destroys
        # are only those never sent (a real unplug also loses bytes in flight; a test could
        # not tell those from frames the reader failed to deliver).
        until = time.monotonic() + limit_s
        buffer = bytearray(4)
        time.sleep(0.005)  # pty writes reach the other side through a kernel work queue
        while time.monotonic() < until:
            try:
                fcntl.ioctl(self._slave, termios.FIONREAD, buffer)
            except OSError:
                return
            if int.from_bytes(buffer, sys.byteorder) == 0:
                return
            time.sleep(0.0005)

    def _disconnect(self, length: float) -> None:
        self.stats.disconnects += 1
        self._drain()
        self._vanish()
        until = time.monotonic() + length
        while not self._stop.is_set() and time.monotonic() < until:
            time.sleep(min(0.01, max(0.0, until - time.monotonic())))
        if self.mode is not None:
            # ticks that fell into the gap: the glove's clock ran on, nobody heard
            missed = round(length * self.rate_hz)
            self.stats.away += missed
            self._row += missed
        self.mode = None  # like a glove that lost its link: it waits for a new start
        if not self._stop.is_set():
            self.open()
            self.reconnected_at.append(time.monotonic())

    def serve(self, duration: float | None = None) -> None:
        """Answer commands and stream until close() (or `duration` seconds)."""
        if self.path is None:
            self.open()
        period = 1.0 / self.rate_hz
        end = None if duration is None else time.monotonic() + duration
        self._next = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if end is not None and now >= end:
                break
            if self._stream_t0 is not None and self._events:
                at, length, kind = self._events[0]
                if kind == "disconnect" and now - self._stream_t0 >= at:
                    self._events.pop(0)
                    self._disconnect(length)
                    continue
                if kind == "stall" and now - self._stream_t0 >= at + length:
                    self._events.pop(0)  # the stall is over; _emit checks the window
            wait = 0.05 if self.mode is None else max(0.0, self._next - now)
            ready, _, _ = select.select([self._master], [], [], wait)
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:
                    data = b""  # EIO: no reader has the port open; not an error
                    time.sleep(0.001)
                for command in self._parser.feed(data):
                    self._handle(command, time.monotonic())  # type: ignore[arg-type]
            if self.mode is not None:
                now = time.monotonic()
                if now >= self._next:
                    if now - self._next > 0.5:  # we were starved (suspended): do not burst
                        self._next = now
                    self._emit(now, self._next)
                    self._tick += 1
                    self._next += period

    def stream_time(self) -> float | None:
        """Seconds since streaming first started (the fault schedule's clock)."""
        return None if self._stream_t0 is None else time.monotonic() - self._stream_t0


def run_emulator(
    *,
    source: str = "synthetic",
    rate_hz: float = 100.0,
    faults: str | None = None,
    link: str | Path | None = None,
    channels: str = "0,1,2,3,4",
    device_id: int = 1,
    seed: int = 0,
    duration: float | None = None,
    announce: Callable[[str], None] = print,
) -> EmulatorStats:
    """`glovesim emulate`: serve a DG5 on a new pty until Ctrl-C, SIGTERM or `duration`."""
    import signal

    spec = FaultSpec.parse(faults)
    try:
        wiring = tuple(int(c) for c in channels.split(","))
    except ValueError:
        raise GloveError(f"--channels {channels!r}: integers 0..4, thumb first") from None
    if not 0 < rate_hz <= 1000:
        raise GloveError(f"--rate must be in (0, 1000] Hz, got {rate_hz}")
    if duration is not None:
        check_number(duration, "--duration", low=0.0, low_open=True, high=MAX_DURATION_S, unit="s")
    check_count(device_id, "--device-id", low=0, high=0xFFFF)
    check_seed(seed)
    values = synthetic_source(rate_hz, seed) if source == "synthetic" else file_source(source)
    emulator = Emulator(
        values, rate_hz=rate_hz, faults=spec, link=link, device_id=device_id, channels=wiring
    )
    emulator.open()

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        announce(emulator.path or "")
        if link is not None:
            announce(f"link {emulator.link} -> {emulator.path}")
        emulator.serve(duration)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        emulator.close()
    return emulator.stats
