"""The gymnasium grasp environment: API conformance, determinism, and real grasps."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import glovesim.envs
from glovesim.envs.grasp import EPISODE_PHASES, GraspEnv
from glovesim.errors import RenderError
from glovesim.joints import JOINT_NAMES
from glovesim.paths import SCENARIOS_DIR


def _scripted_episode(env: GraspEnv, angles) -> tuple[float, dict, int]:
    """Run an episode whose action at time t is angles(t) (degrees); (return, last info, steps)."""
    total, steps, terminated, info = 0.0, 0, False, {}
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(
            env.action_from_degrees(angles(env.time_s))
        )
        assert not truncated
        assert env.observation_space.contains(obs)
        total += reward
        steps += 1
    return total, info, steps


@pytest.fixture(scope="module")
def power() -> GraspEnv:
    return GraspEnv("power")


def test_every_grasp_is_registered() -> None:
    for env_id in glovesim.envs.ENV_IDS:
        assert env_id in gym.registry
    assert set(glovesim.envs.GRASP_ENV_IDS) == {
        "power", "precision", "lateral", "extension", "tripod",
    }  # fmt: skip


def test_check_env_passes() -> None:
    env = gym.make("glovesim/Grasp-v0").unwrapped
    check_env(env, skip_render_check=True)
    env.close()


def test_metadata_matches_the_control_period(power: GraspEnv) -> None:
    assert power.metadata["render_modes"] == ["rgb_array"]
    assert power.metadata["render_fps"] == round(1.0 / power.dt)
    assert power.frame_skip * power.model.opt.timestep == pytest.approx(0.02)
    assert GraspEnv("power", frame_skip=1).metadata["render_fps"] == round(
        1.0 / power.model.opt.timestep
    )


def test_same_seed_same_observation(power: GraspEnv) -> None:
    first, _ = power.reset(seed=7)
    again, _ = power.reset(seed=7)
    other, _ = power.reset(seed=8)
    np.testing.assert_array_equal(first, again)
    # The approach jitter moves the hand relative to the object.
    assert not np.allclose(first[20:23], other[20:23])
    # Same seed and same actions: the same trajectory.
    action = power.action_from_degrees(power.reference_angles(0.5))
    power.reset(seed=7)
    a = [power.step(action)[0] for _ in range(5)]
    power.reset(seed=7)
    b = [power.step(action)[0] for _ in range(5)]
    np.testing.assert_array_equal(np.array(a), np.array(b))


def test_random_subjects_come_from_the_seed() -> None:
    env = GraspEnv("power", subjects=20)
    first, info = env.reset(seed=3)
    subject, length = info["subject"], env.model.geom("middle_distal").size.copy()
    again, info = env.reset(seed=3)
    np.testing.assert_array_equal(first, again)
    assert info["subject"] == subject
    np.testing.assert_array_equal(env.model.geom("middle_distal").size, length)
    drawn = set()
    sizes = set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        drawn.add(info["subject"])
        sizes.add(round(float(env.model.geom("middle_distal").size[1]), 6))
    # Different people: different hands.
    assert len(drawn) > 1 and len(sizes) > 1
    check_env(env, skip_render_check=True)


def test_action_from_degrees_sets_those_targets(power: GraspEnv) -> None:
    power.reset(seed=0)
    angles = np.zeros(len(JOINT_NAMES))
    angles[JOINT_NAMES.index("index_pip")] = 45.0
    angles[JOINT_NAMES.index("thumb_abd")] = 30.0
    power.step(power.action_from_degrees(angles))
    ctrl = np.degrees(power.data.ctrl[power.actuators.ids])
    np.testing.assert_allclose(ctrl, power.actuators.ctrl_vector(angles) * 180 / np.pi, atol=1e-3)
    assert abs(ctrl[JOINT_NAMES.index("index_pip")] - 45.0) < 1e-3


def test_reference_posture_lifts_and_holds_the_object(power: GraspEnv) -> None:
    power.reset(seed=0)
    total, info, steps = _scripted_episode(power, power.reference_angles)
    assert steps == power.episode_steps
    assert info["phase"] == "hold"
    assert info["rise_m"] >= power.scenario.success.min_lift_m
    assert info["contacts"] > 0
    assert info["success"], info["reason"]
    # Lift-and-hold earns at most 1, success 1 more.
    assert 1.5 < total <= 2.0 + 1e-9


# The grasps that hold from the average subject's reference posture (docs/hand-model.md).
@pytest.mark.parametrize("grasp", ["precision", "lateral"])
def test_every_holding_grasp_succeeds_from_the_reference_posture(grasp: str) -> None:
    env = GraspEnv(grasp)
    env.reset(seed=1)
    _, info, _ = _scripted_episode(env, env.reference_angles)
    assert info["success"], info["reason"]


def test_an_open_hand_does_not_lift_the_object(power: GraspEnv) -> None:
    power.reset(seed=0)
    open_posture = power.reference_angles(0.0)
    total, info, _ = _scripted_episode(power, lambda t: open_posture)
    assert not info["success"]
    assert info["rise_m"] < 0.02
    assert total < 0.3


def test_phases_run_in_order(power: GraspEnv) -> None:
    power.reset(seed=0)
    seen = []
    terminated = False
    while not terminated:
        _, _, terminated, _, info = power.step(power.action_space.sample() * 0)
        if not seen or seen[-1] != info["phase"]:
            seen.append(info["phase"])
    assert tuple(seen) == EPISODE_PHASES[1:] or tuple(seen) == EPISODE_PHASES
    with pytest.raises(RuntimeError, match="reset"):
        power.step(np.zeros(20, dtype=np.float32))


def test_render_rgb_array() -> None:
    env = gym.make("glovesim/Grasp-v0", render_mode="rgb_array", width=160, height=120).unwrapped
    env.reset(seed=0)
    try:
        frame = env.render()
    except RenderError as error:
        pytest.skip(f"offscreen rendering unavailable: {error}")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0
    # The fingers close between two frames of the same episode.
    for _ in range(40):
        env.step(env.action_from_degrees(env.reference_angles(env.time_s)))
    assert np.abs(env.render().astype(float) - frame).mean() > 0.5
    check_env(env)
    env.close()


@pytest.mark.parametrize("grasp", sorted(glovesim.envs.GRASP_ENV_IDS))
def test_each_grasp_env_builds(grasp: str) -> None:
    if not (SCENARIOS_DIR / f"{grasp}.toml").is_file():
        pytest.skip(f"scenarios/{grasp}.toml not written yet")
    env = gym.make(glovesim.envs.GRASP_ENV_IDS[grasp])
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    assert info["phase"] == "close"
    env.close()
