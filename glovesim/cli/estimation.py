"""The estimation family: calibrate (from a file or live with a glove), estimate, score."""

from __future__ import annotations

import argparse

from glovesim.cli._command import Command
from glovesim.cli._common import glove_arguments, names, note, print_json, reader_settings
from glovesim.errors import GlovesimError

__all__ = ["COMMANDS"]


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
        "--prior",
        metavar="PRIOR.json",
        help="--method population: the population prior (glovesim pretrain); default: the "
        "prior shipped in the package, pretrained on synthetic people",
    )
    parser.add_argument(
        "--task-trials",
        metavar="FILE.csv",
        help="--method population: a few trials of your own target task (sensors and angles), "
        "weighted into the personal calibration",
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
    glove_arguments(live)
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
        prior=args.prior,
        task_trials_csv=args.task_trials,
    )
    for line in summary.lines():
        print(line)
    return 0


# --- pretrain -----------------------------------------------------------------------------


def _pretrain_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recordings",
        nargs="+",
        metavar="RECORDING.csv",
        help="recordings of many people with sensors and angles (one person per file, or "
        "--split-subjects)",
    )
    parser.add_argument("-o", "--output", required=True, metavar="PRIOR.json")
    parser.add_argument(
        "--sense",
        action="store_true",
        help="the recordings carry angles only: put the DG5 model on them first (one glove "
        "per person, as glovesim sense)",
    )
    parser.add_argument(
        "--calibrate-on",
        default=None,
        metavar="P1,P2,...",
        help="the patterns each person is normalised by, the ones users will calibrate on "
        "(default: cylindrical,spherical,tip)",
    )
    parser.add_argument(
        "--split-subjects",
        action="store_true",
        help="a file holds several people, told apart by the trial name's prefix before the "
        "first '_' (glovesim synth writes s01_power_1)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, metavar="N", help="seeds the gloves and the fit (default 0)"
    )
    parser.add_argument(
        "--components",
        type=int,
        default=4,
        metavar="K",
        help="Gaussians in the posture mixture (default 4)",
    )
    parser.add_argument(
        "--blend",
        type=float,
        default=None,
        metavar="B",
        help="weight of the ridge regression against the mixture (default: chosen by leaving "
        "people of the pool out)",
    )


def _pretrain(args: argparse.Namespace) -> int:
    from glovesim.pretraining import PretrainOptions, pretrain_files

    summary = pretrain_files(
        args.recordings,
        args.output,
        calibrate_on=names(args.calibrate_on),
        sense=args.sense,
        split_subjects=args.split_subjects,
        seed=args.seed,
        options=PretrainOptions(components=args.components, blend=args.blend),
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
        note(report.clamp_line())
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
        print_json(table.to_dict())
    else:
        print(table.format())
    return 0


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
        reader_settings=reader_settings(args),
    )
    for line in summary.lines():
        print(line)
    return 0


COMMANDS: list[Command] = [
    Command(
        "calibrate",
        "fit an estimator to a calibration set",
        _calibrate_arguments,
        _calibrate,
        inputs=("calibration_csv", "angles", "reference", "port", "prior", "task_trials"),
        outputs=("output", "save_trials"),
    ),
    Command(
        "pretrain",
        "fit a population prior on recordings of many people (for --method population)",
        _pretrain_arguments,
        _pretrain,
        inputs=("recordings",),
        outputs=("output",),
    ),
    Command(
        "estimate",
        "estimate joint angles from sensor values",
        _estimate_arguments,
        _estimate,
        inputs=("calibration", "input_csv"),
        outputs=("output",),
    ),
    Command("score", "joint-angle error table (the paper's Table I)", _score_arguments, _score),
]
