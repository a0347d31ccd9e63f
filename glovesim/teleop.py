"""Live teleoperation: glove frames -> calibrated estimator -> the MuJoCo hand's actuators.

The hand is the engine's (glovesim.sim.episode.Episode) in its live mode: the scene of
glovesim.sim.runner.prepare_live (the hand alone, or a scenario's object where the file puts it
and the hand at its approach pose; a "held" object stays held), one phase that never ends, the
engine's per-tick checks (a MuJoCo warning or a NaN ends the session with its reason).

The loop is single-threaded on purpose: it waits on the serial port (select) only until the
next control tick (10 ms) is due, so a frame's joint targets are written to `data.ctrl`
(Episode.set_command) within microseconds of its bytes arriving, and the ticks run in real
time between frames. When the glove drops out, the targets stay as they were (the hand holds
its last pose) while the reader looks for the port; frames resume when it returns.

The viewer (glovesim.sim.viewer) is used only when a display exists: without one
mujoco.viewer ends the whole process, which no exception can catch, so the display is checked
first and the loop runs headless otherwise. `record_video` keeps the states at 30 frames per
second (at most MAX_VIDEO_S of them) and writes an MP4 or GIF of what the hand did at the end
(glovesim.sim.render, written atomically), so a user without a display sees the hand.
"""

from __future__ import annotations

import gc
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from glovesim.errors import GlovesimError
from glovesim.sim.viewer import display_available

__all__ = ["MAX_VIDEO_S", "TeleopSummary", "display_available", "run_teleop"]

STATUS_EVERY_S = 0.5
AWAY_AFTER_S = 0.25  # no frame for this long: the status line says the pose is held
MAX_VIDEO_S = 600.0  # a recorded video keeps the first ten minutes of a session
VIDEO_FPS = 30.0
_CATCH_UP_TICKS = 10  # after a long pause, do not try to catch up all at once


@dataclass
class TeleopSummary:
    frames: int = 0
    seconds: float = 0.0
    sim_steps: int = 0
    dropouts: int = 0  # times the glove went away (the hand held its pose)
    clamped: int = 0
    viewer: bool = False
    latencies_s: list[float] = field(default_factory=list)  # read -> ctrl written, per frame
    final_ctrl: np.ndarray | None = None  # data.ctrl when the session ended
    final_qpos: np.ndarray | None = None
    reader: dict[str, Any] = field(default_factory=dict)
    failure: str = ""  # why the engine stopped the session (unstable), "" if it did not
    video: Path | None = None

    def latency_ms(self, q: float) -> float | None:
        if not self.latencies_s:
            return None
        return float(np.quantile(self.latencies_s, q)) * 1000.0

    def line(self) -> str:
        med, p99 = self.latency_ms(0.5), self.latency_ms(0.99)
        latency = "-" if med is None else f"median {med:.3f} ms, p99 {p99:.3f} ms"
        r = self.reader
        return (
            f"teleop: {self.frames} frames in {self.seconds:.1f} s "
            f"({r.get('rate_hz') or '-'} Hz glove clock); read->actuator {latency}; "
            f"dropped {r.get('dropped', 0)}, CRC errors {r.get('crc_errors', 0)}, "
            f"dropouts {self.dropouts}, reconnects {r.get('reconnects', 0)}, "
            f"clamped frames {self.clamped}; {'viewer' if self.viewer else 'headless'}"
            + (f"; video {self.video}" if self.video else "")
            + (f"; stopped: {self.failure}" if self.failure else "")
        )


def _check_video_path(path: str | Path) -> Path:
    """Refuse a bad video name before the session, not after it."""
    from glovesim.sim.render import VIDEO_SUFFIXES

    target = Path(path)
    if target.suffix.lower() not in VIDEO_SUFFIXES:
        raise GlovesimError(f"{target}: --record-video must name a .mp4 or .gif file")
    if target.is_dir() or not target.parent.is_dir():
        raise GlovesimError(f"{target}: not a file in an existing folder")
    return target


