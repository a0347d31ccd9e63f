"""The plainest estimator: every joint a cubic in its own finger's sensor.

Per joint j of finger f, theta_j = c0 + c1 u_f + c2 u_f^2 + c3 u_f^3, u_f the finger's sensor
normalised by the calibrated range, fitted by least squares over every calibration sample of
every pattern pooled. No pattern blend, no coupling between fingers, nothing learned from other
people: the baseline the stronger estimators have to beat (on the West recordings it beats the
paper's method and the synergy estimator; docs/experiment.md). Sensors are clamped to the
calibrated range plus the usual margin, so a cubic never extrapolates far.

The same fit gives the population estimator its joints under and beyond each sensor (PIP and
DIP, the thumb's MCP and IP), which the sensor determines better than any prior.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from glovesim.data import Recording
from glovesim.errors import CalibrationError
from glovesim.estimators.base import (
    Estimate,
    Estimator,
    FitSettings,
    SensorRange,
    parameter_array,
)
from glovesim.estimators.linearisation import cubic_design
from glovesim.joints import FINGERS, JOINT_NAMES, finger_of

__all__ = ["CubicEstimator", "fit_own_sensor_cubics", "own_sensor_index"]


def own_sensor_index(joints: tuple[str, ...]) -> np.ndarray:
    """The sensor (FINGERS order) under each joint's finger."""
    return np.array([FINGERS.index(finger_of(j)) for j in joints], dtype=int)


def fit_own_sensor_cubics(u: np.ndarray, angles: np.ndarray, joints: tuple[str, ...]) -> np.ndarray:
    """(J, 4) least-squares cubic coefficients of each joint in its own normalised sensor; the
    samples of a joint with a missing angle are left out of that joint's fit."""
    sensor = own_sensor_index(joints)
    coefficients = np.zeros((len(joints), 4))
    for j in range(len(joints)):
        ok = np.isfinite(angles[:, j])
        if ok.sum() < 4:
            raise CalibrationError(f"fewer than 4 samples of {joints[j]} to fit a cubic")
        design = cubic_design(u[ok, sensor[j]])
        coefficients[j], *_ = np.linalg.lstsq(design, angles[ok, j], rcond=None)
    return coefficients


class CubicEstimator(Estimator):
    """Each joint a least-squares cubic in its own finger's sensor (a plain baseline)."""

    name: ClassVar[str] = "cubic"
    summary: ClassVar[str] = "each joint a cubic in its own finger's sensor (a plain baseline)"

    def __init__(
        self,
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
        *,
        coefficients: np.ndarray,
    ) -> None:
        super().__init__(joint_names, patterns, sensor_range, settings)
        self.coefficients = np.asarray(coefficients, dtype=float)
        self._sensor = own_sensor_index(self.joint_names)
        self._low = sensor_range.low
        self._span = sensor_range.span

    @classmethod
    def fit(cls, calibration_set: Recording, settings: FitSettings) -> CubicEstimator:
        if calibration_set.sensors is None:
            raise CalibrationError(f"{calibration_set.source}: calibration set has no sensors")
        joints = tuple(
            j
            for j in JOINT_NAMES
            if j in calibration_set.angles and np.isfinite(calibration_set.angles[j]).sum() >= 4
        )
        if not joints:
            raise CalibrationError(f"{calibration_set.source}: no angle columns to calibrate on")
        sensor_range = SensorRange.of(calibration_set.sensors, settings.clamp_margin)
        u = sensor_range.normalise(calibration_set.sensors)
        coefficients = fit_own_sensor_cubics(u, calibration_set.angle_matrix(joints), joints)
        return cls(
            joints,
            tuple(calibration_set.patterns()),
            sensor_range,
            settings,
            coefficients=coefficients,
        )

    def estimate(self, sensors: np.ndarray) -> Estimate:
        sensors = np.asarray(sensors, dtype=float)
        if sensors.ndim != 2 or sensors.shape[1] != len(FINGERS):
            raise ValueError(f"sensors must be (N, 5), not {sensors.shape}")
        clamped, was_clamped = self.clamp(sensors)
        u = ((clamped - self._low) / self._span)[:, self._sensor]
        c = self.coefficients
        angles = ((c[:, 3] * u + c[:, 2]) * u + c[:, 1]) * u + c[:, 0]
        return Estimate(angles, self.joint_names, np.zeros((len(u), 0)), (), was_clamped)

    def parameters(self) -> dict[str, Any]:
        return {"coefficients": self.coefficients.tolist()}

    @classmethod
    def from_parameters(
        cls,
        parameters: dict[str, Any],
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> CubicEstimator:
        try:
            coefficients = parameter_array(parameters, "coefficients", (len(joint_names), 4))
        except CalibrationError as error:
            raise CalibrationError(f"malformed cubic parameters: {error}") from None
        return cls(joint_names, patterns, sensor_range, settings, coefficients=coefficients)
