"""The summary of an evaluation: success rate per grasp x method with its Wilson interval and
the other metrics' medians, as summary.json, summary.md and a plot (summary.png).

Computed from runs.csv rows alone, sorted (grasps in the ADL order, then methods by name), so
it does not depend on the order the runs finished in.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from glovesim.atomic import atomic_path, atomic_write
from glovesim.evaluation import IDENTITY_COLUMNS
from glovesim.sim.perturbation import PERTURBATION_COLUMNS

__all__ = [
    "REFERENCE_METHOD",
    "SUMMARY_FILES",
    "format_summary",
    "plot_summary",
    "summarize",
    "wilson_interval",
    "write_summary",
]

SUMMARY_FILES: tuple[str, ...] = ("summary.json", "summary.md", "summary.png")
# How a run driven by reference angles (no estimator) is listed among the methods.
REFERENCE_METHOD = "reference"
# The two-sided 95 % normal quantile.
_Z95 = 1.959963984540054
# Columns that are neither metrics nor outcomes: no medians for them.
_NOT_METRICS = (*IDENTITY_COLUMNS, "success", "reason", *PERTURBATION_COLUMNS)


def wilson_interval(successes: int, trials: int, z: float = _Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default); (0, 1) for no
    trials. Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n
    successes."""
    if trials <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= trials:
        raise ValueError(f"{successes} successes out of {trials} trials")
    p = successes / trials
    z2 = z * z
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = z / (1 + z2 / trials) * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials))
    return max(0.0, centre - half), min(1.0, centre + half)


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _grasp_order(grasp: str) -> tuple[int, str]:
    from glovesim.subjects import ADL_GRASPS

    return (ADL_GRASPS.index(grasp) if grasp in ADL_GRASPS else len(ADL_GRASPS), grasp)


def summarize(
    header: Sequence[str], rows: Sequence[dict[str, str]], settings: dict[str, Any]
) -> dict[str, Any]:
    """summary.json's content for these runs.csv rows."""
    metrics = [c for c in header if c not in _NOT_METRICS]
    groups: dict[tuple[str, str], list[dict[str, str]]] = {}
    for row in rows:
        method = row["method"] or REFERENCE_METHOD
        groups.setdefault((row["grasp"], method), []).append(row)
    out = []
    for grasp, method in sorted(groups, key=lambda g: (_grasp_order(g[0]), g[1])):
        members = groups[(grasp, method)]
        successes = sum(row["success"] == "true" for row in members)
        low, high = wilson_interval(successes, len(members))
        medians: dict[str, float | None] = {}
        for column in metrics:
            values = np.array([_number(row[column]) for row in members])
            values = values[np.isfinite(values)]
            medians[column] = round(float(np.median(values)), 6) if len(values) else None
        out.append(
            {
                "grasp": grasp,
                "method": method,
                "scenarios": sorted({row["scenario"] for row in members}),
                "runs": len(members),
                "successes": successes,
                "success_rate": round(successes / len(members), 6),
                "wilson95": [round(low, 6), round(high, 6)],
                "median": medians,
            }
        )
    total = sum(row["success"] == "true" for row in rows)
    return {
        "runs": len(rows),
        "successes": total,
        "success_rate": round(total / len(rows), 6) if rows else None,
        "grid": settings,
        "groups": out,
    }


def format_summary(summary: dict[str, Any]) -> str:
    """summary.md: the success-rate table, with the main metrics' medians."""
    lines = [
        "# Evaluation summary",
        "",
        f"{summary['runs']} runs, {summary['successes']} succeeded."
        + (f" Perturbation: `{summary['grid']['perturb']}`." if summary["grid"]["perturb"] else ""),
        "",
        "| grasp | method | runs | success | rate | 95 % Wilson | lift cm | slip mm | pen. mm |",
        "|---|---|---:|---:|---:|---|---:|---:|---:|",
    ]

    def median(group: dict[str, Any], column: str, scale: float, digits: int) -> str:
        value = group["median"].get(column)
        return "-" if value is None else f"{value * scale:.{digits}f}"

    for group in summary["groups"]:
        low, high = group["wilson95"]
        lines.append(
            f"| {group['grasp']} | {group['method']} | {group['runs']} | {group['successes']} | "
            f"{100 * group['success_rate']:.0f} % | {100 * low:.0f}-{100 * high:.0f} % | "
            f"{median(group, 'lift_m', 100, 1)} | {median(group, 'slip_mm', 1, 1)} | "
            f"{median(group, 'max_penetration_mm', 1, 2)} |"
        )
    lines += [
        "",
        "Medians over all runs of a group (failed ones too); every column is in summary.json.",
    ]
    return "\n".join(lines) + "\n"


def plot_summary(summary: dict[str, Any], path: str | Path) -> None:
    """Success rate per grasp (groups of bars) and method (bars), with Wilson 95 % bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = summary["groups"]
    grasps = list(dict.fromkeys(g["grasp"] for g in groups))
    methods = sorted({g["method"] for g in groups})
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(1.2 + 1.3 * max(1, len(grasps)), 3.4), layout="constrained")
    for k, method in enumerate(methods):
        xs, rates, lows, highs = [], [], [], []
        for i, grasp in enumerate(grasps):
            for group in groups:
                if group["grasp"] == grasp and group["method"] == method:
                    xs.append(i - 0.4 + width * (k + 0.5))
                    rates.append(group["success_rate"])
                    lows.append(group["success_rate"] - group["wilson95"][0])
                    highs.append(group["wilson95"][1] - group["success_rate"])
        ax.bar(xs, rates, width * 0.9, yerr=[lows, highs], capsize=3, label=method)
    ax.set_xticks(range(len(grasps)), grasps)
    ax.set_ylim(0.0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(f"{summary['runs']} runs, Wilson 95 % intervals", fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def write_summary(
    results_dir: str | Path,
    header: Sequence[str],
    rows: Sequence[dict[str, str]],
    settings: dict[str, Any],
) -> dict[str, Any]:
    """Write summary.json, summary.md and summary.png (each atomically); return the summary."""
    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(header, rows, settings)
    with atomic_write(results_dir / "summary.json") as handle:
        json.dump(summary, handle, indent=2)
        handle.write("\n")
    with atomic_write(results_dir / "summary.md") as handle:
        handle.write(format_summary(summary))
    plot_summary(summary, results_dir / "summary.png")
    return summary
