"""Glove sources for scenarios: the frames (time, five sensor values) and, where known, the
reference angles; and the calibrated estimator that turns frames into joint angles.

Three kinds (a scenario's [source] section, glovesim.sim.scenario.SourceSection):
- "reference": a synthetic subject's true joint angles, fed to the hand with no estimator.
- "synthetic": the same subject wearing the synthetic DG5 (glovesim.synth); its sensor values
  go through a calibrated estimator. With the same seed, the motion is the very one a
  "reference" source replays, so the two runs differ only by the glove and the estimator.
- "recording": a CSV in the interchange format with the sensor columns (one trial of it);
  reference angles are used too when the file carries all of them.

This module imports neither MuJoCo nor pyserial.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from glovesim.blas import one_blas_thread
from glovesim.data import Recording, read_recording
from glovesim.errors import ScenarioError
from glovesim.estimators.base import Estimator
from glovesim.joints import JOINT_NAMES
from glovesim.limits import MAX_GLOVE_SIGNAL_S
from glovesim.subjects import PostureFit

__all__ = [
    "GloveFrames",
    "calibrate_for_source",
    "frame_angles",
    "glove_frames",
    "subject_for",
]


@dataclass(frozen=True)
class GloveFrames:
    """One trial of glove frames.

    t: (N,) s from the start of the trial. sensors: (N, 5) DG5 values, or None for a
    reference source. reference: (N, 20) true angles in degrees, JOINT_NAMES order, or None.
    hand_length_mm: the wearer's hand length where known."""

    t: np.ndarray
    sensors: np.ndarray | None
    reference: np.ndarray | None
    pattern: str
    hand_length_mm: float | None
    label: str

    def __len__(self) -> int:
        return len(self.t)


def subject_for(name: str, seed: int):
    """ "average" or "sNN": subject NN of make_subjects(NN, seed), drawn on its own (a subject
    does not depend on how many others are drawn, so none of them is built)."""
    from glovesim.subjects import average_subject, make_subject

    if name == "average":
        return average_subject()
    if not (name[:1] == "s" and name[1:].isdigit()):
        raise ScenarioError(f"subject '{name}' is neither 'average' nor sNN")
    return make_subject(int(name[1:]), seed)


def _synthetic_trial(
    subject, pattern: str, seed: int, rate_hz: float, fit: PostureFit | None = None
) -> Recording:
    from glovesim.synth import synthesize

    return synthesize([subject], [pattern], trials=1, seed=seed, rate_hz=rate_hz, fit=fit)


def _angle_matrix(recording: Recording) -> np.ndarray | None:
    if not all(name in recording.angles for name in JOINT_NAMES):
        return None
    return recording.angle_matrix(JOINT_NAMES)


def _recording_trial(path: Path, trial: str | None) -> Recording:
    recording = read_recording(path)
    if recording.sensors is None:
        raise ScenarioError(f"{path}: a recording source needs the sensor columns s_thumb..")
    trials = recording.trials()
    if trial is None:
        if len(trials) != 1:
            names = ", ".join(tr.name for tr in trials[:5])
            raise ScenarioError(
                f"{path}: holds {len(trials)} trials ({names}...); name one with [source].trial"
            )
        chosen = trials[0]
    else:
        matches = [tr for tr in trials if tr.name == trial]
        if not matches:
            raise ScenarioError(f"{path}: has no trial '{trial}' ([source].trial)")
        chosen = matches[0]
    part = recording.select(chosen.rows)
    order = np.argsort(part.t, kind="stable")
    part = part.select(order)
    span = float(part.t[-1] - part.t[0])
    if span > MAX_GLOVE_SIGNAL_S:
        # The closing phase lasts as long as the signal: a stray time stamp would make the
        # simulation run for hours.
        raise ScenarioError(
            f"{path}: trial '{chosen.name}' spans {span:.6g} s; a scenario's glove signal may "
            f"last at most {MAX_GLOVE_SIGNAL_S:g} s (a time stamp in the wrong unit?)"
        )
    return part


