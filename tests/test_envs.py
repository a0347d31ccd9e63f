"""The gymnasium grasp environment: API conformance, the engine's outcomes, observations and
policies, vectorisation, and rendering (offscreen, and the viewer under a virtual display)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from conftest import screenshot, skin_pixels
from gymnasium.utils.env_checker import check_env

import glovesim.envs
from glovesim.envs.grasp import EPISODE_PHASES, GraspEnv
from glovesim.envs.policies import GlovePolicy, ReferencePolicy
from glovesim.errors import ActionError, RenderError
from glovesim.joints import JOINT_NAMES
from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.runner import run_scenario


def _episode(env, policy) -> tuple[float, dict, int, list[dict]]:
    """Run an episode of `policy(obs, info)`; (return, last info, steps, every info)."""
    obs, info = env.reset(seed=0)
    total, steps, done, infos = 0.0, 0, False, []
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        assert env.observation_space.contains(obs)
        total += reward
        steps += 1
        infos.append(info)
        done = terminated or truncated
    return total, info, steps, infos


@pytest.fixture(scope="module")
def power() -> GraspEnv:
    return GraspEnv("power")


def test_every_grasp_is_registered_with_a_time_limit() -> None:
    for env_id in glovesim.envs.ENV_IDS:
        assert gym.spec(env_id).max_episode_steps == glovesim.envs.MAX_EPISODE_STEPS
    assert set(glovesim.envs.GRASP_ENV_IDS) == {
        "power", "precision", "lateral", "extension", "tripod",
    }  # fmt: skip
    env = gym.make("glovesim/PowerGrasp-v0")
    assert isinstance(env, gym.wrappers.TimeLimit) or "TimeLimit" in str(env)
    # The guard lies well past the grasp's own end, even at one control tick per step.
    assert GraspEnv("power", frame_skip=2).episode_steps < glovesim.envs.MAX_EPISODE_STEPS
    env.close()


def test_check_env_passes_for_every_option() -> None:
    check_env(gym.make("glovesim/Grasp-v0").unwrapped, skip_render_check=True)
    env = GraspEnv("tripod", glove_observation=True, touch_observation=True, action_type="degrees")
    with pytest.warns(UserWarning, match="symmetric and normalized"):
        check_env(env, skip_render_check=True)  # joint targets in degrees are neither
    assert env.observation_space.shape == (29 + 5 + 16,)
    assert env.action_space.dtype == np.float64


def test_metadata_and_the_control_period(power: GraspEnv) -> None:
    assert power.metadata["render_modes"] == ["human", "rgb_array"]
    assert power.metadata["render_fps"] == round(1.0 / power.dt) == 50
    assert power.frame_skip * power.model.opt.timestep == pytest.approx(0.02)
    one_tick = GraspEnv("power", frame_skip=2)
    assert one_tick.ticks_per_step == 1 and one_tick.metadata["render_fps"] == 100
    with pytest.raises(ValueError, match="multiple"):
        GraspEnv("power", frame_skip=3)
    with pytest.raises(ValueError, match="action_type"):
        GraspEnv("power", action_type="torque")


def test_same_seed_same_observation(power: GraspEnv) -> None:
    first, _ = power.reset(seed=7)
    again, _ = power.reset(seed=7)
    other, _ = power.reset(seed=8)
    np.testing.assert_array_equal(first, again)
    # The approach jitter moves the hand relative to the object.
    assert not np.allclose(first[20:23], other[20:23])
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
    drawn, sizes = set(), set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        drawn.add(info["subject"])
        sizes.add(round(float(env.model.geom("middle_distal").size[1]), 6))
    assert len(drawn) > 1 and len(sizes) > 1
    check_env(env, skip_render_check=True)


def test_action_from_degrees_sets_those_targets(power: GraspEnv) -> None:
    power.reset(seed=0)
    angles = np.zeros(len(JOINT_NAMES))
    angles[JOINT_NAMES.index("index_pip")] = 45.0
    angles[JOINT_NAMES.index("thumb_abd")] = 30.0
    power.step(power.action_from_degrees(angles))
    ctrl = np.degrees(power.data.ctrl[power.actuators.ids])
    np.testing.assert_allclose(ctrl, np.degrees(power.actuators.ctrl_vector(angles)), atol=1e-3)
    assert abs(ctrl[JOINT_NAMES.index("index_pip")] - 45.0) < 1e-3


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_non_finite_action_never_reaches_ctrl(power: GraspEnv, value: float) -> None:
    power.reset(seed=0)
    power.step(power.action_space.sample() * 0)
    before = power.data.ctrl.copy()
    time_before = power.time_s
    action = np.zeros(len(JOINT_NAMES), dtype=np.float32)
    action[4] = value
    with pytest.raises(ActionError, match="NaN or inf") as error:
        power.step(action)
    assert isinstance(error.value, ValueError)
    np.testing.assert_array_equal(power.data.ctrl, before)
    assert power.time_s == time_before
    with pytest.raises(ActionError, match="shape"):
        power.step(np.zeros(3))
    # Finite actions outside the box are clipped to the actuators' ranges.
    power.step(np.full(len(JOINT_NAMES), 5.0, dtype=np.float32))
    np.testing.assert_allclose(power.data.ctrl[power.actuators.ids], power.actuators.high)


def test_reference_policy_lifts_and_holds_with_is_success_on_every_step() -> None:
    # Precision: a grasp that holds from the reference posture (docs/hand-model.md).
    power = GraspEnv("precision")
    total, info, steps, infos = _episode(power, ReferencePolicy(power))
    assert steps == power.episode_steps
    assert all("is_success" in i for i in infos)
    lift = [i["is_success"] for i in infos if i["phase"] not in ("lift", "hold", "disturb")]
    assert lift and not any(lift)  # nothing is a success before the lift
    assert infos[-1]["is_success"] and info["success"], info["reason"]
    assert info["phase"] == "disturb" and info["rise_m"] >= power.scenario.success.min_lift_m
    assert info["contacts"] > 0
    assert 1.5 < total <= 2.0 + 1e-9  # lift-and-hold earns at most 1, success 1 more


# The grasps that hold from the average subject's reference posture (docs/hand-model.md).
@pytest.mark.parametrize("grasp", ["precision", "lateral"])
def test_every_holding_grasp_succeeds_from_the_reference_posture(grasp: str) -> None:
    env = GraspEnv(grasp)
    _, info, _, _ = _episode(env, ReferencePolicy(env))
    assert info["success"], info["reason"]


@pytest.mark.parametrize(
    ("scenario", "policy"),
    [("power.toml", ReferencePolicy), ("paper/tripod.toml", GlovePolicy)],
)
def test_the_env_reproduces_glovesim_run(scenario: str, policy) -> None:
    """One control tick per step, joint targets in degrees, no jitter: `glovesim run`'s episode."""
    path = SCENARIOS_DIR / scenario
    expected = run_scenario(path, log_fps=None)
    env = GraspEnv(path, frame_skip=2, approach_jitter_m=0.0, action_type="degrees")
    _, info, _, _ = _episode(env, policy(env))
    result = env.episode.result()
    for name in ("lift_m", "slip_mm", "max_penetration_mm"):
        assert getattr(result, name) == pytest.approx(getattr(expected, name), abs=1e-9)
    assert (result.steps, result.contacts) == (expected.steps, expected.contacts)
    assert info["success"] == expected.success and info["reason"] == expected.reason


