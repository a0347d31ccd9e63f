"""Helpers shared by the command families: JSON and notes on the terminal, the glove's and the
sensor model's common flags."""

from __future__ import annotations

import argparse
import json
import sys

from glovesim.errors import GlovesimError

__all__ = [
    "glove_arguments",
    "names",
    "note",
    "print_json",
    "reader_settings",
    "sensor_model_arguments",
]


def print_json(payload: object) -> None:
    json.dump(payload, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


def note(message: str) -> None:
    print(message, file=sys.stderr)


def names(text: str | None) -> list[str] | None:
    """A comma list (empty items dropped), or None."""
    if text is None:
        return None
    return [name.strip() for name in text.split(",") if name.strip()]


def sensor_model_arguments(parser: argparse.ArgumentParser) -> None:
    from glovesim.glove.sensor_model import EFFECTS

    parser.add_argument(
        "--sensor-model",
        default="default",
        choices=("default", "ideal"),
        help="the synthetic DG5: default (every effect on, realistic) or ideal (a noiseless "
        "linear sensor of the joint under the strip)",
    )
    parser.add_argument(
        "--without",
        default=None,
        metavar="EFFECT[,EFFECT...]",
        help=f"turn these sensor effects off: {', '.join(EFFECTS)}",
    )


def glove_arguments(parser: argparse._ActionsContainer, *, mode: bool = False) -> None:
    parser.add_argument(
        "--port",
        metavar="PORT",
        help="serial port of the DG5 (/dev/ttyUSB0, COM3, an emulator's pty); 'auto' or "
        "omitted: look for it",
    )
    parser.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")
    parser.add_argument(
        "--channels",
        metavar="MAP",
        help="wire channel of each finger, thumb first ('0,1,2,3,4', the default, or "
        "'thumb=4,index=3,...'): the DG5 does not document its order",
    )
    parser.add_argument(
        "--hand",
        choices=("right", "left"),
        default="right",
        help="which hand the glove is for (default right)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=2.0,
        metavar="S",
        help="give up after S seconds without a frame (default 2)",
    )
    if mode:
        parser.add_argument(
            "--mode",
            type=int,
            default=5,
            choices=(1, 3, 5),
            help="streaming mode (default 5: fingers only)",
        )


def reader_settings(args: argparse.Namespace, mode: int = 5):  # -> ReaderSettings
    from glovesim.glove.serial_reader import ChannelMap, ReaderSettings

    if not args.timeout > 0:
        raise GlovesimError(f"--timeout must be positive, not {args.timeout}")
    return ReaderSettings(
        baudrate=args.baud,
        mode=mode,
        timeout_s=args.timeout,
        channel_map=ChannelMap.parse(args.channels, args.hand),
    )
