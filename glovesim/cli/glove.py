"""The glove family: emulate (a DG5 on a pseudo-terminal), record, teleop."""

from __future__ import annotations

import argparse

from glovesim.cli._command import Command
from glovesim.cli._common import glove_arguments, note, reader_settings

__all__ = ["COMMANDS"]


def _emulate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--source",
        default="synthetic",
        metavar="synthetic|FILE.csv",
        help="what the glove streams: an average synthetic subject looping over the patterns "
        "(default), or the sensor columns of a recording, row by row, looping",
    )
    parser.add_argument(
        "--rate", type=float, default=100.0, metavar="HZ", help="frames per second (default 100)"
    )
    parser.add_argument(
        "--faults",
        metavar="SPEC",
        help="fault injection, e.g. 'garbage=0.01,crc=0.01,drop=0.001,stall=5@2,"
        "disconnect=10@1.5' (probabilities per packet; T@D: at T s of streaming, for D s; "
        "seed=N); see docs/glove.md",
    )
    parser.add_argument(
        "--link",
        metavar="PATH",
        help="also make PATH a symlink to the pty; it vanishes and returns with a disconnect",
    )
    parser.add_argument(
        "--channels",
        metavar="MAP",
        default="0,1,2,3,4",
        help="wire channel of each finger, thumb first (emulate a glove wired differently)",
    )
    parser.add_argument("--device-id", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic source")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")


def _emulate(args: argparse.Namespace) -> int:
    from glovesim.glove.emulator import run_emulator

    stats = run_emulator(
        source=args.source,
        rate_hz=args.rate,
        faults=args.faults,
        link=args.link,
        channels=args.channels,
        device_id=args.device_id,
        seed=args.seed,
        duration=args.duration,
        announce=lambda line: print(line, flush=True),
    )
    note("emulator: " + ", ".join(f"{k} {v}" for k, v in stats.as_dict().items()))
    return 0


def _record_arguments(parser: argparse.ArgumentParser) -> None:
    glove_arguments(parser, mode=True)
    parser.add_argument("-o", "--output", required=True, metavar="SESSION.csv")
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="seconds of glove time to record (default: until Ctrl-C)",
    )
    parser.add_argument("--trial", default="session", help="trial name (default 'session')")
    parser.add_argument("--pattern", default="", help="pattern performed, if any")
    parser.add_argument("--force", action="store_true", help="overwrite SESSION.csv")


def _record(args: argparse.Namespace) -> int:
    from glovesim.recorder import record_session

    summary = record_session(
        args.port,
        args.output,
        mode=args.mode,
        duration=args.duration,
        trial=args.trial,
        pattern=args.pattern,
        force=args.force,
        settings=reader_settings(args, args.mode),
        status=lambda line: note("record: " + line),
    )
    print(summary.line())
    return 0


def _teleop_arguments(parser: argparse.ArgumentParser) -> None:
    glove_arguments(parser, mode=True)
    parser.add_argument("--calibration", required=True, metavar="CALIB.json")
    parser.add_argument("--scenario", metavar="FILE.toml", help="a grasp scenario (object)")
    parser.add_argument(
        "--headless",
        action="store_true",
        help="no viewer (also the case without DISPLAY / WAYLAND_DISPLAY)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stop after S seconds (default: until Ctrl-C or the viewer closes)",
    )
    parser.add_argument(
        "--record-video",
        metavar="VIDEO.mp4|VIDEO.gif",
        help="write a video of what the hand did when the session ends (works headless; "
        "the first 10 minutes)",
    )


def _teleop(args: argparse.Namespace) -> int:
    from glovesim.teleop import run_teleop, stderr_status

    summary = run_teleop(
        args.port,
        args.calibration,
        scenario=args.scenario,
        headless=args.headless,
        duration=args.duration,
        settings=reader_settings(args, args.mode),
        status=stderr_status,
        record_video=args.record_video,
    )
    print(summary.line())
    return 1 if summary.failure else 0


COMMANDS: list[Command] = [
    Command(
        "emulate",
        "an emulated DG5 glove on a pseudo-terminal (with fault injection)",
        _emulate_arguments,
        _emulate,
        inputs=("source",),
    ),
    Command(
        "record",
        "record a live glove to an interchange CSV, flushed frame by frame",
        _record_arguments,
        _record,
        inputs=("port",),
        outputs=("output",),
    ),
    Command(
        "teleop",
        "drive the MuJoCo hand live from the glove",
        _teleop_arguments,
        _teleop,
        inputs=("calibration", "scenario", "port"),
        outputs=("record_video",),
    ),
]
