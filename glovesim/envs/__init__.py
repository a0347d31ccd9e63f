"""gymnasium environments, registered on import (the one place environment ids are defined).

    import gymnasium as gym
    import glovesim.envs  # registers the ids below

    env = gym.make("glovesim/Grasp-v0", scenario="tripod", render_mode="rgb_array")
    env = gym.make("glovesim/PowerGrasp-v0")  # one id per ADL grasp, scenarios/<grasp>.toml
    env = gym.make("glovesim.envs:glovesim/TripodGrasp-v0")  # imports this package itself

Every id carries a TimeLimit of MAX_EPISODE_STEPS: a guard, well past the grasp's own end
(the environment terminates when the hold is over, about 275 steps at its default 50 Hz).
The glove-driven policy is glovesim.envs.policies.GlovePolicy.

Importing this package does not import MuJoCo; `gym.make` does.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "GRASP_ENV_IDS", "MAX_EPISODE_STEPS"]

_ENTRY_POINT = "glovesim.envs.grasp:GraspEnv"
# 10 s at one control tick (10 ms) per step, 20 s at the default two.
MAX_EPISODE_STEPS = 1000

# The five ADL grasps of glovesim.subjects.ADL_GRASPS, each with its scenario file.
GRASP_ENV_IDS: dict[str, str] = {
    grasp: f"glovesim/{grasp.capitalize()}Grasp-v0"
    for grasp in ("power", "precision", "lateral", "extension", "tripod")
}
ENV_IDS: tuple[str, ...] = ("glovesim/Grasp-v0", *GRASP_ENV_IDS.values())


def _register() -> None:
    if "glovesim/Grasp-v0" not in registry:
        register(
            id="glovesim/Grasp-v0",
            entry_point=_ENTRY_POINT,
            kwargs={"scenario": "power"},
            max_episode_steps=MAX_EPISODE_STEPS,
        )
    for grasp, env_id in GRASP_ENV_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point=_ENTRY_POINT,
                kwargs={"scenario": grasp},
                max_episode_steps=MAX_EPISODE_STEPS,
            )


_register()
