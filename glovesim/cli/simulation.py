"""The simulation family: run grasp scenarios headless; list the packaged ones."""

from __future__ import annotations

import argparse

from glovesim.cli._command import Command
from glovesim.cli._common import note, print_json

__all__ = ["COMMANDS"]


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a scenario file, a folder of them, or a packaged scenario by name "
        "(power, paper/power, paper: see `glovesim scenarios`)",
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--render",
        metavar="PICTURE.png|VIDEO.mp4",
        help="write a picture of the held grasp or a video of the run (one scenario only)",
    )
    parser.add_argument(
        "--allow-outside",
        action="store_true",
        help="let the scenario read files outside its folder and the packaged assets",
    )


def _run(args: argparse.Namespace) -> int:
    from glovesim.sim.runner import format_table, run_path

    results = run_path(args.scenario, render=args.render, allow_outside=args.allow_outside)
    if args.json:
        payload = [r.to_dict() for r in results]
        print_json(payload[0] if len(payload) == 1 and not _is_dir(args.scenario) else payload)
    else:
        print(format_table(results))
    if args.render:
        note(f"wrote {args.render}")
    return 0 if all(r.success for r in results) else 1


def _is_dir(path: str) -> bool:
    from pathlib import Path

    return Path(path).is_dir()


def _scenarios_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the list as JSON")


def _scenarios(args: argparse.Namespace) -> int:
    from glovesim.sim.catalog import format_catalog, list_scenarios

    entries = list_scenarios()
    if args.json:
        print_json([entry.to_dict() for entry in entries])
    else:
        print(format_catalog(entries))
    return 0


COMMANDS: list[Command] = [
    Command(
        "run",
        "run grasp scenarios headless: success, lift, slip, penetration",
        _run_arguments,
        _run,
        inputs=("scenario",),
        outputs=("render",),
    ),
    Command(
        "scenarios",
        "list the packaged scenarios (name, grasp, source, description) for `glovesim run NAME`",
        _scenarios_arguments,
        _scenarios,
    ),
]
