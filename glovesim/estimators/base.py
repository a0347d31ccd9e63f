"""What every estimator is: fitted on a calibration set, then maps five sensor values to angles.

An estimator instance is a fitted model. `estimate` takes a batch (N, 5) and `estimate_frame`
one frame (5,); both return an `Estimate`. `parameters()` / `from_parameters()` carry the
fitted state through the calibration file (plain JSON types only, floats exact).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from glovesim.data import Recording
from glovesim.errors import CalibrationError
from glovesim.joints import SENSOR_COLUMNS
from glovesim.limits import MAX_POINTS, SENSOR_WIRE_RANGE, check_count, check_number

__all__ = [
    "CLAMP_MODES",
    "Estimate",
    "Estimator",
    "FitSettings",
    "SensorRange",
    "parameter_array",
]

# How sensor values outside the calibrated range are treated (method.md: clamp and say so).
# global: to the range of the whole calibration set plus margin (the default);
# pattern: each pattern's formulas to that pattern's own range (its cubic's fitted domain);
# none: not at all, the paper as printed (a cubic extrapolates freely).
CLAMP_MODES: tuple[str, ...] = ("global", "pattern", "none")


@dataclass(frozen=True)
class FitSettings:
    """Calibration settings shared by the estimators; each uses those that apply to it.

    points: samples of normalised time per pattern for the pattern statistics (method.md).
    dip_ratio: k in j1 = k * j2; a number (2/3 is the paper's) or "fit" (per pattern, finger).
    ridge: lambda added to the covariance diagonal before the pseudo-inverse (0: the paper).
    pinv_rtol: singular values below rtol * the largest of a covariance count as zero.
    clamp_margin: sensors are clamped to the calibrated range widened by this fraction of it.
    clamp: one of CLAMP_MODES.
    """

    points: int = 50
    dip_ratio: float | str = 2.0 / 3.0
    ridge: float = 0.0
    pinv_rtol: float = 1e-6
    clamp_margin: float = 0.05
    clamp: str = "global"

    def __post_init__(self) -> None:
        check_count(self.points, "--points", low=2, high=MAX_POINTS)
        if self.dip_ratio != "fit":
            check_number(self.dip_ratio, "--dip-ratio", low=0.0, high=2.0)
        check_number(self.ridge, "--ridge", low=0.0, high=1e12)
        check_number(self.pinv_rtol, "pinv_rtol", low=0.0, high=1.0)
        check_number(self.clamp_margin, "clamp_margin", low=0.0, high=10.0)
        if self.clamp not in CLAMP_MODES:
            raise ValueError(f"clamp must be one of {', '.join(CLAMP_MODES)}, not {self.clamp!r}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "points": self.points,
            "dip_ratio": self.dip_ratio,
            "ridge": self.ridge,
            "pinv_rtol": self.pinv_rtol,
            "clamp_margin": self.clamp_margin,
            "clamp": self.clamp,
        }

    @classmethod
    def from_dict(cls, payload: dict[str, Any]) -> FitSettings:
        return cls(**{k: payload[k] for k in cls().to_dict() if k in payload})


@dataclass(frozen=True)
class SensorRange:
    """The sensor values seen during calibration, and the clamp derived from them."""

    low: np.ndarray
    high: np.ndarray
    margin: float

    @classmethod
    def of(cls, sensors: np.ndarray, margin: float) -> SensorRange:
        return cls(low=sensors.min(axis=0), high=sensors.max(axis=0), margin=margin)

    @property
    def span(self) -> np.ndarray:
        """high - low, 1 where a sensor never moved during calibration (no division by zero)."""
        span = self.high - self.low
        return np.where(span > 0, span, 1.0)

    def normalise(self, sensors: np.ndarray) -> np.ndarray:
        """Sensors as fractions of the calibrated range: 0 at the minimum, 1 at the maximum."""
        return (sensors - self.low) / self.span

    def normalise_clamped(self, sensors: np.ndarray) -> np.ndarray:
        """`normalise` of sensors first clamped to the range plus its margin."""
        return self.normalise(np.clip(sensors, self.clamp_low, self.clamp_high))

    @property
    def clamp_low(self) -> np.ndarray:
        return self.low - self.margin * (self.high - self.low)

    @property
    def clamp_high(self) -> np.ndarray:
        return self.high + self.margin * (self.high - self.low)

    def to_dict(self) -> dict[str, Any]:
        return {
            "columns": list(SENSOR_COLUMNS),
            "min": self.low.tolist(),
            "max": self.high.tolist(),
            "margin": self.margin,
        }

    @classmethod
    def from_dict(cls, payload: dict[str, Any]) -> SensorRange:
        """From a calibration file: five minima and maxima a glove can send, low <= high."""
        low = np.asarray(payload["min"], dtype=float)
        high = np.asarray(payload["max"], dtype=float)
        if low.shape != (len(SENSOR_COLUMNS),) or high.shape != low.shape:
            raise ValueError(f"expected {len(SENSOR_COLUMNS)} sensor minima and maxima")
        lowest, highest = SENSOR_WIRE_RANGE
        with np.errstate(invalid="ignore"):
            valid = (lowest <= low) & (low <= high) & (high <= highest)
        if not valid.all():
            raise ValueError(
                f"minima and maxima must be finite with {lowest:g} <= min <= max <= {highest:g}"
            )
        margin = check_number(payload["margin"], "margin", low=0.0, high=10.0)
        return cls(low=low, high=high, margin=margin)


@dataclass(slots=True)  # not frozen: a frozen __init__ costs a microsecond per frame
class Estimate:
    """Estimated angles (degrees) for a batch (N, J) or one frame (J,).

    ratios: r_p of each representative pattern, (N, P) or (P,); empty when the estimator has
    no pattern blend. clamped: whether the frame's sensors were clamped to the calibrated range.
    sd: per-joint uncertainty (one standard deviation, degrees), shaped like angles, from the
    estimators that know it (population); None from the others.
    """

    angles: np.ndarray
    joint_names: tuple[str, ...]
    ratios: np.ndarray
    patterns: tuple[str, ...]
    clamped: np.ndarray
    sd: np.ndarray | None = None

    def angle(self, name: str) -> np.ndarray:
        return self.angles[..., self.joint_names.index(name)]

    def as_dict(self) -> dict[str, float]:
        """One frame's angles by joint name."""
        if self.angles.ndim != 1:
            raise ValueError("as_dict is for a single frame")
        return dict(zip(self.joint_names, self.angles.tolist(), strict=True))


class Estimator(ABC):
    """A fitted estimator. Subclasses register themselves in glovesim.estimators.ESTIMATORS."""

    name: ClassVar[str]
    summary: ClassVar[str]

    def __init__(
        self,
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> None:
        self.joint_names = tuple(joint_names)
        self.patterns = tuple(patterns)
        self.sensor_range = sensor_range
        self.settings = settings
        if settings.clamp == "none":
            self._clamp_low = np.full(len(SENSOR_COLUMNS), -np.inf)
            self._clamp_high = np.full(len(SENSOR_COLUMNS), np.inf)
        else:
            self._clamp_low = sensor_range.clamp_low
            self._clamp_high = sensor_range.clamp_high

    @classmethod
    @abstractmethod
    def fit(cls, calibration_set: Recording, settings: FitSettings) -> Estimator:
        """Fit on trials carrying sensor and angle columns and a pattern per trial."""

    @abstractmethod
    def estimate(self, sensors: np.ndarray) -> Estimate:
        """Angles for a batch of sensor vectors, (N, 5)."""

    def estimate_frame(self, sensors: np.ndarray) -> Estimate:
        """Angles for one frame (5,). Same numbers as `estimate` on a batch of one."""
        batch = self.estimate(np.asarray(sensors, dtype=float).reshape(1, -1))
        return Estimate(
            angles=batch.angles[0],
            joint_names=batch.joint_names,
            ratios=batch.ratios[0],
            patterns=batch.patterns,
            clamped=batch.clamped[0],
            sd=None if batch.sd is None else batch.sd[0],
        )

    @abstractmethod
    def parameters(self) -> dict[str, Any]:
        """The fitted state as JSON types."""

    @classmethod
    @abstractmethod
    def from_parameters(
        cls,
        parameters: dict[str, Any],
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> Estimator:
        """Rebuild a fitted estimator from `parameters()` output."""

    def clamp(self, sensors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sensors clamped to the calibrated range plus margin (unless the clamp is "none"), and
        which rows were clamped."""
        clamped = np.clip(sensors, self._clamp_low, self._clamp_high)
        return clamped, np.any(clamped != sensors, axis=-1)

    def diagnostics(self) -> list[str]:
        """Human-readable remarks on the fit (rank-deficient statistics and the like)."""
        return []


def parameter_array(payload: dict[str, Any], key: str, shape: tuple[int, ...]) -> np.ndarray:
    """payload[key] as a finite float array of `shape`; a CalibrationError naming the key
    otherwise (fitted parameters read back from a file)."""
    try:
        value = np.asarray(payload[key], dtype=float)
    except KeyError:
        raise CalibrationError(f"missing '{key}'") from None
    except (TypeError, ValueError) as error:
        raise CalibrationError(f"'{key}': not an array of numbers ({error})") from None
    if value.shape != shape:
        raise CalibrationError(f"'{key}': shape {value.shape}, expected {shape}")
    if not np.all(np.isfinite(value)):
        raise CalibrationError(f"'{key}': not finite")
    return value
