"""The interchange CSV of docs/data-format.md: read, validate, write (atomically).

Files whose name ends in .npz are the binary twin: the same columns, one array each, exact,
loaded without pickle. The CSV parsing and formatting itself lives in glovesim/table_io.py;
this module knows what the columns mean: which are numbers, which are required, the physical
range of each (SENSOR_LIMITS, ANGLE_LIMIT_DEG, RATIO_LIMIT, TIME_LIMIT_S) and the bounds on a
file (MAX_FILE_BYTES, MAX_ROWS, MAX_SPAN_S); docs/data-format.md lists them.

A `Recording` holds one file's samples column-wise: trial and pattern labels, time, the five
sensor values (when present), the angle columns present, and any extra columns, passed through.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glovesim.atomic import atomic_write
from glovesim.errors import DataFormatError
from glovesim.joints import JOINT_NAMES, SENSOR_COLUMNS, ratio_column
from glovesim.limits import ANGLE_LIMIT_DEG
from glovesim.table_io import read_csv_columns, read_csv_header, write_csv_blocks

__all__ = [
    "ANGLE_LIMIT_DEG",
    "ESTIMATE_DECIMALS",
    "MAX_FILE_BYTES",
    "MAX_ROWS",
    "MAX_SPAN_S",
    "RATIO_LIMIT",
    "SENSOR_LIMITS",
    "TIME_LIMIT_S",
    "Recording",
    "Trial",
    "normalised_time",
    "read_recording",
    "validate_recording",
    "write_recording",
    "write_recording_blocks",
]

# Bounds on one file, so that no input can make a command hang or eat the machine's memory.
MAX_FILE_BYTES = 2 * 1024**3  # a 5 M-row recording with every column fits twice over
MAX_ROWS = 5_000_000  # 14 h at 100 Hz; about 1.1 GB of float64 with all 28 columns
# The sum over trials of each trial's time span. `glovesim sense` resamples every trial on the
# glove's clock, so its output has about span x rate rows: 10 h at 100 Hz is 3.6 M rows.
MAX_SPAN_S = 36_000.0
TIME_LIMIT_S = 1e7  # |t|: time since the start of a trial, so a few hours at most in practice

# Physical ranges. The DG5 reports 0..1000; a synthetic glove without saturation (and drift)
# can leave that range, so files allow one full scale either side. Angles: one full turn
# (glovesim.limits.ANGLE_LIMIT_DEG, shared with calibration files).
SENSOR_LIMITS = (-1000.0, 2000.0)
RATIO_LIMIT = 1000.0  # r_p are blend weights (0..1); the bound only keeps sums finite

# Estimates are written with this many decimals in angle (degrees) and ratio columns: 1e-4
# deg is far below any glove's resolution. Time is written exactly; .npz files are exact.
ESTIMATE_DECIMALS = 4


@dataclass(frozen=True)
class Trial:
    """One continuous trial of a recording: the row indices it owns, in file order."""

    name: str
    pattern: str
    rows: np.ndarray


@dataclass
class Recording:
    """Samples of one interchange file, column-wise.

    `sensors` is (N, 5) in SENSOR_COLUMNS order, or None when the file has no sensor columns.
    `angles` maps canonical joint names to (N,) arrays in degrees; `extra` holds every other
    column as strings so it can be written back unchanged. `ratios` maps pattern names to the
    r_p columns of an estimate file."""

    trial: np.ndarray
    pattern: np.ndarray
    t: np.ndarray
    sensors: np.ndarray | None = None
    angles: dict[str, np.ndarray] = field(default_factory=dict)
    ratios: dict[str, np.ndarray] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self) -> None:
        n = len(self.t)
        self.trial = np.asarray(self.trial, dtype=object)
        self.pattern = np.asarray(self.pattern, dtype=object)
        self.t = np.asarray(self.t, dtype=float)
        if self.sensors is not None:
            self.sensors = np.asarray(self.sensors, dtype=float).reshape(n, len(SENSOR_COLUMNS))
        for name, values in self.angles.items():
            if name not in JOINT_NAMES:
                raise ValueError(f"not a canonical joint: {name}")
            self.angles[name] = np.asarray(values, dtype=float)
        if len(self.trial) != n or len(self.pattern) != n:
            raise ValueError("trial, pattern and t must have the same length")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def angle_names(self) -> tuple[str, ...]:
        """Angle columns present, in canonical order."""
        return tuple(name for name in JOINT_NAMES if name in self.angles)

    def angle_matrix(self, names: Sequence[str] | None = None) -> np.ndarray:
        """(N, J) array of the named angle columns (default: all present, canonical order)."""
        names = self.angle_names if names is None else names
        if not names:
            return np.zeros((len(self), 0))
        return np.column_stack([self.angles[name] for name in names])

    def trials(self) -> list[Trial]:
        """The trials in order of first appearance. A trial's rows need not be contiguous."""
        names, codes = _first_appearance(self.trial)
        rows = np.argsort(codes, kind="stable")
        bounds = np.cumsum(np.bincount(codes, minlength=len(names)))[:-1]
        return [
            Trial(name=name, pattern=str(self.pattern[index[0]]), rows=index)
            for name, index in zip(names, np.split(rows, bounds), strict=True)
        ]

    def patterns(self) -> list[str]:
        """Pattern names in order of first appearance (empty names skipped)."""
        names, _ = _first_appearance(self.pattern)
        return [str(name) for name in names if name]

    def select(self, rows: np.ndarray) -> Recording:
        """A new recording holding only `rows` (an index or boolean array)."""
        return Recording(
            trial=self.trial[rows],
            pattern=self.pattern[rows],
            t=self.t[rows],
            sensors=None if self.sensors is None else self.sensors[rows],
            angles={k: v[rows] for k, v in self.angles.items()},
            ratios={k: v[rows] for k, v in self.ratios.items()},
            extra={k: v[rows] for k, v in self.extra.items()},
            source=self.source,
        )

    @staticmethod
    def concatenate(recordings: Sequence[Recording]) -> Recording:
        """Rows of several recordings, one after the other (columns: those all of them have)."""
        if not recordings:
            raise ValueError("nothing to concatenate")
        has_sensors = all(r.sensors is not None for r in recordings)
        angle_names = set.intersection(*(set(r.angles) for r in recordings))
        ratio_names = set.intersection(*(set(r.ratios) for r in recordings))
        extra_names = set.intersection(*(set(r.extra) for r in recordings))
        return Recording(
            trial=np.concatenate([r.trial for r in recordings]),
            pattern=np.concatenate([r.pattern for r in recordings]),
            t=np.concatenate([r.t for r in recordings]),
            sensors=np.concatenate([r.sensors for r in recordings]) if has_sensors else None,
            angles={
                k: np.concatenate([r.angles[k] for r in recordings])
                for k in JOINT_NAMES
                if k in angle_names
            },
            ratios={k: np.concatenate([r.ratios[k] for r in recordings]) for k in ratio_names},
            extra={
                k: np.concatenate([r.extra[k] for r in recordings]) for k in sorted(extra_names)
            },
        )