def run_teleop(
    port: str | None,
    calibration: str | Path,
    *,
    scenario: str | Path | None = None,
    headless: bool = False,
    duration: float | None = None,
    settings: Any = None,
    status: Callable[[str], None] | None = None,
    on_ctrl: Callable[[Any, float], None] | None = None,
    record_video: str | Path | None = None,
) -> TeleopSummary:
    """Drive the hand from the glove until `duration` seconds, Ctrl-C, the viewer closing or
    the simulation failing; with `record_video`, write a video of the session at the end.

    `on_ctrl(sample, t)` is called after each frame's targets are written (t: time.monotonic()),
    for tests and the latency benchmark."""
    from glovesim.calibration import load_calibration
    from glovesim.glove.serial_reader import GloveReader, ReaderSettings
    from glovesim.joints import JOINT_NAMES
    from glovesim.limits import MAX_DURATION_S, check_number
    from glovesim.sim.episode import Episode
    from glovesim.sim.runner import prepare_live, render_result

    if duration is not None:
        check_number(duration, "--duration", low=0.0, low_open=True, high=MAX_DURATION_S, unit="s")
    video = None if record_video is None else _check_video_path(record_video)
    estimator = load_calibration(calibration)
    columns = [k for k, name in enumerate(estimator.joint_names) if name in JOINT_NAMES]
    if not columns:
        raise GlovesimError(f"{calibration}: estimates no joint the hand has an actuator for")
    rows = np.asarray([JOINT_NAMES.index(estimator.joint_names[k]) for k in columns], np.intp)
    columns_ix = np.asarray(columns, dtype=np.intp)
    episode = Episode(
        prepare_live(scenario), live=True, log_fps=VIDEO_FPS if video is not None else None
    )
    reader = GloveReader(port, settings or ReaderSettings(mode=5))
    if reader.settings.mode not in (1, 3, 5):
        raise GlovesimError(f"mode {reader.settings.mode} carries no finger values")
    summary = TeleopSummary(viewer=not headless and display_available())
    latencies: deque[float] = deque(maxlen=2000)
    tick_s = episode.tick_s
    video_ticks = round(MAX_VIDEO_S / tick_s)
    reader.open()
    # Everything built so far lives as long as the session: keep it out of the collector's
    # way, so a full collection in the loop does not walk MuJoCo's and numpy's objects.
    gc.collect()
    gc.freeze()
    viewer = None
    start = time.monotonic()
    try:
        if summary.viewer:
            from glovesim.sim.viewer import open_viewer

            viewer = open_viewer(episode.model, episode.data)
        start = time.monotonic()
        next_status = start + STATUS_EVERY_S
        next_sync = start
        last_frame = start
        away = False
        skipped = 0  # ticks given up after pauses: real time moves on without them
        while not episode.failure:
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if viewer is not None and not viewer.is_running():
                break
            due = start + (episode.ticks + skipped + 1) * tick_s
            sample = reader.poll(min(max(0.0, due - now), 0.01))
            while sample is not None:
                estimate = estimator.estimate_frame(sample.fingers)
                targets = episode.command.copy()
                targets[rows] = estimate.angles[columns_ix]
                episode.set_command(targets)
                t_ctrl = time.monotonic()
                latency = t_ctrl - sample.host_time
                latencies.append(latency)
                summary.latencies_s.append(latency)
                summary.frames += 1
                summary.clamped += bool(estimate.clamped)
                last_frame = t_ctrl
                if on_ctrl is not None:
                    on_ctrl(sample, t_ctrl)
                sample = reader.poll(0.0)
            now = time.monotonic()
            was_away = away
            away = now - last_frame > AWAY_AFTER_S
            if away != was_away:
                next_status = now  # say at once that the pose is held, or live again
                summary.dropouts += away
            # the engine's ticks in real time
            behind = int((now - start) / tick_s) - episode.ticks - skipped
            for _ in range(min(behind, _CATCH_UP_TICKS)):
                if not episode.tick():
                    break
                if episode.ticks == video_ticks:
                    episode.stop_logging()
            if behind > _CATCH_UP_TICKS:
                skipped += behind - _CATCH_UP_TICKS
            if viewer is not None and now >= next_sync:
                viewer.sync()
                next_sync = now + 1.0 / 60.0
            if status is not None and now >= next_status:
                next_status = now + STATUS_EVERY_S
                st = reader.stats
                rate = f"{st.rate_hz:6.1f} Hz" if st.rate_hz else "    - Hz"
                if latencies:
                    arr = np.asarray(latencies)
                    lat = f"{np.median(arr) * 1e3:.2f} ms (p99 {np.quantile(arr, 0.99) * 1e3:.2f})"
                else:
                    lat = "-"
                state = "glove away: holding pose" if away else "live"
                status(
                    f"{rate} | latency {lat} | dropped {st.dropped} | CRC {st.crc_errors} | "
                    f"reconnects {st.reconnects} | {state}"
                )
    except KeyboardInterrupt:
        pass
    finally:
        if viewer is not None:
            viewer.close()
        reader.close()
        gc.unfreeze()
        summary.final_ctrl = episode.data.ctrl.copy()
        summary.final_qpos = episode.data.qpos.copy()
        summary.sim_steps = episode.steps
        summary.failure = episode.failure
        summary.seconds = time.monotonic() - start
        summary.reader = reader.stats.as_dict()
    if video is not None:
        if episode.log() is None:
            raise GlovesimError(f"{video}: the session ended before a frame was simulated")
        summary.video = render_result(episode.result(), video)
    return summary


def stderr_status(line: str) -> None:
    end = "\r" if sys.stderr.isatty() else "\n"
    print(line, end=end, file=sys.stderr, flush=True)
