"""The output rules: same-file refusal (names, symlinks, hard links) and what a path at -o is."""

from __future__ import annotations

import argparse
import os

import pytest

from glovesim.cli import COMMANDS, build_parser
from glovesim.errors import OutputError
from glovesim.outputs import check_outputs, resolve_output


def test_an_output_that_is_an_input_is_refused(tmp_path):
    source = tmp_path / "in.csv"
    source.write_text("x")
    (tmp_path / "link.csv").symlink_to(source)
    os.link(source, tmp_path / "hard.csv")
    for output in (source, tmp_path / "link.csv", tmp_path / "hard.csv", tmp_path / "." / "in.csv"):
        with pytest.raises(OutputError, match="also an input"):
            check_outputs([output], [source])
    check_outputs([tmp_path / "other.csv"], [source])  # a new file is fine
    check_outputs([source], [tmp_path / "missing.csv"])  # an absent input clashes with nothing


def test_two_outputs_naming_one_file_are_refused(tmp_path):
    with pytest.raises(OutputError, match="same file"):
        check_outputs([tmp_path / "a.csv", tmp_path / "sub" / ".." / "a.csv"])
    check_outputs(["/dev/null", "/dev/null"])  # devices are written through: no clash


def test_devices_are_never_the_same_file_as_an_input():
    check_outputs(["/dev/null"], ["/dev/null"])


def test_what_a_path_at_o_is(tmp_path):
    assert resolve_output(tmp_path / "new.csv").kind == "new"
    existing = tmp_path / "old.csv"
    existing.write_text("x")
    existing.chmod(0o640)
    target = resolve_output(existing)
    assert target.kind == "file" and target.mode == 0o640
    (tmp_path / "link.csv").symlink_to(existing)
    assert resolve_output(tmp_path / "link.csv").path == existing.resolve()
    assert resolve_output("/dev/null").kind == "special"
    os.mkfifo(tmp_path / "fifo")
    assert resolve_output(tmp_path / "fifo").kind == "special"
    with pytest.raises(OutputError, match="is a directory"):
        resolve_output(tmp_path)
    with pytest.raises(OutputError, match="empty"):
        resolve_output("")


def test_every_command_with_an_output_declares_it():
    """A command with -o lists it in Command.outputs, so the same-file check covers it (the
    experiment's and evaluate's -o are folders whose files they check themselves)."""
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for command in COMMANDS:
        actions = _actions(sub.choices[command.name])
        dests = {a.dest for a in actions if "-o" in a.option_strings}
        if command.name in ("experiment", "evaluate"):
            continue
        assert dests <= set(command.outputs), command.name
        declared = set(command.inputs) | set(command.outputs)
        assert declared <= {a.dest for a in actions}, command.name


def _actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """A parser's actions and those of its sub-commands (`glovesim import west|csv|mat`)."""
    actions = list(parser._actions)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                actions.extend(_actions(child))
    return actions
