"""Batch evaluation: a grid of grasp runs, their runs.csv, resume, and the summary.

A grid's cells are scenario x subject x seed x method x perturbation draw
(`glovesim evaluate`, docs/evaluate.md). `build_grid` validates everything before the first
run: the scenarios (as `glovesim run` reads them), the subjects, seeds, methods, the
--perturb spec, the time step and the grid's size. `evaluate` runs the cells that
RESULTS_DIR/runs.csv does not hold yet on a backend (glovesim.backends), appends one row per
run as it finishes, and writes summary.json, summary.md and summary.png
(glovesim.evaluation_summary).

Rows are a function of their cell alone: the perturbation is drawn from a generator seeded by
the cell's seed, draw, grasp and subject (not by the order of the runs), the synthetic
calibration is deterministic, and MuJoCo is. So the same grid gives the same rows, timings
aside (TIMING_COLUMNS), whatever the backend, the worker count or the order.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from glovesim.atomic import atomic_write
from glovesim.backends import Backend, make_backend
from glovesim.blas import one_blas_thread
from glovesim.errors import DataFormatError, GlovesimError
from glovesim.limits import MAX_SUBJECT_NUMBER, MAX_SUBJECTS, check_count, check_seed
from glovesim.outputs import check_outputs

if TYPE_CHECKING:  # both import MuJoCo, which the grid's bookkeeping does not need
    from glovesim.sim.perturbation import Perturbation
    from glovesim.sim.scenario import Scenario

__all__ = [
    "IDENTITY_COLUMNS",
    "MAX_CELLS",
    "MAX_DRAWS",
    "MAX_SEEDS",
    "RESULT_COLUMNS",
    "RUNS_FILE",
    "TIMING_COLUMNS",
    "Cell",
    "EvaluationError",
    "Grid",
    "build_grid",
    "cell_rows",
    "evaluate",
    "read_runs",
    "subject_names",
]

RUNS_FILE = "runs.csv"
GRID_FILE = "grid.json"
LOCK_FILE = ".lock"
# Bounds (beside glovesim.limits' on subjects and seeds): a grid is a few thousand runs of
# seconds each, not an accident of a typo.
MAX_SEEDS = 1000
MAX_DRAWS = 100
MAX_CELLS = 20000
# Cells sharing a calibration (subject, seed, method) go to one worker together, up to this
# many: each process calibrates a subject once (glovesim.sources caches it).
_CHUNK = 5

# What identifies a run; then what was drawn; then the outcome; then every other flat field of
# RunResult.to_dict() in its order (dicts flattened as "key.subkey").
IDENTITY_COLUMNS: tuple[str, ...] = (
    "scenario",
    "path",
    "grasp",
    "subject",
    "seed",
    "method",
    "draw",
)
RESULT_COLUMNS: tuple[str, ...] = (
    "success",
    "reason",
    "lift_m",
    "slip_mm",
    "max_penetration_mm",
    "wall_s",
)
# Columns that measure the machine, not the run: they differ between two runs of one cell.
TIMING_COLUMNS: tuple[str, ...] = ("wall_s", "setup_s", "realtime_factor", "loop_realtime_factor")
_KEY_COLUMNS = ("scenario", "subject", "seed", "method", "draw")
# to_dict fields that are strings described better by the identity columns.
_SKIPPED_FIELDS = ("source",)


class EvaluationError(GlovesimError):
    """A grid, its flags, or its results folder cannot be evaluated."""


@dataclass(frozen=True)
class Cell:
    """One run of a grid: the scenario as it runs (subject, seed, method and time step already
    replaced), and what identifies it in runs.csv. method is "" for a reference source."""

    scenario: Scenario
    subject: str
    seed: int
    method: str
    draw: int
    perturbation: Perturbation

    @property
    def key(self) -> tuple[str, str, str, str, str]:
        """The cell as runs.csv spells it (scenario, subject, seed, method, draw)."""
        return (self.scenario.name, self.subject, str(self.seed), self.method, str(self.draw))


@dataclass(frozen=True)
class Grid:
    """The cells of an evaluation, in a fixed order, and the settings they were built with."""

    cells: tuple[Cell, ...]
    settings: dict[str, Any]

    def __len__(self) -> int:
        return len(self.cells)


def subject_names(subjects: int | Sequence[str] | None) -> list[str] | None:
    """`--subjects N` (s01..sNN) or a list of names ("average" or sNN), validated; None
    keeps each scenario's own."""
    if subjects is None:
        return None
    if isinstance(subjects, int):
        check_count(subjects, "--subjects", high=MAX_SUBJECTS)
        return [f"s{k:02d}" for k in range(1, subjects + 1)]
    names = list(subjects)
    if not names:
        raise EvaluationError("--subjects: no subject named")
    for name in names:
        if name != "average" and not (
            len(name) >= 2 and name[0] == "s" and name[1:].isdigit() and int(name[1:]) > 0
        ):
            raise EvaluationError(f"--subjects: '{name}' is neither 'average' nor sNN (s01, ...)")
        if name != "average":
            check_count(int(name[1:]), f"--subjects: '{name}': the number", high=MAX_SUBJECT_NUMBER)
    if len(set(names)) != len(names):
        raise EvaluationError("--subjects: a subject is named twice")
    return names


