"""The population prior and the per-person normalisation it works in.

A `PopulationPrior` is what `glovesim pretrain` (glovesim.pretraining) learns from many people
and the population estimator (glovesim.estimators.population) personalises: in each person's
normalised units, a ridge regression of the angles on the degree-2 features of the bends, a
Gaussian mixture of postures with a measurement model for the minimum-variance update, their
blend, and the share of the person's own cubics. `personalise` is the one per-person step, run
on every pool person when pretraining and on the user when calibrating: the bend
linearisation (PIP + w * MCP, a monotone cubic continued as its tangent) and the centring and
scaling of bends and angles by the person's calibration set. `population_normalised` is the
prior's estimate in the plain form, for fitting.

This module imports neither MuJoCo nor pyserial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from glovesim.errors import CalibrationError
from glovesim.estimators.base import SensorRange, parameter_array
from glovesim.estimators.cubic import fit_own_sensor_cubics, own_sensor_index
from glovesim.estimators.linearisation import evaluate_linearisation, fit_linearisation
from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints

__all__ = [
    "N_QUADRATIC",
    "PAIR_A",
    "PAIR_B",
    "PERSONAL_OPTIONS",
    "Personalisation",
    "PopulationPrior",
    "cubic_input",
    "evaluate_cubics",
    "is_sensed",
    "personal_cubics",
    "personalise",
    "population_normalised",
    "quadratic_features",
]

_N = len(FINGERS)
# (a, b) of the degree-2 features z_a z_b, a <= b, after the constant and the five z_a.
_PAIRS = [(a, b) for a in range(_N) for b in range(a, _N)]
PAIR_A = np.array([a for a, _ in _PAIRS])
PAIR_B = np.array([b for _, b in _PAIRS])
N_QUADRATIC = 1 + _N + len(_PAIRS)  # 21

# How a person's calibration set is normalised; stored in the prior, so that pretraining and
# calibration normalise alike. Chosen on the West recordings (docs/experiment.md says how).
PERSONAL_OPTIONS: dict[str, float] = {
    # sensors are clamped this fraction of the calibrated range beyond it (linear beyond)
    "extrapolation_margin": 0.5,
    # floor of a linearised bend's spread: a strip that barely moved in calibration (the thumb)
    # must not turn small excursions into huge normalised values
    "bend_sd_floor_deg": 8.0,
    # an angle's scale is sqrt(variance + floor^2): a joint that did not move still has a scale
    "angle_sd_floor_deg": 3.0,
    # normalised bends are clipped to +- this (the degree-2 features must not extrapolate)
    "feature_limit": 4.0,
    # ridge on the linearisation's cubic coefficients, relative to the data scale
    "linearisation_ridge": 1e-6,
    # task trials: ridge of the affine correction of every joint, per unit of weight, and the
    # weight of a task sample against a calibration sample. Pretraining replaces both by the
    # pair that served the people it left out (glovesim.estimators.task_correction); these
    # are what a pool it cannot choose on (two people, no task patterns) keeps.
    "task_ridge": 0.3,
    "task_weight": 100.0,
}


def is_sensed(joint: str) -> bool:
    """A joint the finger's own sensor determines: j2 under the strip and j1 beyond it."""
    finger = joint.split("_", 1)[0]
    return joint in flexion_joints(finger)[:2]


def quadratic_features(z: np.ndarray) -> np.ndarray:
    """(N, 21): 1, z_a, z_a z_b (a <= b) of normalised bends (N, 5)."""
    return np.concatenate([np.ones((len(z), 1)), z, z[:, PAIR_A] * z[:, PAIR_B]], axis=1)