def _first_appearance(labels: np.ndarray) -> tuple[list, np.ndarray]:
    """The distinct labels in order of first appearance, and each row's index among them."""
    codes_of: dict[object, int] = {}
    codes = np.fromiter(
        (codes_of.setdefault(label, len(codes_of)) for label in labels),
        dtype=np.intp,
        count=len(labels),
    )
    return list(codes_of), codes


def normalised_time(t: np.ndarray) -> np.ndarray:
    """A trial's time rescaled to run from 0 (its first sample) to 1 (its last)."""
    t = np.asarray(t, dtype=float)
    span = t[-1] - t[0] if len(t) else 0.0
    if span <= 0:
        return np.linspace(0.0, 1.0, len(t)) if len(t) > 1 else np.zeros(len(t))
    return (t - t[0]) / span


def read_recording(
    path: str | Path,
    *,
    require_sensors: bool = False,
    require_angles: bool = False,
    require_patterns: bool = False,
    columns: Iterable[str] | None = None,
) -> Recording:
    """Read and validate an interchange CSV (or its .npz twin).

    `columns` reads only the named columns of a CSV (the others are neither parsed nor checked,
    as if absent): `glovesim estimate` needs only trial, pattern, t and the sensors.

    Sensor cells must be finite numbers when the sensor columns exist; angle cells must be
    finite when present (an empty angle cell is missing and reads as NaN); every value must lie
    in its physical range (the *_LIMIT* constants) and the file within MAX_FILE_BYTES, MAX_ROWS and
    MAX_SPAN_S. A bad cell raises a DataFormatError naming file, row and column. A file
    without a `t` column gets the row index at 100 Hz within each trial; one without `trial`
    is a single trial."""
    path = str(path)
    if path.endswith(".npz"):
        recording = _read_npz(path)
        _check_requirements(recording, path, require_sensors, require_angles, require_patterns)
        _check_time(recording, path)
        return recording
    header = read_csv_header(path, max_bytes=MAX_FILE_BYTES)
    duplicates = sorted({c for c in header if header.count(c) > 1})
    if duplicates:
        raise DataFormatError(path, f"duplicate column(s): {', '.join(duplicates)}", row=1)
    include = None if columns is None else set(columns)
    index = {name: i for i, name in enumerate(header) if include is None or name in include}

    present_sensors = [c for c in SENSOR_COLUMNS if c in index]
    if present_sensors and len(present_sensors) < len(SENSOR_COLUMNS):
        missing = [c for c in SENSOR_COLUMNS if c not in index]
        raise DataFormatError(path, f"missing sensor column(s): {', '.join(missing)}", row=1)
    if require_sensors and not present_sensors:
        raise DataFormatError(path, f"missing sensor columns ({', '.join(SENSOR_COLUMNS)})", row=1)
    angle_names = [name for name in JOINT_NAMES if name in index]
    if require_angles and not angle_names:
        raise DataFormatError(path, "no angle columns (such as index_pip)", row=1)
    if require_patterns and "pattern" not in index:
        raise DataFormatError(path, "missing column 'pattern'", row=1)
    ratio_names = [c[2:] for c in index if c.startswith("r_") and len(c) > 2]
    ratio_columns = [ratio_column(p) for p in ratio_names]
    known = set(SENSOR_COLUMNS) | set(angle_names) | {"trial", "pattern", "t"}
    known |= set(ratio_columns)
    extra_names = [c for c in index if c not in known]
    required = [*present_sensors, *(["t"] if "t" in index else [])]
    numeric = [*required, *angle_names, *ratio_columns]

    cells = read_csv_columns(
        path,
        header,
        numeric=numeric,
        required=required,
        max_rows=MAX_ROWS,
        include=index,
        strip=("trial", "pattern"),
    )
    n = len(next(iter(cells.values())))
    for name in numeric:
        _check_range(path, name, cells[name], rows=True)
    trial = cells["trial"] if "trial" in index else _constant("trial", n)
    empty = np.flatnonzero(trial == "")
    if len(empty):
        raise DataFormatError(path, "empty trial name", row=int(empty[0]) + 2, column="trial")
    pattern = cells["pattern"] if "pattern" in index else _constant("", n)
    if require_patterns:
        empty = np.flatnonzero(pattern == "")
        if len(empty):
            raise DataFormatError(
                path, "empty pattern name", row=int(empty[0]) + 2, column="pattern"
            )
    recording = Recording(
        trial=trial,
        pattern=pattern,
        t=cells["t"] if "t" in index else np.zeros(n),
        sensors=_stacked(cells, SENSOR_COLUMNS) if present_sensors else None,
        angles={name: cells[name] for name in angle_names},
        ratios={name: cells[ratio_column(name)] for name in ratio_names},
        extra={name: cells[name] for name in extra_names},
        source=path,
    )
    if "t" not in index:
        for tr in recording.trials():
            recording.t[tr.rows] = np.arange(len(tr.rows)) / 100.0
    _check_time(recording, path)
    return recording


