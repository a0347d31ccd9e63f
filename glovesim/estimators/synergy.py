"""Synergy-based minimum-variance estimator, after Bianchi, Salaris and Bicchi.

M. Bianchi, P. Salaris, A. Bicchi, "Synergy-based hand pose sensing: reconstruction
enhancement", The International Journal of Robotics Research 32(4), 2013, 396-406
(and "Synergy-based hand pose sensing: optimal glove design", IJRR 32(4), 407-424).

Their idea: a glove with fewer sensors than joints measures y = H q + nu; the missing
information comes from a prior on hand postures (the postural synergies), a Gaussian with mean
mu and covariance P learned from grasps. The minimum-variance (posterior mean) estimate is

    q_hat = mu + P H^T (H P H^T + R)^-1 (y - H mu - b)

which for a DG5 means: each bend sensor pins down (mostly) its own joint, and every other
joint (DIP, MCP, abduction, the thumb's CMC) follows from how postures co-vary, not from a
fixed rule such as DIP = 2/3 PIP.

What glovesim adds to their linear model, and why:
- The DG5's response is nonlinear, so the measurement y is not the raw sensor: each sensor is
  first linearised by a cubic map (lowered in degree until monotone) fitted, pooled over every
  calibration pattern, to the joint under it (y_i ~ theta_j2). Beyond the calibrated range the
  map continues as its tangent, up to half the range further (then clamps): a tight power grip
  bends the strips further than the calibration patterns did.
- H: row i selects the joint under strip i (Bianchi's H is fixed by where the sensors sit),
  plus a ridge-shrunk fit of how much the strip also feels its own finger's other flexion
  joints (cross-talk); b the offset of that fit. What remains (noise, lag, hysteresis, drift,
  the cross-talk the fit misses) is the measurement noise R, the covariance of the residuals,
  shrunk toward its diagonal and floored.
- The prior mu, P comes from the calibration set itself (all joint angles over all trials).
  P is shrunk in two steps: couplings *between* fingers by `finger_shrinkage` (those within a
  finger, such as DIP-PIP, are anatomy and carry over to unseen grasps; those between fingers
  are partly the calibration grasps' own), then toward its diagonal, plus a variance floor, so
  that four trials per pattern cannot make the prior claim certainty about directions it has
  barely seen. The estimate is linear in y and bounded for any input, so it cannot extrapolate
  wildly the way per-pattern cubics fitted to four trials can. The DIP joint follows from the
  data (no 2/3 rule).
- `SynergyMixtureEstimator` ("synergy-mix") replaces the single Gaussian prior with one per
  representative pattern (a Gaussian-mixture regression: components are patterns, weighted by
  the likelihood of y under each), and reports those weights as r_p, like the paper's ratios.

The fit ignores FitSettings.dip_ratio and ridge (the paper's knobs); it uses clamp_margin.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from glovesim.data import Recording
from glovesim.errors import CalibrationError
from glovesim.estimators.base import Estimate, Estimator, FitSettings, SensorRange
from glovesim.estimators.linearisation import (
    cubic_design,
    evaluate_linearisation,
    fit_linearisation,
)
from glovesim.joints import FINGERS, JOINT_NAMES, finger_of, flexion_joints

__all__ = ["SynergyEstimator", "SynergyMixtureEstimator", "SynergyOptions"]

SynergyOptions = dict[str, float]

# Defaults chosen by measurement on the synthetic subjects and the West recordings
# (docs/experiment.md): enough shrinkage that four trials per pattern do not make the prior
# claim certainty, not so much that the joint couplings are lost.
DEFAULT_OPTIONS: SynergyOptions = {
    # prior covariance P = (1 - a) * S + a * diag(S) + floor^2 * I
    "prior_shrinkage": 0.1,
    # ... after shrinking the covariance between fingers by this fraction
    "finger_shrinkage": 0.6,
    "prior_floor_deg": 5.0,
    # noise covariance R = (1 - a) * residual covariance + a * its diagonal + floor^2 * I
    "noise_shrinkage": 0.5,
    "noise_floor_deg": 1.0,
    # ridge on the cubic coefficients of the linearisation, relative to the data scale
    "linearisation_ridge": 1e-6,
    # mixture: each pattern's covariance is shrunk this far toward the pooled one
    "component_shrinkage": 0.3,
    # 0: H selects the sensed joint (Bianchi's fixed H); > 0: H row fitted on the finger's own
    # flexion joints, ridge toward the selection
    "strip_ridge": 0.1,
    # sensors are clamped this fraction of the calibrated range beyond it (linear beyond)
    "extrapolation_margin": 0.5,
}


def _shrink(cov: np.ndarray, shrinkage: float, floor: float) -> np.ndarray:
    shrunk = (1.0 - shrinkage) * cov + shrinkage * np.diag(np.diag(cov))
    return shrunk + floor**2 * np.eye(len(cov))


class SynergyEstimator(Estimator):
    """Minimum-variance estimate of every joint from five linearised sensors and a posture
    prior learned from the calibration set (Bianchi, Salaris & Bicchi 2013)."""

    name: ClassVar[str] = "synergy"
    summary: ClassVar[str] = (
        "synergy prior + linearised sensors, minimum-variance estimate (Bianchi et al. 2013)"
    )
    mixture: ClassVar[bool] = False

    def __init__(
        self,
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
        *,
        options: SynergyOptions,
        linearisation: np.ndarray,
        sensed: tuple[str | None, ...],
        weights: np.ndarray,
        means: np.ndarray,
        gains: np.ndarray,
        measurement_means: np.ndarray,
        measurement_precisions: np.ndarray,
        measurement_log_dets: np.ndarray,
    ) -> None:
        super().__init__(joint_names, patterns, sensor_range, settings)
        self.options = dict(options)
        self.linearisation = np.asarray(linearisation, dtype=float)  # (5, 4) cubic coefficients
        self.sensed = tuple(sensed)  # the joint each sensor's linearisation targets
        self.weights = np.asarray(weights, dtype=float)  # (K,) prior weights of components
        self.means = np.asarray(means, dtype=float)  # (K, J) posture means
        self.gains = np.asarray(gains, dtype=float)  # (K, J, 5) P H^T (H P H^T + R)^-1
        self.measurement_means = np.asarray(measurement_means, dtype=float)  # (K, 5) H mu
        self.measurement_precisions = np.asarray(measurement_precisions, dtype=float)  # (K,5,5)
        self.measurement_log_dets = np.asarray(measurement_log_dets, dtype=float)  # (K,)
        self._low = sensor_range.low
        self._span = sensor_range.span

    # --- fitting ------------------------------------------------------------------------------

    @classmethod
    def fit(
        cls,
        calibration_set: Recording,
        settings: FitSettings,
        options: SynergyOptions | None = None,
    ) -> SynergyEstimator:
        opts = {**DEFAULT_OPTIONS, **(options or {})}
        unknown = set(opts) - set(DEFAULT_OPTIONS)
        if unknown:
            raise CalibrationError(f"unknown synergy option(s): {', '.join(sorted(unknown))}")
        if calibration_set.sensors is None:
            raise CalibrationError("the calibration set has no sensor columns")
        joints = tuple(
            name
            for name in JOINT_NAMES
            if name in calibration_set.angles and np.isfinite(calibration_set.angles[name]).any()
        )
        if not joints:
            raise CalibrationError("the calibration set has no angle columns")
        angles = calibration_set.angle_matrix(joints)
        sensors = calibration_set.sensors
        usable = np.isfinite(angles).all(axis=1) & np.isfinite(sensors).all(axis=1)
        if usable.sum() < 10:
            raise CalibrationError(
                f"the calibration set has only {int(usable.sum())} samples with every angle "
                "present; the synergy estimator needs at least 10"
            )
        angles, sensors = angles[usable], sensors[usable]
        labels = np.asarray(calibration_set.pattern, dtype=object)[usable]
        patterns = tuple(p for p in calibration_set.patterns() if np.any(labels == p))
        # The estimate extrapolates linearly, so it may follow the sensors further out than
        # the paper's cubics; the stored range carries that wider clamp.
        margin = max(settings.clamp_margin, opts["extrapolation_margin"])
        sensor_range = SensorRange.of(sensors, margin)
        u = sensor_range.normalise(sensors)
        moved = sensor_range.high > sensor_range.low

        # Linearise each sensor onto the joint it sits over (j2); a finger whose j2 is absent
        # keeps its sensor on a 0..100 scale.
        linearisation = np.zeros((5, 4))
        sensed: list[str | None] = []
        for i, finger in enumerate(FINGERS):
            j2 = flexion_joints(finger)[1]
            if j2 in joints and moved[i]:
                coef = fit_linearisation(
                    u[:, i], angles[:, joints.index(j2)], opts["linearisation_ridge"]
                )
                sensed.append(j2)
            else:
                coef = np.array([0.0, 100.0, 0.0, 0.0])
                sensed.append(None)
            linearisation[i] = coef
        measured = np.einsum("nik,ik->ni", cubic_design(u), linearisation)

        # H selects the sensed joints; for a sensor without one, H is the regression of its
        # linearised value on all joints (the measurement still carries information).
        centred = angles - angles.mean(axis=0)
        pooled_prior = _shrink(np.cov(centred, rowvar=False), opts["prior_shrinkage"], 0.0)
        pooled_prior = np.atleast_2d(pooled_prior)
        h = np.zeros((5, len(joints)))
        b = np.zeros(5)
        for i, joint in enumerate(sensed):
            if joint is not None:
                h[i, joints.index(joint)] = 1.0
                if opts["strip_ridge"] > 0:
                    # The strip also feels its finger's other joints: fit that, shrunk toward
                    # the pure selection (collinear joints in calibration must not swing it).
                    own = [joints.index(j) for j in flexion_joints(FINGERS[i]) if j in joints]
                    x = centred[:, own]
                    target = measured[:, i] - measured[:, i].mean() - centred[:, own] @ h[i, own]
                    scale = float(np.mean(np.var(x, axis=0)))
                    a = x.T @ x + opts["strip_ridge"] * scale * len(x) * np.eye(len(own))
                    h[i, own] += np.linalg.solve(a, x.T @ target)
                    b[i] = measured[:, i].mean() - h[i] @ angles.mean(axis=0)
            else:
                scale = np.trace(pooled_prior) / len(joints)
                a = centred.T @ centred + 1e-3 * scale * len(centred) * np.eye(len(joints))
                h[i] = np.linalg.solve(a, centred.T @ (measured[:, i] - measured[:, i].mean()))
                b[i] = measured[:, i].mean() - h[i] @ angles.mean(axis=0)
        residual = measured - angles @ h.T - b
        noise = _shrink(
            np.cov(residual, rowvar=False), opts["noise_shrinkage"], opts["noise_floor_deg"]
        )

        fingers = np.array([finger_of(j) for j in joints])
        same_finger = fingers[:, None] == fingers[None, :]
        if cls.mixture:
            groups = [labels == p for p in patterns]
        else:
            groups = [np.ones(len(angles), dtype=bool)]
        pooled_mean = angles.mean(axis=0)
        pooled_cov = np.atleast_2d(np.cov(angles, rowvar=False))
        weights, means, gains, m_means, m_precisions, m_log_dets = [], [], [], [], [], []
        for group in groups:
            mean = angles[group].mean(axis=0)
            cov = np.atleast_2d(np.cov(angles[group], rowvar=False)) if group.sum() > 1 else 0
            if cls.mixture:
                beta = opts["component_shrinkage"]
                cov = (1.0 - beta) * cov + beta * pooled_cov
            else:
                mean, cov = pooled_mean, pooled_cov
            if opts["finger_shrinkage"] > 0:
                # Couplings within a finger (tendons, the DIP-PIP linkage) are anatomy and carry
                # over to any grasp; those between fingers are partly the calibration grasps'.
                c = opts["finger_shrinkage"]
                cov = (1.0 - c) * cov + c * np.where(same_finger, cov, 0.0)
            prior = _shrink(cov, opts["prior_shrinkage"], opts["prior_floor_deg"])
            innovation = h @ prior @ h.T + noise
            precision = np.linalg.inv(innovation)
            precision = 0.5 * (precision + precision.T)
            weights.append(group.sum() / len(angles))
            means.append(mean)
            gains.append(prior @ h.T @ precision)
            m_means.append(h @ mean + b)
            m_precisions.append(precision)
            m_log_dets.append(np.linalg.slogdet(innovation)[1])
        return cls(
            joints,
            patterns,
            sensor_range,
            settings,
            options=opts,
            linearisation=linearisation,
            sensed=tuple(sensed),
            weights=np.asarray(weights),
            means=np.asarray(means),
            gains=np.asarray(gains),
            measurement_means=np.asarray(m_means),
            measurement_precisions=np.asarray(m_precisions),
            measurement_log_dets=np.asarray(m_log_dets),
        )

    # --- estimation ---------------------------------------------------------------------------

    def measurements(self, sensors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linearised measurements y (N, 5) of clamped sensors, and which rows were clamped."""
        sensors = np.asarray(sensors, dtype=float)
        if sensors.ndim != 2 or sensors.shape[1] != 5:
            raise ValueError(f"sensors must be (N, 5), got {sensors.shape}")
        clamped, was_clamped = self.clamp(sensors)
        u = (clamped - self._low) / self._span
        # Beyond the calibrated range the cubic continues as its tangent: a tight power grip
        # bends the strips further than any calibration pattern did.
        y = evaluate_linearisation(u, self.linearisation)
        return y, was_clamped

    def estimate(self, sensors: np.ndarray) -> Estimate:
        y, was_clamped = self.measurements(sensors)
        k = len(self.weights)
        n, j = len(y), len(self.joint_names)
        per_component = np.empty((k, n, j))
        log_like = np.empty((k, n))
        for c in range(k):
            innovation = y - self.measurement_means[c]
            # Sums over the five measurements, written out so no BLAS kernel choice can make a
            # batch of one differ from the same row in a large batch.
            angles = np.broadcast_to(self.means[c], (n, j)).copy()
            quad = np.zeros(n)
            for i in range(5):
                angles += innovation[:, i : i + 1] * self.gains[c][:, i]
                weighted = np.zeros(n)
                for m in range(5):
                    weighted += self.measurement_precisions[c][i, m] * innovation[:, m]
                quad += innovation[:, i] * weighted
            per_component[c] = angles
            log_like[c] = np.log(self.weights[c]) - 0.5 * quad - 0.5 * self.measurement_log_dets[c]
        if k == 1:
            ratios = np.ones((n, 1))
            result = per_component[0]
        else:
            shifted = log_like - log_like.max(axis=0)
            w = np.exp(shifted)
            w /= w.sum(axis=0)
            ratios = w.T
            result = np.zeros((n, j))
            for c in range(k):
                result += w[c][:, None] * per_component[c]
        if self.mixture:
            return Estimate(
                angles=result,
                joint_names=self.joint_names,
                ratios=ratios,
                patterns=self.patterns,
                clamped=was_clamped,
            )
        return Estimate(
            angles=result,
            joint_names=self.joint_names,
            ratios=np.zeros((n, 0)),
            patterns=(),
            clamped=was_clamped,
        )

    # --- persistence --------------------------------------------------------------------------

    def parameters(self) -> dict[str, Any]:
        return {
            "options": dict(self.options),
            "sensed": list(self.sensed),
            "linearisation": self.linearisation.tolist(),
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "gains": self.gains.tolist(),
            "measurement_means": self.measurement_means.tolist(),
            "measurement_precisions": self.measurement_precisions.tolist(),
            "measurement_log_dets": self.measurement_log_dets.tolist(),
        }

    @classmethod
    def from_parameters(
        cls,
        parameters: dict[str, Any],
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> SynergyEstimator:
        try:
            k = len(parameters["weights"])
            j = len(joint_names)
            arrays = {
                "linearisation": (np.asarray(parameters["linearisation"], float), (5, 4)),
                "weights": (np.asarray(parameters["weights"], float), (k,)),
                "means": (np.asarray(parameters["means"], float), (k, j)),
                "gains": (np.asarray(parameters["gains"], float), (k, j, 5)),
                "measurement_means": (
                    np.asarray(parameters["measurement_means"], float),
                    (k, 5),
                ),
                "measurement_precisions": (
                    np.asarray(parameters["measurement_precisions"], float),
                    (k, 5, 5),
                ),
                "measurement_log_dets": (
                    np.asarray(parameters["measurement_log_dets"], float),
                    (k,),
                ),
            }
            sensed = tuple(None if s is None else str(s) for s in parameters["sensed"])
            options = {str(key): float(value) for key, value in parameters["options"].items()}
        except (KeyError, TypeError, ValueError) as error:
            raise CalibrationError(f"malformed {cls.name} parameters: {error}") from None
        for key, (value, shape) in arrays.items():
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise CalibrationError(
                    f"malformed {cls.name} parameters: '{key}' should be finite, shape {shape}"
                )
        if k < 1 or (cls.mixture and k != len(patterns)) or len(sensed) != 5:
            raise CalibrationError(f"malformed {cls.name} parameters: inconsistent sizes")
        return cls(
            tuple(joint_names),
            tuple(patterns),
            sensor_range,
            settings,
            options=options,
            sensed=sensed,
            **{key: value for key, (value, _) in arrays.items()},
        )

    def diagnostics(self) -> list[str]:
        notes = []
        for finger, joint in zip(FINGERS, self.sensed, strict=True):
            if joint is None:
                notes.append(f"s_{finger}: its sensed joint is not calibrated; used as is")
        return notes


class SynergyMixtureEstimator(SynergyEstimator):
    """The synergy estimator with one Gaussian posture prior per representative pattern
    (a Gaussian-mixture regression); the component weights are reported as r_p."""

    name: ClassVar[str] = "synergy-mix"
    summary: ClassVar[str] = (
        "per-pattern synergy priors blended by likelihood (Gaussian-mixture regression)"
    )
    mixture: ClassVar[bool] = True
