"""The import family: recordings of other gloves and data sets -> the interchange format."""

from __future__ import annotations

import argparse

from glovesim.cli._command import Command

__all__ = ["COMMANDS"]


def _import_arguments(parser: argparse.ArgumentParser) -> None:
    kinds = parser.add_subparsers(dest="kind", metavar="KIND", required=True)
    west = kinds.add_parser(
        "west",
        help="the West & Hogan reach-to-grasp data set (Zenodo 10.5281/zenodo.14532969)",
        description="Convert the data set's X_R2G_SUBJECTbyOBJECT*.mat and "
        "t_R2G_SUBJECTbyOBJECT*.mat into one interchange CSV per subject "
        "(west_s<k>_angles.csv), one reach-to-grasp trial per recording.",
    )
    west.add_argument("source_dir", metavar="SOURCE_DIR", help="folder holding the two .mat files")
    west.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    for kind, what in (("csv", "a CSV file with a header row"), ("mat", "a MATLAB .mat file")):
        child = kinds.add_parser(
            kind,
            help=f"a many-sensor glove's recording: {what}",
            description=f"Convert {what} into an angles-only interchange CSV; MAP.toml names "
            "the source column of each joint, its units, scale and offset "
            "(docs/data-format.md).",
        )
        child.add_argument("source", metavar="SOURCE")
        child.add_argument("--columns", required=True, metavar="MAP.toml")
        child.add_argument("-o", "--output", required=True, metavar="OUT.csv")


def _import(args: argparse.Namespace) -> int:
    if args.kind == "west":
        from glovesim.importers.west import import_west

        for line in import_west(args.source_dir, args.output).lines():
            print(line)
        return 0
    from glovesim.importers.generic import import_generic

    print(import_generic(args.kind, args.source, args.columns, args.output).line())
    return 0


COMMANDS: list[Command] = [
    Command(
        "import",
        "convert other gloves' recordings and data sets (west, csv, mat)",
        _import_arguments,
        _import,
        inputs=("source_dir", "source", "columns"),
        outputs=("output",),
    ),
]
