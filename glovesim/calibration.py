"""A calibration: an estimator fitted for one person, saved and loaded as versioned JSON.

The file holds the method name, the settings, the patterns, the joints it estimates, the sensor
range seen, and the estimator's fitted parameters. Floats are written with `repr`, the shortest
text that reads back to the same double, so a calibration round-trips bit for bit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from glovesim.atomic import atomic_write
from glovesim.blas import one_blas_thread
from glovesim.data import (
    ESTIMATE_DECIMALS,
    Recording,
    normalised_time,
    read_recording,
    write_recording_blocks,
)
from glovesim.errors import CalibrationError, DataFormatError, GlovesimError
from glovesim.estimators import (
    Estimator,
    FitSettings,
    PopulationEstimator,
    PopulationPrior,
    SensorRange,
    get_estimator,
)
from glovesim.estimators.base import CLAMP_MODES
from glovesim.joints import JOINT_NAMES, SENSOR_COLUMNS
from glovesim.limits import ANGLE_LIMIT_DEG, MAX_CALIBRATION_BYTES
from glovesim.outputs import os_error_text

__all__ = [
    "ALIGNMENTS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "CalibrationSummary",
    "EstimateReport",
    "align_by_normalised_time",
    "calibrate_and_save",
    "calibrate_from_files",
    "estimate_file",
    "estimate_recording",
    "fit_estimator",
    "load_calibration",
    "motion_anchors",
    "parse_dip_ratio",
    "read_json_file",
    "save_calibration",
    "uncertainty_column",
]

FORMAT_NAME = "glovesim-calibration"
FORMAT_VERSION = 1


def parse_dip_ratio(text: str | float) -> float | str:
    """'fit' or a number for k in j1 = k * j2."""
    if isinstance(text, int | float):
        value = float(text)
    elif text.strip().lower() == "fit":
        return "fit"
    else:
        try:
            value = float(text)
        except ValueError:
            raise CalibrationError(f"--dip-ratio must be 'fit' or a number, not {text!r}") from None
    if not math.isfinite(value) or not 0.0 <= value <= 2.0:
        raise CalibrationError(f"--dip-ratio must lie between 0 and 2, not {value}")
    return value


def fit_estimator(
    calibration_set: Recording,
    method: str = "paper",
    settings: FitSettings | None = None,
    patterns: list[str] | None = None,
    *,
    prior: PopulationPrior | None = None,
    task_trials: Recording | None = None,
) -> Estimator:
    """Fit the named estimator on a calibration set (trials with sensors, angles, patterns).

    prior and task_trials are for the population method (its pretrained prior, default the
    shipped one; a few trials of the user's own target task)."""
    settings = settings or FitSettings()
    estimator_class = get_estimator(method)
    _check_population_options(method, prior is not None or task_trials is not None)
    source = calibration_set.source or "<calibration set>"
    if calibration_set.sensors is None:
        raise CalibrationError(f"{source}: a calibration set needs the sensor columns")
    if not calibration_set.angle_names:
        raise CalibrationError(f"{source}: a calibration set needs reference angle columns")
    found = calibration_set.patterns()
    if patterns is not None:
        missing = [p for p in patterns if p not in found]
        if missing:
            raise CalibrationError(
                f"{source}: pattern(s) {', '.join(missing)} have no trials "
                f"(the file has: {', '.join(found) or 'none'})"
            )
        calibration_set = calibration_set.select(np.isin(calibration_set.pattern, patterns))
    unlabelled = [tr.name for tr in calibration_set.trials() if not tr.pattern]
    if unlabelled:
        raise CalibrationError(
            f"{source}: trial '{unlabelled[0]}' has an empty pattern; every calibration trial "
            "must name the pattern it performs"
        )
    if not calibration_set.patterns():
        raise CalibrationError(f"{source}: no patterns to calibrate on")
    if estimator_class is PopulationEstimator:
        return PopulationEstimator.fit(calibration_set, settings, prior, task_trials)
    return estimator_class.fit(calibration_set, settings)


def _check_population_options(method: str, given: bool) -> None:
    if given and get_estimator(method) is not PopulationEstimator:
        raise CalibrationError(
            f"--prior and --task-trials are for --method {PopulationEstimator.name}, not {method}"
        )


ALIGNMENTS: tuple[str, ...] = ("trial", "motion")


def motion_anchors(
    t: np.ndarray, values: np.ndarray, low: float = 0.1, high: float = 0.9
) -> np.ndarray:
    """(start, onset, closure, end) of one open-to-close trial.

    Onset and closure are the first instants the distance from the opening posture reaches
    `low` and `high` of its largest value; the series may be sensors or angles."""
    opening = values[: max(1, min(5, len(values)))].mean(axis=0)
    spread = values.std(axis=0)
    spread[spread == 0] = 1.0
    distance = np.linalg.norm((values - opening) / spread, axis=1)
    top = distance.max()
    if top <= 0 or len(t) < 4:
        return np.array([t[0], t[0], t[-1], t[-1]], dtype=float)
    onset = t[int(np.argmax(distance >= low * top))]
    closure = t[int(np.argmax(distance >= high * top))]
    anchors = np.array([t[0], onset, max(closure, onset), t[-1]], dtype=float)
    # Strictly increasing, so that the piecewise-linear warp is a function.
    span = max(t[-1] - t[0], 1e-9)
    for k in range(1, 4):
        anchors[k] = max(anchors[k], anchors[k - 1] + 1e-6 * span)
    return anchors


def align_by_normalised_time(
    sensors: Recording, angles: Recording, alignment: str = "trial"
) -> Recording:
    """Pair sensor trials with reference-angle trials recorded separately, as the paper did.

    Per pattern, the k-th sensor trial is paired with the k-th angle trial (file order; the
    shorter list sets the count) and the angles are interpolated onto the sensor trial's time.
    alignment "trial" (the paper's): both trials rescaled to run from 0 (first sample) to 1
    (last). "motion": a piecewise-linear warp that also lines up motion onset and closure, so
    rests and holds of different lengths in the two sessions do not shift the closing phase."""
    if alignment not in ALIGNMENTS:
        raise CalibrationError(
            f"alignment must be one of {', '.join(ALIGNMENTS)}, not {alignment!r}"
        )
    if sensors.sensors is None:
        raise CalibrationError(f"{sensors.source}: the sensor recording has no sensor columns")
    if not angles.angle_names:
        raise CalibrationError(f"{angles.source}: the reference recording has no angle columns")
    angle_trials: dict[str, list] = {}
    for trial in angles.trials():
        angle_trials.setdefault(trial.pattern, []).append(trial)
    missing = [p for p in sensors.patterns() if not angle_trials.get(p)]
    if missing:
        raise CalibrationError(
            f"{angles.source}: no reference trials for pattern(s) {', '.join(missing)}"
        )
    reference_matrix = angles.angle_matrix()
    used: dict[str, int] = {}
    pieces = []
    for trial in sensors.trials():
        candidates = angle_trials.get(trial.pattern, [])
        k = used.get(trial.pattern, 0)
        if k >= len(candidates):
            continue
        used[trial.pattern] = k + 1
        reference = candidates[k]
        t = sensors.t[trial.rows]
        t_ref = angles.t[reference.rows]
        if alignment == "trial":
            tau = normalised_time(t)
            tau_ref = normalised_time(t_ref)
        else:
            tau = np.interp(t, motion_anchors(t, sensors.sensors[trial.rows]), [0, 1, 2, 3])
            ref_values = reference_matrix[reference.rows]
            ref_values = np.where(np.isfinite(ref_values), ref_values, 0.0)
            tau_ref = np.interp(t_ref, motion_anchors(t_ref, ref_values), [0, 1, 2, 3])
        piece = sensors.select(trial.rows)
        piece.angles = {
            name: np.interp(tau, tau_ref, angles.angles[name][reference.rows])
            for name in angles.angle_names
        }
        pieces.append(piece)
    aligned = Recording.concatenate(pieces)
    aligned.source = sensors.source
    return aligned


# --- the file ---------------------------------------------------------------------------------


def save_calibration(estimator: Estimator, path: str | Path) -> None:
    """Write a calibration file atomically."""
    payload = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "method": estimator.name,
        "settings": estimator.settings.to_dict(),
        "patterns": list(estimator.patterns),
        "joint_names": list(estimator.joint_names),
        "sensor_range": estimator.sensor_range.to_dict(),
        "parameters": estimator.parameters(),
    }
    text = json.dumps(payload, indent=1, allow_nan=False)
    with atomic_write(path) as handle:
        handle.write(text + "\n")


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed")


