"""The canonical joint set: fingers, joint levels and the column names shared by data files,
estimators and the MuJoCo hand (whose joints and actuators carry the same names)."""

from __future__ import annotations

__all__ = [
    "ABDUCTION_JOINTS",
    "FINGERS",
    "FLEXION_JOINTS",
    "JOINT_NAMES",
    "META_COLUMNS",
    "SENSOR_COLUMNS",
    "abduction_joint",
    "finger_of",
    "flexion_joints",
    "ratio_column",
    "sensor_column",
]

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")

# The DG5 has one bend sensor per finger, over j2 (PIP; the thumb's MCP).
SENSOR_COLUMNS: tuple[str, ...] = tuple(f"s_{finger}" for finger in FINGERS)

META_COLUMNS: tuple[str, ...] = ("trial", "pattern", "t")

_FLEXION_SUFFIXES: dict[str, tuple[str, str, str]] = {
    # j1 (distal), j2 (middle, under the sensor), j3 (proximal)
    "thumb": ("ip", "mcp", "cmc"),
    "index": ("dip", "pip", "mcp"),
    "middle": ("dip", "pip", "mcp"),
    "ring": ("dip", "pip", "mcp"),
    "little": ("dip", "pip", "mcp"),
}


def flexion_joints(finger: str) -> tuple[str, str, str]:
    """(j1, j2, j3) joint names of a finger, distal first."""
    return tuple(f"{finger}_{suffix}" for suffix in _FLEXION_SUFFIXES[finger])  # type: ignore[return-value]


def abduction_joint(finger: str) -> str:
    """The abduction joint: thumb CMC abduction, finger MCP abduction."""
    return f"{finger}_abd"


def sensor_column(finger: str) -> str:
    return f"s_{finger}"


def ratio_column(pattern: str) -> str:
    """Column of an estimate file holding the ratio r_p of one representative pattern."""
    return f"r_{pattern}"


# Per finger: j1, j2, j3, abduction; the order of data-format.md and of the MJCF actuators.
JOINT_NAMES: tuple[str, ...] = tuple(
    name for finger in FINGERS for name in (*flexion_joints(finger), abduction_joint(finger))
)
FLEXION_JOINTS: tuple[str, ...] = tuple(j for f in FINGERS for j in flexion_joints(f))
ABDUCTION_JOINTS: tuple[str, ...] = tuple(abduction_joint(f) for f in FINGERS)

_FINGER_OF = {name: name.split("_", 1)[0] for name in JOINT_NAMES}


def finger_of(joint: str) -> str:
    """The finger a canonical joint belongs to."""
    return _FINGER_OF[joint]
