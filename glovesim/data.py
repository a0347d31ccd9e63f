"""The interchange CSV of docs/data-format.md: read, validate, write (atomically).

Files whose name ends in .npz are the binary twin: the same columns, one array each, for
recordings too large for CSV to be quick. They are loaded without pickle.

A `Recording` holds one file's samples column-wise: trial and pattern labels, time, the five
sensor values (when present), the angle columns present, and any extra columns, passed through.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from glovesim.atomic import atomic_write
from glovesim.errors import DataFormatError
from glovesim.joints import JOINT_NAMES, SENSOR_COLUMNS, ratio_column

__all__ = [
    "Recording",
    "Trial",
    "normalised_time",
    "read_recording",
    "write_recording",
]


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
        order: dict[str, list[int]] = {}
        for index, name in enumerate(self.trial):
            order.setdefault(name, []).append(index)
        trials = []
        for name, rows in order.items():
            index = np.asarray(rows, dtype=np.intp)
            trials.append(Trial(name=name, pattern=str(self.pattern[index[0]]), rows=index))
        return trials

    def patterns(self) -> list[str]:
        """Pattern names in order of first appearance (empty names skipped)."""
        seen: dict[str, None] = {}
        for name in self.pattern:
            if name:
                seen.setdefault(str(name), None)
        return list(seen)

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


def normalised_time(t: np.ndarray) -> np.ndarray:
    """A trial's time rescaled to run from 0 (its first sample) to 1 (its last)."""
    t = np.asarray(t, dtype=float)
    span = t[-1] - t[0] if len(t) else 0.0
    if span <= 0:
        return np.linspace(0.0, 1.0, len(t)) if len(t) > 1 else np.zeros(len(t))
    return (t - t[0]) / span


def _parse_float(text: str, path: str, row: int, column: str, *, required: bool) -> float:
    text = text.strip()
    if not text:
        if required:
            raise DataFormatError(path, "empty cell (a missing value)", row=row, column=column)
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DataFormatError(path, f"not a number: {text!r}", row=row, column=column) from None
    if not math.isfinite(value):
        raise DataFormatError(path, f"not a finite number: {text!r}", row=row, column=column)
    return value