def test_the_glove_policy_drives_a_reference_scenario() -> None:
    """PowerGrasp-v0 replays the reference; the glove policy gives it the paper's estimate of the
    same subject's glove instead, streamed frame by frame as teleop does."""
    env = gym.make("glovesim/PowerGrasp-v0", glove_observation=True)
    policy = GlovePolicy(env, method="paper", streaming=True)
    obs, info = env.reset(seed=0)
    glove = [obs[29:34]]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        glove.append(obs[29:34])
        done = terminated or truncated
    assert policy.estimator.name == "paper"
    glove = np.array(glove)
    assert glove.min() >= 0 and glove.max() <= 1000
    # The glove closes: its values rise over the closing trial, then hold.
    assert (glove[-1] - glove[0]).max() > 100
    np.testing.assert_array_equal(glove[-1], env.unwrapped.glove_frames().sensors[-1])
    assert "success" in info and info["reason"]
    env.close()


def test_touch_observation_feels_the_object() -> None:
    env = GraspEnv("precision", touch_observation=True)
    obs, _ = env.reset(seed=0)
    touch = obs[29:]
    assert touch.shape == (16,) and touch.sum() == 0.0
    policy = ReferencePolicy(env)
    done = False
    while not done:
        obs, _, done, _, info = env.step(policy(obs, info=None))
    touch = obs[29:]
    assert info["success"]
    # The thumb and index pads press on the held ball with human-scale forces (the grip loop:
    # about 1 N each, glovesim.sim.grip).
    assert (touch > 0.01).sum() >= 2 and touch.max() < 5.0
    assert touch.sum() > 0.012 * 9.81  # it holds the object's weight at least


