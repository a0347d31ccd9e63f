"""A synthetic DG5 VHand: true joint angles -> the five bend values the glove would report.

One resistive bend strip per finger lies over the middle joint (PIP; the thumb's MCP). The
model, per finger f, applied in this order (docs/sensor-model.md explains each effect, why it
is there, typical values, and what turning it off does):

    bend_f   = j2 + crosstalk_distal * j1 + crosstalk_proximal * j3        (degrees)
    bend_f   = play(bend_f, hysteresis_deg)          backlash of the strip in its sleeve
    bend_f   = first-order lag, time constant lag_tau_s
    x        = bend_f / full_scale_deg
    y        = tanh(nonlinearity * x) / tanh(nonlinearity)   (= x when nonlinearity is 0)
    value    = offset_f + gain_f * span_counts * y + drift_f(t) + noise
    value    = clip(value, 0, 1000) if saturate;  round(value) if quantise

sampled on the glove's own clock: rate_hz with Gaussian jitter of each sample interval.
gain_f and offset_f belong to one glove as worn (a `GloveUnit`, drawn from a seed); drift is
an Ornstein-Uhlenbeck process (slow, bounded wander of the zero).

Every effect is a named field of `SensorModelParams` and is off at its neutral value;
`SensorModelParams.ideal()` turns all of them off (a noiseless linear sensor of j2 only).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

import numpy as np

from glovesim.errors import GlovesimError
from glovesim.joints import FINGERS, SENSOR_COLUMNS, flexion_joints

__all__ = [
    "EFFECTS",
    "DG5SensorModel",
    "GloveUnit",
    "MissingSensedJointError",
    "SensorModelError",
    "SensorModelParams",
]

DG5_MIN = 0.0
DG5_MAX = 1000.0


class SensorModelError(GlovesimError):
    """Sensor model parameters or the angles given to it are unusable."""


class MissingSensedJointError(SensorModelError):
    """The angles lack a joint a DG5 strip lies over (a j2 joint), or it has missing values."""


@dataclass(frozen=True)
class SensorModelParams:
    """Parameters of the synthetic DG5. Defaults are the realistic glove; each effect turns off
    at the neutral value given in brackets.

    crosstalk_distal: fraction of j1 (DIP, thumb IP) flexion the strip feels [0]. The strip
        runs past the PIP toward the DIP.
    crosstalk_proximal: fraction of j3 (finger MCP, thumb CMC) flexion the strip feels [0].
    nonlinearity: curvature of the saturating tanh response [0: linear].
    full_scale_deg: effective bend that maps to `span_counts` in the linear sensor.
    span_counts: counts for `full_scale_deg` of bend at unit gain.
    gain_sd: spread of the per-glove gain around 1 (relative) [0: gain 1].
    offset_mean, offset_sd: per-glove zero reading, counts [0, 0: no offset].
    noise_sd: white noise on every sample, counts [0].
    hysteresis_deg: width of the backlash (play) band on the bend, degrees [0].
    lag_tau_s: time constant of the first-order lag of the strip and its electronics [0].
    drift_sd: stationary spread of the slow drift of each sensor's zero, counts [0].
    drift_tau_s: correlation time of the drift (Ornstein-Uhlenbeck), seconds.
    saturate: clip to the glove's 0..1000 [False: values can leave the range].
    quantise: round to integers, as the glove reports [False].
    rate_hz: mean sample rate of the glove.
    jitter_sd_s: spread of each sample interval, seconds [0: a perfect clock].
    """

    crosstalk_distal: float = 0.2
    crosstalk_proximal: float = 0.12
    nonlinearity: float = 0.8
    full_scale_deg: float = 150.0
    span_counts: float = 1000.0
    gain_sd: float = 0.1
    offset_mean: float = 60.0
    offset_sd: float = 20.0
    noise_sd: float = 3.0
    hysteresis_deg: float = 1.5
    lag_tau_s: float = 0.04
    drift_sd: float = 8.0
    drift_tau_s: float = 60.0
    saturate: bool = True
    quantise: bool = True
    rate_hz: float = 100.0
    jitter_sd_s: float = 0.0015

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool):
                continue
            if not np.isfinite(value):
                raise SensorModelError(f"sensor model: {item.name} must be finite, got {value}")
            if value < 0:
                raise SensorModelError(f"sensor model: {item.name} must be >= 0, got {value}")
        for name in ("full_scale_deg", "span_counts", "rate_hz", "drift_tau_s"):
            if getattr(self, name) <= 0:
                raise SensorModelError(f"sensor model: {name} must be positive")

    @classmethod
    def ideal(cls) -> SensorModelParams:
        """Every effect off: value = span_counts * j2 / full_scale_deg, on a perfect clock."""
        return cls().without(*EFFECTS)

    def without(self, *effects: str) -> SensorModelParams:
        """A copy with the named effects (keys of EFFECTS) turned off."""
        changes: dict[str, object] = {}
        for effect in effects:
            if effect not in EFFECTS:
                raise SensorModelError(
                    f"unknown sensor effect {effect!r}; known: {', '.join(EFFECTS)}"
                )
            changes.update(EFFECTS[effect])
        return replace(self, **changes)  # type: ignore[arg-type]

    def active_effects(self) -> tuple[str, ...]:
        """Names of the effects that are on."""
        return tuple(
            name
            for name, off in EFFECTS.items()
            if any(getattr(self, key) != value for key, value in off.items())
        )

    def to_dict(self) -> dict[str, float | bool]:
        return {item.name: getattr(self, item.name) for item in fields(self)}


# Effect name -> the parameter values that turn it off.
EFFECTS: dict[str, dict[str, float | bool]] = {
    "crosstalk": {"crosstalk_distal": 0.0, "crosstalk_proximal": 0.0},
    "nonlinearity": {"nonlinearity": 0.0},
    "gain": {"gain_sd": 0.0},
    "offset": {"offset_mean": 0.0, "offset_sd": 0.0},
    "noise": {"noise_sd": 0.0},
    "hysteresis": {"hysteresis_deg": 0.0},
    "lag": {"lag_tau_s": 0.0},
    "drift": {"drift_sd": 0.0},
    "saturation": {"saturate": False},
    "quantisation": {"quantise": False},
    "jitter": {"jitter_sd_s": 0.0},
}


@dataclass(frozen=True)
class GloveUnit:
    """One glove as worn: per-sensor gain (relative) and zero offset (counts), SENSOR_COLUMNS
    order."""

    gain: tuple[float, ...] = (1.0,) * len(FINGERS)
    offset: tuple[float, ...] = (0.0,) * len(FINGERS)

    @classmethod
    def draw(cls, params: SensorModelParams, rng: np.random.Generator) -> GloveUnit:
        # Always draw both so that turning one effect off leaves the other's values unchanged.
        z_gain = rng.normal(0.0, 1.0, len(FINGERS))
        z_offset = rng.normal(0.0, 1.0, len(FINGERS))
        gain = np.clip(1.0 + params.gain_sd * z_gain, 0.5, 1.5)
        offset = np.maximum(params.offset_mean + params.offset_sd * z_offset, 0.0)
        return cls(gain=tuple(float(v) for v in gain), offset=tuple(float(v) for v in offset))


def _play(x: np.ndarray, width: float) -> np.ndarray:
    """Backlash operator: the output follows the input only once it leaves a band of `width`."""
    if width <= 0 or len(x) == 0:
        return x.copy()
    half = width / 2.0
    values = x.tolist()
    y = values[0]
    out = []
    # Scalar loop over Python floats: several times faster than per-sample NumPy indexing.
    for value in values:
        if value > y + half:
            y = value - half
        elif value < y - half:
            y = value + half
        out.append(y)
    return np.asarray(out)


def _recurrence(decay: np.ndarray, drive: np.ndarray, start: float) -> np.ndarray:
    """y_k = decay_k * y_(k-1) + drive_k, from y_(-1) = start."""
    y = start
    out = []
    for d, u in zip(decay.tolist(), drive.tolist(), strict=True):
        y = d * y + u
        out.append(y)
    return np.asarray(out)


def _lag(x: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """First-order lag, exact for piecewise-constant input; starts settled at x[0]."""
    if tau <= 0 or len(x) == 0:
        return x.copy()
    alpha = 1.0 - np.exp(-np.diff(t, prepend=t[0]) / tau)
    return _recurrence(1.0 - alpha, alpha * x, float(x[0]))


class DG5SensorModel:
    """The synthetic DG5 for one glove unit. `sense` consumes the model's random stream, so
    repeated calls see fresh noise, drift and jitter (identical values when those are off)."""

    def __init__(
        self,
        params: SensorModelParams | None = None,
        seed: int | np.random.SeedSequence = 0,
        glove: GloveUnit | None = None,
    ) -> None:
        self.params = SensorModelParams() if params is None else params
        sequence = (
            seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        )
        glove_seq, stream_seq = sequence.spawn(2)
        self.glove = (
            GloveUnit.draw(self.params, np.random.default_rng(glove_seq))
            if glove is None
            else glove
        )
        self._rng = np.random.default_rng(stream_seq)

    @classmethod
    def for_glove(
        cls, seed: int | np.random.SeedSequence, params: SensorModelParams | None = None
    ) -> DG5SensorModel:
        """A model of the glove unit drawn from `seed` (gain and offset per sensor)."""
        return cls(params, seed)

    def clock(self, t_start: float, t_end: float) -> np.ndarray:
        """The glove's sample times within [t_start, t_end], from t_start, jittered."""
        p = self.params
        step = 1.0 / p.rate_hz
        count = int(np.floor((t_end - t_start) * p.rate_hz * 1.1)) + 8
        # Nominal instants k/rate plus the accumulated error of each interval, so that a
        # perfect clock gives exactly t_start + k / rate.
        error = np.zeros(count)
        if p.jitter_sd_s > 0:
            error[1:] = np.cumsum(
                np.clip(self._rng.normal(0.0, p.jitter_sd_s, count - 1), -0.8 * step, None)
            )
        times = t_start + np.arange(count) / p.rate_hz + error
        return times[times <= t_end + 1e-12]

    def bend(self, angles: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        """(n, 5) effective bend under each strip, degrees, before any dynamics."""
        p = self.params
        out = np.empty((n, len(FINGERS)))
        for fi, finger in enumerate(FINGERS):
            j1, j2, j3 = flexion_joints(finger)
            if j2 not in angles:
                raise MissingSensedJointError(
                    f"no '{j2}' angles: the DG5 {finger} sensor lies over that joint"
                )
            sensed = np.asarray(angles[j2], dtype=float)
            if not np.all(np.isfinite(sensed)):
                bad = int(np.flatnonzero(~np.isfinite(sensed))[0])
                raise MissingSensedJointError(
                    f"'{j2}' has a missing or non-finite value at sample {bad}"
                )
            total = sensed.copy()
            # Neighbours the strip also feels count only where present (a missing cell reads
            # as no contribution rather than poisoning the sensed value).
            for joint, weight in ((j1, p.crosstalk_distal), (j3, p.crosstalk_proximal)):
                if weight > 0 and joint in angles:
                    total += weight * np.nan_to_num(np.asarray(angles[joint], dtype=float))
            out[:, fi] = total
        return out

    def sense(
        self,
        t: np.ndarray,
        angles: Mapping[str, np.ndarray],
        *,
        resample: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sense one continuous trial. `t` (N,) seconds, `angles` {joint: (N,) degrees}.

        Returns (sample times, sensors (M, 5) in SENSOR_COLUMNS order). With `resample` the
        angle trajectory is interpolated at the glove's jittered clock; without, the glove
        samples exactly at `t`."""
        p = self.params
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or len(t) == 0:
            raise SensorModelError("sense needs a non-empty 1-D time array")
        if np.any(np.diff(t) < 0):
            raise SensorModelError("sense: time goes backwards")
        for name, values in angles.items():
            if np.shape(values) != t.shape:
                raise SensorModelError(
                    f"sense: '{name}' has {np.size(values)} samples, t has {len(t)}"
                )
        bend = self.bend(angles, len(t))
        if resample and len(t) > 1:
            times = self.clock(float(t[0]), float(t[-1]))
            bend = np.column_stack([np.interp(times, t, bend[:, i]) for i in range(bend.shape[1])])
        else:
            times = t.copy()
        n = len(times)
        for i in range(len(FINGERS)):
            bend[:, i] = _lag(_play(bend[:, i], p.hysteresis_deg), times, p.lag_tau_s)
        x = bend / p.full_scale_deg
        if p.nonlinearity > 0:
            x = np.tanh(p.nonlinearity * x) / np.tanh(p.nonlinearity)
        gain = np.asarray(self.glove.gain) if p.gain_sd > 0 else np.ones(len(FINGERS))
        offset = (
            np.asarray(self.glove.offset)
            if (p.offset_mean > 0 or p.offset_sd > 0)
            else np.zeros(len(FINGERS))
        )
        values = offset + gain * p.span_counts * x
        if p.drift_sd > 0:
            values += self._drift(times)
        if p.noise_sd > 0:
            values += self._rng.normal(0.0, p.noise_sd, (n, len(FINGERS)))
        if p.saturate:
            values = np.clip(values, DG5_MIN, DG5_MAX)
        if p.quantise:
            values = np.rint(values)
        return times, values

    def _drift(self, times: np.ndarray) -> np.ndarray:
        p = self.params
        n = len(times)
        # Starts from the stationary distribution: a trial begins wherever the drift had
        # wandered to, so trials of one session differ by a slowly varying zero.
        state = self._rng.normal(0.0, p.drift_sd, len(FINGERS))
        shocks = self._rng.normal(0.0, 1.0, (n, len(FINGERS)))
        decay = np.exp(-np.diff(times, prepend=times[0]) / p.drift_tau_s)
        scale = p.drift_sd * np.sqrt(1.0 - decay * decay)
        return np.column_stack(
            [_recurrence(decay, scale * shocks[:, i], float(state[i])) for i in range(len(FINGERS))]
        )

    @property
    def columns(self) -> tuple[str, ...]:
        return SENSOR_COLUMNS
