"""The `glovesim` command line: thin, one function per command, one module per command family.

Each command is a pair: `_<name>_arguments(parser)` declares its arguments and `_<name>(args)`
calls one library function and prints its result. Heavy imports (MuJoCo, pyserial) happen
inside the command that needs them, so `glovesim estimate` starts fast. The families:
estimation (calibrate, estimate, score), synthetic (synth, sense, experiment), glove (emulate,
record, teleop), simulation (run, scenarios), evaluation (evaluate), importing (import).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import zipfile
from collections.abc import Iterator, Sequence

from glovesim import __version__
from glovesim.cli import estimation, evaluation, glove, importing, simulation, synthetic
from glovesim.cli._command import Command
from glovesim.errors import GlovesimError
from glovesim.outputs import check_outputs, os_error_text

__all__ = ["COMMANDS", "Terminated", "build_parser", "main"]

# The order of `glovesim --help`: the data flow, from glove data to the simulated hand.
COMMANDS: list[Command] = [
    *estimation.COMMANDS,
    *synthetic.COMMANDS,
    *glove.COMMANDS,
    *simulation.COMMANDS,
    *evaluation.COMMANDS,
    *importing.COMMANDS,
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
        child.set_defaults(_command=command)
    return parser


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived. A BaseException like KeyboardInterrupt, so that every
    `with` and `finally` on the way out runs: temporary files are removed, ports closed."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """SIGTERM and SIGHUP raise Terminated while a command runs (only in the main thread)."""
    wanted = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    try:
        previous = {signum: signal.signal(signum, _terminate) for signum in wanted}
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _run_command(command: Command, args: argparse.Namespace) -> int:
    check_outputs(command.files(args, command.outputs), command.files(args, command.inputs))
    return int(command.run(args) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    name = f"glovesim {args.command}"

    def fail(message: str) -> int:
        print(f"{name}: error: {' '.join(message.split())}", file=sys.stderr)
        return 2

    try:
        with _signals_raise():
            return _run_command(args._command, args)
    except GlovesimError as error:
        return fail(str(error))
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except Terminated as stop:
        print(f"{name}: terminated by {signal.Signals(stop.signum).name}", file=sys.stderr)
        return 128 + stop.signum
    except BrokenPipeError:
        return 0
    # Last resort: each of these is caught where it can happen with a better message; one
    # that slips through is still the user's input or system, not a reason for a traceback.
    except OSError as error:
        where = error.filename if error.filename is not None else "input/output"
        return fail(f"{where}: {os_error_text(error)}")
    except RecursionError:
        return fail("an input is nested too deeply to read")
    except MemoryError:
        return fail("not enough memory for this input (see the limits in docs/files.md)")
    except (OverflowError, ValueError) as error:
        return fail(f"invalid value: {error}")
    except zipfile.BadZipFile as error:  # a file named .npz that is not one
        return fail(f"not a readable .npz file: {error}")


if __name__ == "__main__":
    raise SystemExit(main())
