"""The grip force loop: targets scaled to the load, closing until contact, pressing to target."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from glovesim.joints import FINGERS, JOINT_NAMES
from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.contacts import outward_normal
from glovesim.sim.episode import Episode
from glovesim.sim.grip import GripController, GripSettings, opposition_slides
from glovesim.sim.perturbation import Perturbation
from glovesim.sim.reach import TOUCH_N
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario


def _directions(value: float = 1.0) -> dict[str, np.ndarray]:
    return {f: np.full(len(JOINT_NAMES), value) for f in ("thumb", "index", "middle")}


def test_targets_follow_weight_and_friction() -> None:
    medium = GripController("tripod", mass_kg=0.3, friction=0.8)
    heavy = GripController("tripod", mass_kg=0.6, friction=0.4)
    assert heavy.total_target_n == pytest.approx(medium.total_target_n * 4.0)
    # The thumb opposes index and middle: half the grasp's force.
    assert heavy.target_n["thumb"] == pytest.approx(2 * heavy.target_n["index"])


def test_the_force_floor_raises_the_whole_grip_and_keeps_it_in_balance() -> None:
    light = GripController("tripod", mass_kg=0.011, friction=0.8)
    floor = GripSettings().min_finger_n
    assert light.target_n["index"] == pytest.approx(floor)
    assert light.target_n["middle"] == pytest.approx(floor)
    # The thumb still presses as hard as the two fingers together: a balance the object has.
    assert light.target_n["thumb"] == pytest.approx(2 * floor)


def test_a_free_finger_closes_and_a_pressing_one_settles_at_its_target() -> None:
    grip = GripController("precision", mass_kg=0.012, friction=0.8)
    offsets = grip.update({"thumb": 0.0, "index": 0.0}, _directions(), 0.1, squeezing=True)
    assert offsets[JOINT_NAMES.index("index_pip")] == pytest.approx(4.0)
    target = grip.target_n["index"]
    before = grip.offset_deg.copy()
    grip.update({"thumb": target, "index": target}, _directions(), 0.1, squeezing=True)
    assert np.allclose(grip.offset_deg, before)
    grip.update({"thumb": 5.0, "index": 5.0}, _directions(), 0.1, squeezing=True)
    assert np.all(
        grip.offset_deg[[JOINT_NAMES.index("index_pip")]] < before[JOINT_NAMES.index("index_pip")]
    )


def test_before_the_squeeze_only_backing_off_acts_and_offsets_are_bounded() -> None:
    grip = GripController("precision", mass_kg=0.012, friction=0.8)
    grip.update({"thumb": 0.0, "index": 0.0}, _directions(), 1.0, squeezing=False)
    assert np.all(grip.offset_deg == 0.0)
    for _ in range(100):
        grip.update({"thumb": 0.0, "index": 0.0}, _directions(), 1.0, squeezing=True)
    assert np.abs(grip.offset_deg).max() == pytest.approx(GripSettings().max_offset_deg)


@pytest.mark.parametrize("bound", [20.0, 0.0])
def test_an_offset_step_is_the_clipped_sum_to_the_last_bit(bound: float) -> None:
    # The loop steps joint by joint on floats (cheaper than numpy on four entries); it must
    # give np.clip(offset + degrees * direction, -bound, bound) exactly, signed zeros and NaN
    # included.
    rng = np.random.default_rng(3)
    settings = GripSettings(max_offset_deg=bound)
    grip = GripController("tripod", mass_kg=0.05, friction=0.8, settings=settings)
    rows = grip._joints["index"]
    for _ in range(200):
        grip.offset_deg[:] = rng.choice([0.0, -0.0, bound, -bound, 7.5, np.nan]) * rng.random(20)
        direction = rng.choice([0.0, -0.0, 1.0, -1.0, 0.3], size=20)
        degrees = float(rng.choice([0.0, -0.0, 0.4, -30.0, 25.0]))
        expected = grip.offset_deg.copy()
        expected[rows] = np.clip(expected[rows] + degrees * direction[rows], -bound, bound)
        grip._advance("index", degrees, direction)
        assert grip.offset_deg.tobytes() == expected.tobytes()


@pytest.mark.parametrize("bound", [20.0, 0.0])
def test_a_touch_stop_is_numpys_clipped_minimum_to_the_last_bit(bound: float) -> None:
    # As the offset step: joint by joint on floats, numpy's floats exactly.
    rng = np.random.default_rng(4)
    settings = GripSettings(max_offset_deg=bound, touch_stop_deg=2.0)
    grip = GripController("power", mass_kg=0.3, friction=0.8, settings=settings)
    values = [0.0, -0.0, 2.0, -2.0, bound, -bound, 7.5, np.nan]
    for _ in range(300):
        grip.offset_deg[:] = rng.choice(values, size=20)
        joints = rng.choice(values, size=20)
        glove = rng.choice([*values, 4.0], size=20)
        force = {f: float(rng.choice([0.0, 1.0])) for f in grip.fingers}
        expected = grip.offset_deg.copy()
        for finger in grip.fingers:
            if force[finger] >= TOUCH_N:
                rows = grip._flexion_rows[finger]
                stop = joints[rows] + 2.0 - glove[rows]
                expected[rows] = np.clip(np.minimum(expected[rows], stop), -bound, bound)
        grip.stop_on_touch(force, joints, glove)
        assert grip.offset_deg.tobytes() == expected.tobytes()


def test_a_wrap_curls_each_digit_along_its_flexion_whatever_the_pad_direction() -> None:
    from glovesim.joints import FINGERS, abduction_joint, flexion_joints
    from glovesim.sim.grip import FLEXION_PRESS

    assert "power" in FLEXION_PRESS and "tripod" not in FLEXION_PRESS
    grip = GripController("power", mass_kg=0.27, friction=0.8)
    # Directions that would push every joint back (a pad pressing toward the wrist) are not
    # what a wrap presses along.
    toward_wrist = {f: np.full(len(JOINT_NAMES), -1.0) for f in FINGERS}
    grip.update(dict.fromkeys(FINGERS, 0.0), toward_wrist, 0.1, squeezing=True)
    for finger in FINGERS:
        flexion = [JOINT_NAMES.index(j) for j in flexion_joints(finger)]
        assert grip.offset_deg[flexion] == pytest.approx([4.0, 4.0, 4.0])
        assert grip.offset_deg[JOINT_NAMES.index(abduction_joint(finger))] == 0.0
    # Pressing harder than its target, a wrapped finger uncurls along the same direction.
    pressing = dict.fromkeys(FINGERS, 3.0 * grip.target_n["index"])
    grip.update(pressing, toward_wrist, 0.1, squeezing=True)
    assert grip.offset_deg[JOINT_NAMES.index("index_pip")] < 4.0


def test_a_support_finger_closes_until_it_touches_and_then_stays() -> None:
    grip = GripController("extension", mass_kg=0.35, friction=0.8)
    assert grip.support == ("middle", "ring", "little")
    middle = JOINT_NAMES.index("middle_pip")
    directions = {f: np.full(len(JOINT_NAMES), 1.0) for f in FINGERS}
    free = dict.fromkeys(FINGERS, 0.0)
    grip.update(free, directions, 0.1, squeezing=True)
    closed = grip.offset_deg[middle]
    assert closed == pytest.approx(GripSettings().close_rate_deg_s * 0.1)
    # Touching: it stays, however hard the object presses back (no force regulation).
    for force in (0.2, 5.0, 50.0):
        grip.update({**free, "middle": force}, directions, 0.1, squeezing=True)
        assert grip.offset_deg[middle] == pytest.approx(closed)
    # Before the squeeze it does not move at all.
    before = GripController("extension", mass_kg=0.35, friction=0.8)
    before.update(free, directions, 0.1, squeezing=False)
    assert before.offset_deg[middle] == 0.0


def _pad_normals(model, data, object_geoms) -> dict[str, np.ndarray]:
    fromto = np.zeros(6)
    out = {}
    for finger in ("thumb", "index"):
        pad = model.geom(f"{finger}_distal").id
        mujoco.mj_geomDistance(model, data, pad, int(object_geoms[0]), 0.05, fromto)
        out[finger] = outward_normal(model, data, pad, fromto[3:])
    return out


def test_pads_off_a_balls_diameter_slide_toward_opposition() -> None:
    # A precision pinch whose wrist is 6 degrees off: both pads touch the ball, not opposed.
    scenario = load_scenario(SCENARIOS_DIR / "precision.toml")
    turned = Perturbation(wrist_rotation_deg=(0.0, 6.0, 0.0))
    episode = Episode(prepare_scenario(scenario, perturbation=turned), log_fps=None)

    def both_touch() -> bool:
        return all(episode._snapshot.force[f] > 0 for f in ("thumb", "index"))

    while episode.phase != "squeeze" or not both_touch():
        episode.tick()
        assert episode.phase in ("settle", "close", "squeeze")
    model, data = episode.model, episode.data
    objects = episode._object_geom_ids
    normals = _pad_normals(model, data, objects)
    before = float(normals["thumb"] @ normals["index"])  # -1: opposed
    assert before > -0.97
    shares = episode.grip.shares
    slides = opposition_slides(model, data, shares, objects, episode._joint_dofs)
    assert all(np.abs(slides[f]).max() > 0 for f in ("thumb", "index"))
    # A small move of the joints along the slides turns the pads' normals toward opposition.
    qpos = data.qpos.copy()
    data.qpos[episode.joint_qpos] += np.radians(2.0 * (slides["thumb"] + slides["index"]))
    mujoco.mj_kinematics(model, data)
    after = _pad_normals(model, data, objects)
    assert float(after["thumb"] @ after["index"]) < before
    data.qpos[:] = qpos
    # Opposed pads (the unperturbed, fitted pinch) do not slide.
    episode = Episode(prepare_scenario(scenario), log_fps=None)
    while episode.phase != "squeeze":
        episode.tick()
    slides = opposition_slides(
        episode.model, episode.data, episode.grip.shares, episode._object_geom_ids,
        episode._joint_dofs,
    )  # fmt: skip
    assert all(not np.any(v) for v in slides.values())


def test_the_lateral_index_presses_with_its_side_along_its_abduction() -> None:
    from glovesim.joints import abduction_joint, flexion_joints
    from glovesim.sim.grip import SIDE_PRESS

    assert SIDE_PRESS["lateral"] == ("index",) and "precision" not in SIDE_PRESS
    abd = JOINT_NAMES.index(abduction_joint("index"))
    flexion = [JOINT_NAMES.index(j) for j in flexion_joints("index")]
    thumb = [JOINT_NAMES.index(j) for j in (*flexion_joints("thumb"), abduction_joint("thumb"))]
    grip = GripController("lateral", mass_kg=0.02, friction=0.8)
    # Not touching: the index abducts toward the key (radially, as the pad's direction says);
    # its flexion stays the glove's; the thumb moves along its own direction.
    grip.update({"thumb": 0.0, "index": 0.0}, _directions(), 0.1, squeezing=True)
    assert grip.offset_deg[abd] == pytest.approx(4.0)
    assert np.all(grip.offset_deg[flexion] == 0.0)
    assert grip.offset_deg[thumb] == pytest.approx([4.0] * 4)
    # Pressing too hard, it backs off along the same axis.
    grip.update({"thumb": 0.0, "index": 5.0}, _directions(), 0.1, squeezing=True)
    assert grip.offset_deg[abd] < 4.0
    # A key on the ulnar side (the pad's direction adducts): pressed toward it, not away.
    ulnar = GripController("lateral", mass_kg=0.02, friction=0.8)
    ulnar.update({"thumb": 0.0, "index": 0.0}, _directions(-1.0), 0.1, squeezing=True)
    assert ulnar.offset_deg[abd] == pytest.approx(-4.0)
    # Other grasps press the index along the direction they are given, flexion included.
    pinch = GripController("precision", mass_kg=0.02, friction=0.8)
    pinch.update({"thumb": 0.0, "index": 0.0}, _directions(), 0.1, squeezing=True)
    assert pinch.offset_deg[flexion] == pytest.approx([4.0] * 3)


def test_a_touching_digit_stops_where_it_touched_during_the_close() -> None:
    # [grip] touch_stop_deg: a touching digit's flexion targets stay at most that far past its
    # joints, whatever the glove asks; a digit that does not touch follows the glove.
    settings = GripSettings(touch_stop_deg=8.0, max_offset_deg=45.0)
    grip = GripController("power", mass_kg=0.27, friction=0.8, settings=settings)
    glove = np.full(len(JOINT_NAMES), 70.0)
    joints = np.full(len(JOINT_NAMES), 40.0)
    grip.stop_on_touch({"index": 1.0, "middle": 0.0}, joints, glove)
    index = [JOINT_NAMES.index(j) for j in ("index_mcp", "index_pip", "index_dip")]
    middle = [JOINT_NAMES.index(j) for j in ("middle_mcp", "middle_pip", "middle_dip")]
    assert np.allclose(glove[index] + grip.offset_deg[index], joints[index] + 8.0)
    assert np.all(grip.offset_deg[middle] == 0.0)
    assert grip.offset_deg[JOINT_NAMES.index("index_abd")] == 0.0
    # A glove target already short of the stop is left alone (the stop only holds back).
    grip.reset()
    grip.stop_on_touch({"index": 1.0}, joints, np.full(len(JOINT_NAMES), 45.0))
    assert np.all(grip.offset_deg == 0.0)
    # Far from the joints, the hold-back is bounded by max_offset_deg.
    grip.stop_on_touch({"index": 1.0}, np.zeros(len(JOINT_NAMES)), np.full(len(JOINT_NAMES), 90.0))
    assert np.allclose(grip.offset_deg[index], -45.0)


def test_the_power_scenarios_stop_their_digits_on_touch() -> None:
    for name in ("power.toml", "paper/power.toml"):
        assert load_scenario(SCENARIOS_DIR / name).grip.touch_stop_deg > 0.0
    assert load_scenario(SCENARIOS_DIR / "tripod.toml").grip.touch_stop_deg == 0.0


def test_touching_pads_stay_in_place_while_the_wrist_moves() -> None:
    from glovesim.sim.grip import KEEP_TOUCH_GRASPS, REGRASP_GRASPS

    # Only the tripod: the precision pinch measured worse with it (docs/hand-model.md).
    assert "tripod" in KEEP_TOUCH_GRASPS and "precision" not in KEEP_TOUCH_GRASPS
    assert KEEP_TOUCH_GRASPS <= REGRASP_GRASPS
    assert not GripController("precision", mass_kg=0.01, friction=0.8).keeps_touch
    episode = Episode(prepare_scenario(load_scenario(SCENARIOS_DIR / "tripod.toml")), log_fps=None)
    assert episode.grip.keeps_touch
    while episode.phase != "squeeze":
        episode.tick()
    model, data, grip = episode.model, episode.data, episode.grip
    pads = {f: model.geom(f"{f}_distal").id for f in grip.fingers}
    before = {f: data.geom_xpos[g].copy() for f, g in pads.items()}
    offsets = grip.offset_deg.copy()
    step = np.array([0.0006, -0.0003, 0.0004])  # one tick of the arm's correction, m
    grip.keep_pads(model, data, ("thumb",), step, episode._joint_dofs)
    # The thumb's joints alone move; the wrist's step plus their motion leaves the pad in place
    # (to first order: the joints' motion through the pad's Jacobian cancels the step).
    changed = np.flatnonzero(grip.offset_deg != offsets)
    assert {JOINT_NAMES[i].split("_")[0] for i in changed} == {"thumb"}
    qpos = data.qpos.copy()
    data.qpos[episode.joint_qpos] += np.radians(grip.offset_deg - offsets)
    data.qpos[episode.hand_root_qpos : episode.hand_root_qpos + 3] += step
    mujoco.mj_kinematics(model, data)
    assert np.linalg.norm(data.geom_xpos[pads["thumb"]] - before["thumb"]) < 0.1 * np.linalg.norm(
        step
    )
    assert np.linalg.norm(data.geom_xpos[pads["index"]] - before["index"]) > 0.9 * np.linalg.norm(
        step
    )
    data.qpos[:] = qpos
    # A step far beyond the digit's reach stops at the offset bound.
    grip.keep_pads(model, data, ("thumb",), np.array([0.5, 0.5, 0.5]), episode._joint_dofs)
    assert np.abs(grip.offset_deg).max() <= grip.settings.max_offset_deg