@dataclass(frozen=True)
class PopulationPrior:
    """What a pool of people says about hands, in each person's normalised units.

    joint_names: the joints it estimates (every pool recording carried them).
    calibration_patterns: the patterns each person's normalisation is computed on; a user's
        calibration set must contain them.
    crosstalk: (5,) w of each strip's target PIP + w * MCP (thumb: MCP + w * CMC).
    ridge: (21, J) the ridge regression of normalised angles on quadratic_features(z).
    blend: weight of the ridge regression against the mixture.
    personal_weight: share of the person's own cubic in the joints the prior estimates.
    weights (K,), means (K, J), covariances (K, J, J): the Gaussian-mixture posture prior.
    measurement (5, J), measurement_offset (5,), noise (5, 5): z = H a + b + noise.
    options: PERSONAL_OPTIONS as pretrained. pool: provenance (subjects, samples, seed, ...).
    """

    joint_names: tuple[str, ...]
    calibration_patterns: tuple[str, ...]
    crosstalk: np.ndarray
    ridge: np.ndarray
    blend: float
    personal_weight: float
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    measurement: np.ndarray
    measurement_offset: np.ndarray
    noise: np.ndarray
    options: dict[str, float] = field(default_factory=lambda: dict(PERSONAL_OPTIONS))
    pool: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "joint_names": list(self.joint_names),
            "calibration_patterns": list(self.calibration_patterns),
            "options": dict(self.options),
            "crosstalk": self.crosstalk.tolist(),
            "ridge": self.ridge.tolist(),
            "blend": self.blend,
            "personal_weight": self.personal_weight,
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
            "measurement": self.measurement.tolist(),
            "measurement_offset": self.measurement_offset.tolist(),
            "noise": self.noise.tolist(),
            "pool": self.pool,
        }

    @classmethod
    def from_dict(cls, payload: dict[str, Any]) -> PopulationPrior:
        """Validate and rebuild; any defect raises a CalibrationError naming the field."""
        if not isinstance(payload, dict):
            raise CalibrationError("the prior is not a JSON object")
        try:
            joints = tuple(str(j) for j in payload["joint_names"])
            patterns = tuple(str(p) for p in payload["calibration_patterns"])
            raw_options = payload["options"]
            blend = float(payload["blend"])
            personal_weight = float(payload["personal_weight"])
            k = len(payload["weights"])
        except KeyError as error:
            raise CalibrationError(f"missing {error}") from None
        except (TypeError, ValueError) as error:
            raise CalibrationError(f"malformed field ({error})") from None
        unknown = [j for j in joints if j not in JOINT_NAMES]
        if unknown or not joints or len(set(joints)) != len(joints):
            raise CalibrationError(
                f"'joint_names': unknown or repeated joint(s) {', '.join(unknown) or joints}"
            )
        if not patterns:
            raise CalibrationError("'calibration_patterns': empty")
        if not isinstance(raw_options, dict) or set(raw_options) != set(PERSONAL_OPTIONS):
            raise CalibrationError(f"'options': expected the keys {', '.join(PERSONAL_OPTIONS)}")
        options = {}
        for key, value in raw_options.items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise CalibrationError(f"'options': {key} is not a number")
            if not math.isfinite(value) or value < 0:
                raise CalibrationError(f"'options': {key} must be a finite number >= 0")
            options[key] = float(value)
        for key, value in (("blend", blend), ("personal_weight", personal_weight)):
            if not 0.0 <= value <= 1.0:
                raise CalibrationError(f"'{key}' must lie in [0, 1], not {value}")
        if not 1 <= k <= 64:
            raise CalibrationError(f"'weights': {k} components; 1 to 64 are allowed")
        j = len(joints)
        weights = parameter_array(payload, "weights", (k,))
        if np.any(weights <= 0) or abs(weights.sum() - 1.0) > 1e-6:
            raise CalibrationError("'weights' must be positive and sum to 1")
        covariances = parameter_array(payload, "covariances", (k, j, j))
        for c in range(k):
            _check_covariance(covariances[c], f"covariances[{c}]")
        noise = parameter_array(payload, "noise", (_N, _N))
        _check_covariance(noise, "noise")
        pool = payload.get("pool", {})
        if not isinstance(pool, dict):
            raise CalibrationError("'pool' must be an object")
        return cls(
            joint_names=joints,
            calibration_patterns=patterns,
            crosstalk=parameter_array(payload, "crosstalk", (_N,)),
            ridge=parameter_array(payload, "ridge", (N_QUADRATIC, j)),
            blend=blend,
            personal_weight=personal_weight,
            weights=weights,
            means=parameter_array(payload, "means", (k, j)),
            covariances=covariances,
            measurement=parameter_array(payload, "measurement", (_N, j)),
            measurement_offset=parameter_array(payload, "measurement_offset", (_N,)),
            noise=noise,
            options=options,
            pool=pool,
        )


