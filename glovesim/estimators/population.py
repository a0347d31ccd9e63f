"""An estimator that knows people: a population prior plus a short personal calibration.

Three calibration patterns of one person cannot say what the joints without a sensor (the
thumb's CMC and abduction, the finger MCPs and abductions) do in a grasp that person has not
calibrated; other people can. `glovesim pretrain` fits a `PopulationPrior` on recordings of
many people (glovesim.pretraining); `glovesim calibrate --method population` then personalises
it from the same three patterns the paper uses, in well under a second. The pieces:

- Bend linearisation, per person: each sensor is mapped onto PIP + w * MCP of its finger (the
  thumb: MCP + w * CMC) by a monotone cubic on the calibrated range that continues as its
  tangent beyond it (glovesim.estimators.linearisation); w, the strip's cross-talk from the
  joint behind it, is the population's.
- Per-person normalisation: the linearised bends and every angle are centred and scaled by the
  person's own calibration set (bend spread floored at `bend_sd_floor_deg`, angle spread
  widened by `angle_sd_floor_deg`), so that the population model works in units of "how far
  into this person's calibrated range", whatever their glove unit or hand. The normalised
  bends z are clipped to +-`feature_limit`.
- Two population models of the normalised angles given z: a ridge regression on the degree-2
  features of z (1, z_a, z_a z_b: 21), and a Gaussian-mixture posture prior conditioned on z
  with the minimum-variance update of Bianchi, Salaris and Bicchi (IJRR 32(4), 2013), z
  modelled as H a + b + noise: per component k, a_k = mu_k + P_k H^T (H P_k H^T + R)^-1
  (z - H mu_k - b), weighted by the likelihood of z under the component. The estimate is
  `blend * ridge + (1 - blend) * mixture`; `blend` is chosen when pretraining by leaving pool
  subjects out.
- The joints a sensor determines (PIP and DIP, the thumb's MCP and IP) come from the person's
  own cubic in that sensor (glovesim.estimators.cubic): there the person's own data beat any
  prior. Every other joint comes from the prior, de-normalised with the person's statistics.
- Uncertainty: per joint, the prior's posterior standard deviation (the mixture's spread given
  z, so it grows when the sensors say little) for the prior's joints, the residual of the
  person's cubic for the sensed ones; `Estimate.sd`, the sd_<joint> columns of an estimate.
- Task trials (`calibrate --task-trials`): a few trials of the person's own target task fit an
  affine correction in z of every joint's estimate (weighted `task_weight` per sample against
  the calibration samples, shrunk toward no correction by `task_ridge`; both chosen when
  pretraining by leaving pool people out: glovesim.estimators.task_correction).

Speed: everything but the softmax over components is linear in 36 features of the sensors (the
21 degree-2 features of z, u, u^2, u^3 of each clamped sensor), so a batch is one matrix product
per chunk and a frame a handful of small numpy calls.

This module imports neither MuJoCo nor pyserial.
"""

from __future__ import annotations

import math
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
from glovesim.estimators.cubic import own_sensor_index
from glovesim.estimators.prior import (
    N_QUADRATIC,
    PAIR_A,
    PAIR_B,
    Personalisation,
    PopulationPrior,
    evaluate_cubics,
    is_sensed,
    personal_cubics,
    personalise,
)
from glovesim.estimators.task_correction import fit_task_correction, personal_normalised
from glovesim.joints import FINGERS, JOINT_NAMES

__all__ = ["PopulationEstimator"]

_N = len(FINGERS)
_N_FEATURES = N_QUADRATIC + 3 * _N  # + u, u^2, u^3 of each sensor, for the personal cubics
_BATCH_CHUNK = 2048

# --- the estimator ----------------------------------------------------------------------------


