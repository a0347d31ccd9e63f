"""Fuzzing every command's files and flags: bad input is one line and exit 2, and loses nothing.

Each case runs `glovesim` in a fresh folder holding a small valid world (a calibration set, a
glove recording, a calibration, an angles-only reference, a scenario). Most cases call
glovesim.cli.main in the test process (fast), under a 10 s alarm; the cases about signals and
blocking run the command in a subprocess with a 10 s timeout. Every case asserts:

- the exit status (2 for a user error, 0 where the output is legal);
- no traceback, no warning: stderr is one line, "glovesim CMD: error: ...", naming the problem;
- every file present before the case is byte-identical after it (mode and symlinks included);
- no temporary file is left, beside the output or in the system's temporary folder;
- no output half-written: a failed command creates no file at all.

Classes covered:
 1. output = input: the same name, through a symlink, through a hard link, two outputs naming
    one file (synth --separate), a file the scenario reads (run --render), experiment's report
    files against --reference;
 2. outputs that cannot be written: a directory, a missing folder, a folder that refuses files
    (/proc), a name too long, an empty name;
 3. special outputs, which are legal: /dev/null stays a device, a FIFO gets the data and stays
    a FIFO, a symlink is kept and its target replaced, a replaced file keeps its mode;
 4. counts: --points, --subjects, --trials (synth, experiment, live calibration), sample totals;
 5. rates, durations, timeouts, baud rates, device ids: zero, negative, NaN, infinite, huge;
 6. seeds: negative, beyond 2**63 (synth, sense, experiment, emulate);
 7. calibration files: missing, a directory, empty, not JSON, binary, nested 100 000 deep,
    oversized, empty patterns or joints, NaN / 1e308 / wrong types in settings, ranges and
    parameters, missing fields (plus a hypothesis search over edits of a valid file);
 8. scenario files: missing, a directory, not UTF-8, nested too deeply, oversized, subject
    numbers (s0, s-1, sabc; s999999 is built from its own seed, in milliseconds);
 9. recordings: a time stamp in the wrong unit (t = 1e5 in `sense`), a fake .npz, a directory,
    a missing file; out-of-range cells (test_recording_values_are_bounded: validated by
    glovesim.data; plus a hypothesis search over garbage in one cell);
10. glove links: emulate --link over a regular file or a foreign symlink is refused, a stale
    pty link is replaced and removed;
11. signals: SIGTERM while writing through to a FIFO, SIGHUP and SIGTERM while `record --force`
    waits for a silent glove: exit 128+N, no temporary file, the old file untouched.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from glovesim.cli import main
from glovesim.data import read_recording

TIMEOUT_S = 10.0
REPO = Path(__file__).resolve().parents[1]

SCENARIO = """\
name = "fuzz"
grasp = "power"

[object]
name = "can"
position = [0.45, 0.0, 0.781]
euler = [0, 0, 0]
support = "table"

[hand]
offset = [-0.0566, 0.0791, -0.0116]
euler = [65, -90, 0]

[source]
kind = "recording"
file = "rec.png"

[estimator]
calibration = "calib.json"

[phases]
settle_s = 0.3
squeeze_s = 0.3
release_s = 0.2
lift_s = 1.0
lift_m = 0.10
hold_s = 2.0

[squeeze]
thumb = 20
index = 20
middle = 20
ring = 20
little = 20

