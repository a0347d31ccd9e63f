"""`glovesim calibrate --live`: a guided calibration with only a DG5 on the hand.

The user opens the hand and closes it into each representative pattern, k times, while the
glove streams. A DG5 gives no angles, so, as in the paper, each trial is paired by normalised
time (0 = open, 1 = closed) with a reference angle trajectory of the same pattern: the average
synthetic subject's by default, or a trial of a reference file recorded with a many-sensor
glove (`--reference`; its trials are reused in turn when it has fewer than k). The result is an
ordinary calibration file (glovesim.calibration.calibrate_and_save).

Interactive: Enter starts a trial (hand open), Enter ends it (hand closed), then keep or redo.
Non-interactive (`--yes`): timed trials (`trial_seconds` each after `open_seconds` of rest), a
trial whose fingers barely moved is redone automatically (at most `max_redos` times).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from glovesim.calibration import (
    CalibrationSummary,
    align_by_normalised_time,
    calibrate_and_save,
)
from glovesim.data import Recording, read_recording, write_recording
from glovesim.errors import CalibrationError, GloveError, GlovesimError
from glovesim.estimators.base import FitSettings
from glovesim.joints import FINGERS
from glovesim.limits import MAX_LIVE_TRIALS, MAX_TRIAL_SECONDS, check_count, check_number

__all__ = ["LiveTrial", "TrialRecorder", "reference_recording", "run_live_calibration"]

MIN_TRAVEL = 30.0  # DG5 counts: a trial in which no finger moved this much is no trial
MIN_FRAMES = 10


@dataclass
class LiveTrial:
    pattern: str
    t: np.ndarray  # glove seconds from the trial's start
    sensors: np.ndarray  # (N, 5)

    @property
    def travel(self) -> np.ndarray:
        if len(self.sensors) == 0:
            return np.zeros(len(FINGERS))
        return self.sensors.max(axis=0) - self.sensors.min(axis=0)

    def problem(self) -> str | None:
        if len(self.t) < MIN_FRAMES:
            return f"only {len(self.t)} frames: hold the trial longer"
        if float(self.travel.max()) < MIN_TRAVEL:
            return "the fingers barely moved: open fully, then close into the grasp"
        return None


class TrialRecorder:
    """Reads the glove on a background thread so prompts can wait on stdin meanwhile."""

    def __init__(self, reader: object) -> None:
        self.reader = reader
        self._lock = threading.Lock()
        self._samples: list[tuple[float, float, np.ndarray]] = []  # host, glove, fingers
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="glove-reader", daemon=True)

    def __enter__(self) -> TrialRecorder:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                sample = self.reader.poll(0.05)  # type: ignore[attr-defined]
                if sample is not None and sample.fingers is not None:
                    with self._lock:
                        self._samples.append((sample.host_time, sample.glove_time, sample.fingers))
        except BaseException as error:
            self._error = error

    def check(self) -> None:
        if self._error is not None:
            raise self._error

    def latest(self) -> np.ndarray | None:
        with self._lock:
            return self._samples[-1][2] if self._samples else None

    def last_frame_at(self) -> float | None:
        with self._lock:
            return self._samples[-1][0] if self._samples else None

    def between(self, start: float, end: float, pattern: str) -> LiveTrial:
        with self._lock:
            picked = [s for s in self._samples if start <= s[0] <= end]
        if not picked:
            return LiveTrial(pattern, np.zeros(0), np.zeros((0, len(FINGERS))))
        glove = np.array([s[1] for s in picked])
        return LiveTrial(pattern, glove - glove[0], np.vstack([s[2] for s in picked]))


def reference_recording(
    patterns: Sequence[str],
    trials: int,
    reference: str | Path | None = None,
    *,
    rate_hz: float = 100.0,
    seed: int = 0,
) -> Recording:
    """Reference angle trials: `trials` per pattern, named ref_<pattern>_<k>, in order.

    From the average synthetic subject, or from a file's trials of the same pattern (reused in
    turn when it has fewer)."""
    pieces: list[Recording] = []
    if reference is None:
        from glovesim.subjects import average_subject

        subject = average_subject()
        for pattern in patterns:
            rng = np.random.default_rng([seed, sum(pattern.encode())])
            for k in range(trials):
                t, angles = subject.motion(pattern, rng, rate_hz)
                name = f"ref_{pattern}_{k + 1}"
                pieces.append(
                    Recording(
                        trial=np.full(len(t), name, dtype=object),
                        pattern=np.full(len(t), pattern, dtype=object),
                        t=t,
                        angles=angles,
                    )
                )
        out = Recording.concatenate(pieces)
        out.source = "average synthetic subject"
        return out
    recording = read_recording(reference, require_angles=True, require_patterns=True)
    by_pattern: dict[str, list] = {}
    for trial in recording.trials():
        by_pattern.setdefault(trial.pattern, []).append(trial)
    missing = [p for p in patterns if p not in by_pattern]
    if missing:
        raise CalibrationError(
            f"{reference}: no reference trials for pattern(s) {', '.join(missing)} "
            f"(the file has: {', '.join(by_pattern) or 'none'})"
        )
    for pattern in patterns:
        for k in range(trials):
            source = by_pattern[pattern][k % len(by_pattern[pattern])]
            piece = recording.select(source.rows)
            piece.trial = np.full(len(piece), f"ref_{pattern}_{k + 1}", dtype=object)
            piece.sensors = None
            pieces.append(piece)
    out = Recording.concatenate(pieces)
    out.source = str(reference)
    return out


def _bar(fraction: float, width: int = 24) -> str:
    filled = round(min(max(fraction, 0.0), 1.0) * width)
    return "[" + "#" * filled + "." * (width - filled) + "]"


def _sensor_text(values: np.ndarray | None) -> str:
    if values is None:
        return "no frames yet"
    return " ".join(f"{f[:2]} {v:4.0f}" for f, v in zip(FINGERS, values, strict=True))


def run_live_calibration(
    port: str | None,
    output: str | Path,
    *,
    patterns: Sequence[str] | None = None,
    trials: int = 3,
    reference: str | Path | None = None,
    method: str = "paper",
    settings: FitSettings | None = None,
    interactive: bool = True,
    trial_seconds: float = 2.5,
    open_seconds: float = 1.0,
    max_redos: int = 3,
    save_trials: str | Path | None = None,
    reader_settings: object | None = None,
    prompt: Callable[[str], str] | None = None,
    out: TextIO | None = None,
) -> CalibrationSummary:
    """Guide the trials, pair them with the reference, fit, save; returns the summary."""
    from glovesim.glove.serial_reader import GloveReader, ReaderSettings
    from glovesim.subjects import REPRESENTATIVE_PATTERNS

    out = out or sys.stderr
    patterns = list(patterns or REPRESENTATIVE_PATTERNS)
    if trials < 2:
        # the pattern statistics need a spread over trials (method.md)
        raise GlovesimError(f"--trials must be at least 2 per pattern, not {trials}")
    if not trial_seconds > 0 or open_seconds < 0:
        raise GlovesimError("trial and rest times must be positive")
    check_count(trials, "--trials", low=2, high=MAX_LIVE_TRIALS)
    check_number(trial_seconds, "--trial-seconds", low=0.0, low_open=True, high=MAX_TRIAL_SECONDS)
    check_number(open_seconds, "open_seconds", low=0.0, high=MAX_TRIAL_SECONDS)
    # the reference first: a bad --reference fails before the user does any work
    ref = reference_recording(patterns, trials, reference)

    def say(text: str, end: str = "\n") -> None:
        print(text, end=end, file=out, flush=True)

    def ask(text: str) -> str:
        print(text, end="", file=out, flush=True)
        line = sys.stdin.readline()
        if not line:
            raise GlovesimError("standard input closed: calibration abandoned, nothing written")
        return line

    prompt = prompt or ask

    settings_r = reader_settings if isinstance(reader_settings, ReaderSettings) else None
    reader = GloveReader(port, settings_r or ReaderSettings(mode=5))
    reader.open()
    kept: list[LiveTrial] = []
    try:
        with TrialRecorder(reader) as recorder:
            deadline = time.monotonic() + reader.settings.timeout_s
            while recorder.latest() is None:
                recorder.check()
                if time.monotonic() > deadline:
                    raise GloveError(f"no frames from the glove on '{reader.port}'")
                time.sleep(0.01)
            total = len(patterns) * trials
            say(
                f"live calibration: {len(patterns)} patterns x {trials} trials; glove on "
                f"{reader.port}, reference: {ref.source}"
            )
            for pattern in patterns:
                k = 0
                redos = 0
                while k < trials:
                    label = f"[{len(kept) + 1}/{total}] {pattern} trial {k + 1}/{trials}"
                    if interactive:
                        prompt(
                            f"{label}: open your hand flat, then press Enter and start "
                            f"closing into '{pattern}' "
                        )
                        start = time.monotonic()
                        prompt(f"{label}: recording... press Enter when fully closed ")
                        end = time.monotonic()
                    else:
                        say(f"{label}: open your hand flat", end="")
                        time.sleep(open_seconds)
                        say(f"\r{label}: close into '{pattern}' now")
                        start = time.monotonic()
                        while (elapsed := time.monotonic() - start) < trial_seconds:
                            recorder.check()
                            say(
                                f"\r  {_bar(elapsed / trial_seconds)} {elapsed:4.1f} s  "
                                f"{_sensor_text(recorder.latest())}",
                                end="",
                            )
                            time.sleep(0.1)
                        say("")
                        end = time.monotonic()
                    recorder.check()
                    trial = recorder.between(start, end, pattern)
                    travel = " ".join(
                        f"{f} {v:.0f}" for f, v in zip(FINGERS, trial.travel, strict=True)
                    )
                    duration = float(trial.t[-1]) if len(trial.t) else 0.0
                    say(f"  {len(trial.t)} frames, {duration:.2f} s; travel: {travel}")
                    problem = trial.problem()
                    if interactive:
                        question = "  keep it? [Y/n, n = redo] "
                        if problem:
                            question = f"  {problem}. keep it anyway? [y/N, N = redo] "
                        answer = prompt(question).strip().lower()
                        keep = answer in ("y", "yes") if problem else answer not in ("n", "no")
                    else:
                        keep = problem is None
                        if problem:
                            redos += 1
                            say(f"  {problem}: redoing ({redos}/{max_redos})")
                            if redos > max_redos:
                                raise CalibrationError(
                                    f"pattern '{pattern}': {max_redos} trials in a row were "
                                    f"unusable ({problem})"
                                )
                    if keep:
                        kept.append(trial)
                        k += 1
                        redos = 0
    finally:
        reader.close()

    pieces = []
    counters: dict[str, int] = {}
    for trial in kept:
        counters[trial.pattern] = counters.get(trial.pattern, 0) + 1
        name = f"live_{trial.pattern}_{counters[trial.pattern]}"
        n = len(trial.t)
        pieces.append(
            Recording(
                trial=np.full(n, name, dtype=object),
                pattern=np.full(n, trial.pattern, dtype=object),
                t=trial.t,
                sensors=trial.sensors,
            )
        )
    sensors = Recording.concatenate(pieces)
    sensors.source = f"glove on {reader.port}"
    aligned = align_by_normalised_time(sensors, ref)
    if save_trials is not None:
        write_recording(save_trials, aligned)
    return calibrate_and_save(aligned, output, method, settings or FitSettings(), patterns)
