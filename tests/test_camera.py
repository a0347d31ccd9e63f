"""The camera frames the hand and its object whatever the hand's pose (no GL needed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from glovesim.joints import JOINT_NAMES
from glovesim.sim.camera import frame_subject, hand_azimuth, hand_geoms, hand_joint_addresses
from glovesim.sim.hand import ObjectPlacement, build_scene


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    # The can standing on the table beside the hand, as in the power grasp.
    return build_scene(
        placement=ObjectPlacement("can", (0.40, -0.02, 0.72 + 0.061)), hand_pos=(0.30, 0.0, 0.80)
    )


def test_camera_frames_hand_and_object(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    view = frame_subject(model, [data])
    hand = data.body("palm").xpos
    can = data.body("object").xpos
    centre = np.array(view.lookat)
    # Looks between the hand and the can, from a distance that holds both (not the whole room).
    assert np.linalg.norm(centre - (hand + can) / 2) < 0.1
    assert 0.1 < view.distance < 1.0


def test_a_wider_margin_steps_back_and_more_states_widen_the_frame(
    model: mujoco.MjModel,
) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tight = frame_subject(model, [data])
    assert frame_subject(model, [data], margin=1.5).distance > tight.distance
    lifted = mujoco.MjData(model)
    lifted.qpos[:] = data.qpos
    lifted.qpos[2] += 0.3  # the hand's free joint: 30 cm up
    mujoco.mj_forward(model, lifted)
    assert frame_subject(model, [data, lifted]).distance > tight.distance


def test_the_azimuth_turns_with_the_hand(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    before = hand_azimuth(model, data)
    turned = mujoco.MjData(model)
    turned.qpos[:] = data.qpos
    # The hand's free joint turned 90 degrees about the vertical.
    turned.qpos[3:7] = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    mujoco.mj_forward(model, turned)
    after = hand_azimuth(model, turned)
    assert abs(((after - before + 180.0) % 360.0) - 180.0) == pytest.approx(90.0, abs=1.0)


def test_the_hand_is_found_by_its_canonical_joints(model: mujoco.MjModel) -> None:
    assert len(hand_joint_addresses(model)) == len(JOINT_NAMES)
    geoms = hand_geoms(model)
    names = {model.geom(int(g)).name for g in geoms}
    assert "palm" in names and "index_distal" in names
    assert not any(model.geom_bodyid[g] == model.body("object").id for g in geoms)