def _stacked(cells: dict[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """The named columns side by side, each dropped from `cells` once copied: the peak holds
    the matrix and one column, not the matrix and all of them."""
    out = np.empty((len(cells[names[0]]), len(names)))
    for j, name in enumerate(names):
        out[:, j] = cells.pop(name)
    return out


def _constant(word: str, n: int) -> np.ndarray:
    out = np.empty(n, dtype=object)
    out[:] = word
    return out


def _limits_of(column: str) -> tuple[float, float, str]:
    if column == "t":
        return -TIME_LIMIT_S, TIME_LIMIT_S, "s (time since the start of the trial)"
    if column in SENSOR_COLUMNS:
        low, high = SENSOR_LIMITS
        return low, high, "(DG5 counts: 0..1000, one full scale of slack either side)"
    if column in JOINT_NAMES:
        return -ANGLE_LIMIT_DEG, ANGLE_LIMIT_DEG, "deg"
    return -RATIO_LIMIT, RATIO_LIMIT, "(a pattern ratio)"


def _check_range(path: str, column: str, values: np.ndarray, *, rows: bool) -> None:
    """Values of `column` must lie within LIMITS; NaN (a missing value) passes."""
    low, high, unit = _limits_of(column)
    with np.errstate(invalid="ignore"):
        bad = (values < low) | (values > high)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = {"row": k + 2} if rows else {}
        prefix = "" if rows else f"sample {k}: "
        raise DataFormatError(
            path,
            f"{prefix}{values[k]:g} is outside {low:g}..{high:g} {unit}",
            column=column,
            **where,
        )


def _check_requirements(
    recording: Recording,
    path: str,
    require_sensors: bool,
    require_angles: bool,
    require_patterns: bool,
) -> None:
    if require_sensors and recording.sensors is None:
        raise DataFormatError(path, f"missing sensor columns ({', '.join(SENSOR_COLUMNS)})")
    if require_angles and not recording.angles:
        raise DataFormatError(path, "no angle columns (such as index_pip)")
    if require_patterns:
        empty = np.flatnonzero(recording.pattern == "")
        if len(empty):
            raise DataFormatError(
                path, f"empty pattern name at sample {empty[0]}", column="pattern"
            )


def _read_npz(path: str) -> Recording:
    """The binary twin: one array per column, same names as the CSV. Never unpickles."""
    try:
        archive = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataFormatError(path, "no such file") from None
    except (OSError, ValueError) as error:
        raise DataFormatError(path, f"not a readable .npz file ({error})") from None
    with archive:
        # The archive's own record of each array's size, before anything is decompressed.
        unpacked = sum(info.file_size for info in archive.zip.infolist())
        if unpacked > MAX_FILE_BYTES:
            raise DataFormatError(
                path, f"holds {unpacked:,} bytes of arrays; the limit is {MAX_FILE_BYTES:,}"
            )
        try:
            columns = {name: archive[name] for name in archive.files}
        except ValueError as error:  # object arrays would need pickle: refuse them
            raise DataFormatError(path, f"unsupported array in .npz file ({error})") from None
    lengths = {name: len(values) for name, values in columns.items() if values.ndim == 1}
    if not lengths or len(set(lengths.values())) != 1 or len(lengths) != len(columns):
        raise DataFormatError(path, "every .npz column must be a 1-D array of the same length")
    n = next(iter(lengths.values()))
    if n == 0:
        raise DataFormatError(path, "no samples")
    if n > MAX_ROWS:
        raise DataFormatError(path, f"{n:,} samples; the limit is {MAX_ROWS:,}")

    def numeric(name: str, required: bool) -> np.ndarray:
        values = columns[name]
        if values.dtype.kind not in "fiu":
            raise DataFormatError(path, f"not numeric ({values.dtype})", column=name)
        values = values.astype(float)
        bad = ~np.isfinite(values) if required else np.isinf(values)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(path, f"sample {k}: not a finite number", column=name)
        _check_range(path, name, values, rows=False)
        return values

    def text(name: str, default: str) -> np.ndarray:
        if name not in columns:
            return np.full(n, default, dtype=object)
        return columns[name].astype(str).astype(object)

    present = [c for c in SENSOR_COLUMNS if c in columns]
    if present and len(present) < len(SENSOR_COLUMNS):
        missing = [c for c in SENSOR_COLUMNS if c not in columns]
        raise DataFormatError(path, f"missing sensor column(s): {', '.join(missing)}")
    ratio_names = [c[2:] for c in columns if c.startswith("r_") and len(c) > 2]
    known = {"trial", "pattern", "t", *SENSOR_COLUMNS, *JOINT_NAMES}
    known |= {ratio_column(p) for p in ratio_names}
    return Recording(
        trial=text("trial", "trial"),
        pattern=text("pattern", ""),
        t=numeric("t", True) if "t" in columns else np.zeros(n),
        sensors=np.column_stack([numeric(c, True) for c in SENSOR_COLUMNS]) if present else None,
        angles={j: numeric(j, False) for j in JOINT_NAMES if j in columns},
        ratios={p: numeric(ratio_column(p), False) for p in ratio_names},
        extra={c: v.astype(str).astype(object) for c, v in columns.items() if c not in known},
        source=path,
    )


def _write_npz(path: str | Path, recording: Recording) -> None:
    columns: dict[str, np.ndarray] = {
        "trial": recording.trial.astype(str),
        "pattern": recording.pattern.astype(str),
        "t": recording.t,
    }
    if recording.sensors is not None:
        for j, name in enumerate(SENSOR_COLUMNS):
            columns[name] = recording.sensors[:, j]
    for name in recording.angle_names:
        columns[name] = recording.angles[name]
    for name, values in recording.ratios.items():
        columns[ratio_column(name)] = values
    for name, values in recording.extra.items():
        columns[name] = values.astype(str)
    with atomic_write(path, "wb") as handle:
        np.savez_compressed(handle, **columns)


def validate_recording(recording: Recording, path: str, *, rows: bool = True) -> None:
    """The checks read_recording makes, for a recording built in memory from another source
    (importers): every value within LIMITS, time forward within each trial, the span bounded.
    Errors name `path` and the row (the header being row 1) or, with rows=False, the sample."""
    columns = {"t": recording.t, **recording.angles}
    if recording.sensors is not None:
        columns |= {c: recording.sensors[:, j] for j, c in enumerate(SENSOR_COLUMNS)}
    columns |= {ratio_column(p): v for p, v in recording.ratios.items()}
    for name, values in columns.items():
        bad = (
            np.isinf(values)
            if name in JOINT_NAMES or name.startswith("r_")
            else ~np.isfinite(values)
        )
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(
                path,
                f"{'' if rows else f'sample {k}: '}not a finite number",
                row=k + 2 if rows else None,
                column=name,
            )
        _check_range(path, name, values, rows=rows)
    _check_time(recording, path, rows=rows)


def _check_time(recording: Recording, path: str, *, rows: bool | None = None) -> None:
    """Time never goes backwards within a trial; the trials' spans add up to MAX_SPAN_S."""
    npz = path.endswith(".npz") if rows is None else not rows
    total = 0.0
    for tr in recording.trials():
        times = recording.t[tr.rows]
        steps = np.diff(times)
        if np.any(steps < 0):
            bad = int(tr.rows[1:][steps < 0][0])
            raise DataFormatError(
                path,
                f"{f'sample {bad}: ' if npz else ''}time goes backwards within trial '{tr.name}'",
                row=None if npz else bad + 2,
                column="t",
            )
        total += float(times[-1] - times[0])
        if total > MAX_SPAN_S:
            last = int(tr.rows[-1])
            raise DataFormatError(
                path,
                f"{f'sample {last}: ' if npz else ''}trial '{tr.name}' brings the recording's "
                f"time span to {total:g} s; a file may span at most {MAX_SPAN_S:g} s (its "
                "trials' spans added up; split the recording)",
                row=None if npz else last + 2,
                column="t",
            )


def write_recording(
    path: str | Path,
    recording: Recording,
    *,
    columns: Iterable[str] | None = None,
    decimals: int | None = None,
) -> None:
    """Write a recording as interchange CSV (or its .npz twin, by suffix), atomically.

    Column order: trial, pattern, t, sensors, angles (canonical order), ratios, extra.
    By default every value round-trips exactly (the shortest text that reads back to the same
    double). `decimals` rounds the angle and ratio columns (estimates: ESTIMATE_DECIMALS);
    time and sensor values are always written as they are. The .npz twin is always exact."""
    write_recording_blocks(path, [recording], columns=columns, decimals=decimals)


def write_recording_blocks(
    path: str | Path,
    blocks: Iterable[Recording],
    *,
    columns: Iterable[str] | None = None,
    decimals: int | None = None,
) -> None:
    """write_recording for a recording that arrives in consecutive blocks of rows (all with
    the same columns), so that only one block need exist at a time: `glovesim estimate`
    estimates and writes a block at a time. A .npz file joins the blocks first."""
    if str(path).endswith(".npz"):
        _write_npz(path, Recording.concatenate(list(blocks)))
        return
    iterator = iter(blocks)
    first = next(iterator, None)
    if first is None:
        raise ValueError("no blocks to write")
    header, _ = _layout(first)
    rounded = set(first.angle_names) | {ratio_column(p) for p in first.ratios}
    keep = list(range(len(header)))
    if columns is not None:
        keep = [header.index(c) for c in columns if c in header]

    def series() -> Iterator[list[np.ndarray]]:
        for block in itertools.chain([first], iterator):
            names, values = _layout(block)
            if names != header:
                raise ValueError(f"a block's columns differ from the first's: {names}")
            yield [values[i] for i in keep]

    write_csv_blocks(
        path,
        [header[i] for i in keep],
        series(),
        decimals=[decimals if header[i] in rounded else None for i in keep],
    )


def _layout(recording: Recording) -> tuple[list[str], list[np.ndarray]]:
    """Column names and arrays in the interchange order: trial, pattern, t, sensors, angles
    (canonical order), ratios, extra."""
    header: list[str] = ["trial", "pattern", "t"]
    series: list[np.ndarray] = [recording.trial, recording.pattern, recording.t]
    if recording.sensors is not None:
        header += list(SENSOR_COLUMNS)
        series += [recording.sensors[:, j] for j in range(len(SENSOR_COLUMNS))]
    for name in recording.angle_names:
        header.append(name)
        series.append(recording.angles[name])
    for name, values in recording.ratios.items():
        header.append(ratio_column(name))
        series.append(values)
    for name, values in recording.extra.items():
        header.append(name)
        series.append(values)
    return header, series
