"""The paper's estimator: a likelihood-weighted blend of per-pattern joint-angle formulas.

Per representative pattern p (docs/estimator.md):
- j2 of finger i is a cubic in its own sensor S_i (eq. 2);
- j1 = k * j2, k = 2/3 by default (eq. 1), or fitted per pattern and finger;
- j3 and every abduction joint are a linear regression on all five sensors (eq. 8);
- the sensor vector's mean mu_{p,n} and covariance Sigma_{p,n} at N points of normalised time.
For a sample S: L_{p,n} = exp(-1/2 (S - mu)^T Sigma^+ (S - mu)) (eq. 4), L_p = max_n L_{p,n}
(eq. 5), r_p = L_p / sum_q L_q (eq. 6), theta = sum_p r_p theta_p(S) (eq. 7), computed in the
log domain so that a sample far from every pattern still gets finite ratios.

Speed: every per-pattern formula and every Mahalanobis distance is linear in 26 monomials of
the centred sensors (u_a u_b, u_a, 1, u_a^3), so a whole batch is one matrix product and a few
reductions, and one frame a dozen small numpy calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from glovesim.data import Recording, normalised_time
from glovesim.errors import CalibrationError
from glovesim.estimators.base import Estimate, Estimator, FitSettings, SensorRange
from glovesim.joints import (
    ABDUCTION_JOINTS,
    FINGERS,
    JOINT_NAMES,
    abduction_joint,
    finger_of,
    flexion_joints,
)

__all__ = ["PaperEstimator", "PatternModel", "pattern_statistics", "resample_trial"]

_N_SENSORS = len(FINGERS)
# The 26 monomials g(u) of the centred sensors u (u_5 = 1 stands for the constant), ordered
# so that each family is a contiguous slice: squares, cross terms, linear, constant, cubes.
_SQUARES = [(a, a) for a in range(_N_SENSORS)]
_CROSS = [(a, b) for a in range(_N_SENSORS) for b in range(a + 1, _N_SENSORS)]
_PAIRS = np.array([*_SQUARES, *_CROSS, *((a, _N_SENSORS) for a in range(_N_SENSORS))])
_TRI_A, _TRI_B = _PAIRS[:, 0], _PAIRS[:, 1]
_SQUARE = slice(0, _N_SENSORS)
_LINEAR = slice(_N_SENSORS + len(_CROSS), 2 * _N_SENSORS + len(_CROSS))
_CONSTANT = 2 * _N_SENSORS + len(_CROSS)
_CUBE = slice(_CONSTANT + 1, _CONSTANT + 1 + _N_SENSORS)
_N_FEATURES = _CUBE.stop
_QUADRATIC = _CONSTANT + 1  # g[:_QUADRATIC] are the entries of u1 u1^T, u1 = [u, 1]
_BATCH_CHUNK = 2048  # measured fastest here: the (P*N, chunk) products stay in cache


@dataclass
class PatternModel:
    """Everything fitted for one representative pattern.

    cubic[f]: (E, F, G, H) of j2 of finger f in raw sensor units (eq. 2).
    dip_ratio[f]: k of j1 = k * j2.
    linear[joint]: (C_1..C_5, I) of a j3 or abduction joint (eq. 8).
    mean (N, 5), covariance (N, 5, 5), precision (N, 5, 5) = pseudo-inverse, rank (N,).
    sensor_low, sensor_high: the range of each sensor over this pattern's samples."""

    name: str
    cubic: dict[str, np.ndarray]
    dip_ratio: dict[str, float]
    linear: dict[str, np.ndarray]
    mean: np.ndarray
    covariance: np.ndarray
    precision: np.ndarray
    rank: np.ndarray
    trials: int
    sensor_low: np.ndarray
    sensor_high: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "trials": self.trials,
            "cubic": {f: c.tolist() for f, c in self.cubic.items()},
            "dip_ratio": dict(self.dip_ratio),
            "linear": {j: c.tolist() for j, c in self.linear.items()},
            "mean": self.mean.tolist(),
            "covariance": self.covariance.tolist(),
            "precision": self.precision.tolist(),
            "rank": self.rank.tolist(),
            "sensor_min": self.sensor_low.tolist(),
            "sensor_max": self.sensor_high.tolist(),
        }

    @classmethod
    def from_dict(cls, name: str, payload: dict[str, Any]) -> PatternModel:
        return cls(
            name=name,
            cubic={f: np.asarray(c, dtype=float) for f, c in payload["cubic"].items()},
            dip_ratio={f: float(k) for f, k in payload["dip_ratio"].items()},
            linear={j: np.asarray(c, dtype=float) for j, c in payload["linear"].items()},
            mean=np.asarray(payload["mean"], dtype=float),
            covariance=np.asarray(payload["covariance"], dtype=float),
            precision=np.asarray(payload["precision"], dtype=float),
            rank=np.asarray(payload["rank"], dtype=int),
            trials=int(payload["trials"]),
            sensor_low=np.asarray(payload["sensor_min"], dtype=float),
            sensor_high=np.asarray(payload["sensor_max"], dtype=float),
        )