def glove_frames(source, pattern: str, fit: PostureFit | None = None) -> GloveFrames:
    """The frames of a scenario's [source] section, performing `pattern`; a synthetic subject's
    grasp fitted to the scenario's object by `fit` (glovesim.subjects.Subject.motion; a
    recording is what it is)."""
    if source.kind == "recording":
        part = _recording_trial(Path(source.file), source.trial)
        t = part.t - part.t[0]
        return GloveFrames(
            t=t,
            sensors=part.sensors,
            reference=_angle_matrix(part),
            pattern=str(part.pattern[0]) or pattern,
            hand_length_mm=None,
            label=f"{source.file}:{part.trial[0]}",
        )
    subject = subject_for(source.subject, source.seed)
    part = _synthetic_trial(subject, pattern, source.seed, source.rate_hz, fit)
    reference = _angle_matrix(part)
    return GloveFrames(
        t=part.t - part.t[0],
        sensors=part.sensors if source.kind == "synthetic" else None,
        reference=reference,
        pattern=pattern,
        hand_length_mm=float(subject.hand_length_mm),
        label=f"{source.kind} subject {subject.name}, seed {source.seed}",
    )


def calibrate_for_source(
    source, method: str, calibration: str | Path, trials: int = 10
) -> Estimator:
    """The estimator of a scenario: loaded from a CALIB.json, or ("synthetic") fitted on the
    source's subject performing the representative patterns `trials` times each, wearing the
    same synthetic glove (same seed) as in the scenario's trial."""
    from glovesim.calibration import load_calibration

    if calibration != "synthetic":
        estimator = load_calibration(calibration)
        if estimator.name != method:
            raise ScenarioError(
                f"{calibration}: is a '{estimator.name}' calibration, the scenario asks for "
                f"'{method}' ([estimator].method)"
            )
        return estimator
    if source.kind != "synthetic":
        raise ScenarioError(
            "[estimator].calibration = 'synthetic' needs a synthetic source; a recording needs "
            "a CALIB.json path"
        )
    return _synthetic_calibration(
        source.subject, source.seed, float(source.rate_hz), method, trials
    )


@lru_cache(maxsize=32)
def _synthetic_calibration(
    subject: str, seed: int, rate_hz: float, method: str, trials: int
) -> Estimator:
    """One synthetic calibration per subject, seed, rate, method and trial count in a process:
    everything it depends on is in the key and the synthesis is deterministic, so the five
    scenarios of scenarios/paper/ (same subject and seed) calibrate once instead of five times.
    Estimators are used read-only (estimate, estimate_frame). On one BLAS thread
    (glovesim.blas): its fits are small, and OpenBLAS's default threads made them slower."""
    from glovesim.calibration import fit_estimator
    from glovesim.subjects import REPRESENTATIVE_PATTERNS
    from glovesim.synth import synthesize

    with one_blas_thread():
        calibration_set = synthesize(
            [subject_for(subject, seed)],
            REPRESENTATIVE_PATTERNS,
            trials=trials,
            seed=seed,
            rate_hz=rate_hz,
        )
        return fit_estimator(calibration_set, method=method)


def frame_angles(
    frames: GloveFrames, estimator: Estimator | None, fill: Sequence[float] | None = None
) -> np.ndarray:
    """(N, 20) joint angles in degrees, JOINT_NAMES order, for the hand to follow.

    Without an estimator: the reference angles. With one: its estimate from the sensors; joints
    the calibration does not produce are taken from `fill` (default 0, the flat hand)."""
    if estimator is None:
        if frames.reference is None:
            raise ScenarioError(f"{frames.label}: has no reference angles to replay")
        return frames.reference
    if frames.sensors is None:
        raise ScenarioError(f"{frames.label}: has no sensor values for the estimator")
    # Left on BLAS's default threads: one thread changes the estimate in the last bits, which
    # tests/test_episode.py's bitwise pins of `glovesim run` would see; the time is the fit's.
    estimate = estimator.estimate(frames.sensors)
    out = np.tile(
        np.asarray(fill if fill is not None else np.zeros(len(JOINT_NAMES))), (len(frames), 1)
    )
    for k, name in enumerate(estimate.joint_names):
        if name in JOINT_NAMES:
            out[:, JOINT_NAMES.index(name)] = estimate.angles[:, k]
    return out
