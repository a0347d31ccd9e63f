"""The paper's experiment end to end: calibrate per person, estimate the ADL grasps, score.

`run_cohort` fits every method under every protocol on a cohort (glovesim.experiment_cohorts:
subjects with calibration and test trials):
- per-subject: calibrated on the subject's own calibration set;
- cross-subject: calibrated on every *other* subject's calibration set pooled, the paper's
  "pre-experiment for an average user" (leave one subject out);
and scores each subject's test set twice, over whole trials and over the held grasp (the last
10% of normalised time), into an ExperimentResult (glovesim.experiment_result).
`run_experiment` is what `glovesim experiment` calls: build the cohort, run it, write the
report files (glovesim.experiment_report). The names of those modules that other code uses
are importable from here too.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from glovesim.calibration import estimate_recording, fit_estimator
from glovesim.data import Recording
from glovesim.estimators import ESTIMATORS, FitSettings, PopulationPrior
from glovesim.experiment_cohorts import (
    CohortSubject,
    check_cohort_size,
    reference_cohort,
    synthetic_cohort,
)
from glovesim.experiment_report import report_paths, write_report
from glovesim.experiment_result import (
    HELD_FRACTION,
    PHASES,
    PROTOCOLS,
    ExperimentError,
    ExperimentResult,
)
from glovesim.limits import MAX_TRIALS, check_count, check_seed
from glovesim.outputs import check_outputs
from glovesim.scoring import COLUMNS, score_recordings

if TYPE_CHECKING:
    from glovesim.glove.sensor_model import SensorModelParams

__all__ = [
    "HELD_FRACTION",
    "PHASES",
    "PRETRAIN_OTHERS",
    "PROTOCOLS",
    "CohortSubject",
    "ExperimentError",
    "ExperimentResult",
    "reference_cohort",
    "report_paths",
    "run_cohort",
    "run_experiment",
    "split_task_trials",
    "synthetic_cohort",
    "write_report",
]


PRETRAIN_OTHERS = "others"


def split_task_trials(test: Recording, per_pattern: int) -> tuple[Recording, Recording]:
    """(task trials, the rest): the first `per_pattern` trials of each test pattern become the
    user's own target-task trials (calibrate --task-trials); the rest are scored."""
    chosen = np.zeros(len(test), dtype=bool)
    taken: dict[str, int] = {}
    for trial in test.trials():
        if taken.get(trial.pattern, 0) < per_pattern:
            taken[trial.pattern] = taken.get(trial.pattern, 0) + 1
            chosen[trial.rows] = True
    for pattern in test.patterns():
        if not np.any(~chosen & (test.pattern == pattern)):
            raise ExperimentError(
                f"{test.source}: pattern '{pattern}' has no trial left to test after "
                f"{per_pattern} task trial(s)"
            )
    return test.select(chosen), test.select(~chosen)


def _population_priors(
    cohort: Sequence[CohortSubject], pretrain_on: str | Path, seed: int
) -> Callable[[int], PopulationPrior]:
    """The prior for subject k: pretrained on every other subject of the cohort (all their
    trials; "others", leave one subject out), or one prior file for everyone."""
    from glovesim.pretraining import PoolSubject, load_prior, pretrain

    if str(pretrain_on) != PRETRAIN_OTHERS:
        prior = load_prior(pretrain_on)
        return lambda k: prior
    if len(cohort) < 3:
        raise ExperimentError(
            "--pretrain-on others needs at least 3 subjects (a pool of 2 for each); give a "
            "PRIOR.json instead"
        )
    cache: dict[int, PopulationPrior] = {}

    def prior_for(k: int) -> PopulationPrior:
        if k not in cache:
            pool = [
                PoolSubject(other.name, Recording.concatenate([other.calibration, other.test]))
                for j, other in enumerate(cohort)
                if j != k
            ]
            cache[k] = pretrain(pool, cohort[k].calibration.patterns(), seed=seed)
        return cache[k]

    return prior_for


