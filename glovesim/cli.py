"""The `glovesim` command line: thin, one function per command.

Each command is a pair: `_<name>_arguments(parser)` declares its arguments and `_<name>(args)`
calls one library function and prints its result. Heavy imports (MuJoCo, pyserial) happen
inside the command that needs them, so `glovesim estimate` starts fast.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from glovesim.errors import GlovesimError

__all__ = ["main"]


@dataclass(frozen=True)
class Command:
    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _print_json(payload: object) -> None:
    json.dump(payload, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


def _note(message: str) -> None:
    print(message, file=sys.stderr)


# --- calibrate ----------------------------------------------------------------------------


def _calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    from glovesim.estimators import ESTIMATORS

    methods = ", ".join(f"{name} ({cls.summary})" for name, cls in ESTIMATORS.items())
    parser.add_argument(
        "calibration_csv",
        nargs="?",
        metavar="CALIBRATION.csv",
        help="calibration set: trials of the representative patterns with sensors and angles",
    )
    parser.add_argument("-o", "--output", required=True, metavar="CALIB.json")
    parser.add_argument(
        "--method", default="paper", help=f"estimator to calibrate (default: paper). {methods}"
    )
    parser.add_argument(
        "--points", type=int, default=50, metavar="N",
        help="points of normalised time per pattern (default 50)",
    )
    parser.add_argument(
        "--dip-ratio", default="0.6666666666666666", metavar="fit|VALUE",
        help="j1 = k * j2: a fixed k (default 2/3, the paper) or 'fit' per pattern and finger",
    )
    parser.add_argument(
        "--ridge", type=float, default=0.0, metavar="LAMBDA",
        help="add LAMBDA*I to each covariance before inverting (default 0: the paper's "
        "pseudo-inverse)",
    )
    parser.add_argument(
        "--angles", metavar="REFERENCE.csv",
        help="reference angles recorded separately from the sensors: trials are paired per "
        "pattern in file order and aligned by normalised time, as in the paper",
    )
    parser.add_argument(
        "--patterns", metavar="P1,P2,...",
        help="calibrate only these patterns (default: every pattern in the file)",
    )


def _calibrate(args: argparse.Namespace) -> int:
    from glovesim.calibration import calibrate_from_files

    if args.calibration_csv is None:
        raise GlovesimError("calibrate needs CALIBRATION.csv (or --live with a glove)")
    patterns = args.patterns.split(",") if args.patterns else None
    summary = calibrate_from_files(
        args.calibration_csv,
        args.output,
        method=args.method,
        points=args.points,
        dip_ratio=args.dip_ratio,
        ridge=args.ridge,
        angles_csv=args.angles,
        patterns=patterns,
    )
    for line in summary.lines():
        print(line)
    return 0


# --- estimate -----------------------------------------------------------------------------


def _estimate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("calibration", metavar="CALIB.json")
    parser.add_argument("input_csv", metavar="INPUT.csv", help="a recording with sensor columns")
    parser.add_argument("-o", "--output", required=True, metavar="ESTIMATE.csv")


def _estimate(args: argparse.Namespace) -> int:
    from glovesim.calibration import estimate_file

    report = estimate_file(args.calibration, args.input_csv, args.output)
    print(report.line())
    if report.clamped_frames:
        _note(report.clamp_line())
    return 0


# --- score --------------------------------------------------------------------------------


def _score_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("reference_csv", metavar="REFERENCE.csv")
    parser.add_argument("estimate_csv", metavar="ESTIMATE.csv")
    parser.add_argument(
        "--final", type=float, default=None, metavar="FRACTION",
        help="score only the last FRACTION of each trial's normalised time (0.1: the held grasp)",
    )
    parser.add_argument("--json", action="store_true", help="print the table as JSON")


def _score(args: argparse.Namespace) -> int:
    from glovesim.scoring import score_files

    table = score_files(args.reference_csv, args.estimate_csv, final=args.final)
    if args.json:
        _print_json(table.to_dict())
    else:
        print(table.format())
    return 0


# --- synth / sense -------------------------------------------------------------------------


def _sensor_model_arguments(parser: argparse.ArgumentParser) -> None:
    from glovesim.glove.sensor_model import EFFECTS

    parser.add_argument(
        "--sensor-model", default="default", choices=("default", "ideal"),
        help="the synthetic DG5: default (every effect on, realistic) or ideal (a noiseless "
        "linear sensor of the joint under the strip)",
    )
    parser.add_argument(
        "--without", default=None, metavar="EFFECT[,EFFECT...]",
        help=f"turn these sensor effects off: {', '.join(EFFECTS)}",
    )


def _synth_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", required=True, metavar="OUT.csv")
    parser.add_argument("--subjects", type=int, default=10, metavar="N",
                        help="synthetic subjects s01..sN (default 10)")
    parser.add_argument("--average-subject", action="store_true",
                        help="one subject, the population mean ('avg'), instead of --subjects")
    parser.add_argument("--trials", type=int, default=6, metavar="K",
                        help="trials per subject and pattern (default 6)")
    parser.add_argument(
        "--patterns", default="calibration", metavar="SET|P1,P2,...",
        help="calibration (cylindrical, spherical, tip: the paper's three), calibration4 (+ "
        "parallel_extension), adl (power, precision, lateral, extension, tripod), all "
        "(calibration + adl), or a comma list (default: calibration)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="default 0")
    parser.add_argument(
        "--separate", default=None, metavar="ANGLES_OUT.csv",
        help="the paper's protocol: OUT.csv gets the DG5 values only, ANGLES_OUT.csv the "
        "reference angles of a separate session (pair them with calibrate --angles)",
    )
    parser.add_argument("--no-angles", action="store_true",
                        help="write the sensor columns only (a plain glove recording)")
    parser.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                        help="glove sample rate (default 100)")
    _sensor_model_arguments(parser)


def _synth(args: argparse.Namespace) -> int:
    from glovesim.synth import sensor_params_from_spec, synth_files

    if args.separate and args.no_angles:
        raise GlovesimError("--separate writes the angles to their own file; drop --no-angles")
    summary = synth_files(
        args.output,
        subjects=args.subjects,
        trials=args.trials,
        patterns=args.patterns,
        seed=args.seed,
        separate=args.separate,
        include_angles=not args.no_angles,
        rate_hz=args.rate,
        sensor_params=sensor_params_from_spec(args.sensor_model, args.without),
        average=args.average_subject,
    )
    for line in summary.lines():
        print(line)
    return 0


def _sense_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("reference_csv", metavar="REFERENCE.csv",
                        help="a recording with angle columns and no sensor columns")
    parser.add_argument("-o", "--output", required=True, metavar="WITH_SENSORS.csv")
    parser.add_argument("--seed", type=int, default=0, metavar="N",
                        help="draws the glove unit and its noise (default 0)")
    parser.add_argument(
        "--keep-times", action="store_true",
        help="sample at the file's own time stamps (keeps extra columns) instead of the "
        "glove's jittered clock",
    )
    _sensor_model_arguments(parser)


def _sense(args: argparse.Namespace) -> int:
    from glovesim.synth import sense_file, sensor_params_from_spec

    summary = sense_file(
        args.reference_csv,
        args.output,
        seed=args.seed,
        sensor_params=sensor_params_from_spec(args.sensor_model, args.without),
        resample=not args.keep_times,
    )
    for line in summary.lines():
        print(line)
    return 0


COMMANDS: list[Command] = [
    Command("calibrate", "fit an estimator to a calibration set", _calibrate_arguments, _calibrate),
    Command("estimate", "estimate joint angles from sensor values", _estimate_arguments, _estimate),
    Command("score", "joint-angle error table (the paper's Table I)", _score_arguments, _score),
    Command("synth", "synthetic subjects wearing a synthetic DG5: calibration and test sets",
            _synth_arguments, _synth),
    Command("sense", "add the DG5 values a cheap glove would report to an angles-only recording",
            _sense_arguments, _sense),
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="glovesim",
        description="A testbed for cheap data gloves: DG5 VHand -> joint-angle estimator -> "
        "MuJoCo hand.",
    )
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
