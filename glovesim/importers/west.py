"""The West & Hogan reach-to-grasp data set (CyberGlove, Zenodo DOI 10.5281/zenodo.14532969)
-> interchange recordings, one reach-to-grasp trial per recording.

The published files are two MATLAB cell arrays, subject x object: X_R2G_SUBJECTbyOBJECT holds
n x 23 joint angles in radians (flexion negative) and t_R2G_SUBJECTbyOBJECT the n x 1 time
stamps. Each cell is about four recordings run together; the time stamps restart at each one.
docs/data-format.md ("Importing real data") describes the segmentation implemented here:

1. split a cell where its time stamps restart;
2. m = the mean PIP flexion of the four fingers, smoothed with a 0.15 s moving average; the
   low and high thresholds lie 25 % and 75 % of the way between its 1st and 99th percentiles;
3. the reach-to-grasp is the first crossing above the high threshold after m was below the
   low one; it starts at the local minimum before (walking back from the last sample below the
   low threshold while m keeps falling) and ends at the end of the first 0.4 s window after the
   crossing in which m stays within max(3 deg, 8 % of the range) and at least 40 % of the range
   above the start;
4. trials shorter than 0.5 s or closing by less than 40 % of the range, and recordings whose
   range is under 15 deg, are dropped; each trial is resampled linearly to 100 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glovesim.data import MAX_SPAN_S, Recording
from glovesim.errors import DataFormatError
from glovesim.joints import FINGERS, JOINT_NAMES

__all__ = [
    "OBJECTS",
    "RAW_COLUMNS",
    "WestSegmentation",
    "WestSummary",
    "import_west",
    "read_west_cells",
    "segment_recording",
    "west_recordings",
]

# The objects in the order of the cell array's columns, as the interchange `pattern` names.
OBJECTS = ("scissors", "ziptie", "screwdriver", "harness_tied", "harness_untied")

# The 23 columns of each cell: the CyberGlove's thumb, then MCP, PIP, DIP, ABD per finger,
# then palm arch and wrist.
RAW_COLUMNS = (
    "T Rot", "T MCP", "T IP", "T ABD",
    *(f"{f} {j}" for f in ("I", "M", "R", "L") for j in ("MCP", "PIP", "DIP", "ABD")),
    "PA", "W Pitch", "W Yaw",
)  # fmt: skip

# Canonical joint <- raw column. thumb_cmc from T Rot is an approximation: the CyberGlove's
# thumb rotation sensor is not a pure CMC flexion. Abduction keeps the glove's sign.
_SOURCE = {
    "thumb_ip": "T IP",
    "thumb_mcp": "T MCP",
    "thumb_cmc": "T Rot",
    "thumb_abd": "T ABD",
    **{
        f"{finger}_{joint.lower()}": f"{letter} {joint}"
        for finger, letter in zip(FINGERS[1:], "IMRL", strict=True)
        for joint in ("MCP", "PIP", "DIP", "ABD")
    },
}
_ABDUCTION = {name for name in _SOURCE if name.endswith("_abd")}
_PIP = [RAW_COLUMNS.index(f"{letter} PIP") for letter in "IMRL"]
_X_NAME = "X_R2G_SUBJECTbyOBJECT"
_T_NAME = "t_R2G_SUBJECTbyOBJECT"


@dataclass(frozen=True)
class WestSegmentation:
    """The segmentation's parameters (docs/data-format.md); the defaults made the published
    west_s*_angles.csv files."""

    smooth_s: float = 0.15
    low_fraction: float = 0.25
    high_fraction: float = 0.75
    settle_window_s: float = 0.4
    settle_tolerance_deg: float = 3.0
    settle_tolerance_fraction: float = 0.08
    closure_fraction: float = 0.4
    min_duration_s: float = 0.5
    min_range_deg: float = 15.0
    rate_hz: float = 100.0


@dataclass(frozen=True)
class WestSummary:
    outputs: tuple[str, ...]
    trials: int
    recordings: int
    dropped: tuple[str, ...]

    def lines(self) -> list[str]:
        lines = [
            f"wrote {len(self.outputs)} file(s), {self.trials} reach-to-grasp trials from "
            f"{self.recordings} recordings: {', '.join(self.outputs)}"
        ]
        if self.dropped:
            lines.append(f"dropped {len(self.dropped)}: {'; '.join(self.dropped)}")
        return lines


def read_west_cells(source_dir: str | Path) -> tuple[np.ndarray, np.ndarray, tuple[str, str]]:
    """The angle and time cell arrays (subject x object) from the data set's two .mat files in
    `source_dir` (X_R2G_SUBJECTbyOBJECT*.mat and t_R2G_SUBJECTbyOBJECT*.mat)."""
    from glovesim.importers.matfile import load_variable

    folder = Path(source_dir)
    if not folder.is_dir():
        raise DataFormatError(folder, "not a folder (give the folder holding the .mat files)")
    paths = []
    for name in (_X_NAME, _T_NAME):
        found = sorted(folder.glob(f"{name}*.mat"))
        if not found:
            raise DataFormatError(folder, f"no {name}*.mat file in this folder")
        if len(found) > 1:
            raise DataFormatError(
                folder, f"several {name}*.mat files ({', '.join(p.name for p in found)})"
            )
        paths.append(found[0])
    angles = load_variable(paths[0], _X_NAME)
    times = load_variable(paths[1], _T_NAME)
    for path, cells in zip(paths, (angles, times), strict=True):
        if cells.dtype != object or cells.ndim != 2 or cells.shape[1] != len(OBJECTS):
            raise DataFormatError(
                path,
                f"variable '{path.stem.split('_raw')[0]}' should be a subject x {len(OBJECTS)} "
                f"cell array, not {cells.dtype} {cells.shape}",
            )
    if angles.shape != times.shape:
        raise DataFormatError(paths[1], f"{times.shape} cells, but the angles have {angles.shape}")
    for s, o in np.ndindex(angles.shape):
        where = f"cell ({s + 1}, {o + 1})"
        x = np.asarray(angles[s, o])
        t = np.asarray(times[s, o])
        if x.ndim != 2 or x.shape[1] != len(RAW_COLUMNS) or x.dtype.kind not in "fiu":
            raise DataFormatError(
                paths[0],
                f"{where}: expected an n x {len(RAW_COLUMNS)} numeric array, got {x.shape}",
            )
        if t.size != len(x) or t.dtype.kind not in "fiu":
            raise DataFormatError(
                paths[1], f"{where}: expected {len(x)} time stamps, got {t.shape} {t.dtype}"
            )
        for path, values in ((paths[0], x), (paths[1], t)):
            if not np.all(np.isfinite(values)):
                raise DataFormatError(path, f"{where}: a value is not a finite number")
        if np.any(np.abs(x) > 2 * np.pi):
            raise DataFormatError(paths[0], f"{where}: an angle beyond 2 pi rad (not radians?)")
        angles[s, o] = x.astype(float)
        times[s, o] = t.astype(float).ravel()
    return angles, times, (str(paths[0]), str(paths[1]))


def _on_grid(t: np.ndarray, x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """A recording resampled linearly to `rate_hz` from its first time stamp."""
    steps = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    grid = t[0] + np.arange(steps) / rate_hz
    return grid, np.column_stack([np.interp(grid, t, x[:, c]) for c in range(x.shape[1])])


def _moving_average(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over `width` samples, the ends padded with the end values."""
    padded = np.pad(values, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, np.ones(width) / width, mode="valid")


