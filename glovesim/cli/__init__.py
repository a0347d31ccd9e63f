"""The `glovesim` command line: thin, one function per command, one module per command family.

Each command is a pair: `_<name>_arguments(parser)` declares its arguments and `_<name>(args)`
calls one library function and prints its result. Heavy imports (MuJoCo, pyserial) happen
inside the command that needs them, so `glovesim estimate` starts fast. The families:
estimation (calibrate, estimate, score), synthetic (synth, sense, experiment), glove (emulate,
record, teleop), simulation (run, scenarios), evaluation (evaluate).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from glovesim import __version__
from glovesim.cli import estimation, evaluation, glove, simulation, synthetic
from glovesim.cli._command import Command
from glovesim.errors import GlovesimError

__all__ = ["COMMANDS", "build_parser", "main"]

# The order of `glovesim --help`: the data flow, from glove data to the simulated hand.
COMMANDS: list[Command] = [
    *estimation.COMMANDS,
    *synthetic.COMMANDS,
    *glove.COMMANDS,
    *simulation.COMMANDS,
    *evaluation.COMMANDS,
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="glovesim",
        description="A testbed for cheap data gloves: DG5 VHand -> joint-angle estimator -> "
        "MuJoCo hand.",
    )
    parser.add_argument("--version", action="version", version=f"glovesim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        child = sub.add_parser(command.name, help=command.help, description=command.help)
        command.arguments(child)
        child.set_defaults(_run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except GlovesimError as error:
        print(f"glovesim {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"glovesim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