def test_an_open_hand_does_not_lift_the_object(power: GraspEnv) -> None:
    power.reset(seed=0)
    open_posture = power.reference_angles(0.0)
    total, info, _, _ = _episode(power, lambda obs, info: power.action_from_degrees(open_posture))
    assert not info["success"] and not info["is_success"]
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
    assert tuple(seen) == EPISODE_PHASES
    with pytest.raises(RuntimeError, match="reset"):
        power.step(np.zeros(20, dtype=np.float32))


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode: str) -> None:
    envs = gym.make_vec("glovesim/TripodGrasp-v0", num_envs=2, vectorization_mode=mode)
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 29) and not np.array_equal(obs[0], obs[1])
        single = GraspEnv("tripod")
        expected, _ = single.reset(seed=1)
        np.testing.assert_array_equal(obs[0], expected)
        for _ in range(3):
            obs, reward, _, _, info = envs.step(envs.action_space.sample() * 0)
        assert obs.shape == (2, 29) and reward.shape == (2,)
        assert info["is_success"].shape == (2,) and not info["is_success"].any()
    finally:
        envs.close()


def test_render_rgb_array() -> None:
    env = gym.make("glovesim/Grasp-v0", render_mode="rgb_array", width=160, height=120).unwrapped
    env.reset(seed=0)
    try:
        frame = env.render()
    except RenderError as error:
        pytest.skip(f"offscreen rendering unavailable: {error}")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0
    for _ in range(40):
        env.step(env.action_from_degrees(env.reference_angles()))
    assert np.abs(env.render().astype(float) - frame).mean() > 0.5
    # (gymnasium's render check would also try "human", which needs a display: tested below)
    check_env(env, skip_render_check=True)
    env.close()


def test_human_render_without_a_display_is_a_clear_error(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RenderError, match="display"):
        gym.make("glovesim/Grasp-v0", render_mode="human")


HUMAN_EPISODE = """
import sys
import gymnasium as gym
import glovesim.envs
from glovesim.envs.policies import ReferencePolicy

env = gym.make("glovesim/PrecisionGrasp-v0", render_mode="human")
env.reset(seed=0)
policy = ReferencePolicy(env)
for _ in range(25):  # half a second at 50 Hz, paced in real time
    env.step(policy())
viewer = env.unwrapped._viewer
print("viewer", viewer is not None and viewer.is_running(), flush=True)
sys.stdin.readline()  # the test takes its screenshot meanwhile
env.close()
"""


def test_human_render_opens_the_viewer(xvfb_display: str) -> None:
    # In a process of its own: GLFW keeps its X connection for the life of the process, and
    # Xlib ends a process whose X server goes away (the fixture's, after the tests).
    env = {**os.environ, "DISPLAY": xvfb_display}
    env.pop("WAYLAND_DISPLAY", None)
    child = subprocess.Popen(
        [sys.executable, "-c", HUMAN_EPISODE],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = child.stdout.readline()
        image = screenshot(xvfb_display)
        child.stdin.write("\n")
        child.stdin.flush()
        _, errors = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert line.strip() == "viewer True", errors
    assert child.returncode == 0, errors
    assert image.std() > 10.0
    assert skin_pixels(image) > 2000, "the hand is not on the virtual screen"


@pytest.mark.parametrize("grasp", sorted(glovesim.envs.GRASP_ENV_IDS))
def test_each_grasp_env_builds(grasp: str) -> None:
    env = gym.make(glovesim.envs.GRASP_ENV_IDS[grasp])
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    assert info["phase"] == "close" and info["is_success"] is False
    env.close()