def resample_trial(t: np.ndarray, values: np.ndarray, points: int) -> np.ndarray:
    """A trial's (T, k) values at `points` evenly spaced instants of normalised time."""
    tau = normalised_time(t)
    grid = np.linspace(0.0, 1.0, points)
    if len(tau) == 1:
        return np.repeat(values[:1], points, axis=0)
    return np.column_stack([np.interp(grid, tau, values[:, j]) for j in range(values.shape[1])])


def pattern_statistics(
    trials: list[np.ndarray], times: list[np.ndarray], settings: FitSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean, covariance, pseudo-inverse and rank of the sensor vector at each point.

    The covariance is the unbiased sample covariance across trials (ddof = 1). Singular values
    of (Sigma + ridge I) below pinv_rtol times the largest count as zero: with fewer than six
    trials, or sensors that do not move, Sigma is singular and the pseudo-inverse (eq. 15-16)
    ignores the directions of zero variance."""
    stacked = np.stack(
        [resample_trial(t, s, settings.points) for t, s in zip(times, trials, strict=True)]
    )  # (trials, N, 5)
    mean = stacked.mean(axis=0)
    centred = stacked - mean
    covariance = np.einsum("tni,tnj->nij", centred, centred) / (len(trials) - 1)
    covariance = 0.5 * (covariance + covariance.transpose(0, 2, 1))
    regularised = covariance + settings.ridge * np.eye(_N_SENSORS)
    precision = np.empty_like(covariance)
    rank = np.empty(settings.points, dtype=int)
    for n in range(settings.points):
        eigenvalues, vectors = np.linalg.eigh(regularised[n])
        top = max(float(eigenvalues[-1]), 0.0)
        keep = eigenvalues > settings.pinv_rtol * top if top > 0 else np.zeros(5, dtype=bool)
        inverse = np.where(keep, 1.0 / np.where(keep, eigenvalues, 1.0), 0.0)
        precision[n] = (vectors * inverse) @ vectors.T
        rank[n] = int(keep.sum())
    return mean, covariance, precision, rank


def _fit_cubic(sensor: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(E, F, G, H) in raw units; fitted on sensor / scale for conditioning (same polynomial)."""
    scale = float(np.max(np.abs(sensor))) or 1.0
    x = sensor / scale
    design = np.column_stack([x**3, x**2, x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(design, angle, rcond=None)
    return coef / np.array([scale**3, scale**2, scale, 1.0])


def _fit_linear(sensors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(C_1..C_5, I): ordinary least squares on the five sensors (eq. 8-14)."""
    scale = np.max(np.abs(sensors), axis=0)
    scale[scale == 0] = 1.0
    design = np.column_stack([sensors / scale, np.ones(len(sensors))])
    coef, *_ = np.linalg.lstsq(design, angle, rcond=None)
    return np.concatenate([coef[:-1] / scale, coef[-1:]])


class PaperEstimator(Estimator):
    """The paper's method, exactly (method.md), with its gaps filled as method.md says."""

    name: ClassVar[str] = "paper"
    summary: ClassVar[str] = "the paper's likelihood-weighted blend of per-pattern formulas"

    def __init__(
        self,
        models: list[PatternModel],
        joint_names: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> None:
        super().__init__(joint_names, tuple(m.name for m in models), sensor_range, settings)
        self.models = models
        self._compile()

    # --- fitting ----------------------------------------------------------------------------

    @classmethod
    def fit(cls, calibration_set: Recording, settings: FitSettings) -> PaperEstimator:
        if calibration_set.sensors is None:
            raise CalibrationError(f"{calibration_set.source}: calibration set has no sensors")
        present = set(calibration_set.angle_names)
        joints = _producible_joints(present)
        if not joints:
            raise CalibrationError(
                f"{calibration_set.source}: no sensed-joint angle columns (such as index_pip) "
                "to calibrate on"
            )
        trials = calibration_set.trials()
        by_pattern: dict[str, list] = {}
        for trial in trials:
            if not trial.pattern:
                raise CalibrationError(
                    f"{calibration_set.source}: trial '{trial.name}' has no pattern name"
                )
            by_pattern.setdefault(trial.pattern, []).append(trial)
        models = []
        for pattern, pattern_trials in by_pattern.items():
            models.append(cls._fit_pattern(calibration_set, pattern, pattern_trials, settings))
        sensor_range = SensorRange.of(calibration_set.sensors, settings.clamp_margin)
        return cls(models, joints, sensor_range, settings)

    @classmethod
    def _fit_pattern(
        cls, recording: Recording, pattern: str, trials: list, settings: FitSettings
    ) -> PatternModel:
        where = f"{recording.source}: pattern '{pattern}'"
        if len(trials) < 2:
            raise CalibrationError(
                f"{where} has {len(trials)} trial; its statistics need at least 2 (6 or more "
                "make the covariances full rank)"
            )
        rows = np.concatenate([trial.rows for trial in trials])
        sensors = recording.sensors[rows]  # type: ignore[index]
        present = set(recording.angle_names)
        cubic: dict[str, np.ndarray] = {}
        dip_ratio: dict[str, float] = {}
        linear: dict[str, np.ndarray] = {}
        for i, finger in enumerate(FINGERS):
            j1, j2, j3 = flexion_joints(finger)
            if j2 in present:
                angle = recording.angles[j2][rows]
                ok = np.isfinite(angle)
                if ok.sum() < 4:
                    raise CalibrationError(f"{where}: fewer than 4 samples of {j2} to fit a cubic")
                cubic[finger] = _fit_cubic(sensors[ok, i], angle[ok])
                if settings.dip_ratio == "fit":
                    if j1 not in present:
                        raise CalibrationError(f"{where}: --dip-ratio fit needs a {j1} column")
                    distal = recording.angles[j1][rows]
                    ok = np.isfinite(angle) & np.isfinite(distal)
                    denominator = float(np.dot(angle[ok], angle[ok]))
                    dip_ratio[finger] = (
                        float(np.dot(distal[ok], angle[ok])) / denominator
                        if denominator > 0
                        else 2.0 / 3.0
                    )
                else:
                    dip_ratio[finger] = float(settings.dip_ratio)
            for joint in (j3, abduction_joint(finger)):
                if joint in present:
                    angle = recording.angles[joint][rows]
                    ok = np.isfinite(angle)
                    if ok.sum() < 6:
                        raise CalibrationError(f"{where}: fewer than 6 samples of {joint}")
                    linear[joint] = _fit_linear(sensors[ok], angle[ok])
        sensor_trials = [recording.sensors[t.rows] for t in trials]  # type: ignore[index]
        times = [recording.t[t.rows] for t in trials]
        mean, covariance, precision, rank = pattern_statistics(sensor_trials, times, settings)
        return PatternModel(
            name=pattern,
            cubic=cubic,
            dip_ratio=dip_ratio,
            linear=linear,
            mean=mean,
            covariance=covariance,
            precision=precision,
            rank=rank,
            trials=len(trials),
            sensor_low=sensors.min(axis=0),
            sensor_high=sensors.max(axis=0),
        )

    # --- the fast form ----------------------------------------------------------------------

    def _compile(self) -> None:
        """Precompute the one matrix W of the fast form: W @ g(u) = [log L_{p,n}; theta_{p,j}].

        u = S - c (c: the middle of the calibrated range, for conditioning), u1 = [u, 1] and
        g(u) = [u1_a u1_b for a <= b (21 monomials), u_a^3 (5)]. A Mahalanobis term is
        -1/2 u1^T E u1 with E = [[Q, -Q m], [-m^T Q, m^T Q m]] (Q = Sigma^+, m = mu - c); a
        cubic or linear formula in S is the same polynomial re-expanded around c."""
        patterns = len(self.models)
        points = self.settings.points
        joints = self.joint_names
        self._centre = 0.5 * (self.sensor_range.low + self.sensor_range.high)
        weights = np.zeros((patterns * (points + len(joints)), _N_FEATURES))
        doubled = np.where(_TRI_A == _TRI_B, 1.0, 2.0)
        first = np.append(_TRI_A, _N_SENSORS)  # the constant: u1_5 * u1_5
        second = np.append(_TRI_B, _N_SENSORS)
        for p, model in enumerate(self.models):
            if model.mean.shape[0] != points:
                raise CalibrationError(
                    f"pattern '{model.name}' has {model.mean.shape[0]} points, settings say "
                    f"{points}"
                )
            for n in range(points):
                q = model.precision[n]
                m = model.mean[n] - self._centre
                extended = np.empty((_N_SENSORS + 1, _N_SENSORS + 1))
                extended[:-1, :-1] = q
                extended[:-1, -1] = extended[-1, :-1] = -(q @ m)
                extended[-1, -1] = m @ q @ m
                weights[p * points + n, :_QUADRATIC] = (
                    -0.5 * np.append(doubled, 1.0) * extended[first, second]
                )
            for j, joint in enumerate(joints):
                weights[patterns * points + p * len(joints) + j] = self._formula_row(model, joint)
        self._weights = np.ascontiguousarray(weights)
        self._split = patterns * points
        self._shape = (patterns, len(joints))
        self._per_pattern_clamp = self.settings.clamp == "pattern"
        if self._per_pattern_clamp:
            margin = self.settings.clamp_margin
            spans = [m.sensor_high - m.sensor_low for m in self.models]
            self._pattern_low = np.stack(
                [m.sensor_low - margin * w for m, w in zip(self.models, spans, strict=True)]
            )
            self._pattern_high = np.stack(
                [m.sensor_high + margin * w for m, w in zip(self.models, spans, strict=True)]
            )
            self._loglik_weights = np.ascontiguousarray(weights[: self._split])
            self._formula_weights = np.ascontiguousarray(
                weights[self._split :].reshape(patterns, len(joints), _N_FEATURES)
            )
            self._u1_patterns = np.ones((patterns, _N_SENSORS + 1))
            self._g_patterns = np.empty((patterns, _N_FEATURES))
            self._g_patterns[:, _CONSTANT] = 1.0
        self._u1 = np.ones(_N_SENSORS + 1)
        self._g = np.empty(_N_FEATURES)
        self._g[_CONSTANT] = 1.0
        # Views into one output buffer, and where each pattern's points start, for one frame.
        self._out = np.empty(len(weights))
        self._out_loglik = self._out[: self._split]
        self._out_theta = self._out[self._split :].reshape(self._shape)
        self._pattern_starts = np.arange(patterns) * points

    def _formula_row(self, model: PatternModel, joint: str) -> np.ndarray:
        """The joint's formula for this pattern as weights on g(u)."""
        row = np.zeros(_N_FEATURES)
        finger = finger_of(joint)
        i = FINGERS.index(finger)
        c = self._centre
        j1, j2, _ = flexion_joints(finger)
        if joint in (j1, j2):
            e, f, g, h = model.cubic[finger] * (model.dip_ratio[finger] if joint == j1 else 1.0)
            ci = c[i]
            row[_CUBE.start + i] = e
            row[_SQUARE.start + i] = 3 * e * ci + f
            row[_LINEAR.start + i] = 3 * e * ci**2 + 2 * f * ci + g
            row[_CONSTANT] = e * ci**3 + f * ci**2 + g * ci + h
        else:
            coef = model.linear[joint]
            row[_LINEAR] = coef[:-1]
            row[_CONSTANT] = coef[-1] + coef[:-1] @ c
        return row

    def _features_t(self, sensors_t: np.ndarray) -> np.ndarray:
        """g(u) column-wise, (26, N), for sensors given column-wise, (5, N)."""
        count = sensors_t.shape[1]
        g = np.empty((_N_FEATURES, count))
        u = g[_LINEAR]
        np.subtract(sensors_t, self._centre[:, None], out=u)
        np.multiply(u, u, out=g[_SQUARE])
        offset = _SQUARE.stop
        # Row by row rather than u1[_TRI_A] * u1[_TRI_B]: the same products, no gathered copies.
        for a in range(_N_SENSORS - 1):
            width = _N_SENSORS - 1 - a
            np.multiply(u[a], u[a + 1 :], out=g[offset : offset + width])
            offset += width
        g[_CONSTANT] = 1.0
        np.multiply(g[_SQUARE], u, out=g[_CUBE])
        return g

    def _evaluate_t(self, sensors_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(log L_p (P, N), theta_{p,j} (P, J, N)) for clamped sensors given column-wise."""
        count = sensors_t.shape[1]
        patterns, joints = self._shape
        g = self._features_t(sensors_t)
        if not self._per_pattern_clamp:
            out = self._weights @ g
            log_l = out[: self._split].reshape(patterns, -1, count).max(axis=1)
            return log_l, out[self._split :].reshape(patterns, joints, count)
        log_l = (self._loglik_weights @ g).reshape(patterns, -1, count).max(axis=1)
        per_pattern = np.empty((patterns, joints, count))
        for p in range(patterns):
            own = np.maximum(sensors_t, self._pattern_low[p][:, None])
            np.minimum(own, self._pattern_high[p][:, None], out=own)
            np.matmul(self._formula_weights[p], self._features_t(own), out=per_pattern[p])
        return log_l, per_pattern

    def estimate(self, sensors: np.ndarray) -> Estimate:
        sensors = np.asarray(sensors, dtype=float)
        if sensors.ndim != 2 or sensors.shape[1] != _N_SENSORS:
            raise ValueError(f"sensors must be (N, 5), not {sensors.shape}")
        n = len(sensors)
        patterns, joints = self._shape
        # Column-wise (one row per joint or pattern) so every step is a long contiguous loop.
        angles_t = np.empty((joints, n))
        ratios_t = np.empty((patterns, n))
        clamped_rows = np.empty(n, dtype=bool)
        low, high = self._clamp_low[:, None], self._clamp_high[:, None]
        for start in range(0, n, _BATCH_CHUNK):
            stop = min(start + _BATCH_CHUNK, n)
            raw_t = np.ascontiguousarray(sensors[start:stop].T)
            s_t = np.maximum(raw_t, low)
            np.minimum(s_t, high, out=s_t)
            clamped_rows[start:stop] = (s_t != raw_t).any(axis=0)
            log_l, per_pattern = self._evaluate_t(s_t)
            # r_p = softmax(log L_p): the paper's eq. 6 where it is defined, finite everywhere.
            r_t = np.exp(log_l - log_l.max(axis=0))
            r_t /= r_t.sum(axis=0)
            blended = angles_t[:, start:stop]
            np.multiply(r_t[0], per_pattern[0], out=blended)
            for p in range(1, patterns):
                blended += r_t[p] * per_pattern[p]
            ratios_t[:, start:stop] = r_t
        return Estimate(angles_t.T, self.joint_names, ratios_t.T, self.patterns, clamped_rows)

    def estimate_frame(self, sensors: np.ndarray) -> Estimate:
        # The batch arithmetic for one frame on preallocated buffers: microseconds matter here.
        row = np.asarray(sensors, dtype=float)
        clamped = np.minimum(np.maximum(row, self._clamp_low), self._clamp_high)
        g = self._g
        u1 = self._u1
        np.subtract(clamped, self._centre, out=u1[:-1])
        np.multiply(u1[_TRI_A], u1[_TRI_B], out=g[:_CONSTANT])
        np.multiply(g[_SQUARE], u1[:-1], out=g[_CUBE])
        if self._per_pattern_clamp:
            return self._estimate_frame_per_pattern(row, clamped, g)
        np.matmul(self._weights, g, out=self._out)
        ratios = _softmax(np.maximum.reduceat(self._out_loglik, self._pattern_starts).tolist())
        angles = np.dot(ratios, self._out_theta)
        return Estimate(
            angles, self.joint_names, ratios, self.patterns, clamped.tolist() != row.tolist()
        )

    def _estimate_frame_per_pattern(
        self, row: np.ndarray, clamped: np.ndarray, g: np.ndarray
    ) -> Estimate:
        log_l = np.maximum.reduceat(self._loglik_weights @ g, self._pattern_starts).tolist()
        ratios = _softmax(log_l)
        own = np.minimum(np.maximum(row, self._pattern_low), self._pattern_high)
        u1, gp = self._u1_patterns, self._g_patterns
        np.subtract(own, self._centre, out=u1[:, :-1])
        np.multiply(u1[:, _TRI_A], u1[:, _TRI_B], out=gp[:, :_CONSTANT])
        np.multiply(gp[:, _SQUARE], u1[:, :-1], out=gp[:, _CUBE])
        per_pattern = np.matmul(self._formula_weights, gp[:, :, None])[:, :, 0]
        return Estimate(
            ratios @ per_pattern,
            self.joint_names,
            ratios,
            self.patterns,
            clamped.tolist() != row.tolist(),
        )

    # --- persistence and reporting ------------------------------------------------------------

    def parameters(self) -> dict[str, Any]:
        return {"patterns": {m.name: m.to_dict() for m in self.models}}

    @classmethod
    def from_parameters(
        cls,
        parameters: dict[str, Any],
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> PaperEstimator:
        stored = parameters["patterns"]
        models = [PatternModel.from_dict(name, stored[name]) for name in patterns]
        return cls(models, joint_names, sensor_range, settings)

    def diagnostics(self) -> list[str]:
        lines = []
        for model in self.models:
            deficient = int((model.rank < _N_SENSORS).sum())
            if deficient:
                lines.append(
                    f"pattern '{model.name}': {deficient} of {len(model.rank)} points have a "
                    f"singular covariance (lowest rank {int(model.rank.min())} of 5; "
                    f"{model.trials} trials); the pseudo-inverse ignores the directions of "
                    "zero variance there (--ridge adds a floor)"
                )
        return lines


def _softmax(log_l: list[float]) -> np.ndarray:
    # r_p = softmax(log L_p): the paper's eq. 6 where it is defined, finite everywhere.
    top = max(log_l)
    weights = [math.exp(v - top) for v in log_l]
    total = sum(weights)
    return np.array([w / total for w in weights])


def _producible_joints(present: set[str]) -> tuple[str, ...]:
    """Joints the calibration can estimate: j2 (and j1 from it) where j2 is present, j3 and
    abduction where present. (--dip-ratio fit without a j1 column fails in _fit_pattern.)"""
    joints = []
    for name in JOINT_NAMES:
        j1, j2, j3 = flexion_joints(finger_of(name))
        if (name in (j1, j2) and j2 in present) or (
            (name == j3 or name in ABDUCTION_JOINTS) and name in present
        ):
            joints.append(name)
    return tuple(joints)
