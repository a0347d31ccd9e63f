"""Any many-sensor glove's recording (.csv or .mat) -> an interchange file, by a TOML mapping.

The mapping (docs/data-format.md, "Importing other gloves") names, for each canonical joint,
the source column (CSV header) or variable (.mat), its units and an optional scale and offset:

    degrees = raw * (180 / pi if units == "rad" else 1) * scale + offset

plus, under [source], where time, trial and pattern come from. Every key is checked: an
unknown joint, key or unit is an error naming the mapping file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glovesim.data import MAX_FILE_BYTES, MAX_ROWS, Recording, validate_recording, write_recording
from glovesim.errors import DataFormatError
from glovesim.joints import JOINT_NAMES
from glovesim.table_io import read_csv_columns, read_csv_header

__all__ = ["ColumnMap", "ImportSummary", "JointSource", "import_generic", "load_column_map"]

_UNITS = {"deg": 1.0, "rad": 180.0 / math.pi}
_SOURCE_KEYS = {"time", "time_scale", "rate_hz", "trial", "pattern", "pattern_name", "variable"}
_JOINT_KEYS = {"column", "units", "scale", "offset"}
MAX_RATE_HZ = 100_000.0


@dataclass(frozen=True)
class JointSource:
    """Where one canonical joint comes from. `column`: a CSV header name, a .mat variable name
    (a vector), or a 1-based column number of [source].variable (a matrix) in a .mat file."""

    column: str | int
    units: str = "deg"
    scale: float = 1.0
    offset: float = 0.0

    def degrees(self, raw: np.ndarray) -> np.ndarray:
        return raw * _UNITS[self.units] * self.scale + self.offset


@dataclass(frozen=True)
class ColumnMap:
    """A parsed mapping file. Time: `time` (a column, in seconds times `time_scale`) or
    `rate_hz` (evenly spaced samples). Trials: the `trial` column, else one trial named after
    the source file. Pattern: the `pattern` column, else `pattern_name` (may be empty)."""

    joints: dict[str, JointSource]
    time: str | int | None = None
    time_scale: float = 1.0
    rate_hz: float | None = None
    trial: str | int | None = None
    pattern: str | int | None = None
    pattern_name: str = ""
    variable: str | None = None


@dataclass(frozen=True)
class ImportSummary:
    output: str
    rows: int
    trials: int
    joints: tuple[str, ...]

    def line(self) -> str:
        return (
            f"wrote {self.output}: {self.trials} trial(s), {self.rows} rows, "
            f"{len(self.joints)} joint(s): {', '.join(self.joints)}"
        )


def _number(path: str, key: str, value: object, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DataFormatError(path, f"{key} must be a finite number, not {value!r}")
    if positive and value <= 0:
        raise DataFormatError(path, f"{key} must be positive, not {value!r}")
    return float(value)


def _reference(path: str, key: str, value: object) -> str | int:
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise DataFormatError(path, f"{key} must be a column name or a column number")
    if isinstance(value, int) and value < 1:
        raise DataFormatError(path, f"{key}: column numbers count from 1, not {value}")
    if isinstance(value, str) and not value.strip():
        raise DataFormatError(path, f"{key} must not be empty")
    return value


def load_column_map(path: str | Path) -> ColumnMap:
    """Read and check a mapping file."""
    where = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise DataFormatError(where, "no such mapping file") from None
    except IsADirectoryError:
        raise DataFormatError(where, "is a directory, not a mapping file") from None
    except OSError as error:
        raise DataFormatError(where, f"cannot read: {error.strerror or error}") from None
    if len(raw) > 1_000_000:
        raise DataFormatError(where, "a mapping file over 1 MB is not a mapping file")
    try:
        payload = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise DataFormatError(where, f"not valid TOML: {error}") from None
    unknown = set(payload) - {"source", "joints"}
    if unknown:
        raise DataFormatError(where, f"unknown table(s): {', '.join(sorted(unknown))}")
    source = payload.get("source", {})
    joints = payload.get("joints")
    if not isinstance(source, dict):
        raise DataFormatError(where, "[source] must be a table")
    if not isinstance(joints, dict) or not joints:
        raise DataFormatError(where, "no [joints.<name>] tables: map at least one joint")
    unknown = set(source) - _SOURCE_KEYS
    if unknown:
        raise DataFormatError(
            where,
            f"unknown key(s) in [source]: {', '.join(sorted(unknown))} "
            f"(known: {', '.join(sorted(_SOURCE_KEYS))})",
        )
    parsed: dict[str, JointSource] = {}
    for name, spec in joints.items():
        key = f"[joints.{name}]"
        if name not in JOINT_NAMES:
            raise DataFormatError(
                where, f"{key}: not a canonical joint (such as index_pip; docs/data-format.md)"
            )
        if not isinstance(spec, dict):
            spec = {"column": spec}  # index_pip = "IndexPIP" is short for column = ...
        unknown = set(spec) - _JOINT_KEYS
        if unknown:
            raise DataFormatError(
                where,
                f"{key}: unknown key(s) {', '.join(sorted(unknown))} "
                f"(known: {', '.join(sorted(_JOINT_KEYS))})",
            )
        if "column" not in spec:
            raise DataFormatError(where, f"{key}: missing 'column'")
        units = spec.get("units", "deg")
        if units not in _UNITS:
            raise DataFormatError(where, f"{key}: units must be 'deg' or 'rad', not {units!r}")
        parsed[name] = JointSource(
            column=_reference(where, f"{key} column", spec["column"]),
            units=units,
            scale=_number(where, f"{key} scale", spec.get("scale", 1.0)),
            offset=_number(where, f"{key} offset", spec.get("offset", 0.0)),
        )
    if "time" in source and "rate_hz" in source:
        raise DataFormatError(where, "[source]: give time (a column) or rate_hz, not both")
    rate = source.get("rate_hz")
    if rate is not None:
        rate = _number(where, "[source] rate_hz", rate, positive=True)
        if rate > MAX_RATE_HZ:
            raise DataFormatError(where, f"[source] rate_hz must be at most {MAX_RATE_HZ:g}")
    variable = source.get("variable")
    if variable is not None and (not isinstance(variable, str) or not variable):
        raise DataFormatError(where, "[source] variable must be a variable name")
    pattern_name = source.get("pattern_name", "")
    if not isinstance(pattern_name, str):
        raise DataFormatError(where, "[source] pattern_name must be text")
    return ColumnMap(
        joints=parsed,
        time=_reference(where, "[source] time", source["time"]) if "time" in source else None,
        time_scale=_number(
            where, "[source] time_scale", source.get("time_scale", 1.0), positive=True
        ),
        rate_hz=rate,
        trial=_reference(where, "[source] trial", source["trial"]) if "trial" in source else None,
        pattern=(
            _reference(where, "[source] pattern", source["pattern"])
            if "pattern" in source
            else None
        ),
        pattern_name=pattern_name.strip(),
        variable=variable,
    )


def _csv_columns(path: str, mapping: ColumnMap) -> tuple[dict[str, np.ndarray], bool]:
    header = read_csv_header(path, max_bytes=MAX_FILE_BYTES)
    numeric = {str(j.column) for j in mapping.joints.values()}
    if mapping.time is not None:
        numeric.add(str(mapping.time))
    text = {str(c) for c in (mapping.trial, mapping.pattern) if c is not None}
    for name in sorted(numeric | text):
        if name not in header:
            raise DataFormatError(path, f"no column '{name}' (named in the mapping)", row=1)
    duplicates = sorted({c for c in numeric | text if header.count(c) > 1})
    if duplicates:
        raise DataFormatError(path, f"duplicate column(s): {', '.join(duplicates)}", row=1)
    columns = read_csv_columns(
        path, header, numeric=numeric, required=numeric, max_rows=MAX_ROWS, include=numeric | text
    )
    return columns, True


def _mat_columns(path: str, mapping: ColumnMap) -> tuple[dict[str, np.ndarray], bool]:
    from glovesim.importers.matfile import load_variable

    matrix = None
    if mapping.variable is not None:
        matrix = np.asarray(load_variable(path, mapping.variable))
        if matrix.ndim != 2 or matrix.dtype.kind not in "fiu":
            raise DataFormatError(
                path, f"variable '{mapping.variable}': not a 2-D numeric array ({matrix.shape})"
            )
    columns: dict[str, np.ndarray] = {}
    refs = [j.column for j in mapping.joints.values()]
    refs += [c for c in (mapping.time, mapping.trial, mapping.pattern) if c is not None]
    for ref in refs:
        key = str(ref)
        if key in columns:
            continue
        if isinstance(ref, int):
            if matrix is None:
                raise DataFormatError(
                    path, f"column {ref}: a column number needs [source] variable (a matrix)"
                )
            if ref > matrix.shape[1]:
                raise DataFormatError(
                    path, f"variable '{mapping.variable}' has {matrix.shape[1]} columns, not {ref}"
                )
            columns[key] = matrix[:, ref - 1].astype(float)
            continue
        values = np.asarray(load_variable(path, ref))
        if values.dtype.kind in "US":
            values = values.astype(str).ravel().astype(object)
        elif values.dtype.kind not in "fiu" or values.ndim > 2 or min(values.shape) > 1:
            raise DataFormatError(path, f"variable '{ref}': not a vector ({values.shape})")
        else:
            values = values.astype(float).ravel()
        columns[key] = values
    lengths = {k: len(v) for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        detail = ", ".join(f"{k}: {n}" for k, n in lengths.items())
        raise DataFormatError(path, f"the mapped variables differ in length ({detail})")
    n = next(iter(lengths.values()))
    if n == 0 or n > MAX_ROWS:
        raise DataFormatError(path, f"{n:,} samples; between 1 and {MAX_ROWS:,} are accepted")
    for key, values in columns.items():
        if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
            k = int(np.flatnonzero(~np.isfinite(values))[0])
            raise DataFormatError(path, f"variable/column '{key}', sample {k}: not a finite number")
    return columns, False


def import_generic(
    kind: str, source: str | Path, column_map: str | Path, output: str | Path
) -> ImportSummary:
    """`glovesim import csv|mat SOURCE --columns MAP.toml -o OUT`: an angles-only recording."""
    mapping = load_column_map(column_map)
    path = str(source)
    if kind == "csv":
        columns, rows = _csv_columns(path, mapping)
    elif kind == "mat":
        columns, rows = _mat_columns(path, mapping)
    else:
        raise DataFormatError(path, f"unknown source kind {kind!r} (csv or mat)")
    n = len(next(iter(columns.values())))
    if mapping.trial is not None:
        trial = np.array([str(v).strip() for v in columns[str(mapping.trial)]], dtype=object)
    else:
        trial = np.full(n, Path(path).stem, dtype=object)
    if mapping.pattern is not None:
        pattern = np.array([str(v).strip() for v in columns[str(mapping.pattern)]], dtype=object)
    else:
        pattern = np.full(n, mapping.pattern_name, dtype=object)
    recording = Recording(
        trial=trial,
        pattern=pattern,
        t=np.zeros(n),
        angles={name: j.degrees(columns[str(j.column)]) for name, j in mapping.joints.items()},
        source=path,
    )
    for tr in recording.trials():
        if mapping.time is not None:
            times = columns[str(mapping.time)][tr.rows] * mapping.time_scale
            recording.t[tr.rows] = times - times[0]
        else:
            recording.t[tr.rows] = np.arange(len(tr.rows)) / (mapping.rate_hz or 100.0)
    validate_recording(recording, path, rows=rows)
    write_recording(output, recording)
    return ImportSummary(
        output=str(output),
        rows=n,
        trials=len(recording.trials()),
        joints=recording.angle_names,
    )