def run_cohort(
    cohort: Sequence[CohortSubject],
    methods: Sequence[str],
    protocols: Sequence[str] = PROTOCOLS,
    *,
    settings: FitSettings | None = None,
    source: str = "",
    progress: Callable[[str], None] | None = None,
    pretrain_on: str | Path = PRETRAIN_OTHERS,
    task_trials: int = 0,
    seed: int = 0,
) -> ExperimentResult:
    """Fit, estimate and score every (method, protocol, subject).

    The population method gets a prior pretrained on the other subjects (`pretrain_on`
    "others") or from a file. With `task_trials` K, the first K trials of each test pattern
    are taken out of the test set (every method is scored on the rest) and given to the
    methods that take target-task trials (population)."""
    settings = settings or FitSettings()
    check_count(task_trials, "--task-trials", low=0, high=MAX_TRIALS)
    unknown = [m for m in methods if m not in ESTIMATORS]
    if unknown:
        raise ExperimentError(
            f"unknown method(s) {', '.join(unknown)} (known: {', '.join(ESTIMATORS)})"
        )
    bad = [p for p in protocols if p not in PROTOCOLS]
    if bad:
        raise ExperimentError(
            f"unknown protocol(s) {', '.join(bad)} (known: {', '.join(PROTOCOLS)})"
        )
    if not cohort:
        raise ExperimentError("no subjects")
    if "cross-subject" in protocols and len(cohort) < 2:
        raise ExperimentError("the cross-subject protocol needs at least two subjects")
    # Pretrained before the task trials are taken out: they are other people's data to a pool.
    priors = _population_priors(cohort, pretrain_on, seed) if "population" in methods else None
    tasks: list[Recording | None] = [None] * len(cohort)
    if task_trials:
        split = [split_task_trials(subject.test, task_trials) for subject in cohort]
        tasks = [task for task, _ in split]
        cohort = [
            CohortSubject(subject.name, subject.calibration, rest)
            for subject, (_, rest) in zip(cohort, split, strict=True)
        ]
    grasps: list[str] = []
    for subject in cohort:
        for pattern in subject.test.patterns():
            if pattern not in grasps:
                grasps.append(pattern)
    cells: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for method in methods:
        cells[method] = {}
        for protocol in protocols:
            cells[method][protocol] = {
                phase: np.full((len(cohort), len(grasps), len(COLUMNS)), np.nan) for phase in PHASES
            }
            for k, subject in enumerate(cohort):
                if protocol == "per-subject":
                    calibration = subject.calibration
                else:
                    calibration = Recording.concatenate(
                        [other.calibration for j, other in enumerate(cohort) if j != k]
                    )
                    calibration.source = f"calibration trials of every subject but {subject.name}"
                if method == "population":
                    assert priors is not None
                    estimator = fit_estimator(
                        calibration, method, settings, prior=priors(k), task_trials=tasks[k]
                    )
                else:
                    estimator = fit_estimator(calibration, method, settings)
                estimate = estimate_recording(estimator, subject.test)
                for phase, final in PHASES.items():
                    table = score_recordings(subject.test, estimate, final)
                    for g, grasp in enumerate(grasps):
                        row = table.rows.get(grasp)
                        if row is not None:
                            cells[method][protocol][phase][k, g] = [row[c] for c in COLUMNS]
                if progress:
                    progress(f"{method} {protocol} {subject.name}")
    return ExperimentResult(
        subjects=[s.name for s in cohort],
        grasps=grasps,
        methods=list(methods),
        protocols=list(protocols),
        cells=cells,
        source=source,
    )


def _sensor_params(params: SensorModelParams | None) -> SensorModelParams:
    from glovesim.glove.sensor_model import SensorModelParams

    return params or SensorModelParams()


def _progress_bar(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, unit="step", leave=False, dynamic_ncols=True)


