"""gymnasium environments, registered on import (the one place environment ids are defined).

    import gymnasium as gym
    import glovesim.envs  # registers the ids below

    env = gym.make("glovesim/Grasp-v0", scenario="tripod", render_mode="rgb_array")
    env = gym.make("glovesim/PowerGrasp-v0")  # one id per ADL grasp, scenarios/<grasp>.toml
    env = gym.make("glovesim.envs:glovesim/TripodGrasp-v0")  # imports this package itself

Importing this package does not import MuJoCo; `gym.make` does.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "GRASP_ENV_IDS"]

_ENTRY_POINT = "glovesim.envs.grasp:GraspEnv"

# The five ADL grasps of glovesim.subjects.ADL_GRASPS, each with its scenario file.
GRASP_ENV_IDS: dict[str, str] = {
    grasp: f"glovesim/{grasp.capitalize()}Grasp-v0"
    for grasp in ("power", "precision", "lateral", "extension", "tripod")
}
ENV_IDS: tuple[str, ...] = ("glovesim/Grasp-v0", *GRASP_ENV_IDS.values())


def _register() -> None:
    if "glovesim/Grasp-v0" not in registry:
        register(id="glovesim/Grasp-v0", entry_point=_ENTRY_POINT, kwargs={"scenario": "power"})
    for grasp, env_id in GRASP_ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=_ENTRY_POINT, kwargs={"scenario": grasp})


_register()
