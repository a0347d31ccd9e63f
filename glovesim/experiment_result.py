"""What the paper's experiment produces: errors per method, protocol, phase, subject and grasp.

`ExperimentResult` holds the scored cells and reduces them to the Table I layout (mean and
standard deviation across subjects, with the paper's average row and column), to summary lines
and to the JSON summary. The scoring phases (whole trial, held grasp) and the protocols are
named here, so the run (glovesim.experiment) and the report files (glovesim.experiment_report)
use one vocabulary.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from glovesim.errors import GlovesimError
from glovesim.scoring import COLUMNS, PAPER_TABLE_I

__all__ = [
    "HELD_FRACTION",
    "PHASES",
    "PHASE_TITLES",
    "PROTOCOLS",
    "ExperimentError",
    "ExperimentResult",
    "format_cell",
    "nanmean",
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
            per_subject = np.concatenate([values, nanmean(values, axis=1)[:, None, :]], axis=1)
            mean = nanmean(per_subject, axis=0)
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
                    parts.append(f"{PHASE_TITLES[phase]} {format_cell(mean[-1, -1], std[-1, -1])}")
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
                            s: _clean(float(nanmean(values[k, :, -1], axis=0)))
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


def nanmean(values: np.ndarray, axis: int) -> np.ndarray:
    finite = np.isfinite(values)
    count = finite.sum(axis=axis)
    total = np.where(finite, values, 0.0).sum(axis=axis)
    with np.errstate(all="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _nanstd(values: np.ndarray, axis: int) -> np.ndarray:
    mean = np.expand_dims(nanmean(values, axis), axis)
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


def format_cell(mean: float, std: float) -> str:
    if not math.isfinite(mean):
        return "-"
    return f"{mean:.1f} ± {std:.1f}"
