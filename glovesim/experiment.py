"""The paper's experiment end to end: calibrate per person, estimate the ADL grasps, score.

A *cohort* is a list of subjects, each with a calibration set (the representative patterns,
sensors and reference angles) and a test set (the grasps to score). It comes either from
synthetic subjects (`synthetic_cohort`: `glovesim.synth`, the subjects and the DG5 sensor
model) or from reference recordings that carry angles only (`reference_cohort`: the DG5 model
is applied on top, then each subject's patterns are split into calibration and test).

`run_cohort` fits every method under every protocol:
- per-subject: calibrated on the subject's own calibration set;
- cross-subject: calibrated on every *other* subject's calibration set pooled, the paper's
  "pre-experiment for an average user" (leave one subject out);
and scores each subject's test set twice, over whole trials and over the held grasp (the last
10% of normalised time). `write_report` writes the Table I layout (per grasp and finger, mean
and standard deviation across subjects) as Markdown and CSV beside the paper's own Table I, a
heatmap, and a JSON summary, all atomically. `run_experiment` is what `glovesim experiment`
calls.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from glovesim.atomic import atomic_path, atomic_write
from glovesim.calibration import estimate_recording, fit_estimator
from glovesim.data import Recording, read_recording
from glovesim.errors import GlovesimError
from glovesim.estimators import ESTIMATORS, FitSettings, PopulationPrior
from glovesim.limits import MAX_COHORT, MAX_TRIALS, check_count, check_seed
from glovesim.outputs import check_outputs, os_error_text
from glovesim.scoring import COLUMNS, PAPER_TABLE_I, score_recordings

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

# The held grasp: the paper compares "the average of estimated joint angles" with the true ones
# once the hand has closed; glovesim scores the last 10% of each trial's normalised time.
HELD_FRACTION = 0.1
PHASES: dict[str, float | None] = {"whole": None, "held": HELD_FRACTION}
PHASE_TITLES = {"whole": "whole trial", "held": f"held grasp (final {HELD_FRACTION:.0%})"}
PROTOCOLS: tuple[str, ...] = ("per-subject", "cross-subject")


class ExperimentError(GlovesimError):
    """The experiment's inputs cannot make an experiment (options, subjects, patterns)."""


@dataclass
class CohortSubject:
    """One person: calibration trials and test trials, both with sensors and angles."""

    name: str
    calibration: Recording
    test: Recording