def _check_covariance(matrix: np.ndarray, name: str) -> None:
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-9):
        raise CalibrationError(f"'{name}' is not symmetric")
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        raise CalibrationError(f"'{name}' is not positive definite") from None


# --- the personal part ------------------------------------------------------------------------


@dataclass(frozen=True)
class Personalisation:
    """One person's linearisation and normalisation, from their calibration set.

    sensor_range: the calibrated range (margin: the extrapolation margin). linearisation:
    (5, 4) cubic coefficients on u. bend_mean, bend_sd (5,); angle_mean, angle_sd (J,)."""

    sensor_range: SensorRange
    linearisation: np.ndarray
    bend_mean: np.ndarray
    bend_sd: np.ndarray
    angle_mean: np.ndarray
    angle_sd: np.ndarray
    feature_limit: float

    @property
    def span(self) -> np.ndarray:
        return self.sensor_range.span

    def normalised_sensors(self, sensors: np.ndarray) -> np.ndarray:
        """u = (s - low) / span of sensors clamped to the range plus the extrapolation margin."""
        return self.sensor_range.normalise_clamped(sensors)

    def features(self, sensors: np.ndarray) -> np.ndarray:
        """The normalised bends z (N, 5) of raw sensors (N, 5)."""
        y = evaluate_linearisation(self.normalised_sensors(sensors), self.linearisation)
        z = (y - self.bend_mean) / self.bend_sd
        return np.clip(z, -self.feature_limit, self.feature_limit)

    def normalise_angles(self, angles: np.ndarray) -> np.ndarray:
        return (angles - self.angle_mean) / self.angle_sd

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor_range": self.sensor_range.to_dict(),
            "linearisation": self.linearisation.tolist(),
            "bend_mean": self.bend_mean.tolist(),
            "bend_sd": self.bend_sd.tolist(),
            "angle_mean": self.angle_mean.tolist(),
            "angle_sd": self.angle_sd.tolist(),
            "feature_limit": self.feature_limit,
        }

    @classmethod
    def from_dict(cls, payload: dict[str, Any], joints: int) -> Personalisation:
        try:
            sensor_range = SensorRange.from_dict(payload["sensor_range"])
            limit = float(payload["feature_limit"])
        except (KeyError, TypeError, ValueError) as error:
            raise CalibrationError(f"malformed personalisation ({error})") from None
        if sensor_range.low.shape != (_N,) or sensor_range.high.shape != (_N,):
            raise CalibrationError("malformed personalisation: 'sensor_range' needs 5 values")
        bend_sd = parameter_array(payload, "bend_sd", (_N,))
        angle_sd = parameter_array(payload, "angle_sd", (joints,))
        if np.any(bend_sd <= 0) or np.any(angle_sd <= 0) or not limit > 0:
            raise CalibrationError("malformed personalisation: spreads must be positive")
        return cls(
            sensor_range=sensor_range,
            linearisation=parameter_array(payload, "linearisation", (_N, 4)),
            bend_mean=parameter_array(payload, "bend_mean", (_N,)),
            bend_sd=bend_sd,
            angle_mean=parameter_array(payload, "angle_mean", (joints,)),
            angle_sd=angle_sd,
            feature_limit=limit,
        )


