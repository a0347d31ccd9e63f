"""One command of the `glovesim` command line: its name, help, arguments and body.

`inputs` and `outputs` name the argument destinations (argparse `dest`) holding files the
command reads and writes; before the body runs, the command line refuses an output that is the
same file as an input (glovesim.outputs.check_outputs). A command with an `-o` must list it."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Command"]


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def files(self, args: argparse.Namespace, names: tuple[str, ...]) -> list[str]:
        """The paths in the named arguments (lists flattened, options not given skipped)."""
        paths: list[str] = []
        for name in names:
            value = getattr(args, name, None)
            if isinstance(value, list | tuple):
                paths += [str(v) for v in value if v is not None]
            elif value is not None:
                paths.append(str(value))
        return paths