@dataclass
class ExperimentResult:
    """cells[method][protocol][phase]: (subjects, grasps, len(COLUMNS)) errors in degrees."""

    subjects: list[str]
    grasps: list[str]
    methods: list[str]
    protocols: list[str]
    cells: dict[str, dict[str, dict[str, np.ndarray]]]
    source: str
    config: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def table(self, method: str, protocol: str, phase: str) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std across subjects, (grasps + 1, len(COLUMNS)): the last row is the
        average row (each subject's mean over grasps, then mean and std across subjects)."""
        values = self.cells[method][protocol][phase]
        with np.errstate(all="ignore"):
            per_subject = np.concatenate([values, _nanmean(values, axis=1)[:, None, :]], axis=1)
            mean = _nanmean(per_subject, axis=0)
            std = _nanstd(per_subject, axis=0)
        return mean, std

    def average(self, method: str, protocol: str, phase: str) -> float:
        """The table's overall average (bottom-right cell)."""
        return float(self.table(method, protocol, phase)[0][-1, -1])

    def summary_lines(self) -> list[str]:
        """The overall averages, one line per method and protocol."""
        lines = [f"{self.source}: mean absolute error [deg], mean ± std across subjects"]
        width = max(len(m) for m in self.methods)
        for method in self.methods:
            for protocol in self.protocols:
                parts = []
                for phase in PHASES:
                    mean, std = self.table(method, protocol, phase)
                    parts.append(f"{PHASE_TITLES[phase]} {_cell(mean[-1, -1], std[-1, -1])}")
                lines.append(f"  {method.ljust(width)}  {protocol:13s}  " + ";  ".join(parts))
        paper = PAPER_TABLE_I["average"][-1]
        lines.append(f"  (the paper's Table I average, held grasp: {paper:.1f})")
        return lines

    def to_dict(self) -> dict[str, Any]:
        results: dict[str, Any] = {}
        for method in self.methods:
            results[method] = {}
            for protocol in self.protocols:
                results[method][protocol] = {}
                for phase in PHASES:
                    mean, std = self.table(method, protocol, phase)
                    rows = [*self.grasps, "average"]
                    values = self.cells[method][protocol][phase]
                    results[method][protocol][phase] = {
                        "average": _clean(mean[-1, -1]),
                        "mean": _rows_dict(rows, mean),
                        "std": _rows_dict(rows, std),
                        "per_subject_average": {
                            s: _clean(float(_nanmean(values[k, :, -1], axis=0)))
                            for k, s in enumerate(self.subjects)
                        },
                        "per_subject": {
                            s: _rows_dict(self.grasps, values[k])
                            for k, s in enumerate(self.subjects)
                        },
                    }
        paper = {g: dict(zip(COLUMNS, row, strict=True)) for g, row in PAPER_TABLE_I.items()}
        return {
            "experiment": "glovesim Table I",
            "source": self.source,
            "unit": "degrees",
            "cell": "mean absolute error of the finger's three flexion joints",
            "phases": {k: PHASE_TITLES[k] for k in PHASES},
            "columns": list(COLUMNS),
            "grasps": list(self.grasps),
            "subjects": list(self.subjects),
            "methods": list(self.methods),
            "protocols": list(self.protocols),
            "config": self.config,
            "results": results,
            "paper_table_i": paper,
        }


def _nanmean(values: np.ndarray, axis: int) -> np.ndarray:
    finite = np.isfinite(values)
    count = finite.sum(axis=axis)
    total = np.where(finite, values, 0.0).sum(axis=axis)
    with np.errstate(all="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _nanstd(values: np.ndarray, axis: int) -> np.ndarray:
    mean = np.expand_dims(_nanmean(values, axis), axis)
    finite = np.isfinite(values)
    count = finite.sum(axis=axis)
    dev = np.where(finite, (values - mean) ** 2, 0.0).sum(axis=axis)
    with np.errstate(all="ignore"):
        # Sample standard deviation across subjects; a single subject has no spread (0).
        return np.where(count > 1, np.sqrt(dev / np.maximum(count - 1, 1)), 0.0)


def _clean(value: float) -> float | None:
    return None if not math.isfinite(value) else round(float(value), 4)


def _rows_dict(rows: Sequence[str], matrix: np.ndarray) -> dict[str, dict[str, float | None]]:
    return {
        r: {c: _clean(float(matrix[i, j])) for j, c in enumerate(COLUMNS)}
        for i, r in enumerate(rows)
    }


# --- cohorts ----------------------------------------------------------------------------------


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


def _check_cohort_size(subjects: int, trials: int) -> None:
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

    _check_cohort_size(subjects, trials)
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


# --- running ----------------------------------------------------------------------------------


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


# --- the report -------------------------------------------------------------------------------


def _cell(mean: float, std: float) -> str:
    if not math.isfinite(mean):
        return "-"
    return f"{mean:.1f} ± {std:.1f}"


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def format_markdown(result: ExperimentResult) -> str:
    """Table I per method, protocol and phase, the paper's Table I, and a summary."""
    n = len(result.subjects)
    out = [
        "# glovesim: the paper's Table I",
        "",
        f"Source: {result.source}. Subjects: {n} ({', '.join(result.subjects)}).",
        "Cell: mean absolute error [degrees] of the finger's three flexion joints, "
        f"mean ± standard deviation across the {n} subject(s).",
        f"Held grasp: the final {HELD_FRACTION:.0%} of each trial's normalised time.",
        "Protocols: per-subject = calibrated on the subject's own calibration trials; "
        "cross-subject = calibrated on all other subjects pooled (the paper's average user).",
        "",
        "## Summary: overall average error [degrees]",
        "",
    ]
    header = ["method", *(f"{p}, {PHASE_TITLES[ph]}" for p in result.protocols for ph in PHASES)]
    rows = []
    for method in result.methods:
        row = [method]
        for protocol in result.protocols:
            for phase in PHASES:
                mean, std = result.table(method, protocol, phase)
                row.append(_cell(mean[-1, -1], std[-1, -1]))
        rows.append(row)
    rows.append(["paper, Table I (held)", *["-"] * (len(header) - 1)])
    rows[-1][1:] = [
        f"{PAPER_TABLE_I['average'][-1]:.1f}" if ph == "held" else "-"
        for _ in result.protocols
        for ph in PHASES
    ]
    out += _markdown_table(header, rows)
    for phase in PHASES:
        for protocol in result.protocols:
            for method in result.methods:
                mean, std = result.table(method, protocol, phase)
                out += ["", f"## {method}, {protocol}, {PHASE_TITLES[phase]}", ""]
                body = [
                    [grasp, *(_cell(mean[i, j], std[i, j]) for j in range(len(COLUMNS)))]
                    for i, grasp in enumerate([*result.grasps, "average"])
                ]
                out += _markdown_table(["grasp", *COLUMNS], body)
    out += ["", "## The paper's Table I (DG5, PIP-only sensors, its subjects)", ""]
    body = [[g, *(f"{v:.1f}" for v in row)] for g, row in PAPER_TABLE_I.items()]
    out += _markdown_table(["grasp", *COLUMNS], body)
    return "\n".join(out) + "\n"


def format_csv(result: ExperimentResult) -> str:
    """Long form: one row per method, protocol, phase, grasp, column; the paper's value beside."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        ["method", "protocol", "phase", "grasp", "finger", "mean", "std", "subjects", "paper"]
    )
    for method in result.methods:
        for protocol in result.protocols:
            for phase in PHASES:
                mean, std = result.table(method, protocol, phase)
                values = result.cells[method][protocol][phase]
                counts = np.concatenate(
                    [
                        np.isfinite(values).sum(axis=0),
                        np.isfinite(_nanmean(values, axis=1)).sum(axis=0)[None, :],
                    ]
                )
                for i, grasp in enumerate([*result.grasps, "average"]):
                    paper_row = PAPER_TABLE_I.get(grasp)
                    for j, column in enumerate(COLUMNS):
                        paper = "" if paper_row is None else f"{paper_row[j]:.1f}"
                        writer.writerow(
                            [
                                method,
                                protocol,
                                phase,
                                grasp,
                                column,
                                "" if not math.isfinite(mean[i, j]) else f"{mean[i, j]:.4f}",
                                "" if not math.isfinite(std[i, j]) else f"{std[i, j]:.4f}",
                                int(counts[i, j]),
                                paper,
                            ]
                        )
    return buffer.getvalue()


def plot_heatmap(result: ExperimentResult, path: str | Path) -> None:
    """One panel per method and protocol (held grasp on top, whole trial below) and the
    paper's Table I, on one colour scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(m, p) for m in result.methods for p in result.protocols]
    tables = {(m, p, ph): result.table(m, p, ph)[0] for m, p in panels for ph in PHASES}
    paper = np.array(list(PAPER_TABLE_I.values()))
    finite = [t[np.isfinite(t)] for t in tables.values()] + [paper.ravel()]
    vmax = max(float(np.max(v)) for v in finite if len(v))
    columns = len(panels) + 1
    height = 0.42 * (len(result.grasps) + 1) + 1.3
    fig, axes = plt.subplots(
        2,
        columns,
        figsize=(2.6 * columns + 1.6, 2 * height),
        squeeze=False,
        layout="constrained",
    )
    labels = [c if c == "average" else c[:1].upper() for c in COLUMNS]
    labels = ["avg" if c == "average" else c for c in labels]
    image = None
    for r, phase in enumerate(("held", "whole")):
        for c in range(columns):
            ax = axes[r][c]
            if c < len(panels):
                method, protocol = panels[c]
                data = tables[(method, protocol, phase)]
                rows = [*result.grasps, "average"]
                title = f"{method}, {protocol}\n{PHASE_TITLES[phase]}"
            elif phase == "held":
                data, rows, title = paper, list(PAPER_TABLE_I), "the paper's Table I\n(held grasp)"
            else:
                ax.axis("off")
                continue
            image = ax.imshow(data, cmap="viridis", vmin=0.0, vmax=vmax, aspect="auto")
            ax.set_xticks(range(len(COLUMNS)), labels, fontsize=7)
            ax.set_yticks(range(len(rows)), rows if c in (0, len(panels)) else [], fontsize=7)
            ax.set_title(title, fontsize=8)
            for i in range(data.shape[0]):
                for j in range(data.shape[1]):
                    if math.isfinite(data[i, j]):
                        ax.text(
                            j,
                            i,
                            f"{data[i, j]:.1f}",
                            ha="center",
                            va="center",
                            fontsize=6,
                            color="white" if data[i, j] < 0.6 * vmax else "black",
                        )
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.6, label="mean abs. error [deg]")
    fig.suptitle(f"Table I, {result.source}", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def report_paths(outdir: str | Path) -> dict[str, Path]:
    """The files of a report in `outdir`: table.md, table.csv, heatmap.png, summary.json."""
    outdir = Path(outdir)
    return {
        "markdown": outdir / "table.md",
        "csv": outdir / "table.csv",
        "heatmap": outdir / "heatmap.png",
        "summary": outdir / "summary.json",
    }


def write_report(result: ExperimentResult, outdir: str | Path) -> dict[str, Path]:
    """table.md, table.csv, heatmap.png and summary.json in `outdir`, each written atomically."""
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise ExperimentError(f"{outdir}: exists and is not a directory")
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ExperimentError(f"{outdir}: cannot make the folder: {os_error_text(error)}") from None
    paths = report_paths(outdir)
    # Render everything before writing anything, so a failure leaves no half report behind.
    markdown, table_csv = format_markdown(result), format_csv(result)
    summary = json.dumps(result.to_dict(), indent=1, allow_nan=False) + "\n"
    plot_heatmap(result, paths["heatmap"])
    with atomic_write(paths["markdown"]) as handle:
        handle.write(markdown)
    with atomic_write(paths["csv"]) as handle:
        handle.write(table_csv)
    with atomic_write(paths["summary"]) as handle:
        handle.write(summary)
    return paths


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
        _check_cohort_size(subjects, trials)  # before the progress bar shows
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
