"""The paper's Table I: mean absolute joint-angle error per grasp and finger.

Each cell is the mean absolute error in degrees over a finger's three flexion joints (those both
files carry) and over the samples of that grasp's trials, whole trials or, with `final`, only the
last fraction of each trial's normalised time (the held grasp). The average column is the mean
of the finger cells; the average row the mean of the grasp rows, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from glovesim.data import Recording, normalised_time, read_recording
from glovesim.errors import DataFormatError, GlovesimError
from glovesim.joints import FINGERS, flexion_joints

__all__ = ["COLUMNS", "PAPER_TABLE_I", "ErrorTable", "score_files", "score_recordings"]

COLUMNS: tuple[str, ...] = (*FINGERS, "average")

# The paper's Table I (DG5, PIP-only sensors), degrees: rows grasp, columns COLUMNS.
PAPER_TABLE_I: dict[str, tuple[float, ...]] = {
    "power": (7.3, 12.0, 10.5, 12.5, 10.0, 10.5),
    "precision": (8.1, 9.2, 7.2, 7.0, 6.8, 7.7),
    "lateral": (9.4, 6.0, 8.8, 7.5, 10.5, 8.4),
    "extension": (9.8, 8.1, 11.0, 11.3, 9.0, 9.9),
    "tripod": (8.5, 8.5, 7.2, 11.6, 10.9, 9.3),
    "average": (8.6, 8.7, 8.9, 10.0, 9.4, 9.2),
}


@dataclass(frozen=True)
class ErrorTable:
    """rows[pattern][column] in degrees (NaN where a finger has no joint in both files)."""

    rows: dict[str, dict[str, float]]
    samples: dict[str, int]
    final: float | None

    @property
    def average(self) -> dict[str, float]:
        return {column: _nanmean([row[column] for row in self.rows.values()]) for column in COLUMNS}

    def to_dict(self) -> dict[str, Any]:
        def clean(value: float) -> float | None:
            return None if math.isnan(value) else round(value, 4)

        return {
            "unit": "degrees",
            "window": "whole trial" if self.final is None else f"final {self.final:g}",
            "columns": list(COLUMNS),
            "rows": {p: {c: clean(v) for c, v in row.items()} for p, row in self.rows.items()},
            "average": {c: clean(v) for c, v in self.average.items()},
            "samples": dict(self.samples),
        }

    def format(self, title: str | None = None) -> str:
        window = "whole trials" if self.final is None else f"last {self.final:.0%} of each trial"
        lines = [title or f"Mean absolute joint-angle error [degrees], {window}"]
        width = max(10, *(len(p) for p in self.rows)) + 1
        lines.append("grasp".ljust(width) + "".join(c.rjust(9) for c in COLUMNS))
        for pattern, row in [*self.rows.items(), ("average", self.average)]:
            cells = "".join(
                ("-" if math.isnan(row[c]) else f"{row[c]:.1f}").rjust(9) for c in COLUMNS
            )
            lines.append(pattern.ljust(width) + cells)
        return "\n".join(lines)


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.mean(finite)) if finite else math.nan


def _match_rows(reference: Recording, estimate: Recording) -> np.ndarray:
    """For each reference row, the estimate row with the same trial and time."""
    if (
        len(reference) == len(estimate)
        and np.array_equal(reference.trial, estimate.trial)
        and np.allclose(reference.t, estimate.t, rtol=0, atol=1e-6)
    ):
        return np.arange(len(reference))
    lookup = {
        (trial, round(float(t), 6)): i
        for i, (trial, t) in enumerate(zip(estimate.trial, estimate.t, strict=True))
    }
    matched = np.empty(len(reference), dtype=np.intp)
    for i, (trial, t) in enumerate(zip(reference.trial, reference.t, strict=True)):
        j = lookup.get((trial, round(float(t), 6)))
        if j is None:
            raise DataFormatError(
                estimate.source,
                f"no row for trial '{trial}' at t = {float(t):g} (reference row {i + 2})",
            )
        matched[i] = j
    return matched


def score_recordings(
    reference: Recording, estimate: Recording, final: float | None = None
) -> ErrorTable:
    """Table I for an estimate against its reference (rows: the reference's patterns)."""
    if final is not None and not (0.0 < final <= 1.0):
        raise GlovesimError(f"--final must be a fraction in (0, 1], not {final}")
    common = [j for j in reference.angle_names if j in estimate.angles]
    if not common:
        raise DataFormatError(
            estimate.source, "no angle column in common with the reference", row=1
        )
    matched = _match_rows(reference, estimate)
    keep = np.ones(len(reference), dtype=bool)
    if final is not None:
        for trial in reference.trials():
            tau = normalised_time(reference.t[trial.rows])
            keep[trial.rows] = tau >= 1.0 - final - 1e-12
    errors = {j: np.abs(estimate.angles[j][matched] - reference.angles[j]) for j in common}
    rows: dict[str, dict[str, float]] = {}
    samples: dict[str, int] = {}
    labels = np.array([p if p else "(none)" for p in reference.pattern], dtype=object)
    for pattern in dict.fromkeys(labels):
        mask = keep & (labels == pattern)
        row: dict[str, float] = {}
        for finger in FINGERS:
            joints = [j for j in flexion_joints(finger) if j in errors]
            if not joints:
                row[finger] = math.nan
                continue
            values = np.concatenate([errors[j][mask] for j in joints])
            values = values[np.isfinite(values)]
            row[finger] = float(values.mean()) if len(values) else math.nan
        row["average"] = _nanmean([row[f] for f in FINGERS])
        rows[str(pattern)] = row
        samples[str(pattern)] = int(mask.sum())
    return ErrorTable(rows=rows, samples=samples, final=final)


def score_files(
    reference_csv: str | Path, estimate_csv: str | Path, final: float | None = None
) -> ErrorTable:
    """`glovesim score`."""
    reference = read_recording(reference_csv, require_angles=True)
    estimate = read_recording(estimate_csv, require_angles=True)
    return score_recordings(reference, estimate, final)
