"""The experiment's cohorts: subjects, each with calibration trials and test trials.

A cohort comes either from synthetic subjects (`synthetic_cohort`: glovesim.subjects wearing
the default DG5 sensor model of glovesim.synth) or from reference recordings that carry angles
only (`reference_cohort`: the DG5 model is applied on top, then each subject's patterns are
split into calibration and test). glovesim.experiment runs the protocols on a cohort.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from glovesim.data import Recording, read_recording
from glovesim.experiment_result import ExperimentError
from glovesim.limits import MAX_COHORT, MAX_TRIALS, check_count

if TYPE_CHECKING:
    from glovesim.glove.sensor_model import SensorModelParams

__all__ = ["CohortSubject", "check_cohort_size", "reference_cohort", "synthetic_cohort"]


@dataclass
class CohortSubject:
    """One person: calibration trials and test trials, both with sensors and angles."""

    name: str
    calibration: Recording
    test: Recording


def _relabel(recording: Recording, subject: str, role: str) -> Recording:
    """Trial names prefixed with the subject, so pooled sets keep trials apart; the source
    names subject and role, so error messages can say which data they are about."""
    relabelled = recording.select(np.arange(len(recording)))
    origin = f" of {recording.source}" if recording.source else ""
    relabelled.source = f"subject {subject}, {role} trials{origin}"
    prefix = f"{subject}/"
    relabelled.trial = np.array(
        [t if str(t).startswith(prefix) else prefix + str(t) for t in recording.trial],
        dtype=object,
    )
    return relabelled


def check_cohort_size(subjects: int, trials: int) -> None:
    if subjects < 1:
        raise ExperimentError(f"--subjects must be at least 1, not {subjects}")
    if trials < 1:
        raise ExperimentError(f"--trials must be at least 1, not {trials}")
    check_count(subjects, "--subjects", high=MAX_COHORT)
    check_count(trials, "--trials", high=MAX_TRIALS)


def synthetic_cohort(
    subjects: int,
    seed: int,
    trials: int,
    *,
    calibration_patterns: Sequence[str] | None = None,
    test_patterns: Sequence[str] | None = None,
    rate_hz: float = 100.0,
    sensor_params: SensorModelParams | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[CohortSubject]:
    """Synthetic subjects (glovesim.subjects) wearing the default DG5 model (glovesim.synth).

    One synthesize call per subject covers both sessions, so a subject keeps one glove (gain,
    offset, drift) through calibration and test, as a person wearing one glove would."""
    from glovesim.subjects import ADL_GRASPS, REPRESENTATIVE_PATTERNS, make_subjects
    from glovesim.synth import synthesize

    check_cohort_size(subjects, trials)
    calibration = tuple(calibration_patterns or REPRESENTATIVE_PATTERNS)
    test = tuple(test_patterns or ADL_GRASPS)
    people = make_subjects(subjects, seed)
    cohort = []
    for person in people:
        name = person.name
        # synthesize seeds each subject's glove and trials by (seed, subject name): the same
        # subject gets the same data whatever the cohort size.
        recording = synthesize(
            [person],
            list(dict.fromkeys((*calibration, *test))),
            trials,
            seed,
            sensor_params=sensor_params,
            rate_hz=rate_hz,
        )
        cohort.append(_cohort_subject(name, recording, calibration, test, f"subject {name}"))
        if progress:
            progress(name)
    return cohort


def _cohort_subject(
    name: str,
    recording: Recording,
    calibrate_on: Sequence[str],
    test_on: Sequence[str],
    source: str,
) -> CohortSubject:
    """One subject's calibration and test rows, their trials renamed per session."""
    calib, test = _split_patterns(recording, calibrate_on, test_on, source)
    return CohortSubject(
        name=name,
        calibration=_relabel(calib, name, "calibration"),
        test=_relabel(test, name, "test"),
    )


def _split_patterns(
    recording: Recording, calibrate_on: Sequence[str], test_on: Sequence[str], source: str
) -> tuple[Recording, Recording]:
    """Rows for calibration and for test. A pattern named in both lists has its trials split:
    the first half (rounded up) calibrates, the rest are tested."""
    found = recording.patterns()
    missing = [p for p in (*calibrate_on, *test_on) if p not in found]
    if missing:
        raise ExperimentError(
            f"{source}: no trials of pattern(s) {', '.join(dict.fromkeys(missing))} "
            f"(the file has: {', '.join(found)})"
        )
    calib = np.zeros(len(recording), dtype=bool)
    test = np.zeros(len(recording), dtype=bool)
    by_pattern: dict[str, list] = {}
    for trial in recording.trials():
        by_pattern.setdefault(trial.pattern, []).append(trial)
    for pattern, trials in by_pattern.items():
        wanted_c, wanted_t = pattern in calibrate_on, pattern in test_on
        if wanted_c and wanted_t:
            if len(trials) < 2:
                raise ExperimentError(
                    f"{source}: pattern '{pattern}' has one trial; it cannot be both "
                    "calibrated on and tested"
                )
            half = math.ceil(len(trials) / 2)
            for trial in trials[:half]:
                calib[trial.rows] = True
            for trial in trials[half:]:
                test[trial.rows] = True
        elif wanted_c:
            for trial in trials:
                calib[trial.rows] = True
        elif wanted_t:
            for trial in trials:
                test[trial.rows] = True
    return recording.select(calib), recording.select(test)


def reference_cohort(
    paths: Sequence[str | Path],
    calibrate_on: Sequence[str],
    test_on: Sequence[str] | None = None,
    *,
    seed: int = 0,
    sensor_params: SensorModelParams | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[CohortSubject]:
    """One subject per reference recording (angles only, such as the West and Hogan CyberGlove
    recordings of docs/experiment.md): the default DG5 model adds the sensor values, then
    patterns are split into calibration and test.

    `test_on` defaults to every pattern not calibrated on. Each file gets its own glove, seeded
    from `seed` and the file's position."""
    from glovesim.synth import sense_recording

    if not paths:
        raise ExperimentError("no reference recordings given")
    if not calibrate_on:
        raise ExperimentError("--reference needs --calibrate-on PATTERN,...")
    seeds = np.random.SeedSequence(seed).generate_state(len(paths))
    cohort = []
    names: set[str] = set()
    for k, path in enumerate(paths):
        recording = read_recording(path, require_angles=True, require_patterns=True)
        tests = (
            list(test_on) if test_on else [p for p in recording.patterns() if p not in calibrate_on]
        )
        if not tests:
            raise ExperimentError(f"{path}: no patterns left to test on")
        name = Path(path).stem
        if name.endswith("_angles"):
            name = name[: -len("_angles")]
        if name in names:
            name = f"{name}_{k + 1}"
        names.add(name)
        sensed = sense_recording(recording, int(seeds[k]), sensor_params)
        sensed.source = str(path)
        cohort.append(_cohort_subject(name, sensed, calibrate_on, tests, str(path)))
        if progress:
            progress(name)
    return cohort