def _seeds(seeds: Sequence[int] | None) -> list[int] | None:
    if seeds is None:
        return None
    seeds = list(seeds)
    if not 1 <= len(seeds) <= MAX_SEEDS:
        raise EvaluationError(f"--seeds: give 1 to {MAX_SEEDS} seeds, not {len(seeds)}")
    for seed in seeds:
        check_seed(seed, "--seeds: each seed")
    if len(set(seeds)) != len(seeds):
        raise EvaluationError("--seeds: a seed is given twice")
    return seeds


def _methods(methods: Sequence[str] | None) -> list[str] | None:
    if methods is None:
        return None
    from glovesim.estimators import ESTIMATORS

    methods = list(methods)
    if not methods:
        raise EvaluationError("--methods: no method named")
    for method in methods:
        if method not in ESTIMATORS:
            raise EvaluationError(f"--methods: '{method}' is not one of {', '.join(ESTIMATORS)}")
    if len(set(methods)) != len(methods):
        raise EvaluationError("--methods: a method is given twice")
    return methods


def _perturbation_seed(seed: int, draw: int, grasp: str, subject: str) -> np.random.Generator:
    """The generator of one cell's perturbation. The estimator is not in the key: the methods
    of one cell meet the same wrist error and object (a paired comparison), and so does the
    reference run of the same grasp, subject and seed."""
    words = [seed, draw, zlib.crc32(grasp.encode()), zlib.crc32(subject.encode())]
    return np.random.default_rng(np.random.SeedSequence(words))


def build_grid(
    paths: Sequence[str | Path],
    *,
    subjects: int | Sequence[str] | None = None,
    seeds: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    perturb: str | None = None,
    draws: int = 1,
    timestep_s: float | None = None,
    allow_outside: bool = False,
) -> Grid:
    """Validate the scenarios and the flags, and list the cells (scenario-major within each
    subject, seed and method, so that runs sharing a calibration are neighbours).
    `allow_outside` lets the scenarios read files outside their folder (as `glovesim run`)."""
    from glovesim.sim.perturbation import PerturbationSpec
    from glovesim.sim.scenario import load_scenario, scenario_files, timestep_problem

    if not paths:
        raise EvaluationError("name at least one scenario file or folder")
    spec = PerturbationSpec.parse(perturb)
    check_count(draws, "--draws", high=MAX_DRAWS)
    if draws > 1 and spec.is_identity:
        raise EvaluationError("--draws needs --perturb: without it every draw is the same run")
    if timestep_s is not None:
        problem = timestep_problem(float(timestep_s))
        if problem is not None:
            raise EvaluationError(f"--timestep: {problem}")
    subject_list = subject_names(subjects)
    seed_list = _seeds(seeds)
    method_list = _methods(methods)

    files: list[Path] = []
    for path in paths:
        files.extend(scenario_files(path))
    scenarios = [load_scenario(file, allow_outside=allow_outside) for file in files]
    names: dict[str, Path] = {}
    for scenario, file in zip(scenarios, files, strict=True):
        if scenario.name in names:
            raise EvaluationError(
                f"{file}: scenario name '{scenario.name}' is also the name of "
                f"{names[scenario.name]} (runs.csv tells runs apart by name)"
            )
        names[scenario.name] = file
        if (
            method_list is not None
            and scenario.source.kind != "reference"
            and scenario.estimator.calibration != "synthetic"
        ):
            raise EvaluationError(
                f"{file}: [estimator].calibration is a file ({scenario.estimator.calibration}), "
                "which fixes the method; --methods needs calibration = 'synthetic'"
            )

    cells: list[Cell] = []
    for scenario in scenarios:
        source = scenario.source
        # A recording is one person: --subjects does not apply (seeds still draw the
        # perturbation).
        cell_subjects = [""] if source.kind == "recording" else subject_list or [source.subject]
        cell_methods = (
            [""] if source.kind == "reference" else (method_list or [scenario.estimator.method])
        )
        for subject in cell_subjects:
            for seed in seed_list or [source.seed]:
                for method in cell_methods:
                    variant = _variant(scenario, subject, seed, method, timestep_s)
                    for draw in range(draws):
                        rng = _perturbation_seed(seed, draw, scenario.grasp, subject)
                        cells.append(Cell(variant, subject, seed, method, draw, spec.draw(rng)))
                        if len(cells) > MAX_CELLS:
                            raise EvaluationError(
                                f"the grid has more than {MAX_CELLS} runs; split it"
                            )
    order = {name: index for index, name in enumerate(names)}
    cells.sort(key=lambda c: (c.subject, c.seed, c.method, c.draw, order[c.scenario.name]))
    settings = {
        "scenarios": [str(file) for file in files],
        "subjects": subject_list,
        "seeds": seed_list,
        "methods": method_list,
        "perturb": spec.text(),
        "draws": draws,
        "timestep_s": timestep_s,
    }
    return Grid(cells=tuple(cells), settings=settings)