def segment_recording(
    t: np.ndarray, x: np.ndarray, settings: WestSegmentation | None = None
) -> tuple[np.ndarray | None, str]:
    """The reach-to-grasp of one recording (raw radians, n x 23) on the 100 Hz grid, or None
    and why it was dropped. The segmentation runs on the resampled signal, so the trial's
    rows are grid rows."""
    s = settings or WestSegmentation()
    if len(t) < 2 or t[-1] <= t[0]:
        return None, "fewer than two time stamps"
    _, grid = _on_grid(t, x, s.rate_hz)
    flexion = -np.degrees(grid[:, _PIP]).mean(axis=1)
    m = _moving_average(flexion, max(1, round(s.smooth_s * s.rate_hz)))
    p1, p99 = np.percentile(m, [1, 99])
    span = p99 - p1
    if span < s.min_range_deg:
        return None, f"PIP range {span:.1f} deg < {s.min_range_deg:g}"
    low = p1 + s.low_fraction * span
    high = p1 + s.high_fraction * span
    below = np.flatnonzero(m < low)
    if not len(below):
        return None, "never below the low threshold"
    above = np.flatnonzero((m >= high) & (np.arange(len(m)) > below[0]))
    if not len(above):
        return None, "no closure above the high threshold"
    crossing = int(above[0])
    start = int(below[below < crossing][-1])
    while start > 0 and m[start - 1] < m[start]:
        start -= 1
    width = round(s.settle_window_s * s.rate_hz)
    tolerance = max(s.settle_tolerance_deg, s.settle_tolerance_fraction * span)
    floor = m[start] + s.closure_fraction * span
    end = None
    for k in range(crossing, len(m) - width):
        window = m[k : k + width + 1]
        if window.max() - window.min() <= tolerance and window.min() >= floor:
            end = k + width
            break
    if end is None:
        return None, "the hand never settles after closing"
    if (end - start) / s.rate_hz < s.min_duration_s:
        return None, f"shorter than {s.min_duration_s:g} s"
    if m[end] - m[start] < s.closure_fraction * span:
        return None, "closes by less than 40 % of the range"
    return grid[start : end + 1], ""


