"""The experiment's report files: table.md, table.csv, heatmap.png and summary.json.

`write_report` writes the Table I layout (per grasp and finger, mean and standard deviation
across subjects) as Markdown and CSV beside the paper's own Table I, a heatmap, and the JSON
summary (ExperimentResult.to_dict), each atomically and only after all of them rendered.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from glovesim.atomic import atomic_path, atomic_write
from glovesim.experiment_result import (
    HELD_FRACTION,
    PHASE_TITLES,
    PHASES,
    ExperimentError,
    ExperimentResult,
    format_cell,
    nanmean,
)
from glovesim.outputs import os_error_text
from glovesim.scoring import COLUMNS, PAPER_TABLE_I

__all__ = ["format_csv", "format_markdown", "plot_heatmap", "report_paths", "write_report"]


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
                row.append(format_cell(mean[-1, -1], std[-1, -1]))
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
                    [grasp, *(format_cell(mean[i, j], std[i, j]) for j in range(len(COLUMNS)))]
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
                        np.isfinite(nanmean(values, axis=1)).sum(axis=0)[None, :],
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
