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
        "--points",
        type=int,
        default=50,
        metavar="N",
        help="points of normalised time per pattern (default 50)",
    )
    parser.add_argument(
        "--dip-ratio",
        default="0.6666666666666666",
        metavar="fit|VALUE",
        help="j1 = k * j2: a fixed k (default 2/3, the paper) or 'fit' per pattern and finger",
    )
    parser.add_argument(
        "--ridge",
        type=float,
        default=0.0,
        metavar="LAMBDA",
        help="add LAMBDA*I to each covariance before inverting (default 0: the paper's "
        "pseudo-inverse)",
    )
    parser.add_argument(
        "--angles",
        metavar="REFERENCE.csv",
        help="reference angles recorded separately from the sensors: trials are paired per "
        "pattern in file order and aligned by normalised time, as in the paper",
    )
    parser.add_argument(
        "--patterns",
        metavar="P1,P2,...",
        help="calibrate only these patterns (default: every pattern in the file)",
    )
    parser.add_argument(
        "--clamp",
        choices=("global", "pattern", "none"),
        default="global",
        help="sensor values outside the calibrated range: clamped to the whole set's range plus "
        "5%% (global, default), each pattern's formulas to that pattern's own range (pattern), "
        "or not at all, the paper as printed (none)",
    )
    parser.add_argument(
        "--align",
        choices=("trial", "motion"),
        default="trial",
        help="with --angles: pair trials by normalised time over the whole trial (trial, the "
        "paper's) or also line up motion onset and closure (motion)",
    )
    live = parser.add_argument_group("live calibration with a glove (--live)")
    live.add_argument(
        "--live",
        action="store_true",
        help="guided calibration at the terminal with a DG5 on the hand (no CALIBRATION.csv)",
    )
    _glove_arguments(live)
    live.add_argument(
        "--reference",
        metavar="FILE.csv",
        help="reference angle trials per pattern (a many-sensor glove recording); default: "
        "the average synthetic subject",
    )
    live.add_argument(
        "--trials", type=int, default=3, metavar="K", help="trials per pattern (default 3)"
    )
    live.add_argument(
        "--yes",
        action="store_true",
        help="no prompts: timed trials, unusable ones redone automatically",
    )
    live.add_argument(
        "--trial-seconds",
        type=float,
        default=2.5,
        metavar="S",
        help="length of a timed trial with --yes (default 2.5)",
    )
    live.add_argument(
        "--save-trials",
        metavar="TRIALS.csv",
        help="also write the paired live trials (sensors + reference angles)",
    )


def _calibrate(args: argparse.Namespace) -> int:
    if args.live:
        return _calibrate_live(args)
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
        clamp=args.clamp,
        alignment=args.align,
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
        "--final",
        type=float,
        default=None,
        metavar="FRACTION",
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


