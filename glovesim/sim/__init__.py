"""Everything that needs MuJoCo: the hand (hand.py), scenario files (scenario.py), the episode
engine (episode.py), the runner (runner.py: setups and `glovesim run`), offscreen pictures
(render.py) and the interactive viewer (viewer.py).

Importing glovesim.sim imports MuJoCo; the estimator and the glove code never do."""

from __future__ import annotations

from glovesim.errors import SimulationError

try:
    import mujoco  # noqa: F401
except RuntimeError as error:  # MuJoCo checks MUJOCO_GL when it is imported
    raise SimulationError(
        f"cannot load MuJoCo: {error} (use MUJOCO_GL=egl for offscreen rendering on the CPU, "
        "or unset it)"
    ) from None

from glovesim.sim.hand import (
    NOMINAL_HAND_LENGTH_M,
    OBJECTS,
    HandActuators,
    ObjectPlacement,
    build_scene,
    hand_qpos,
    scale_hand,
)

__all__ = [
    "NOMINAL_HAND_LENGTH_M",
    "OBJECTS",
    "HandActuators",
    "ObjectPlacement",
    "build_scene",
    "hand_qpos",
    "scale_hand",
]