def read_json_file(path: str, kind: str) -> object:
    """A JSON file of glovesim's own (a calibration, a prior): at most MAX_CALIBRATION_BYTES,
    no NaN or Infinity; any defect raises a DataFormatError naming the file."""
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read(MAX_CALIBRATION_BYTES + 1)
        if len(text) > MAX_CALIBRATION_BYTES:
            raise DataFormatError(
                path, f"larger than {MAX_CALIBRATION_BYTES // 2**20} MB: not a {kind} file"
            )
        return json.loads(text, parse_constant=_reject_constant)
    except FileNotFoundError:
        raise DataFormatError(path, f"no such {kind} file") from None
    except IsADirectoryError:
        raise DataFormatError(path, f"is a directory, not a {kind} file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataFormatError(path, f"not a JSON {kind} file ({error})") from None
    except ValueError as error:
        raise DataFormatError(path, f"invalid number in {kind}: {error}") from None
    except RecursionError:
        raise DataFormatError(path, f"nested too deeply: not a {kind} file") from None
    except OSError as error:
        raise DataFormatError(path, f"cannot read: {os_error_text(error)}") from None


def load_calibration(path: str | Path) -> Estimator:
    """Read and validate a calibration file; any defect raises a DataFormatError naming it."""
    path = str(path)
    payload = read_json_file(path, "calibration")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT_NAME:
        raise DataFormatError(path, f'not a glovesim calibration (no "format": "{FORMAT_NAME}")')
    version = payload.get("version")
    if version != FORMAT_VERSION:
        raise DataFormatError(
            path, f"calibration format version {version!r}; this glovesim reads {FORMAT_VERSION}"
        )
    field = "?"
    try:
        field = "method"
        estimator_class = get_estimator(str(payload["method"]))
        field = "settings"
        settings = FitSettings.from_dict(payload["settings"])
        if settings.dip_ratio != "fit":
            settings = FitSettings(**{**settings.to_dict(), "dip_ratio": float(settings.dip_ratio)})
        field = "patterns"
        patterns = tuple(str(p) for p in payload["patterns"])
        if not patterns:
            raise ValueError("no patterns: a calibration needs at least one")
        field = "joint_names"
        joint_names = tuple(str(j) for j in payload["joint_names"])
        unknown = [j for j in joint_names if j not in JOINT_NAMES]
        if not joint_names:
            raise ValueError("no joints: a calibration estimates at least one")
        if unknown:
            raise ValueError(f"unknown joint(s) {', '.join(unknown)}")
        field = "sensor_range"
        sensor_range = SensorRange.from_dict(payload["sensor_range"])
        field = "parameters"
        with np.errstate(all="ignore"):  # non-finite results are refused just below
            estimator = estimator_class.from_parameters(
                payload["parameters"], joint_names, patterns, sensor_range, settings
            )
    except GlovesimError as error:
        raise DataFormatError(path, f"invalid field '{field}': {error}") from None
    except (
        KeyError,
        TypeError,
        ValueError,
        IndexError,
        AttributeError,
        OverflowError,
        RecursionError,
    ) as error:
        detail = f"missing {error}" if isinstance(error, KeyError) else str(error)
        raise DataFormatError(path, f"invalid field '{field}': {detail}") from None
    _check_finite(estimator, path)
    return estimator


def _check_finite(estimator: Estimator, path: str) -> None:
    """Finite angles within a turn at the corners of the calibrated sensor range."""
    low, high = estimator.sensor_range.low, estimator.sensor_range.high
    with np.errstate(all="ignore"):
        result = estimator.estimate(np.vstack([low, high]))
    if not np.all(np.isfinite(result.angles)):
        raise DataFormatError(path, "calibration produces non-finite angles")
    if np.abs(result.angles).max(initial=0.0) > ANGLE_LIMIT_DEG:
        raise DataFormatError(
            path, f"calibration produces angles beyond +-{ANGLE_LIMIT_DEG:g} degrees"
        )


# --- what the commands call -----------------------------------------------------------------


@dataclass(frozen=True)
class CalibrationSummary:
    output: str
    method: str
    patterns: dict[str, int]
    joints: int
    samples: int
    diagnostics: list[str]

    def lines(self) -> list[str]:
        trials = ", ".join(f"{p} ({n} trials)" for p, n in self.patterns.items())
        out = [
            f"calibrated '{self.method}' on {self.samples} samples: {trials}",
            f"{self.joints} joints estimated; wrote {self.output}",
        ]
        out += [f"note: {line}" for line in self.diagnostics]
        return out


def calibrate_from_files(
    calibration_csv: str | Path,
    output: str | Path,
    *,
    method: str = "paper",
    points: int = 50,
    dip_ratio: str | float = 2.0 / 3.0,
    ridge: float = 0.0,
    angles_csv: str | Path | None = None,
    patterns: list[str] | None = None,
    clamp: str = "global",
    alignment: str = "trial",
    prior: str | Path | None = None,
    task_trials_csv: str | Path | None = None,
) -> CalibrationSummary:
    """`glovesim calibrate`: read, (align), fit, save. `prior` (a PRIOR.json of glovesim
    pretrain) and `task_trials_csv` (trials of the user's own target task, sensors and
    angles) are for the population method."""
    if not math.isfinite(ridge) or ridge < 0:
        raise CalibrationError(f"--ridge must be a non-negative number, not {ridge}")
    if clamp not in CLAMP_MODES:
        raise CalibrationError(f"--clamp must be one of {', '.join(CLAMP_MODES)}, not {clamp!r}")
    settings = FitSettings(
        points=points, dip_ratio=parse_dip_ratio(dip_ratio), ridge=ridge, clamp=clamp
    )
    if angles_csv is None:
        recording = read_recording(
            calibration_csv, require_sensors=True, require_angles=True, require_patterns=True
        )
    else:
        sensors = read_recording(calibration_csv, require_sensors=True, require_patterns=True)
        angles = read_recording(angles_csv, require_angles=True, require_patterns=True)
        recording = align_by_normalised_time(sensors, angles, alignment)
    _check_population_options(method, prior is not None or task_trials_csv is not None)
    loaded_prior = None
    if prior is not None:
        from glovesim.pretraining import load_prior

        loaded_prior = load_prior(prior)
    task = None
    if task_trials_csv is not None:
        task = read_recording(task_trials_csv, require_sensors=True, require_angles=True)
    return calibrate_and_save(
        recording, output, method, settings, patterns, prior=loaded_prior, task_trials=task
    )


def calibrate_and_save(
    recording: Recording,
    output: str | Path,
    method: str = "paper",
    settings: FitSettings | None = None,
    patterns: list[str] | None = None,
    *,
    prior: PopulationPrior | None = None,
    task_trials: Recording | None = None,
) -> CalibrationSummary:
    """Fit on a calibration set, write the calibration file, and say what was fitted."""
    estimator = fit_estimator(
        recording, method, settings, patterns, prior=prior, task_trials=task_trials
    )
    save_calibration(estimator, output)
    counts: dict[str, int] = {}
    for trial in recording.trials():
        if trial.pattern in estimator.patterns:
            counts[trial.pattern] = counts.get(trial.pattern, 0) + 1
    return CalibrationSummary(
        output=str(output),
        method=estimator.name,
        patterns=counts,
        joints=len(estimator.joint_names),
        samples=int(np.isin(recording.pattern, estimator.patterns).sum()),
        diagnostics=estimator.diagnostics(),
    )


@dataclass(frozen=True)
class EstimateReport:
    output: str
    frames: int
    clamped_frames: int
    clamped_by_sensor: dict[str, int]

    def line(self) -> str:
        return f"estimated {self.frames} frames; wrote {self.output}"

    def clamp_line(self) -> str:
        detail = ", ".join(f"{k} {v}" for k, v in self.clamped_by_sensor.items() if v)
        return (
            f"note: {self.clamped_frames} frames had sensor values outside the calibrated range "
            f"(plus margin) and were clamped to it ({detail})"
        )


def estimate_recording(estimator: Estimator, recording: Recording) -> Recording:
    """The estimate of a recording: trial, pattern, t copied, the angles and the r_p ratios."""
    if recording.sensors is None:
        raise DataFormatError(recording.source, "no sensor columns to estimate from", row=1)
    result = estimator.estimate(recording.sensors)
    uncertainty = {}
    if result.sd is not None:
        # sd_<joint> columns ride in `extra`, as text, the way every other column does there.
        uncertainty = {
            uncertainty_column(name): np.char.mod("%.3f", result.sd[:, j]).astype(object)
            for j, name in enumerate(result.joint_names)
        }
    return Recording(
        trial=recording.trial,
        pattern=recording.pattern,
        t=recording.t,
        angles={name: result.angles[:, j] for j, name in enumerate(result.joint_names)},
        ratios={p: result.ratios[:, k] for k, p in enumerate(result.patterns)},
        extra=uncertainty,
        source=recording.source,
    )


def uncertainty_column(joint: str) -> str:
    """Column of an estimate file holding a joint's uncertainty (one sd, degrees)."""
    return f"sd_{joint}"


_ESTIMATE_BLOCK = 1 << 13  # rows estimated and written at a time by estimate_file


def estimate_file(
    calibration: str | Path, input_csv: str | Path, output: str | Path
) -> EstimateReport:
    """`glovesim estimate`: angles for every frame of a recording, written as CSV."""
    estimator = load_calibration(calibration)
    # The estimate carries trial, pattern and t over; reading nothing else halves the cost.
    recording = read_recording(
        input_csv, require_sensors=True, columns=("trial", "pattern", "t", *SENSOR_COLUMNS)
    )
    # Estimated and written a block of rows at a time: the angles of the whole file never
    # exist at once (memory: the input's sensors plus one block).
    blocks = (
        estimate_recording(estimator, recording.select(slice(start, start + _ESTIMATE_BLOCK)))
        for start in range(0, len(recording), _ESTIMATE_BLOCK)
    )
    # One BLAS thread: the estimator's products are small (a block of 8192 frames), and
    # OpenBLAS's worker threads spin: on a busy 2-core machine two threads took 2.5x the CPU
    # time and wall time of one (benchmarks/io.py).
    with one_blas_thread():
        write_recording_blocks(output, blocks, decimals=ESTIMATE_DECIMALS)
    sensors = recording.sensors
    assert sensors is not None
    low, high = estimator.sensor_range.clamp_low, estimator.sensor_range.clamp_high
    outside = (sensors < low) | (sensors > high)
    return EstimateReport(
        output=str(output),
        frames=len(recording),
        clamped_frames=int(outside.any(axis=1).sum()),
        clamped_by_sensor={c: int(outside[:, i].sum()) for i, c in enumerate(SENSOR_COLUMNS)},
    )
