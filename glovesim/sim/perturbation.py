"""Perturbations of a grasp run: a wrist placement error and changes to the object.

`PerturbationSpec` is the text of `glovesim evaluate --perturb` (docs/evaluate.md):

    wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1

each key optional: the wrist's position error, uniform within +-wrist_mm per world axis; its
rotation error, uniform within +-wrist_deg per world axis (xyz Euler angles about the wrist);
with `wrist_shape=ball` instead uniform within a ball: the position error at most wrist_mm
long, the rotation at most wrist_deg about a random axis (its rotation vector uniform in the
ball; `box`, per axis, is the default and what the published grids use);
the object's mass (and inertia, as for a uniform change of density) times U(low, high); the
object's friction coefficients (sliding, torsional, rolling) times U(low, high). A bare number
for mass or friction is a fixed factor. `draw(rng)` turns a spec into one `Perturbation`;
`Perturbation` is what a run applies, in one place: `wrist_pose` moves the approach pose and
`apply_to_object` changes the compiled model (glovesim.sim.runner.prepare_scenario calls both).

MuJoCo uses the larger friction of the two geoms in contact (or the one of higher `priority`),
so the object's friction acts on the hand-object pair only where the object's geoms win the
pair (mjcf/objects/ sets that up; docs/hand-model.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from glovesim.errors import GlovesimError

__all__ = [
    "PERTURBATION_COLUMNS",
    "Perturbation",
    "PerturbationError",
    "PerturbationSpec",
]

# The drawn values as runs.csv columns, in this order (Perturbation.columns).
PERTURBATION_COLUMNS: tuple[str, ...] = (
    "wrist_dx_mm",
    "wrist_dy_mm",
    "wrist_dz_mm",
    "wrist_rx_deg",
    "wrist_ry_deg",
    "wrist_rz_deg",
    "mass_scale",
    "friction_scale",
)

# Bounds of the spec: beyond these a run no longer asks "does the grasp tolerate an error".
_MAX_WRIST_MM = 50.0
_MAX_WRIST_DEG = 45.0
_SCALE_RANGE = (0.05, 20.0)
# Drawn values are rounded to this many decimals before they are applied, so a runs.csv row
# states exactly what its run used.
_DIGITS = 4
# How the wrist's error is bounded: per world axis (a box, the default) or in length (a ball).
# A tracker's error stated as "5 mm, 10 degrees" is often meant as the ball: per axis, the
# box's corners reach sqrt(3) times as far (8.7 mm, 17 degrees).
WRIST_SHAPES: tuple[str, ...] = ("box", "ball")


class PerturbationError(GlovesimError):
    """A malformed --perturb spec."""


@dataclass(frozen=True)
class Perturbation:
    """One run's perturbation. wrist_offset_mm: added to the approach position (world axes).
    wrist_rotation_deg: xyz Euler angles of a rotation about the wrist in world axes, applied
    after the approach orientation. mass_scale, friction_scale: factors on the object."""

    wrist_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wrist_rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mass_scale: float = 1.0
    friction_scale: float = 1.0

    def __post_init__(self) -> None:
        values = (*self.wrist_offset_mm, *self.wrist_rotation_deg)
        if len(values) != 6 or not all(math.isfinite(v) for v in values):
            raise PerturbationError("wrist offset and rotation must be 3 finite numbers each")
        for name in ("mass_scale", "friction_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise PerturbationError(f"{name} must be a positive number, got {value}")

    @property
    def is_identity(self) -> bool:
        return self == Perturbation()

    def columns(self) -> dict[str, float]:
        """The drawn values under PERTURBATION_COLUMNS."""
        values = (
            *self.wrist_offset_mm,
            *self.wrist_rotation_deg,
            self.mass_scale,
            self.friction_scale,
        )
        return dict(zip(PERTURBATION_COLUMNS, values, strict=True))

    def wrist_pose(
        self, pos: Sequence[float], quat: Sequence[float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The approach pose (world position m, quaternion w x y z) with the wrist error."""
        moved = np.asarray(pos, dtype=float) + np.asarray(self.wrist_offset_mm) / 1000.0
        error = np.zeros(4)
        mujoco.mju_euler2Quat(error, np.radians(self.wrist_rotation_deg), "XYZ")
        turned = np.zeros(4)
        # World-axis rotation about the wrist: error * orientation.
        mujoco.mju_mulQuat(turned, error, np.asarray(quat, dtype=float))
        mujoco.mju_normalize4(turned)
        return moved, turned

    def apply_to_object(self, model: mujoco.MjModel, object_body: int) -> None:
        """Scale the mass and inertia of `object_body` and its descendants, and the friction of
        their geoms, in the compiled model."""
        from glovesim.sim.hand import subtree_bodies

        inside = subtree_bodies(model, object_body)
        if self.mass_scale != 1.0:
            model.body_mass[inside] *= self.mass_scale
            model.body_inertia[inside] *= self.mass_scale
        if self.friction_scale != 1.0:
            model.geom_friction[inside[model.geom_bodyid]] *= self.friction_scale