def personalise(
    sensors: np.ndarray,
    angles: np.ndarray,
    joints: tuple[str, ...],
    crosstalk: np.ndarray,
    options: dict[str, float],
) -> Personalisation:
    """A person's linearisation and normalisation from their calibration samples (sensors
    (N, 5), angles (N, J) in `joints` order, every value finite). The one mechanism used both
    for pool subjects when pretraining and for a user when calibrating."""
    sensor_range = SensorRange.of(sensors, options["extrapolation_margin"])
    u = sensor_range.normalise(sensors)
    moved = sensor_range.high > sensor_range.low
    linearisation = np.zeros((_N, 4))
    for i, finger in enumerate(FINGERS):
        _, j2, j3 = flexion_joints(finger)
        if j2 not in joints or not moved[i]:
            linearisation[i] = [0.0, 100.0, 0.0, 0.0]  # the sensor on a 0..100 scale
            continue
        target = angles[:, joints.index(j2)]
        if j3 in joints:
            target = target + crosstalk[i] * angles[:, joints.index(j3)]
        linearisation[i] = fit_linearisation(u[:, i], target, options["linearisation_ridge"])
    y = evaluate_linearisation(u, linearisation)
    return Personalisation(
        sensor_range=sensor_range,
        linearisation=linearisation,
        bend_mean=y.mean(axis=0),
        bend_sd=np.maximum(y.std(axis=0), options["bend_sd_floor_deg"]),
        angle_mean=angles.mean(axis=0),
        angle_sd=np.sqrt(angles.var(axis=0) + options["angle_sd_floor_deg"] ** 2),
        feature_limit=options["feature_limit"],
    )


def personal_cubics(
    sensors: np.ndarray, angles: np.ndarray, joints: tuple[str, ...], cubic_range: SensorRange
) -> np.ndarray:
    """(J, 4): each joint's least-squares cubic in its own sensor over `cubic_range`."""
    return fit_own_sensor_cubics(cubic_input(sensors, cubic_range), angles, joints)


def evaluate_cubics(
    sensors: np.ndarray, cubics: np.ndarray, joints: tuple[str, ...], cubic_range: SensorRange
) -> np.ndarray:
    """(N, J): the personal cubics at raw sensors (clamped to the range plus its margin)."""
    u = cubic_input(sensors, cubic_range)[:, own_sensor_index(joints)]
    return ((cubics[:, 3] * u + cubics[:, 2]) * u + cubics[:, 1]) * u + cubics[:, 0]


def cubic_input(sensors: np.ndarray, sensor_range: SensorRange) -> np.ndarray:
    """u of sensors clamped to the calibrated range plus the settings' margin (the cubics')."""
    return sensor_range.normalise_clamped(sensors)


def population_normalised(prior: PopulationPrior, z: np.ndarray) -> np.ndarray:
    """The prior's estimate of normalised angles (N, J) from normalised bends z (N, 5):
    blend * ridge + (1 - blend) * the conditioned mixture. The plain form, for fitting."""
    ridge = quadratic_features(z) @ prior.ridge
    if prior.blend >= 1.0:
        return ridge
    h, b, r = prior.measurement, prior.measurement_offset, prior.noise
    k = len(prior.weights)
    log_l = np.empty((len(z), k))
    components = np.empty((k, len(z), len(prior.joint_names)))
    for c in range(k):
        p = prior.covariances[c]
        innovation = h @ p @ h.T + r
        precision = np.linalg.inv(innovation)
        residual = z - (h @ prior.means[c] + b)
        components[c] = prior.means[c] + residual @ (p @ h.T @ precision).T
        log_l[:, c] = (
            math.log(prior.weights[c])
            - 0.5 * np.linalg.slogdet(innovation)[1]
            - 0.5 * np.einsum("ni,ij,nj->n", residual, precision, residual)
        )
    w = np.exp(log_l - log_l.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    mixture = np.einsum("nk,knj->nj", w, components)
    return prior.blend * ridge + (1.0 - prior.blend) * mixture