def read_recording(
    path: str | Path,
    *,
    require_sensors: bool = False,
    require_angles: bool = False,
    require_patterns: bool = False,
) -> Recording:
    """Read and validate an interchange CSV.

    Sensor cells must be finite numbers when the sensor columns exist; angle cells must be
    finite when present (an empty angle cell is missing and reads as NaN); a bad cell raises a
    DataFormatError naming file, row and column. A file without a `t` column gets the row
    index at 100 Hz within each trial; one without `trial` is a single trial."""
    path = str(path)
    if path.endswith(".npz"):
        recording = _read_npz(path)
        _check_requirements(recording, path, require_sensors, require_angles, require_patterns)
        _check_time(recording, path)
        return recording
    try:
        with open(path, encoding="utf-8-sig", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader, None)
            body = list(reader)
    except FileNotFoundError:
        raise DataFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise DataFormatError(path, "is a directory, not a CSV file") from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise DataFormatError(path, f"not a readable CSV file ({error})") from None
    except OSError as error:
        raise DataFormatError(path, f"cannot read: {error.strerror}") from None
    if header is None or not any(cell.strip() for cell in header):
        raise DataFormatError(path, "empty file: no header row")
    header = [cell.strip() for cell in header]
    duplicates = sorted({c for c in header if header.count(c) > 1})
    if duplicates:
        raise DataFormatError(path, f"duplicate column(s): {', '.join(duplicates)}", row=1)
    while body and not any(cell.strip() for cell in body[-1]):
        body.pop()
    if not body:
        raise DataFormatError(path, "no data rows after the header")
    index = {name: i for i, name in enumerate(header)}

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
    ratio_names = [c[2:] for c in header if c.startswith("r_") and len(c) > 2]
    known = set(SENSOR_COLUMNS) | set(angle_names) | {"trial", "pattern", "t"}
    known |= {ratio_column(p) for p in ratio_names}
    extra_names = [c for c in header if c not in known]

    n = len(body)
    width = len(header)
    trial = np.empty(n, dtype=object)
    pattern = np.empty(n, dtype=object)
    t = np.empty(n)
    sensors = np.empty((n, len(SENSOR_COLUMNS))) if present_sensors else None
    angles = {name: np.empty(n) for name in angle_names}
    ratios = {name: np.empty(n) for name in ratio_names}
    extra = {name: np.empty(n, dtype=object) for name in extra_names}
    i_trial = index.get("trial")
    i_pattern = index.get("pattern")
    i_t = index.get("t")
    sensor_idx = [index[c] for c in SENSOR_COLUMNS] if present_sensors else []
    angle_idx = [(name, index[name]) for name in angle_names]
    ratio_idx = [(name, index[ratio_column(name)]) for name in ratio_names]
    extra_idx = [(name, index[name]) for name in extra_names]
    for k, cells in enumerate(body):
        row = k + 2
        if len(cells) != width:
            if not any(cell.strip() for cell in cells):
                raise DataFormatError(path, "blank line inside the data", row=row)
            raise DataFormatError(
                path, f"has {len(cells)} cells, the header has {width} columns", row=row
            )
        trial[k] = cells[i_trial].strip() if i_trial is not None else "trial"
        if not trial[k]:
            raise DataFormatError(path, "empty trial name", row=row, column="trial")
        pattern[k] = cells[i_pattern].strip() if i_pattern is not None else ""
        if require_patterns and not pattern[k]:
            raise DataFormatError(path, "empty pattern name", row=row, column="pattern")
        t[k] = _parse_float(cells[i_t], path, row, "t", required=True) if i_t is not None else 0.0
        for j, column in enumerate(sensor_idx):
            sensors[k, j] = _parse_float(  # type: ignore[index]
                cells[column], path, row, SENSOR_COLUMNS[j], required=True
            )
        for name, column in angle_idx:
            angles[name][k] = _parse_float(cells[column], path, row, name, required=False)
        for name, column in ratio_idx:
            ratios[name][k] = _parse_float(
                cells[column], path, row, ratio_column(name), required=False
            )
        for name, column in extra_idx:
            extra[name][k] = cells[column]

    recording = Recording(
        trial=trial,
        pattern=pattern,
        t=t,
        sensors=sensors,
        angles=angles,
        ratios=ratios,
        extra=extra,
        source=path,
    )
    if i_t is None:
        for tr in recording.trials():
            recording.t[tr.rows] = np.arange(len(tr.rows)) / 100.0
    else:
        _check_time(recording, path)
    return recording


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

    def numeric(name: str, required: bool) -> np.ndarray:
        values = columns[name]
        if values.dtype.kind not in "fiu":
            raise DataFormatError(path, f"not numeric ({values.dtype})", column=name)
        values = values.astype(float)
        bad = ~np.isfinite(values) if required else np.isinf(values)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(path, f"sample {k}: not a finite number", column=name)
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


def _check_time(recording: Recording, path: str) -> None:
    for tr in recording.trials():
        times = recording.t[tr.rows]
        steps = np.diff(times)
        if np.any(steps < 0):
            bad = int(tr.rows[1:][steps < 0][0])
            raise DataFormatError(
                path,
                f"time goes backwards within trial '{tr.name}'",
                row=bad + 2,
                column="t",
            )


def _format(value: float) -> str:
    if math.isnan(value):
        return ""
    # repr is the shortest text that reads back to the same float: round trips bit for bit.
    return repr(float(value))


def write_recording(
    path: str | Path,
    recording: Recording,
    *,
    columns: Iterable[str] | None = None,
    decimals: int | None = None,
) -> None:
    """Write a recording as interchange CSV (or its .npz twin, by suffix), atomically.

    Column order: trial, pattern, t, sensors, angles (canonical order), ratios, extra.
    `decimals` rounds floats for compact files; by default values round-trip exactly."""
    if str(path).endswith(".npz"):
        _write_npz(path, recording)
        return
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
    if columns is not None:
        wanted = list(columns)
        keep = [header.index(c) for c in wanted if c in header]
        header = [header[i] for i in keep]
        series = [series[i] for i in keep]

    def cell(value: object) -> str:
        if isinstance(value, float | np.floating):
            if decimals is None:
                return _format(float(value))
            if math.isnan(value):
                return ""
            return f"{float(value):.{decimals}f}"
        return str(value)

    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for k in range(len(recording)):
            writer.writerow([cell(column[k]) for column in series])
