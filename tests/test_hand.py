"""The hand: canonical names, scaling to a hand length, degrees -> actuator targets."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from glovesim.errors import SimulationError
from glovesim.joints import JOINT_NAMES
from glovesim.paths import PROJECT_ROOT
from glovesim.sim.hand import (
    NOMINAL_HAND_LENGTH_M,
    HandActuators,
    ObjectPlacement,
    build_scene,
    hand_length_of,
    hand_qpos,
)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_scene()


def test_hinge_joints_are_the_canonical_joints(model: mujoco.MjModel) -> None:
    hinges = [
        model.joint(i).name
        for i in range(model.njnt)
        if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert sorted(hinges) == sorted(JOINT_NAMES)


def test_one_position_actuator_per_joint_in_canonical_order(model: mujoco.MjModel) -> None:
    names = [model.actuator(i).name for i in range(model.nu)]
    assert names == list(JOINT_NAMES)
    for i, name in enumerate(names):
        assert model.joint(int(model.actuator_trnid[i, 0])).name == name
        # A position servo: gain kp, bias -kp * q; its range is the joint's.
        assert model.actuator_gainprm[i, 0] > 0
        assert model.actuator_biasprm[i, 1] == pytest.approx(-model.actuator_gainprm[i, 0])
        joint = model.actuator_trnid[i, 0]
        np.testing.assert_allclose(model.actuator_ctrlrange[i], model.jnt_range[joint])


def test_flexion_is_positive_toward_the_palm(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    palm = model.body("palm").id
    rest = data.site("index_tip").xpos.copy()
    hand_qpos(model, data.qpos, {"index_mcp": 60.0})
    mujoco.mj_forward(model, data)
    moved = data.site("index_tip").xpos - rest
    palm_normal = -data.xmat[palm].reshape(3, 3)[:, 2]  # the palm faces -z of the hand
    assert moved @ palm_normal > 0.03


def test_nominal_hand_length_and_mass_are_adult(model: mujoco.MjModel) -> None:
    assert 0.17 < NOMINAL_HAND_LENGTH_M < 0.21
    mass = model.body_subtreemass[model.body("palm").id]
    assert 0.3 < mass < 0.6


@pytest.mark.parametrize("length", [0.165, 0.185, 0.21])
def test_scaling_sets_the_hand_length_and_masses_follow(length: float) -> None:
    scaled = build_scene(length)
    assert hand_length_of(scaled) == pytest.approx(length, rel=1e-9)
    nominal = build_scene()
    ratio = (
        scaled.body_subtreemass[scaled.body("palm").id]
        / nominal.body_subtreemass[nominal.body("palm").id]
    )
    assert ratio == pytest.approx((length / NOMINAL_HAND_LENGTH_M) ** 3, rel=1e-6)


def test_absurd_scale_is_refused() -> None:
    with pytest.raises(SimulationError):
        build_scene(0.05)


def test_hand_actuators_map_degrees_to_radians_by_name(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    actuators = HandActuators(model)
    actuators.apply(data, {"index_pip": 45.0, "thumb_abd": 30.0})
    assert data.ctrl[model.actuator("index_pip").id] == pytest.approx(math.radians(45.0))
    assert data.ctrl[model.actuator("thumb_abd").id] == pytest.approx(math.radians(30.0))
    # Untouched joints keep their targets.
    assert data.ctrl[model.actuator("middle_pip").id] == 0.0


def test_hand_actuators_clip_to_the_joint_range(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    actuators = HandActuators(model)
    actuators.apply(data, {"index_pip": 500.0, "index_dip": -500.0})
    low, high = model.actuator_ctrlrange[model.actuator("index_pip").id]
    assert data.ctrl[model.actuator("index_pip").id] == pytest.approx(high)
    low, high = model.actuator_ctrlrange[model.actuator("index_dip").id]
    assert data.ctrl[model.actuator("index_dip").id] == pytest.approx(low)


def test_apply_vector_matches_apply(model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(0)
    angles = rng.uniform(-10, 80, len(JOINT_NAMES))
    a, b = mujoco.MjData(model), mujoco.MjData(model)
    actuators = HandActuators(model)
    actuators.apply(a, dict(zip(JOINT_NAMES, angles, strict=True)))
    actuators.apply_vector(b, angles)
    np.testing.assert_array_equal(a.ctrl, b.ctrl)


def test_servo_reaches_its_target(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    HandActuators(model).apply(data, {"middle_pip": 50.0, "middle_mcp": 30.0})
    mujoco.mj_step(model, data, nstep=500)
    assert math.degrees(data.joint("middle_pip").qpos[0]) == pytest.approx(50.0, abs=1.5)
    assert math.degrees(data.joint("middle_mcp").qpos[0]) == pytest.approx(30.0, abs=1.5)


def test_unknown_actuator_name_is_an_error(model: mujoco.MjModel) -> None:
    with pytest.raises(SimulationError, match="no actuator named 'wrist'"):
        HandActuators(model, joint_names=("wrist",))


def test_held_object_stays_put_until_released() -> None:
    scene = build_scene(None, ObjectPlacement("small_ball", (0.45, 0.0, 0.95), support="held"))
    data = mujoco.MjData(scene)
    mujoco.mj_step(scene, data, nstep=250)
    start = data.body("object").xpos.copy()
    np.testing.assert_allclose(start, (0.45, 0.0, 0.95), atol=1e-3)
    data.eq_active[mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_EQUALITY, "object_hold")] = 0
    mujoco.mj_step(scene, data, nstep=100)
    assert data.body("object").xpos[2] < start[2] - 0.01


def test_an_unusable_mujoco_gl_is_a_user_error():
    result = subprocess.run(
        [sys.executable, "-m", "glovesim", "run", "scenarios/power.toml"],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "bogus"},
        cwd=PROJECT_ROOT,
    )
    assert result.returncode == 2
    assert "MUJOCO_GL" in result.stderr and "Traceback" not in result.stderr


def test_subtree_bodies_is_a_body_and_its_descendants() -> None:
    from glovesim.sim.hand import ObjectPlacement, subtree_bodies

    model = build_scene(placement=ObjectPlacement("can", (0.45, 0.0, 0.781)))
    palm = subtree_bodies(model, model.body("palm").id)
    assert palm[model.body("index_distal").id] and palm[model.body("palm").id]
    assert not palm[model.body("object").id] and not palm[0]
    can = subtree_bodies(model, model.body("object").id)
    assert can.sum() == 1 and can[model.body("object").id]
    assert subtree_bodies(model, 0).all()