class PopulationEstimator(Estimator):
    """A population prior (pretrained on many people) personalised by one calibration set."""

    name: ClassVar[str] = "population"
    summary: ClassVar[str] = (
        "a prior pretrained on many people, personalised from the calibration set "
        "(glovesim pretrain; --prior)"
    )

    def __init__(
        self,
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
        *,
        prior: PopulationPrior,
        personal: Personalisation,
        cubics: np.ndarray,
        cubic_sd: np.ndarray,
        correction: np.ndarray,
        task_samples: int = 0,
    ) -> None:
        super().__init__(joint_names, patterns, sensor_range, settings)
        self.prior = prior
        self.personal = personal
        self.cubics = np.asarray(cubics, dtype=float)  # (J, 4) in the 5 %-clamped own sensor
        self.cubic_sd = np.asarray(cubic_sd, dtype=float)  # (J,) their residuals
        self.correction = np.asarray(correction, dtype=float)  # (6, J_prior) affine in [1, z]
        self.task_samples = int(task_samples)
        self._compile()

    # --- fitting ------------------------------------------------------------------------------

    @classmethod
    def fit(
        cls,
        calibration_set: Recording,
        settings: FitSettings,
        prior: PopulationPrior | None = None,
        task_trials: Recording | None = None,
    ) -> PopulationEstimator:
        if prior is None:
            from glovesim.pretraining import shipped_prior

            prior = shipped_prior()
        source = calibration_set.source or "the calibration set"
        joints = prior.joint_names
        _check_joint_set(calibration_set, joints, source)
        missing = [p for p in prior.calibration_patterns if p not in calibration_set.patterns()]
        if missing:
            raise CalibrationError(
                f"{source}: no trials of pattern(s) {', '.join(missing)}; the prior normalises "
                f"each person by {', '.join(prior.calibration_patterns)} "
                f"(the file has: {', '.join(calibration_set.patterns()) or 'none'})"
            )
        rows = np.isin(calibration_set.pattern, prior.calibration_patterns)
        sensors, angles = _complete_samples(calibration_set.select(rows), joints, source)
        personal = personalise(sensors, angles, joints, prior.crosstalk, prior.options)
        if task_trials is not None:
            task_source = task_trials.source or "the task trials"
            _check_joint_set(task_trials, joints, task_source)
            task_sensors, task_angles = _complete_samples(task_trials, joints, task_source)
        else:
            task_sensors = np.zeros((0, _N))
            task_angles = np.zeros((0, len(joints)))
        # The person's own cubics over the calibrated range: all of the sensed joints, a share
        # (the prior's personal_weight) of the others. Fitted on the calibration set only; the
        # task trials correct every joint's estimate through one shrunk affine correction
        # (glovesim.estimators.task_correction), not by refitting the cubics on one trial.
        cubic_range = SensorRange.of(sensors, settings.clamp_margin)
        cubics = personal_cubics(sensors, angles, joints, cubic_range)
        fitted = evaluate_cubics(sensors, cubics, joints, cubic_range)
        cubic_sd = np.sqrt(np.mean((fitted - angles) ** 2, axis=0))
        correction = np.zeros((1 + _N, len(joints)))
        if len(task_sensors):
            correction = _task_correction(
                prior, personal, sensors, angles, task_sensors, task_angles, cubics, cubic_range
            )
        return cls(
            joints,
            tuple(prior.calibration_patterns),
            personal.sensor_range,
            settings,
            prior=prior,
            personal=personal,
            cubics=cubics,
            cubic_sd=np.maximum(cubic_sd, 1e-6),
            correction=correction,
            task_samples=len(task_sensors),
        )

    # --- the fast form ------------------------------------------------------------------------

    def _compile(self) -> None:
        """One matrix W on the 36 features g = [1, z, z_a z_b, u, u^2, u^3]. Rows: K
        log-likelihoods; K x F component means and F ridge rows of the F joints the prior
        estimates; J personal cubics of every joint. Each joint's share of its sources is folded
        into the ridge and cubic rows; the mixture's share stays outside (its components also
        give the spread)."""
        prior, personal = self.prior, self.personal
        joints = self.joint_names
        sensed = np.array([is_sensed(name) for name in joints])
        self._sensed = np.flatnonzero(sensed)
        self._free = free = np.flatnonzero(~sensed)
        k, j, f = len(prior.weights), len(joints), len(free)
        h, b, r = prior.measurement, prior.measurement_offset, prior.noise
        scale, offset = personal.angle_sd, personal.angle_mean
        weights = np.zeros((k + k * f + f + j, _N_FEATURES))
        posterior_var = np.empty((k, f))
        # The task correction (affine in z) is added to every source of a joint: the ratios
        # and the shares sum to one, so the blends carry it through.
        correction = scale[:, None] * self.correction.T  # (J, 6)
        for c in range(k):
            p = prior.covariances[c]
            innovation = h @ p @ h.T + r
            precision = np.linalg.inv(innovation)
            precision = 0.5 * (precision + precision.T)
            gain = p @ h.T @ precision  # (J, 5)
            centre = h @ prior.means[c] + b
            # log L_k = log w_k - 1/2 log det S_k - 1/2 (z - c)^T Q (z - c), in the features.
            row = weights[c]
            row[0] = (
                math.log(prior.weights[c])
                - 0.5 * np.linalg.slogdet(innovation)[1]
                - 0.5 * centre @ precision @ centre
            )
            row[1 : 1 + _N] = precision @ centre
            row[1 + _N : N_QUADRATIC] = (
                -0.5 * np.where(PAIR_A == PAIR_B, 1.0, 2.0) * precision[PAIR_A, PAIR_B]
            )
            # a_k = mu_k + G (z - c), in the person's degrees.
            block = weights[k + c * f : k + (c + 1) * f]
            block[:, 0] = (offset + scale * (prior.means[c] - gain @ centre))[free]
            block[:, 1 : 1 + _N] = (scale[:, None] * gain)[free]
            block[:, : 1 + _N] += correction[free]
            posterior_var[c] = (np.diag(p - gain @ h @ p) * scale**2)[free]
        share = 1.0 - prior.personal_weight
        self._mixture_share = share * (1.0 - prior.blend)
        ridge_rows = weights[k + k * f : k + k * f + f]
        ridge_rows[:, :N_QUADRATIC] = (scale[:, None] * prior.ridge.T)[free]
        ridge_rows[:, 0] += offset[free]
        ridge_rows[:, : 1 + _N] += correction[free]
        ridge_rows *= share * prior.blend
        cubic_rows = weights[k + k * f + f :]
        own = own_sensor_index(joints)
        for row_index, (i, coef) in enumerate(zip(own, self.cubics, strict=True)):
            cubic_rows[row_index, 0] = coef[0]
            for power in range(1, 4):
                cubic_rows[row_index, N_QUADRATIC + (power - 1) * _N + i] = coef[power]
        cubic_rows[:, : 1 + _N] += correction
        cubic_rows *= np.where(sensed, 1.0, prior.personal_weight)[:, None]
        self._weights = np.ascontiguousarray(weights)
        self._k, self._j, self._f = k, j, f
        self._posterior_var = posterior_var
        self._sensed_sd = self.cubic_sd[self._sensed]
        self._sd_template = np.where(sensed, self.cubic_sd, 0.0)
        self._rows_ridge = slice(k + k * f, k + k * f + f)
        self._rows_cubic = slice(k + k * f + f, k + k * f + f + j)
        # The linearisation folded with the normalisation: z = Horner(c', u) + tangents, clipped.
        low = personal.sensor_range.low
        self._low = low
        self._inverse_span = 1.0 / personal.span
        self._z_low, self._z_high = (
            personal.sensor_range.clamp_low,
            personal.sensor_range.clamp_high,
        )
        coefficients = personal.linearisation / personal.bend_sd[:, None]
        coefficients[:, 0] -= personal.bend_mean / personal.bend_sd
        self._z_coefficients = coefficients
        self._slope_low = coefficients[:, 1].copy()
        self._slope_high = coefficients[:, 1] + 2 * coefficients[:, 2] + 3 * coefficients[:, 3]
        self._limit = personal.feature_limit
        cubic_range = SensorRange(low, personal.sensor_range.high, self.settings.clamp_margin)
        self._v_low, self._v_high = cubic_range.clamp_low, cubic_range.clamp_high
        # Plain floats for the single-frame path: five sensors are faster in Python than in numpy.
        self._frame_constants = list(
            zip(
                self._z_low.tolist(),
                self._z_high.tolist(),
                self._v_low.tolist(),
                self._v_high.tolist(),
                low.tolist(),
                self._inverse_span.tolist(),
                *(coefficients[:, m].tolist() for m in range(4)),
                self._slope_low.tolist(),
                self._slope_high.tolist(),
                strict=True,
            )
        )

    def _features_t(self, sensors_t: np.ndarray) -> np.ndarray:
        """g column-wise (36, N) of raw sensors given column-wise (5, N)."""
        count = sensors_t.shape[1]
        g = np.empty((_N_FEATURES, count))
        g[0] = 1.0
        low, inverse = self._low[:, None], self._inverse_span[:, None]
        u = (np.clip(sensors_t, self._z_low[:, None], self._z_high[:, None]) - low) * inverse
        inside = np.clip(u, 0.0, 1.0)
        c = self._z_coefficients
        z = g[1 : 1 + _N]
        np.multiply(c[:, 3:4], inside, out=z)
        z += c[:, 2:3]
        z *= inside
        z += c[:, 1:2]
        z *= inside
        z += c[:, 0:1]
        z += self._slope_low[:, None] * np.minimum(u, 0.0)
        z += self._slope_high[:, None] * np.maximum(u - 1.0, 0.0)
        np.clip(z, -self._limit, self._limit, out=z)
        offset = 1 + _N
        for a in range(_N):  # z_a z_b, b >= a, row by row: no gathered copies
            width = _N - a
            np.multiply(z[a], z[a:], out=g[offset : offset + width])
            offset += width
        v = g[N_QUADRATIC : N_QUADRATIC + _N]
        np.clip(sensors_t, self._v_low[:, None], self._v_high[:, None], out=v)
        v -= low
        v *= inverse
        np.multiply(v, v, out=g[N_QUADRATIC + _N : N_QUADRATIC + 2 * _N])
        np.multiply(g[N_QUADRATIC + _N : N_QUADRATIC + 2 * _N], v, out=g[N_QUADRATIC + 2 * _N :])
        return g

    def estimate(self, sensors: np.ndarray) -> Estimate:
        sensors = np.asarray(sensors, dtype=float)
        if sensors.ndim != 2 or sensors.shape[1] != _N:
            raise ValueError(f"sensors must be (N, 5), not {sensors.shape}")
        n = len(sensors)
        k, j, f = self._k, self._j, self._f
        free, variance = self._free, self._posterior_var
        angles_t = np.empty((j, n))
        sd_t = np.empty((j, n))
        for start in range(0, n, _BATCH_CHUNK):
            stop = min(start + _BATCH_CHUNK, n)
            out = self._weights @ self._features_t(np.ascontiguousarray(sensors[start:stop].T))
            log_l = out[:k]
            r = np.exp(log_l - log_l.max(axis=0))
            r /= r.sum(axis=0)
            components = out[k : k + k * f].reshape(k, f, -1)
            mixture = r[0] * components[0]
            spread = r[0] * (components[0] * components[0] + variance[0][:, None])
            for c in range(1, k):
                mixture += r[c] * components[c]
                spread += r[c] * (components[c] * components[c] + variance[c][:, None])
            spread -= mixture * mixture
            np.maximum(spread, 0.0, out=spread)
            sd_t[free, start:stop] = np.sqrt(spread)
            angles_t[:, start:stop] = out[self._rows_cubic]
            mixture *= self._mixture_share
            mixture += out[self._rows_ridge]
            angles_t[free, start:stop] += mixture
        sd_t[self._sensed] = self._sensed_sd[:, None]
        _, clamped = self.clamp(sensors)
        return Estimate(angles_t.T, self.joint_names, np.zeros((n, 0)), (), clamped, sd_t.T)

    def estimate_frame(self, sensors: np.ndarray) -> Estimate:
        # The batch arithmetic for one frame, the five sensors in plain floats: microseconds
        # matter here.
        row = np.asarray(sensors, dtype=float).tolist()
        if len(row) != _N:
            raise ValueError(f"sensors must be (5,), not {np.shape(sensors)}")
        z, v, clamped = [], [], False
        limit = self._limit
        for value, (zl, zh, vl, vh, low, inverse, c0, c1, c2, c3, sl, sh) in zip(
            row, self._frame_constants, strict=True
        ):
            held = zl if value < zl else zh if value > zh else value
            clamped = clamped or held != value
            u = (held - low) * inverse
            inside = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
            y = ((c3 * inside + c2) * inside + c1) * inside + c0
            if u < 0.0:
                y += sl * u
            elif u > 1.0:
                y += sh * (u - 1.0)
            z.append(-limit if y < -limit else limit if y > limit else y)
            own = vl if value < vl else vh if value > vh else value
            v.append((own - low) * inverse)
        g = [1.0, *z]
        for a in range(_N):
            za = z[a]
            g.extend([za * zb for zb in z[a:]])
        g.extend(v)
        squares = [x * x for x in v]
        g.extend(squares)
        g.extend([x * y for x, y in zip(squares, v, strict=True)])
        out = self._weights @ np.array(g)
        k, f = self._k, self._f
        log_l = out[:k].tolist()
        top = max(log_l)
        weights = [math.exp(x - top) for x in log_l]
        total = sum(weights)
        r = np.array([w / total for w in weights])
        components = out[k : k + k * f].reshape(k, f)
        mixture = r @ components
        spread = r @ (components * components + self._posterior_var) - mixture * mixture
        sd = self._sd_template.copy()
        sd[self._free] = np.sqrt(np.maximum(spread, 0.0))
        angles = out[self._rows_cubic]
        angles[self._free] += self._mixture_share * mixture + out[self._rows_ridge]
        return Estimate(angles, self.joint_names, np.zeros(0), (), clamped, sd)

    # --- persistence --------------------------------------------------------------------------

    def parameters(self) -> dict[str, Any]:
        return {
            "prior": self.prior.to_dict(),
            "personal": self.personal.to_dict(),
            "cubics": self.cubics.tolist(),
            "cubic_sd": self.cubic_sd.tolist(),
            "correction": self.correction.tolist(),
            "task_samples": self.task_samples,
        }

    @classmethod
    def from_parameters(
        cls,
        parameters: dict[str, Any],
        joint_names: tuple[str, ...],
        patterns: tuple[str, ...],
        sensor_range: SensorRange,
        settings: FitSettings,
    ) -> PopulationEstimator:
        if not isinstance(parameters, dict) or "prior" not in parameters:
            raise CalibrationError("malformed population parameters: no 'prior'")
        try:
            prior = PopulationPrior.from_dict(parameters["prior"])
        except CalibrationError as error:
            raise CalibrationError(f"malformed population prior: {error}") from None
        if tuple(joint_names) != prior.joint_names:
            raise CalibrationError("'joint_names' differ from the embedded prior's")
        j = len(joint_names)
        try:
            personal = Personalisation.from_dict(parameters["personal"], len(joint_names))
            cubics = parameter_array(parameters, "cubics", (j, 4))
            cubic_sd = parameter_array(parameters, "cubic_sd", (j,))
            correction = parameter_array(parameters, "correction", (1 + _N, len(joint_names)))
            task_samples = int(parameters.get("task_samples", 0))
        except KeyError as error:
            raise CalibrationError(f"malformed population parameters: missing {error}") from None
        except (TypeError, ValueError) as error:
            raise CalibrationError(f"malformed population parameters: {error}") from None
        return cls(
            tuple(joint_names),
            tuple(patterns),
            personal.sensor_range,
            settings,
            prior=prior,
            personal=personal,
            cubics=cubics,
            cubic_sd=cubic_sd,
            correction=correction,
            task_samples=task_samples,
        )

    def diagnostics(self) -> list[str]:
        pool = self.prior.pool
        notes = [
            f"prior: {pool.get('subjects', '?')} people, {len(self.prior.weights)} posture "
            f"components, blend {self.prior.blend:.2f} (ridge) / {1 - self.prior.blend:.2f} "
            "(mixture)"
        ]
        if self.task_samples:
            notes.append(f"{self.task_samples} task-trial samples weighted into the calibration")
        return notes


