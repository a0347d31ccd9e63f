"""Record a live glove into an interchange CSV, one flushed line per frame.

Unlike every other writer in glovesim this one is deliberately not atomic: a recording must
survive Ctrl-C, a lost glove or the process being killed, so the header and then each frame are
written and flushed as they come (one write per line), and the file on disk always holds every
frame but at most the last. It reads back with glovesim.data.read_recording.

The recording goes to a temporary file beside SESSION.csv that takes its name at the first
frame (glovesim.atomic.live_file): a glove that never sends anything leaves an existing file
(`--force`) untouched and creates no empty one. Frames of a streaming mode other than the one
asked for (a glove still streaming from an earlier session) are dropped and counted by the
reader (`wrong_mode`), so every row has the header's columns.

Columns: trial, pattern, t (seconds of glove clock since the first frame), s_thumb..s_little
(channel map applied), and the extras clock_ms and status; modes 1 and 3 add the quaternion
(q0..q3) or the raw IMU (gyro_*, mag_*, acc_*).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from glovesim.atomic import live_file
from glovesim.errors import GloveError, GlovesimError, GloveTimeoutError
from glovesim.joints import SENSOR_COLUMNS
from glovesim.limits import MAX_DURATION_S, check_number
from glovesim.outputs import resolve_output

if TYPE_CHECKING:
    from glovesim.atomic import LiveFile

__all__ = ["RecordSummary", "record_session"]

FINGER_MODES = (1, 3, 5)


@dataclass
class RecordSummary:
    path: str
    frames: int
    seconds: float
    stats: dict[str, object]
    ended_by: str  # duration | interrupt | timeout
    existed: bool = False  # SESSION.csv was there before (--force)

    def line(self) -> str:
        s = self.stats
        if not self.frames:
            kept = "left unchanged" if self.existed else "not created"
            return f"{self.path}: no frame arrived, the file was {kept} (ended by {self.ended_by})"
        rate = s.get("rate_hz")
        rate_text = f"{rate:.1f} Hz" if isinstance(rate, float) else "rate unknown"
        wrong = f", other-mode frames dropped {s['wrong_mode']}" if s.get("wrong_mode") else ""
        return (
            f"{self.path}: {self.frames} frames, {self.seconds:.2f} s, {rate_text}; "
            f"CRC errors {s['crc_errors']}, dropped {s['dropped']}, late {s['late']}, "
            f"reconnects {s['reconnects']}{wrong} (ended by {self.ended_by})"
        )


def _header(mode: int) -> list[str]:
    columns = ["trial", "pattern", "t", *SENSOR_COLUMNS, "clock_ms", "status"]
    if mode == 1:
        columns += ["q0", "q1", "q2", "q3"]
    if mode == 3:
        columns += [f"{part}_{axis}" for part in ("gyro", "mag", "acc") for axis in "xyz"]
    return columns


def record_session(
    port: str | None,
    output: str | Path,
    *,
    mode: int = 5,
    duration: float | None = None,
    trial: str = "session",
    pattern: str = "",
    force: bool = False,
    settings: object | None = None,
    status: Callable[[str], None] | None = None,
) -> RecordSummary:
    """Record from the glove on `port` (None/'auto': find it) until `duration` seconds of glove
    time, Ctrl-C, or the glove staying away longer than the reader's timeout."""
    from glovesim.glove.serial_reader import GloveReader, ReaderSettings

    if mode not in FINGER_MODES:
        raise GloveError(f"mode {mode} carries no finger values; record in mode 1, 3 or 5")
    if duration is not None:
        check_number(duration, "--duration", low=0.0, low_open=True, high=MAX_DURATION_S, unit="s")
    for name, text in (("trial", trial), ("pattern", pattern)):
        if any(c in text for c in ',"\n\r'):
            raise GlovesimError(f"--{name} must not contain commas, quotes or line breaks")
        if len(text) > 200:
            raise GlovesimError(f"--{name} must be at most 200 characters")
    path = Path(output)
    if resolve_output(path).kind == "file" and not force:
        raise GlovesimError(f"{path} exists; choose another name or pass --force")
    if isinstance(settings, ReaderSettings):
        reader_settings = ReaderSettings(**{**settings.__dict__, "mode": mode})
    else:
        reader_settings = ReaderSettings(mode=mode)
    reader = GloveReader(port, reader_settings)
    reader.open()  # a wrong or busy port fails here, before the file is created
    frames = 0
    first: float | None = None
    last_t = 0.0
    ended_by = "duration"
    next_status = time.monotonic() + 1.0
    existed = False
    try:
        out: LiveFile
        with live_file(path) as out:
            existed = out.existed
            out.write_line(",".join(_header(mode)))
            prefix = f"{trial},{pattern},"
            try:
                while True:
                    sample = reader.read()
                    if first is None:
                        first = sample.glove_time
                    last_t = sample.glove_time - first
                    if duration is not None and last_t > duration + 1e-9:
                        break
                    f = sample.frame
                    cells = [repr(last_t), *(repr(float(v)) for v in sample.fingers)]  # type: ignore[union-attr]
                    cells += [str(f.clock_ms), str(f.status)]
                    if f.quaternion is not None:
                        cells += [repr(q) for q in f.quaternion]
                    if f.gyro is not None and f.fingers is not None:
                        cells += [str(v) for v in (*f.gyro, *f.magnetometer, *f.accelerometer)]  # type: ignore[misc]
                    # one write per line, flushed: a kill loses at most this frame
                    out.write_line(prefix + ",".join(cells))
                    out.publish()  # the first frame: now the file takes its name
                    frames += 1
                    if status is not None and time.monotonic() >= next_status:
                        next_status += 1.0
                        st = reader.stats
                        rate = f"{st.rate_hz:.1f} Hz" if st.rate_hz else "-"
                        status(
                            f"{frames} frames, {last_t:.1f} s, {rate}, CRC {st.crc_errors}, "
                            f"dropped {st.dropped}, reconnects {st.reconnects}"
                        )
            except KeyboardInterrupt:
                ended_by = "interrupt"
            except GloveTimeoutError as error:
                if frames:
                    kept = f"{path} keeps the {frames} frames recorded"
                elif out.existed:
                    kept = f"no frame arrived, {path} was left unchanged"
                else:
                    kept = f"no frame arrived, {path} was not created"
                raise GloveTimeoutError(f"{error}; {kept}") from None
    finally:
        reader.close()
    return RecordSummary(
        path=str(path),
        frames=frames,
        seconds=last_t if frames else 0.0,
        stats=reader.stats.as_dict(),
        ended_by=ended_by,
        existed=existed,
    )


def _stderr_status(line: str) -> None:
    end = "\r" if sys.stderr.isatty() else "\n"
    print(line, end=end, file=sys.stderr, flush=True)