[success]
min_lift_m = 0.08
max_slip_mm = 10
max_penetration_mm = 2.0
"""


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    """The valid files every case starts from."""
    from glovesim.calibration import calibrate_from_files
    from glovesim.synth import synth_files

    root = tmp_path_factory.mktemp("world")
    synth_files(root / "cal.csv", subjects=1, trials=2, seed=1)
    synth_files(root / "test.csv", subjects=1, trials=1, patterns="power", include_angles=False)
    synth_files(root / "sens.csv", subjects=1, trials=2, separate=root / "ref.csv")
    calibrate_from_files(root / "cal.csv", root / "calib.json")
    shutil.copy(root / "test.csv", root / "rec.png")  # a recording named like a picture
    (root / "scen.toml").write_text(SCENARIO)
    return root


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry under `folder`: kind, mode and content hash (links: their target)."""
    entries: dict[str, tuple] = {}
    for base, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(base) / name
            key = str(path.relative_to(folder))
            info = os.lstat(path)
            if stat.S_ISLNK(info.st_mode):
                entries[key] = ("link", os.readlink(path))
            elif stat.S_ISREG(info.st_mode):
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                entries[key] = ("file", stat.S_IMODE(info.st_mode), digest)
            else:
                entries[key] = (stat.S_IFMT(info.st_mode), stat.S_IMODE(info.st_mode))
    return entries


class CaseTimeout(BaseException):
    """The alarm of an in-process case: not an Exception, so main() does not catch it."""


