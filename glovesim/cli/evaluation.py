"""The evaluation family: a grid of grasp runs on local processes or Ray (`glovesim evaluate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from glovesim.cli._command import Command
from glovesim.cli._common import names, note, print_json
from glovesim.errors import GlovesimError

__all__ = ["COMMANDS"]


def _evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO|DIR",
        help="scenario files, or folders of them (their *.toml, as `glovesim run` reads them)",
    )
    parser.add_argument(
        "--subjects",
        metavar="N|s01,s02",
        help="replace each scenario's subject with the synthetic people s01..sNN, or these",
    )
    parser.add_argument(
        "--seeds", metavar="1,2,3", help="replace each scenario's seed with each of these"
    )
    parser.add_argument(
        "--methods",
        metavar="paper,synergy",
        help="run glove-driven scenarios with each of these estimators (reference-angle "
        "scenarios ignore it)",
    )
    parser.add_argument(
        "--perturb",
        metavar="SPEC",
        help="draw per run: wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1 "
        "(any subset; docs/evaluate.md)",
    )
    parser.add_argument(
        "--draws",
        type=int,
        default=1,
        metavar="N",
        help="perturbation draws per cell (default 1; needs --perturb)",
    )
    parser.add_argument(
        "--timestep", type=float, metavar="S", help="replace every scenario's physics step (s)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="local worker processes (default: the machine's cores); with Ray, the local Ray's "
        "CPUs, or on a cluster (--address) at most N tasks at once",
    )
    parser.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="where runs execute"
    )
    parser.add_argument(
        "--address", metavar="ADDR", help="a running Ray cluster (ray.init(address=ADDR))"
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="RESULTS_DIR", help="folder for the results"
    )
    parser.add_argument(
        "--resume", action="store_true", help="skip the runs RESULTS_DIR/runs.csv already holds"
    )
    parser.add_argument("--json", action="store_true", help="print summary.json on stdout")
    parser.add_argument(
        "--allow-outside",
        action="store_true",
        help="let the scenarios read files outside their folder and the packaged assets",
    )


def _subjects(text: str | None) -> int | list[str] | None:
    if text is None:
        return None
    if text.strip().isdigit():
        return int(text)
    return names(text) or []


def _seeds(text: str | None) -> list[int] | None:
    values = names(text)
    if values is None:
        return None
    try:
        return [int(value) for value in values]
    except ValueError:
        raise GlovesimError(f"--seeds: '{text}' is not a comma list of integers") from None


def _evaluate(args: argparse.Namespace) -> int:
    from glovesim.evaluation import build_grid, evaluate
    from glovesim.evaluation_summary import format_summary

    grid = build_grid(
        args.scenarios,
        subjects=_subjects(args.subjects),
        seeds=_seeds(args.seeds),
        methods=names(args.methods),
        perturb=args.perturb,
        draws=args.draws,
        timestep_s=args.timestep,
        allow_outside=args.allow_outside,
    )
    summary = evaluate(
        grid,
        args.output,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        resume=args.resume,
    )
    if args.json:
        print_json(summary)
    else:
        print(format_summary(summary), end="")
    note(f"wrote {Path(args.output) / 'runs.csv'} and summary.json, summary.md, summary.png")
    return 0


COMMANDS: list[Command] = [
    Command(
        "evaluate",
        "run a grid of scenarios x subjects x seeds x methods x perturbations: success rates",
        _evaluate_arguments,
        _evaluate,
        # -o is a folder: evaluate checks the files it writes there against the scenarios'.
        inputs=("scenarios",),
    ),
]