def _variant(
    scenario: Scenario, subject: str, seed: int, method: str, timestep_s: float | None
) -> Scenario:
    """The scenario with a cell's subject, seed, method and time step."""
    from glovesim.sim.scenario import PhysicsSection

    source = scenario.source
    changes: dict[str, Any] = {}
    if source.kind != "recording":
        changes["source"] = dataclasses.replace(source, subject=subject, seed=seed)
    else:
        changes["source"] = dataclasses.replace(source, seed=seed)
    if method:
        changes["estimator"] = dataclasses.replace(scenario.estimator, method=method)
    if timestep_s is not None:
        changes["physics"] = PhysicsSection(timestep_s=float(timestep_s))
    return dataclasses.replace(scenario, **changes)


# --- one run -> one row ------------------------------------------------------------------------


def _flatten(payload: dict[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    for key, value in payload.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, f"{name}.")
        elif value is None or isinstance(value, bool | int | float):
            yield name, value


def _row(cell: Cell, result: dict[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {
        "scenario": cell.scenario.name,
        "path": "" if cell.scenario.path is None else str(cell.scenario.path),
        "grasp": cell.scenario.grasp,
        "subject": cell.subject,
        "seed": cell.seed,
        "method": cell.method,
        "draw": cell.draw,
    }
    row.update(cell.perturbation.columns())
    fields = dict(result)
    fields["wall_s"] = fields.pop("wall_time_s", None)
    for column in RESULT_COLUMNS:
        row[column] = fields.get(column)
    taken = set(row) | set(_SKIPPED_FIELDS)
    for name, value in _flatten(fields):
        if name not in taken:
            row[name] = value
    return row


def cell_rows(cells: Sequence[Cell]) -> list[dict[str, Any]] | str:
    """Run cells in this process: their rows, or the one-line message of the user error
    (a GlovesimError) that stopped one. The function the backends map over.

    BLAS runs single-threaded meanwhile: a backend runs one process per core, and OpenBLAS's
    spinning threads made the synthetic calibration's small fits three times slower on a busy
    2-core machine (glovesim.calibration does the same for `glovesim estimate`)."""
    from glovesim.sim.runner import run_scenario

    rows = []
    with one_blas_thread():
        for cell in cells:
            try:
                result = run_scenario(cell.scenario, log_fps=None, perturbation=cell.perturbation)
            except GlovesimError as error:
                return f"{cell.scenario.name} (subject {cell.subject}, seed {cell.seed}): {error}"
            rows.append(_row(cell, result.to_dict()))
    return rows


# --- runs.csv ------------------------------------------------------------------------------------


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return str(value)


def _csv_line(values: Iterable[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(list(values))
    return buffer.getvalue()


def read_runs(path: str | Path, *, repair: bool = False) -> tuple[list[str], list[dict[str, str]]]:
    """The header and rows of a runs.csv. A last line without its newline is a row torn by a
    kill: it is dropped (and, with `repair`, cut from the file so appends start clean)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return [], []
    end = data.rfind(b"\n") + 1
    if end < len(data):
        data = data[:end]
        if repair:
            with open(path, "r+b") as handle:
                handle.truncate(end)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise DataFormatError(path, f"not UTF-8 text ({error})") from None
    records = list(csv.reader(io.StringIO(text)))
    if not records:
        return [], []
    header = records[0]
    missing = [c for c in (*IDENTITY_COLUMNS, *RESULT_COLUMNS) if c not in header]
    if missing:
        raise DataFormatError(path, f"not a runs file: no column {missing[0]}", row=1)
    rows = []
    for number, record in enumerate(records[1:], start=2):
        if len(record) != len(header):
            raise DataFormatError(
                path, f"{len(record)} fields, the header has {len(header)}", row=number
            )
        rows.append(dict(zip(header, record, strict=True)))
    return header, rows


class _RunsWriter:
    """Appends rows to runs.csv, one flushed line per run (a kill loses only runs in flight).
    The header is the first new row's columns, or the file's own, which a new row must match."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = path
        self.header = header
        self._handle = None

    def write(self, row: dict[str, Any]) -> None:
        columns = list(row)
        if not self.header:
            self.header = columns
            self._open().write(_csv_line(columns))
        elif columns != self.header:
            missing = [c for c in self.header if c not in row]
            extra = [c for c in columns if c not in self.header]
            detail = []
            if missing:
                detail.append(f"it has {', '.join(missing[:4])} which runs now lack")
            if extra:
                detail.append(f"runs now add {', '.join(extra[:4])}")
            raise EvaluationError(
                f"{self.path}: its columns differ from this glovesim's ("
                f"{'; '.join(detail) or 'another order'}): it was written by another version; "
                "evaluate into another -o folder"
            )
        handle = self._open()
        handle.write(_csv_line(_text(row[c]) for c in self.header))
        handle.flush()

    def _open(self):
        if self._handle is None:
            # Kept open across writes (closed by close()): one flushed line per run.
            self._handle = open(self.path, "a", encoding="utf-8", newline="")  # noqa: SIM115
        return self._handle

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def _check_results_dir(results_dir: Path, grid: Grid, resume: bool) -> None:
    runs = results_dir / RUNS_FILE
    grid_file = results_dir / GRID_FILE
    if results_dir.exists() and not results_dir.is_dir():
        raise EvaluationError(f"{results_dir}: exists and is not a folder")
    if not resume:
        if runs.exists() and runs.stat().st_size > 0:
            raise EvaluationError(
                f"{runs}: exists; add --resume to continue it, or choose another -o folder"
            )
        return
    if grid_file.exists():
        try:
            earlier = json.loads(grid_file.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise DataFormatError(grid_file, f"not valid JSON: {error}") from None
        if not isinstance(earlier, dict):
            raise DataFormatError(grid_file, "expected a JSON object")
        for key, flag in (("perturb", "--perturb"), ("timestep_s", "--timestep")):
            if earlier.get(key) != grid.settings[key]:
                raise EvaluationError(
                    f"{results_dir}: was evaluated with {flag} {earlier.get(key)!r}, now "
                    f"{grid.settings[key]!r}: resume with the same, or choose another -o folder"
                )


def _leading_columns() -> list[str]:
    """The columns every row starts with, whatever RunResult.to_dict() adds after them."""
    from glovesim.sim.perturbation import PERTURBATION_COLUMNS

    return [*IDENTITY_COLUMNS, *PERTURBATION_COLUMNS, *RESULT_COLUMNS]


def _calibrates(cell: Cell) -> bool:
    scenario = cell.scenario
    return scenario.source.kind == "synthetic" and scenario.estimator.calibration == "synthetic"


def _chunks(cells: Sequence[Cell]) -> list[list[Cell]]:
    """Neighbouring cells sharing a synthetic calibration (subject, seed, method), up to
    _CHUNK each; every other cell alone (the finest balance between workers)."""
    chunks: list[list[Cell]] = []
    for cell in cells:
        last = chunks[-1] if chunks else None
        if (
            last
            and _calibrates(cell)
            and _calibrates(last[0])
            and len(last) < _CHUNK
            and (last[0].subject, last[0].seed, last[0].method)
            == (cell.subject, cell.seed, cell.method)
        ):
            last.append(cell)
        else:
            chunks.append([cell])
    return chunks


def evaluate(
    grid: Grid,
    results_dir: str | Path,
    *,
    backend: str | Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the grid's cells not yet in RESULTS_DIR/runs.csv, append their rows as they finish,
    and write the summary (returned as summary.json holds it). `backend` is a name of
    glovesim.backends.BACKENDS (started with `workers` / `address` and closed here) or a
    running Backend (left open: the benchmark keeps one warm across grids)."""
    from glovesim.evaluation_summary import SUMMARY_FILES, write_summary

    results_dir = Path(results_dir)
    _check_results_dir(results_dir, grid, resume)
    # What is written here must not be a file the scenarios read.
    outputs = [results_dir / name for name in (RUNS_FILE, GRID_FILE, *SUMMARY_FILES)]
    check_outputs(outputs, {f for cell in grid.cells for f in cell.scenario.input_files()})
    runs_path = results_dir / RUNS_FILE
    header, rows = _existing_runs(runs_path, repair=False)
    if _todo(grid, rows):
        with contextlib.ExitStack() as stack:
            # The backend first: a bad --workers or a missing Ray writes nothing.
            runner = (
                backend
                if isinstance(backend, Backend)
                else stack.enter_context(make_backend(backend, workers, address))
            )
            results_dir.mkdir(parents=True, exist_ok=True)
            stack.enter_context(_exclusive(results_dir))
            header, rows = _existing_runs(runs_path, repair=True)
            todo = _todo(grid, rows)
            with atomic_write(results_dir / GRID_FILE) as handle:
                json.dump(grid.settings, handle, indent=2)
                handle.write("\n")
            _run_cells(runner, todo, _RunsWriter(runs_path, header), progress)
        header, rows = read_runs(runs_path)
    keys = {cell.key for cell in grid.cells}
    in_grid = [row for row in rows if _row_key(row) in keys]
    return write_summary(results_dir, header, in_grid, grid.settings)


def _row_key(row: dict[str, str]) -> tuple[str, ...]:
    return tuple(row[c] for c in _KEY_COLUMNS)


def _todo(grid: Grid, rows: Sequence[dict[str, str]]) -> list[Cell]:
    done = {_row_key(row) for row in rows}
    return [cell for cell in grid.cells if cell.key not in done]


def _existing_runs(path: Path, *, repair: bool) -> tuple[list[str], list[dict[str, str]]]:
    """read_runs, refusing a runs.csv that does not start with this glovesim's columns."""
    header, rows = read_runs(path, repair=repair)
    leading = _leading_columns()
    if header and header[: len(leading)] != leading:
        raise EvaluationError(
            f"{path}: its columns are not this glovesim's ({', '.join(header[:3])}, ...): "
            "it was written by another version; evaluate into another -o folder"
        )
    return header, rows


@contextlib.contextmanager
def _exclusive(results_dir: Path) -> Iterator[None]:
    """Hold RESULTS_DIR for one evaluate at a time (two resumes at once would run the same
    cells twice). An advisory lock the system drops when the process dies, even by SIGKILL;
    where there is no fcntl (Windows) it is not taken."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(results_dir / LOCK_FILE, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise EvaluationError(
                f"{results_dir}: another glovesim evaluate is writing into it"
            ) from None
        yield


def _run_cells(runner: Backend, todo: list[Cell], writer: _RunsWriter, progress: bool) -> None:
    from tqdm import tqdm

    chunks = _chunks(todo)
    bar = tqdm(
        total=len(todo),
        unit="run",
        desc="evaluate",
        disable=None if progress else True,
        file=None,
    )
    try:
        for _, outcome in runner.imap(cell_rows, chunks):
            if isinstance(outcome, str):
                raise EvaluationError(outcome)
            for row in outcome:
                writer.write(row)
            bar.update(len(outcome))
    finally:
        writer.close()
        bar.close()