def _check_joint_set(recording: Recording, joints: tuple[str, ...], source: str) -> None:
    present = tuple(j for j in JOINT_NAMES if j in recording.angles)
    if set(present) != set(joints):
        lacking = [j for j in joints if j not in present]
        extra = [j for j in present if j not in joints]
        detail = "; ".join(
            part
            for part in (
                f"lacks {', '.join(lacking)}" if lacking else "",
                f"has {', '.join(extra)} the prior does not estimate" if extra else "",
            )
            if part
        )
        raise CalibrationError(
            f"{source}: its angle columns differ from the prior's joint set ({detail}); "
            "pretrain a prior on recordings with the same joints"
        )


def _complete_samples(
    recording: Recording, joints: tuple[str, ...], source: str
) -> tuple[np.ndarray, np.ndarray]:
    if recording.sensors is None:
        raise CalibrationError(f"{source}: no sensor columns")
    angles = recording.angle_matrix(joints)
    ok = np.isfinite(angles).all(axis=1)
    if ok.sum() < 10:
        raise CalibrationError(
            f"{source}: only {int(ok.sum())} samples carry every angle of the prior; at least "
            "10 are needed"
        )
    return recording.sensors[ok], angles[ok]


def _task_correction(
    prior: PopulationPrior,
    personal: Personalisation,
    sensors: np.ndarray,
    angles: np.ndarray,
    task_sensors: np.ndarray,
    task_angles: np.ndarray,
    cubics: np.ndarray,
    cubic_range: SensorRange,
) -> np.ndarray:
    """(6, J): the affine correction in [1, z] of the normalised personal estimate of every
    joint (glovesim.estimators.task_correction), with the prior's task settings."""
    joints = prior.joint_names
    all_sensors = np.vstack([sensors, task_sensors])
    z = personal.features(all_sensors)
    target = personal.normalise_angles(np.vstack([angles, task_angles]))
    cubic = personal.normalise_angles(evaluate_cubics(all_sensors, cubics, joints, cubic_range))
    residual = target - personal_normalised(prior, z, cubic)
    task = np.arange(len(z)) >= len(sensors)
    options = prior.options
    return fit_task_correction(z, residual, task, options["task_weight"], options["task_ridge"])