def _trial_angles(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Raw radians -> canonical degrees: flexion negated (the glove's is negative), abduction
    as recorded."""
    out = {}
    for joint in JOINT_NAMES:
        values = np.degrees(rows[:, RAW_COLUMNS.index(_SOURCE[joint])])
        out[joint] = values if joint in _ABDUCTION else -values
    return out


def west_recordings(
    source_dir: str | Path, settings: WestSegmentation | None = None
) -> tuple[list[Recording], int, list[str]]:
    """One Recording per subject, its trials cut as documented; also how many recordings the
    cells held and what was dropped."""
    s = settings or WestSegmentation()
    angles, times, (x_path, t_path) = read_west_cells(source_dir)
    subjects = []
    count = 0
    dropped = []
    for subject in range(angles.shape[0]):
        parts: list[Recording] = []
        for o, pattern in enumerate(OBJECTS):
            t, x = times[subject, o], angles[subject, o]
            cuts = np.r_[0, np.flatnonzero(np.diff(t) <= 0) + 1, len(t)]
            for r in range(len(cuts) - 1):
                count += 1
                name = f"s{subject + 1}_{pattern}_r{r + 1}_c1"
                span = t[cuts[r + 1] - 1] - t[cuts[r]]
                if span > MAX_SPAN_S:  # it is resampled to 100 Hz: bound the grid
                    raise DataFormatError(
                        t_path,
                        f"cell ({subject + 1}, {o + 1}), recording {r + 1}: spans {span:g} s; "
                        f"at most {MAX_SPAN_S:g} s are accepted",
                    )
                rows, why = segment_recording(t[cuts[r] : cuts[r + 1]], x[cuts[r] : cuts[r + 1]], s)
                if rows is None:
                    dropped.append(f"{name} ({why})")
                    continue
                n = len(rows)
                parts.append(
                    Recording(
                        trial=np.full(n, name, dtype=object),
                        pattern=np.full(n, pattern, dtype=object),
                        t=np.arange(n) / s.rate_hz,
                        angles=_trial_angles(rows),
                        source=x_path,
                    )
                )
        if parts:
            subjects.append(Recording.concatenate(parts))
    return subjects, count, dropped


# Angles are written to 1e-3 deg: the CyberGlove resolves about 0.5 deg.
WEST_DECIMALS = 3


def import_west(
    source_dir: str | Path, output_dir: str | Path, settings: WestSegmentation | None = None
) -> WestSummary:
    """`glovesim import west`: write output_dir/west_s<k>_angles.csv, one per subject."""
    from glovesim.data import write_recording

    subjects, count, dropped = west_recordings(source_dir, settings)
    folder = Path(output_dir)
    if folder.exists() and not folder.is_dir():
        raise DataFormatError(folder, "exists and is not a folder (-o names a folder)")
    outputs = []
    for recording in subjects:
        subject = recording.trial[0].split("_", 1)[0]
        path = folder / f"west_{subject}_angles.csv"
        write_recording(path, recording, decimals=WEST_DECIMALS)
        outputs.append(str(path))
    return WestSummary(
        outputs=tuple(outputs),
        trials=sum(len(r.trials()) for r in subjects),
        recordings=count,
        dropped=tuple(dropped),
    )