@contextlib.contextmanager
def alarm(seconds: float):
    def fire(signum, frame):
        raise CaseTimeout(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass(frozen=True)
class Case:
    id: str
    argv: str
    rc: int = 2
    text: str = ""  # in the message
    creates: tuple[str, ...] = ()  # new entries allowed (rc 0 cases)
    changes: tuple[str, ...] = ()  # entries allowed to change or vanish


def check_message(command: str, rc: int, err: str, text: str) -> None:
    assert "Traceback" not in err, err
    assert "Warning" not in err, err
    if rc == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, err
        assert lines[0].startswith(f"glovesim {command}: error: "), err
        assert text in lines[0], err


def run_in_process(case: Case, folder: Path, capsys, monkeypatch) -> str:
    system_tmp = folder.parent / f"{folder.name}-tmp"
    system_tmp.mkdir(exist_ok=True)
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    monkeypatch.chdir(folder)
    before = snapshot(folder)
    capsys.readouterr()
    argv = shlex.split(case.argv)
    with alarm(TIMEOUT_S):
        rc = main(argv)
    err = capsys.readouterr().err
    assert rc == case.rc, err
    check_message(argv[0], rc, err, case.text)
    after = snapshot(folder)
    for name, entry in before.items():
        if name not in case.changes:
            assert after.get(name) == entry, f"{name} changed"
    new = set(after) - set(before)
    assert new <= set(case.creates), f"left behind: {sorted(new - set(case.creates))}"
    assert not list(system_tmp.iterdir()), "temporary file left in the system folder"
    return err


def fresh(world: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "w"
    shutil.copytree(world, folder, symlinks=True)
    return folder


# --- 1, 2: outputs ------------------------------------------------------------------------

LONG = "x" * 300 + ".csv"
OUTPUT_CASES = [
    Case("estimate-o-input", "estimate calib.json test.csv -o test.csv", text="also an input"),
    Case("estimate-o-calib", "estimate calib.json test.csv -o calib.json", text="also an input"),
    Case("estimate-o-symlink", "estimate calib.json test.csv -o link.csv", text="also an input"),
    Case("estimate-o-hardlink", "estimate calib.json test.csv -o hard.csv", text="also an input"),
    Case("calibrate-o-input", "calibrate cal.csv -o cal.csv", text="also an input"),
    Case("calibrate-o-angles", "calibrate sens.csv --angles ref.csv -o ref.csv", text="input"),
    Case("sense-o-input", "sense ref.csv -o ref.csv", text="also an input"),
    Case("synth-two-outputs", "synth -o a.csv --separate ./a.csv --subjects 1", text="same file"),
    Case("run-render-scenario", "run scen.toml --render scen.toml", text="also an input"),
    Case("run-render-its-recording", "run scen.toml --render rec.png", text="also an input"),
    Case(
        "experiment-reference-in-report",
        "experiment -o rep --reference rep/table.csv --calibrate-on tip --no-progress",
        text="also an input",
    ),
    Case("estimate-o-directory", "estimate calib.json test.csv -o sub", text="is a directory"),
    Case("estimate-o-dot", "estimate calib.json test.csv -o .", text="is a directory"),
    Case("estimate-o-proc", "estimate calib.json test.csv -o /proc/x.csv", text="cannot write"),
    Case("estimate-o-too-long", f"estimate calib.json test.csv -o {LONG}", text="name too long"),
    Case("estimate-o-empty", "estimate calib.json test.csv -o ''", text="empty"),
    Case("synth-o-directory", "synth -o sub --subjects 1 --trials 1", text="is a directory"),
    Case("calibrate-o-proc", "calibrate cal.csv -o /proc/c.json", text="cannot write"),
    Case("experiment-o-file", "experiment -o cal.csv --subjects 1 --trials 1", text="directory"),
    Case("experiment-o-proc", "experiment -o /proc/rep --subjects 1 --trials 1 --no-progress"),
]


def prepare_outputs(folder: Path) -> None:
    (folder / "link.csv").symlink_to("test.csv")
    os.link(folder / "test.csv", folder / "hard.csv")
    (folder / "sub").mkdir()
    (folder / "rep").mkdir()
    shutil.copy(folder / "ref.csv", folder / "rep" / "table.csv")


@pytest.mark.parametrize("case", OUTPUT_CASES, ids=lambda c: c.id)
def test_outputs_never_destroy(case, world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    prepare_outputs(folder)
    run_in_process(case, folder, capsys, monkeypatch)


# --- 3: special outputs, which are legal ----------------------------------------------------


def test_dev_null_stays_a_device(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    run_in_process(
        Case("null", "estimate calib.json test.csv -o /dev/null", rc=0), folder, capsys, monkeypatch
    )
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_fifo_gets_the_data_and_stays_a_fifo(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    fifo = folder / "pipe.csv"
    os.mkfifo(fifo)
    received: list[bytes] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    case = Case("fifo", "estimate calib.json test.csv -o pipe.csv", rc=0)
    run_in_process(case, folder, capsys, monkeypatch)
    reader.join(timeout=TIMEOUT_S)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    header = received[0].decode().splitlines()[0]
    assert header.startswith("trial,pattern,t,") and len(received[0].splitlines()) == 1 + len(
        read_recording(folder / "test.csv")
    )


def test_a_symlink_output_keeps_the_link_and_the_mode(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    (folder / "old.csv").write_text("old\n")
    (folder / "old.csv").chmod(0o600)
    (folder / "out.csv").symlink_to("old.csv")
    case = Case("link", "estimate calib.json test.csv -o out.csv", rc=0, changes=("old.csv",))
    run_in_process(case, folder, capsys, monkeypatch)
    assert os.readlink(folder / "out.csv") == "old.csv"
    assert stat.S_IMODE(os.stat(folder / "old.csv").st_mode) == 0o600
    assert len(read_recording(folder / "old.csv")) == len(read_recording(folder / "test.csv"))


# --- 4, 5, 6: numbers ---------------------------------------------------------------------

NUMBER_CASES = [
    Case("points-huge", "calibrate cal.csv -o c.json --points 100000000", text="--points"),
    Case("points-negative", "calibrate cal.csv -o c.json --points -3", text="--points"),
    Case("ridge-inf", "calibrate cal.csv -o c.json --ridge inf", text="--ridge"),
    Case("ridge-nan", "calibrate cal.csv -o c.json --ridge nan", text="--ridge"),
    Case("dip-ratio-huge", "calibrate cal.csv -o c.json --dip-ratio 1e308", text="--dip-ratio"),
    Case("synth-rate-huge", "synth -o x.csv --subjects 1 --trials 1 --rate 1e9", text="--rate"),
    Case("synth-rate-zero", "synth -o x.csv --subjects 1 --trials 1 --rate 0", text="rate"),
    Case("synth-rate-nan", "synth -o x.csv --subjects 1 --trials 1 --rate nan", text="rate"),
    Case("synth-subjects-huge", "synth -o x.csv --subjects 100000", text="--subjects"),
    Case("synth-subjects-zero", "synth -o x.csv --subjects 0", text="subject"),
    Case("synth-trials-huge", "synth -o x.csv --subjects 1 --trials 100000", text="--trials"),
    Case("synth-samples", "synth -o x.csv --subjects 1000 --trials 100", text="samples"),
    Case("synth-seed-negative", "synth -o x.csv --subjects 1 --seed -1", text="--seed"),
    Case("synth-seed-huge", f"synth -o x.csv --subjects 1 --seed {2**64}", text="--seed"),
    Case("sense-seed-negative", "sense ref.csv -o x.csv --seed -5", text="--seed"),
    Case("experiment-seed", "experiment -o rep --subjects 2 --seed -3 --no-progress", text="seed"),
    Case("experiment-subjects", "experiment -o rep --subjects 5000 --no-progress", text="subj"),
    Case("experiment-trials", "experiment -o rep --trials 0 --no-progress", text="--trials"),
    Case(
        "experiment-reference-seed",
        "experiment -o rep --reference ref.csv --calibrate-on tip --seed -1 --no-progress",
        text="--seed",
    ),
    Case("score-final-nan", "score cal.csv cal.csv --final nan", text="--final"),
    Case("score-final-huge", "score cal.csv cal.csv --final 1e308", text="--final"),
    Case("record-baud-negative", "record --port /dev/null -o r.csv --baud -5", text="--baud"),
    Case("record-baud-huge", "record --port /dev/null -o r.csv --baud 99999999999", text="--baud"),
    Case("record-timeout-huge", "record --port /dev/null -o r.csv --timeout 1e9", text="--timeout"),
    Case("record-timeout-nan", "record --port /dev/null -o r.csv --timeout nan", text="timeout"),
    Case("record-duration-zero", "record --port /dev/null -o r.csv --duration 0", text="--dura"),
    Case("record-duration-inf", "record --port /dev/null -o r.csv --duration inf", text="--dura"),
    Case("record-mode", "record --port /dev/null -o r.csv --mode 3 --trial a,b", text="--trial"),
    Case(
        "live-trials-huge",
        "calibrate --live --port /dev/null -o c.json --trials 1000 --yes",
        text="--trials",
    ),
    Case(
        "live-trial-seconds",
        "calibrate --live --port /dev/null -o c.json --trial-seconds 1e9 --yes",
        text="--trial-seconds",
    ),
    Case("live-baud", "calibrate --live --port /dev/null -o c.json --baud -5", text="--baud"),
    Case(
        "teleop-duration",
        "teleop --port /dev/null --calibration calib.json --headless --duration -1",
        text="--duration",
    ),
    Case(
        "teleop-calibration",
        "teleop --port /dev/null --calibration cal.csv --headless --duration 1",
        text="cal.csv",
    ),
    Case("emulate-rate-huge", "emulate --rate 1e9", text="--rate"),
    Case("emulate-rate-nan", "emulate --rate nan", text="--rate"),
    Case("emulate-duration-negative", "emulate --duration -1", text="--duration"),
    Case("emulate-duration-nan", "emulate --duration nan", text="--duration"),
    Case("emulate-seed-negative", "emulate --seed -1 --duration 1", text="--seed"),
    Case("emulate-device-id", "emulate --device-id 70000 --duration 1", text="--device-id"),
]


@pytest.mark.parametrize("case", NUMBER_CASES, ids=lambda c: c.id)
def test_numbers_are_bounded(case, world, tmp_path, capsys, monkeypatch):
    run_in_process(case, fresh(world, tmp_path), capsys, monkeypatch)


# --- 7: calibration files -----------------------------------------------------------------


def _edit(path: Path, change) -> None:
    payload = json.loads(path.read_text())
    change(payload)
    path.write_text(json.dumps(payload))


CALIBRATION_EDITS = {
    "empty": lambda p: p.write_text(""),
    "not-json": lambda p: p.write_text("{format: nope"),
    "binary": lambda p: p.write_bytes(bytes(range(256)) * 4),
    "a-list": lambda p: p.write_text("[1, 2, 3]"),
    "nested": lambda p: p.write_text("[" * 100_000 + "]" * 100_000),
    "nested-settings": lambda p: p.write_text(
        '{"format": "glovesim-calibration", "version": 1, "method": "paper", "settings": '
        + "[" * 50_000
        + "]" * 50_000
        + "}"
    ),
    "nan-literal": lambda p: p.write_text(p.read_text().replace('"ridge": 0.0', '"ridge": NaN')),
    "no-patterns": lambda p: _edit(p, lambda c: c.__setitem__("patterns", [])),
    "no-joints": lambda p: _edit(p, lambda c: c.__setitem__("joint_names", [])),
    "unknown-joint": lambda p: _edit(p, lambda c: c["joint_names"].__setitem__(0, "toe")),
    "no-method": lambda p: _edit(p, lambda c: c.pop("method")),
    "bad-method": lambda p: _edit(p, lambda c: c.__setitem__("method", "magic")),
    "version": lambda p: _edit(p, lambda c: c.__setitem__("version", 99)),
    "points-zero": lambda p: _edit(p, lambda c: c["settings"].__setitem__("points", 0)),
    "points-1e308": lambda p: _edit(p, lambda c: c["settings"].__setitem__("points", 1e308)),
    "ridge-text": lambda p: _edit(p, lambda c: c["settings"].__setitem__("ridge", "x")),
    "dip-1e308": lambda p: _edit(p, lambda c: c["settings"].__setitem__("dip_ratio", 1e308)),
    "range-1e308": lambda p: _edit(p, lambda c: c["sensor_range"]["min"].__setitem__(0, 1e308)),
    "range-inverted": lambda p: _edit(p, lambda c: c["sensor_range"].__setitem__("min", [900] * 5)),
    "range-short": lambda p: _edit(p, lambda c: c["sensor_range"].__setitem__("max", [1, 2])),
    "margin-1e308": lambda p: _edit(p, lambda c: c["sensor_range"].__setitem__("margin", 1e308)),
    "parameters-number": lambda p: _edit(p, lambda c: c.__setitem__("parameters", 1e308)),
    "parameters-empty": lambda p: _edit(p, lambda c: c.__setitem__("parameters", {})),
}


@pytest.mark.parametrize("name", sorted(CALIBRATION_EDITS))
def test_bad_calibration_files(name, world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    CALIBRATION_EDITS[name](folder / "calib.json")
    case = Case(name, "estimate calib.json test.csv -o out.csv", text="calib.json")
    run_in_process(case, folder, capsys, monkeypatch)


def test_calibration_files_that_are_not_there(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    (folder / "dir.json").mkdir()
    for argv, text in [
        ("estimate missing.json test.csv -o out.csv", "no such"),
        ("estimate dir.json test.csv -o out.csv", "directory"),
        (f"estimate {'y' * 300}.json test.csv -o out.csv", "name too long"),
    ]:
        run_in_process(Case(argv, argv, text=text), folder, capsys, monkeypatch)


def test_an_oversized_calibration_is_refused_unread(world, tmp_path, capsys, monkeypatch):
    import glovesim.calibration

    monkeypatch.setattr(glovesim.calibration, "MAX_CALIBRATION_BYTES", 1000)
    case = Case("big", "estimate calib.json test.csv -o out.csv", text="larger than")
    run_in_process(case, fresh(world, tmp_path), capsys, monkeypatch)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    field=st.sampled_from(
        ["method", "settings", "patterns", "joint_names", "sensor_range", "parameters"]
    ),
    value=st.recursive(
        st.none()
        | st.booleans()
        | st.integers(min_value=-(2**70), max_value=2**70)
        | st.floats(allow_nan=False)
        | st.text(max_size=8),
        lambda inner: (
            st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
        ),
        max_leaves=8,
    ),
)
def test_any_edit_of_a_calibration_is_handled(
    field, value, world, tmp_path_factory, capsys, monkeypatch
):
    """One field of a valid calibration replaced by any JSON value: exit 0 or 2, one line."""
    folder = tmp_path_factory.mktemp("edit")
    estimate_edited(
        world,
        folder,
        lambda: _edit(folder / "calib.json", lambda c: c.__setitem__(field, value)),
        "calib.json",
        capsys,
        monkeypatch,
    )


def estimate_edited(world: Path, folder: Path, edit, named: str, capsys, monkeypatch) -> None:
    """`estimate` on the world's calibration and recording after `edit()`: exit 0 (an output
    written) or 2 (none written, one line naming `named`)."""
    shutil.copy(world / "calib.json", folder / "calib.json")
    shutil.copy(world / "test.csv", folder / "test.csv")
    edit()
    monkeypatch.chdir(folder)
    capsys.readouterr()
    with alarm(TIMEOUT_S):
        rc = main(["estimate", "calib.json", "test.csv", "-o", "out.csv"])
    err = capsys.readouterr().err
    assert rc in (0, 2), err
    check_message("estimate", rc, err, named)
    assert (folder / "out.csv").exists() == (rc == 0)


# --- 8: scenario files --------------------------------------------------------------------


def _scenario(text: str):
    return lambda folder: (folder / "scen.toml").write_text(text)


def _synthetic(line: str):
    """The scenario with a synthetic source carrying `line`."""
    recording = 'kind = "recording"\nfile = "rec.png"'
    return _scenario(SCENARIO.replace(recording, f'kind = "synthetic"\n{line}'))


def _replace_with_folder(folder: Path) -> None:
    (folder / "scen.toml").unlink()
    (folder / "scen.toml").mkdir()


SCENARIO_CASES = {
    "missing": (lambda folder: (folder / "scen.toml").unlink(), "no such"),
    "directory": (_replace_with_folder, "folder"),
    "not-utf8": (lambda folder: (folder / "scen.toml").write_bytes(b'name = "\xff"\n'), "UTF-8"),
    "nested": (_scenario("a = " + "[" * 100_000 + "]" * 100_000), "nested too deeply"),
    "oversized": (_scenario("# " + "x" * 2_000_000 + "\n"), "larger than"),
    "subject-zero": (_synthetic('subject = "s0"'), "subject"),
    "subject-negative": (_synthetic('subject = "s-1"'), "subject"),
    "subject-text": (_synthetic('subject = "sabc"'), "subject"),
    "seed-negative": (_synthetic("seed = -4"), "seed"),
    "rate-huge": (_synthetic("rate_hz = 1e9"), "rate_hz"),
}


@pytest.mark.parametrize("name", sorted(SCENARIO_CASES))
def test_bad_scenario_files(name, world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    prepare, text = SCENARIO_CASES[name]
    prepare(folder)
    case = Case(name, "run scen.toml --render out.png", text=text)
    run_in_process(case, folder, capsys, monkeypatch)


def test_a_far_subject_is_drawn_on_its_own(monkeypatch):
    import glovesim.subjects
    from glovesim.sources import subject_for
    from glovesim.subjects import make_subjects

    def draw_all(*args, **kwargs):
        raise AssertionError("subject_for drew every subject before the one asked for")

    with monkeypatch.context() as patch:
        patch.setattr(glovesim.subjects, "make_subjects", draw_all)
        far = subject_for("s999999", 0)
    assert far.name == "s999999"
    assert subject_for("s12", 3) == make_subjects(12, 3)[11]  # the same data as before


# --- 9: recordings ------------------------------------------------------------------------


def _cell(folder: Path, name: str, column: str, value: str, row: int = 5) -> None:
    lines = (folder / name).read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    (folder / name).write_text("\n".join(lines) + "\n")


def test_recordings_bounded_by_glovesim(world, tmp_path, capsys, monkeypatch):
    """Recording defects caught outside the CSV reader."""
    folder = fresh(world, tmp_path)
    for source, name in (
        ("ref.csv", "far.csv"),
        ("test.csv", "rec.png"),
    ):  # scen.toml reads rec.png
        shutil.copy(folder / source, folder / name)
        last = len((folder / name).read_text().splitlines()) - 1
        _cell(folder, name, "t", "1e5", row=last)
    (folder / "fake.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (folder / "text.npz").write_text("trial,pattern\n")
    (folder / "dir.csv").mkdir()
    for argv, text in [
        ("sense far.csv -o out.csv", "spans"),
        ("run scen.toml", "spans"),
        ("estimate /proc/self/mem test.csv -o out.csv", "cannot read"),
        ("estimate calib.json /proc/self/mem -o out.csv", "cannot read"),
        ("run /proc/self/mem", "cannot read"),
        ("estimate calib.json fake.npz -o out.csv", "npz"),
        ("estimate calib.json text.npz -o out.csv", "npz"),
        ("estimate calib.json dir.csv -o out.csv", "directory"),
        ("estimate calib.json missing.csv -o out.csv", "no such"),
        ("calibrate missing.csv -o c.json", "no such"),
        ("emulate --source missing.csv --duration 1", "no such"),
    ]:
        run_in_process(Case(argv, argv, text=text), folder, capsys, monkeypatch)


VALUE_CASES = {
    "sensor-1e308": ("estimate calib.json bad.csv -o out.csv", "test.csv", "s_index", "1e308"),
    "sensor-negative": ("estimate calib.json bad.csv -o out.csv", "test.csv", "s_index", "-5e9"),
    "angle-1e308": ("sense bad.csv -o out.csv", "ref.csv", "index_pip", "1e308"),
    "angle-400-degrees": ("sense bad.csv -o out.csv", "ref.csv", "index_pip", "400"),
    "calibration-sensor-1e308": ("calibrate bad.csv -o c.json", "cal.csv", "s_thumb", "1e308"),
    "calibration-angle-1e308": ("calibrate bad.csv -o c.json", "cal.csv", "index_mcp", "-1e308"),
    "emulated-sensor-negative": (
        "emulate --source bad.csv --duration 1",
        "test.csv",
        "s_ring",
        "-5e9",
    ),
}


@pytest.mark.parametrize("name", sorted(VALUE_CASES))
def test_recording_values_are_bounded(name, world, tmp_path, capsys, monkeypatch):
    """Cells outside the physical ranges: validated by glovesim.data (finite numbers, sensors
    within the glove's range, angles within +-360 degrees), named by file, row and column."""
    folder = fresh(world, tmp_path)
    argv, source, column, value = VALUE_CASES[name]
    shutil.copy(folder / source, folder / "bad.csv")
    _cell(folder, "bad.csv", column, value)
    run_in_process(Case(name, argv, text="bad.csv"), folder, capsys, monkeypatch)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    column=st.sampled_from(["t", "s_thumb", "s_little", "trial"]),
    # No lone surrogates: they cannot be written to a UTF-8 file at all.
    value=st.text(
        alphabet=st.characters(blacklist_characters=',"\r\n', blacklist_categories=("Cs",)),
        max_size=12,
    )
    | st.floats().map(repr),
)
def test_any_cell_of_a_recording_is_handled(
    column, value, world, tmp_path_factory, capsys, monkeypatch
):
    """Any text in one cell of the recording: exit 0 or 2, one line, never a traceback."""
    folder = tmp_path_factory.mktemp("cell")
    edit = lambda: _cell(folder, "test.csv", column, value)  # noqa: E731
    estimate_edited(world, folder, edit, "test.csv", capsys, monkeypatch)


# --- 10: glove links ----------------------------------------------------------------------


def test_emulate_link_replaces_only_its_own(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    (folder / "precious.txt").write_text("keep me\n")
    (folder / "foreign").symlink_to("cal.csv")
    (folder / "subdir").mkdir()
    for argv, text in [
        ("emulate --link precious.txt --duration 0.2", "not a symlink"),
        ("emulate --link foreign --duration 0.2", "not to a pseudo-terminal"),
        ("emulate --link subdir --duration 0.2", "not a symlink"),
        ("emulate --link nowhere/glove --duration 0.2", "cannot make the link"),
    ]:
        run_in_process(Case(argv, argv, text=text), folder, capsys, monkeypatch)
    # A stale link of a killed emulator (a pty path) is the emulator's: replaced, then removed.
    (folder / "glove").symlink_to("/dev/pts/999999")
    case = Case("stale", "emulate --link glove --duration 0.2", rc=0, changes=("glove",))
    run_in_process(case, folder, capsys, monkeypatch)
    assert not os.path.lexists(folder / "glove")


# --- 11: signals (subprocesses) -----------------------------------------------------------


def _spawn(argv: list[str], folder: Path, system_tmp: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(system_tmp)}
    return subprocess.Popen(
        [sys.executable, "-m", "glovesim", *argv],
        cwd=folder,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(predicate, process: subprocess.Popen) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not predicate():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the command never reached the point to signal"
        time.sleep(0.02)


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_sigterm_while_writing_through_to_a_fifo(world, tmp_path):
    """The finished temporary file waits for the FIFO's reader; SIGTERM removes it."""
    folder = fresh(world, tmp_path)
    system_tmp = tmp_path / "sys"
    system_tmp.mkdir()
    os.mkfifo(folder / "pipe.csv")
    before = snapshot(folder)
    process = _spawn(["estimate", "calib.json", "test.csv", "-o", "pipe.csv"], folder, system_tmp)
    _wait_for(lambda: _temporaries(system_tmp), process)
    time.sleep(0.2)  # the copy is now blocked on the FIFO
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=TIMEOUT_S)
    assert process.returncode == 128 + signal.SIGTERM, err
    assert "terminated by SIGTERM" in err and "Traceback" not in err
    assert not list(system_tmp.iterdir())
    assert snapshot(folder) == before


@pytest.mark.parametrize("signum", [signal.SIGHUP, signal.SIGTERM], ids=["SIGHUP", "SIGTERM"])
def test_signal_while_record_force_waits_for_a_silent_glove(signum, world, tmp_path):
    folder = fresh(world, tmp_path)
    system_tmp = tmp_path / "sys"
    system_tmp.mkdir()
    master, slave = os.openpty()
    try:
        port = os.ttyname(slave)
        argv = ["record", "--port", port, "-o", "test.csv", "--force", "--timeout", "30"]
        before = snapshot(folder)
        process = _spawn(argv, folder, system_tmp)
        _wait_for(lambda: _temporaries(folder), process)
        process.send_signal(signum)
        _, err = process.communicate(timeout=TIMEOUT_S)
    finally:
        os.close(master)
        os.close(slave)
    assert process.returncode == 128 + signum, err
    assert f"terminated by {signal.Signals(signum).name}" in err and "Traceback" not in err
    assert snapshot(folder) == before  # the good recording untouched, no temporary file


def test_record_force_against_a_silent_glove_says_so(world, tmp_path, capsys, monkeypatch):
    folder = fresh(world, tmp_path)
    master, slave = os.openpty()
    try:
        argv = f"record --port {os.ttyname(slave)} -o test.csv --force --timeout 0.3"
        case = Case("silent", argv, text="left unchanged")
        run_in_process(case, folder, capsys, monkeypatch)
    finally:
        os.close(master)
        os.close(slave)