def run_experiment(
    outdir: str | Path,
    *,
    subjects: int = 10,
    seed: int = 0,
    trials: int = 4,
    methods: Sequence[str] = ("paper", "synergy"),
    protocol: str = "both",
    reference: Sequence[str | Path] | None = None,
    calibrate_on: Sequence[str] | None = None,
    test_on: Sequence[str] | None = None,
    settings: FitSettings | None = None,
    sensor_params: SensorModelParams | None = None,
    progress: bool = True,
    pretrain_on: str | Path = PRETRAIN_OTHERS,
    task_trials: int = 0,
) -> tuple[ExperimentResult, dict[str, Path]]:
    """`glovesim experiment`: build the cohort, run it, write the report."""
    protocols = PROTOCOLS if protocol == "both" else (protocol,)
    if protocol != "both" and protocol not in PROTOCOLS:
        raise ExperimentError(
            f"--protocol must be per-subject, cross-subject or both, not {protocol}"
        )
    methods = list(dict.fromkeys(methods))
    if not methods:
        raise ExperimentError("--methods names no method")
    unknown = [m for m in methods if m not in ESTIMATORS]
    if unknown:
        raise ExperimentError(
            f"unknown method(s) {', '.join(unknown)} (known: {', '.join(ESTIMATORS)})"
        )
    if reference and not calibrate_on:
        raise ExperimentError("--reference needs --calibrate-on PATTERN,...")
    if Path(outdir).exists() and not Path(outdir).is_dir():
        raise ExperimentError(f"{outdir}: exists and is not a directory")
    check_outputs(report_paths(outdir).values(), reference or ())
    check_seed(seed)
    if not reference:
        check_cohort_size(subjects, trials)  # before the progress bar shows
    count = len(reference) if reference else subjects
    if protocol == "both" and count == 1:
        # One subject has no others to pool: "both" means every protocol that applies.
        protocols = ("per-subject",)
    start = time.perf_counter()
    bar = _progress_bar(count + count * len(methods) * len(protocols), progress)

    def step(label: str) -> None:
        bar.set_description(label, refresh=False)
        bar.update(1)

    try:
        if reference:
            cohort = reference_cohort(
                reference,
                calibrate_on or [],
                test_on,
                seed=seed,
                sensor_params=sensor_params,
                progress=step,
            )
            source = "reference recordings: " + ", ".join(Path(p).name for p in reference)
            config: dict[str, Any] = {
                "reference": [str(p) for p in reference],
                "calibrate_on": list(calibrate_on or []),
                "test_on": list(test_on) if test_on else None,
                "seed": seed,
            }
        else:
            cohort = synthetic_cohort(
                subjects,
                seed,
                trials,
                calibration_patterns=calibrate_on,
                test_patterns=test_on,
                sensor_params=sensor_params,
                progress=step,
            )
            source = f"{subjects} synthetic subject(s), seed {seed}, {trials} trial(s) per pattern"
            config = {
                "subjects": subjects,
                "seed": seed,
                "trials": trials,
                "calibrate_on": list(calibrate_on) if calibrate_on else None,
                "test_on": list(test_on) if test_on else None,
            }
        result = run_cohort(
            cohort,
            methods,
            protocols,
            settings=settings,
            source=source,
            progress=step,
            pretrain_on=pretrain_on,
            task_trials=task_trials,
            seed=seed,
        )
    finally:
        bar.close()
    result.config = {
        **config,
        "methods": methods,
        "protocols": list(protocols),
        "settings": (settings or FitSettings()).to_dict(),
        "sensor_effects": list(_sensor_params(sensor_params).active_effects()),
        "calibration_patterns": cohort[0].calibration.patterns(),
        "pretrain_on": str(pretrain_on),
        "task_trials": task_trials,
    }
    result.seconds = time.perf_counter() - start
    return result, write_report(result, outdir)