def _synth_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", required=True, metavar="OUT.csv")
    parser.add_argument(
        "--subjects",
        type=int,
        default=10,
        metavar="N",
        help="synthetic subjects s01..sN (default 10)",
    )
    parser.add_argument(
        "--average-subject",
        action="store_true",
        help="one subject, the population mean ('avg'), instead of --subjects",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=6,
        metavar="K",
        help="trials per subject and pattern (default 6)",
    )
    parser.add_argument(
        "--patterns",
        default="calibration",
        metavar="SET|P1,P2,...",
        help="calibration (cylindrical, spherical, tip: the paper's three), calibration4 (+ "
        "parallel_extension), adl (power, precision, lateral, extension, tripod), all "
        "(calibration + adl), or a comma list (default: calibration)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="default 0")
    parser.add_argument(
        "--separate",
        default=None,
        metavar="ANGLES_OUT.csv",
        help="the paper's protocol: OUT.csv gets the DG5 values only, ANGLES_OUT.csv the "
        "reference angles of a separate session (pair them with calibrate --angles)",
    )
    parser.add_argument(
        "--no-angles",
        action="store_true",
        help="write the sensor columns only (a plain glove recording)",
    )
    parser.add_argument(
        "--rate", type=float, default=100.0, metavar="HZ", help="glove sample rate (default 100)"
    )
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
    parser.add_argument(
        "reference_csv",
        metavar="REFERENCE.csv",
        help="a recording with angle columns and no sensor columns",
    )
    parser.add_argument("-o", "--output", required=True, metavar="WITH_SENSORS.csv")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="draws the glove unit and its noise (default 0)",
    )
    parser.add_argument(
        "--keep-times",
        action="store_true",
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


# --- experiment ---------------------------------------------------------------------------


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    return [name.strip() for name in text.split(",") if name.strip()]


def _experiment_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUTDIR",
        help="directory for table.md, table.csv, heatmap.png, summary.json",
    )
    parser.add_argument(
        "--subjects", type=int, default=10, metavar="N", help="synthetic subjects (default 10)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seeds the subjects, their gloves and trials (default 0)",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=4,
        metavar="K",
        help="synthetic trials per subject and pattern (default 4)",
    )
    parser.add_argument(
        "--methods",
        default="paper,synergy",
        metavar="M1,M2,...",
        help="estimators to compare, side by side (default paper,synergy)",
    )
    parser.add_argument(
        "--protocol",
        default="both",
        choices=("per-subject", "cross-subject", "both"),
        help="calibrate on the subject's own trials, on the other subjects' trials (the "
        "paper's average user), or both (default)",
    )
    parser.add_argument(
        "--reference",
        nargs="+",
        default=None,
        metavar="FILE.csv",
        help="reference recordings (angles only, one file per subject) instead of synthetic "
        "subjects; the DG5 model adds the sensors",
    )
    parser.add_argument(
        "--calibrate-on",
        default=None,
        metavar="P1,P2,...",
        help="patterns to calibrate on (default for synthetic subjects: the representative "
        "patterns; required with --reference)",
    )
    parser.add_argument(
        "--test-on",
        default=None,
        metavar="P1,P2,...",
        help="patterns to test (default: the five ADL grasps; with --reference, every pattern "
        "not calibrated on). A pattern in both lists has its trials split in halves",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    _sensor_model_arguments(parser)


def _experiment(args: argparse.Namespace) -> int:
    from glovesim.experiment import run_experiment
    from glovesim.synth import sensor_params_from_spec

    result, paths = run_experiment(
        args.output,
        subjects=args.subjects,
        seed=args.seed,
        trials=args.trials,
        methods=_names(args.methods) or [],
        protocol=args.protocol,
        reference=args.reference,
        calibrate_on=_names(args.calibrate_on),
        test_on=_names(args.test_on),
        sensor_params=sensor_params_from_spec(args.sensor_model, args.without),
        progress=not args.no_progress,
    )
    for line in result.summary_lines():
        print(line)
    print("wrote " + ", ".join(str(path) for path in paths.values()))
    return 0


# --- the glove: emulate, record, teleop, calibrate --live ------------------------------------


def _glove_arguments(parser: argparse._ActionsContainer, *, mode: bool = False) -> None:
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


def _reader_settings(args: argparse.Namespace, mode: int = 5):  # -> ReaderSettings
    from glovesim.glove.serial_reader import ChannelMap, ReaderSettings

    if not args.timeout > 0:
        raise GlovesimError(f"--timeout must be positive, not {args.timeout}")
    return ReaderSettings(
        baudrate=args.baud,
        mode=mode,
        timeout_s=args.timeout,
        channel_map=ChannelMap.parse(args.channels, args.hand),
    )


def _calibrate_live(args: argparse.Namespace) -> int:
    from glovesim.calibration import parse_dip_ratio
    from glovesim.estimators.base import FitSettings
    from glovesim.glove.live_calibration import run_live_calibration

    if args.calibration_csv is not None:
        raise GlovesimError("--live records its own trials: drop CALIBRATION.csv")
    settings = FitSettings(
        points=args.points, dip_ratio=parse_dip_ratio(args.dip_ratio), ridge=args.ridge
    )
    summary = run_live_calibration(
        args.port,
        args.output,
        patterns=args.patterns.split(",") if args.patterns else None,
        trials=args.trials,
        reference=args.reference,
        method=args.method,
        settings=settings,
        interactive=not args.yes,
        trial_seconds=args.trial_seconds,
        save_trials=args.save_trials,
        reader_settings=_reader_settings(args),
    )
    for line in summary.lines():
        print(line)
    return 0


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
    _note("emulator: " + ", ".join(f"{k} {v}" for k, v in stats.as_dict().items()))
    return 0


def _record_arguments(parser: argparse.ArgumentParser) -> None:
    _glove_arguments(parser, mode=True)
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
        settings=_reader_settings(args, args.mode),
        status=lambda line: _note("record: " + line),
    )
    print(summary.line())
    return 0


def _teleop_arguments(parser: argparse.ArgumentParser) -> None:
    _glove_arguments(parser, mode=True)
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


def _teleop(args: argparse.Namespace) -> int:
    from glovesim.teleop import run_teleop, stderr_status

    summary = run_teleop(
        args.port,
        args.calibration,
        scenario=args.scenario,
        headless=args.headless,
        duration=args.duration,
        settings=_reader_settings(args, args.mode),
        status=stderr_status,
    )
    print(summary.line())
    return 0


# --- run ----------------------------------------------------------------------------------


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", metavar="SCENARIO.toml", help="a scenario file, or a folder of them"
    )
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument(
        "--render",
        metavar="PICTURE.png|VIDEO.mp4",
        help="write a picture of the held grasp or a video of the run (one scenario only)",
    )


def _run(args: argparse.Namespace) -> int:
    from glovesim.sim.runner import format_table, run_path

    results = run_path(args.scenario, render=args.render)
    if args.json:
        payload = [r.to_dict() for r in results]
        _print_json(payload[0] if len(payload) == 1 and not _is_dir(args.scenario) else payload)
    else:
        print(format_table(results))
    if args.render:
        _note(f"wrote {args.render}")
    return 0 if all(r.success for r in results) else 1


def _is_dir(path: str) -> bool:
    from pathlib import Path

    return Path(path).is_dir()


COMMANDS: list[Command] = [
    Command("calibrate", "fit an estimator to a calibration set", _calibrate_arguments, _calibrate),
    Command("estimate", "estimate joint angles from sensor values", _estimate_arguments, _estimate),
    Command("score", "joint-angle error table (the paper's Table I)", _score_arguments, _score),
    Command(
        "synth",
        "synthetic subjects wearing a synthetic DG5: calibration and test sets",
        _synth_arguments,
        _synth,
    ),
    Command(
        "sense",
        "add the DG5 values a cheap glove would report to an angles-only recording",
        _sense_arguments,
        _sense,
    ),
    Command(
        "experiment",
        "the paper's experiment end to end: Table I for several estimators",
        _experiment_arguments,
        _experiment,
    ),
    Command(
        "emulate",
        "an emulated DG5 glove on a pseudo-terminal (with fault injection)",
        _emulate_arguments,
        _emulate,
    ),
    Command(
        "record",
        "record a live glove to an interchange CSV, flushed frame by frame",
        _record_arguments,
        _record,
    ),
    Command("teleop", "drive the MuJoCo hand live from the glove", _teleop_arguments, _teleop),
    Command(
        "run",
        "run grasp scenarios headless: success, lift, slip, penetration",
        _run_arguments,
        _run,
    ),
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
