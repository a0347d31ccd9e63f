"""Which digit touches the object, with what force; the grasps' required contacts; the
Ferrari-Canny epsilon."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from glovesim.sim.contacts import ContactReader, ferrari_canny, missing_contacts
from glovesim.sim.hand import ObjectPlacement, build_scene


def test_required_contacts_name_what_is_missing() -> None:
    assert missing_contacts("precision", {"thumb", "thumb_tip", "index", "index_tip"}) == []
    assert missing_contacts("precision", {"thumb", "thumb_tip", "index"}) == ["index_tip"]
    assert missing_contacts("tripod", {"thumb", "index", "ring"}) == ["middle"]
    assert missing_contacts("power", {"thumb", "palm", "index", "middle"}) == ["1 more fingers"]
    assert missing_contacts("extension", {"thumb", "index", "middle"}) == []


def test_a_resting_object_loads_the_palm_with_its_weight() -> None:
    # The tripod's ball rests on the upturned palm (the hand is welded to its mocap body): the
    # palm's normal force is the ball's weight, along a normal pointing up into the ball.
    model = build_scene(
        None,
        ObjectPlacement("ball", (0.296, -0.002, 0.9525)),
        hand_pos=(0.25, 0.0, 0.92),
        hand_quat=(0.0, 1.0, 0.0, 0.0),
    )
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_step(model, data, nstep=250)
    snapshot = ContactReader(model).read(data, geometry=True)
    assert "palm" in snapshot.parts
    weight = float(model.body("object").mass[0]) * -float(model.opt.gravity[2])
    assert snapshot.total_force == pytest.approx(weight, rel=0.15)
    assert np.allclose(snapshot.normals[:, 2], 1.0, atol=0.2)


def test_object_friction_rules_the_hand_object_pair() -> None:
    model = build_scene(None, ObjectPlacement("ball", (0.45, 0.0, 0.9), support="held"))
    reader = ContactReader(model)
    assert reader.friction == pytest.approx(0.8)
    ball = int(np.flatnonzero(model.geom_bodyid == model.body("object").id)[0])
    assert model.geom_priority[ball] > model.geom_priority[model.geom("index_distal").id]


def _ring(n: int, z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    angles = 2 * np.pi * np.arange(n) / n
    points = np.stack([np.cos(angles), np.sin(angles), np.full(n, z)], axis=1) * 0.02
    return points, -points / np.linalg.norm(points, axis=1, keepdims=True)


def test_ferrari_canny_is_zero_without_force_closure_and_grows_with_friction() -> None:
    points, normals = _ring(2)
    assert ferrari_canny(points, normals, np.zeros(3), 0.0, 0.02) == 0.0
    # Six contacts around and above/below a ball: force closure; more friction, a larger ball.
    p1, n1 = _ring(3, 0.01)
    p2, n2 = _ring(3, -0.01)
    points = np.concatenate([p1, p2])
    normals = np.concatenate([n1, n2])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    low = ferrari_canny(points, normals, np.zeros(3), 0.3, 0.02)
    high = ferrari_canny(points, normals, np.zeros(3), 0.8, 0.02)
    assert 0.0 < low < high


def test_the_lateral_pinch_is_held_by_the_thumb_pad_and_the_side_of_the_index() -> None:
    from glovesim.paths import SCENARIOS_DIR
    from glovesim.sim.episode import Episode
    from glovesim.sim.runner import prepare_scenario
    from glovesim.sim.scenario import load_scenario

    episode = Episode(prepare_scenario(load_scenario(SCENARIOS_DIR / "lateral.toml")), log_fps=None)
    parts: set[str] = set()
    assert episode.contact_reader is not None
    while episode.tick():
        if episode.phase == "hold":
            full = episode.read_contacts()
            parts |= full.parts
            # The tick's own snapshot has the parts in the hold; a reading without them has
            # the same forces and depth.
            assert episode._snapshot.parts == full.parts
            bare = episode.contact_reader.read(episode.data, parts=False)
            assert not bare.parts
            assert bare.force == full.force and bare.deepest == full.deepest
            assert bare.self_force == full.self_force and bare.count == full.count
    assert {"thumb_pad", "index_side"} <= parts
    assert missing_contacts("lateral", parts) == []