def _number(key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise PerturbationError(f"--perturb {key}: '{text}' is not a number") from None
    if not math.isfinite(value):
        raise PerturbationError(f"--perturb {key}: '{text}' is not a finite number")
    return value


def _scale_range(key: str, text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) > 2:
        raise PerturbationError(f"--perturb {key}: '{text}' is neither F nor LOW:HIGH")
    low = _number(key, parts[0])
    high = _number(key, parts[-1])
    lo_bound, hi_bound = _SCALE_RANGE
    if not (lo_bound <= low <= high <= hi_bound):
        raise PerturbationError(
            f"--perturb {key}: '{text}' must be factors with {lo_bound} <= LOW <= HIGH <= "
            f"{hi_bound:g}"
        )
    return low, high


@dataclass(frozen=True)
class PerturbationSpec:
    """The ranges runs are drawn from (the default: no perturbation)."""

    wrist_mm: float = 0.0
    wrist_deg: float = 0.0
    mass: tuple[float, float] = (1.0, 1.0)
    friction: tuple[float, float] = (1.0, 1.0)
    wrist_shape: str = "box"

    KEYS = ("wrist_mm", "wrist_deg", "mass", "friction", "wrist_shape")

    @classmethod
    def parse(cls, text: str | None) -> PerturbationSpec:
        """`wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1` (any subset; '' or None: none)."""
        if text is None or not text.strip():
            return cls()
        values: dict[str, object] = {}
        for item in text.split(","):
            item = item.strip()
            if not item:
                continue
            key, sep, value = item.partition("=")
            key = key.strip()
            value = value.strip()
            if key not in cls.KEYS:
                raise PerturbationError(
                    f"--perturb: unknown key '{key}' (known: {', '.join(cls.KEYS)})"
                )
            if not sep or not value:
                raise PerturbationError(f"--perturb {key}: missing value ({key}=...)")
            if key in values:
                raise PerturbationError(f"--perturb {key}: given twice")
            if key == "wrist_shape":
                if value not in WRIST_SHAPES:
                    raise PerturbationError(
                        f"--perturb wrist_shape: '{value}' is not one of {', '.join(WRIST_SHAPES)}"
                    )
                values[key] = value
            elif key in ("wrist_mm", "wrist_deg"):
                bound = _MAX_WRIST_MM if key == "wrist_mm" else _MAX_WRIST_DEG
                number = _number(key, value)
                if not 0.0 <= number <= bound:
                    raise PerturbationError(
                        f"--perturb {key}: {value} must be between 0 and {bound:g}"
                    )
                values[key] = number
            else:
                values[key] = _scale_range(key, value)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def is_identity(self) -> bool:
        return self == PerturbationSpec()

    def text(self) -> str:
        """The canonical spec text ('' for none): what summary.json records."""
        parts = []
        if self.wrist_mm:
            parts.append(f"wrist_mm={self.wrist_mm:g}")
        if self.wrist_deg:
            parts.append(f"wrist_deg={self.wrist_deg:g}")
        for key in ("mass", "friction"):
            low, high = getattr(self, key)
            if (low, high) != (1.0, 1.0):
                parts.append(f"{key}={low:g}:{high:g}" if low != high else f"{key}={low:g}")
        if self.wrist_shape != "box":
            parts.append(f"wrist_shape={self.wrist_shape}")
        return ",".join(parts)

    def draw(self, rng: np.random.Generator) -> Perturbation:
        """One perturbation. Always draws the same eight numbers in the same order, so a key
        left out does not shift the others' draws (a ball draws its wrist error after them)."""
        u = rng.uniform(-1.0, 1.0, 6)
        scales = rng.uniform(0.0, 1.0, 2)
        offset = self.wrist_mm * u[:3]
        turn = self.wrist_deg * u[3:]
        if self.wrist_shape == "ball":
            offset = self.wrist_mm * _in_unit_ball(rng)
            turn = _euler_of_rotation_vector(np.radians(self.wrist_deg) * _in_unit_ball(rng))

        def rounded(values: np.ndarray) -> tuple[float, ...]:
            return tuple(round(float(v), _DIGITS) + 0.0 for v in values)

        def factor(bounds: tuple[float, float], t: float) -> float:
            low, high = bounds
            return round(low + (high - low) * float(t), _DIGITS)

        return Perturbation(
            wrist_offset_mm=rounded(offset),  # type: ignore[arg-type]
            wrist_rotation_deg=rounded(turn),  # type: ignore[arg-type]
            mass_scale=factor(self.mass, scales[0]),
            friction_scale=factor(self.friction, scales[1]),
        )


def _in_unit_ball(rng: np.random.Generator) -> np.ndarray:
    """A point uniform in the unit ball: a uniform direction, its length the cube root of a
    uniform number (four draws)."""
    direction = rng.standard_normal(3)
    length = float(np.linalg.norm(direction))
    radius = float(rng.uniform(0.0, 1.0)) ** (1.0 / 3.0)
    if length < 1e-12:
        return np.zeros(3)
    return direction * (radius / length)


def _euler_of_rotation_vector(vector: np.ndarray) -> np.ndarray:
    """The Euler angles (degrees) of the rotation `vector` (axis times angle, rad) in the
    sequence `Perturbation.wrist_pose` applies them (MuJoCo's "XYZ", fixed world axes: scipy's
    lowercase "xyz")."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(vector).as_euler("xyz", degrees=True)
