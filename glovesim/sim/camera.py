"""Where the camera looks: a free camera that frames the hand and its object.

`frame_subject` keeps the hand and every free object of a set of states in view (from their
bounding boxes), at the azimuth `hand_azimuth` gives: off the fingertips, a little toward the
thumb and the palm, so every grasp shows the object between the digits. Pictures and videos
(glovesim.sim.render), the gymnasium environment's rgb_array frames and the live viewer
(glovesim.sim.viewer) all frame the grasp with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from glovesim.joints import JOINT_NAMES

__all__ = [
    "CameraView",
    "frame_subject",
    "hand_azimuth",
    "hand_geoms",
    "hand_joint_addresses",
]


@dataclass(frozen=True)
class CameraView:
    """A free camera: looks at `lookat` from `distance`, at `azimuth` / `elevation` (degrees)."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float

    def apply(self, camera: mujoco.MjvCamera) -> None:
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.lookat
        camera.distance = self.distance
        camera.azimuth = self.azimuth
        camera.elevation = self.elevation


def hand_joint_addresses(model: mujoco.MjModel) -> np.ndarray:
    """qpos addresses of the canonical joints (glovesim.joints.JOINT_NAMES) the model has."""
    addresses = []
    for name in JOINT_NAMES:
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id >= 0:
            addresses.append(model.jnt_qposadr[joint_id])
    return np.array(addresses, dtype=int)


def hand_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Geoms of the kinematic trees that carry the canonical joints (the hand)."""
    roots = set()
    for name in JOINT_NAMES:
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id >= 0:
            roots.add(int(model.body_rootid[model.jnt_bodyid[joint_id]]))
    if not roots:
        return np.arange(0)
    return np.array(
        [g for g in range(model.ngeom) if int(model.body_rootid[model.geom_bodyid[g]]) in roots],
        dtype=int,
    )


def _subject_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Visible geoms the camera must frame: the hand and every free object (not the table)."""
    hand = set(hand_geoms(model).tolist())
    moving = {g for g in range(model.ngeom) if model.body_weldid[model.geom_bodyid[g]] != 0}
    # MjvOption shows groups 0-2 by default; Menagerie keeps collision geoms in group 3.
    visible = {
        g for g in range(model.ngeom) if model.geom_rgba[g, 3] > 0 and model.geom_group[g] < 3
    }
    chosen = sorted((hand | moving) & visible)
    return np.array(chosen or range(model.ngeom), dtype=int)


def _hand_root(model: mujoco.MjModel) -> int | None:
    for name in JOINT_NAMES:
        joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint_id >= 0:
            return int(model.body_rootid[model.jnt_bodyid[joint_id]])
    return None


def hand_azimuth(
    model: mujoco.MjModel, data: mujoco.MjData, subject: np.ndarray | None = None
) -> float:
    """An azimuth (degrees) that shows the grasp whatever the hand's orientation.

    The camera sits off the fingertips, a little toward the thumb and the palm (palm frame of
    mjcf/hand.xml: +x fingertips, +y thumb, +z back of the hand), projected level: a side
    grasp (power) shows the fingers wrapping round the object and the thumb over it, a
    palm-down pinch shows the object between thumb and fingers. Where the `subject` lies well
    off the scene's centre (statistic/center: the table), the camera also moves outward, so
    that it looks in over the table and the table, not the floor, is behind the hand."""
    root = _hand_root(model)
    if root is None:
        return 150.0
    axes = data.xmat[root].reshape(3, 3)
    toward = (axes @ np.array([1.0, 1.0, -0.3]))[:2]
    if np.linalg.norm(toward) < 1e-6:
        return 150.0
    toward = toward / np.linalg.norm(toward)
    if subject is not None:
        outward = (np.asarray(subject) - np.asarray(model.stat.center))[:2]
        off = float(np.linalg.norm(outward))
        weight = 0.8 * min(max((off - 0.05) / 0.1, 0.0), 1.0)
        if weight > 0:
            toward = toward + weight * outward / off
    # A free camera at azimuth a looks along (cos a, sin a): away from where it sits.
    return math.degrees(math.atan2(-float(toward[1]), -float(toward[0])))


def frame_subject(
    model: mujoco.MjModel,
    datas: Sequence[mujoco.MjData],
    *,
    azimuth: float | None = None,
    elevation: float = -25.0,
    aspect: float = 4 / 3,
    margin: float = 1.08,
) -> CameraView:
    """A free camera that keeps the hand and the object of every state in `datas` in view.

    azimuth None: hand_azimuth of the first state (and of the subject's centre). The distance
    is the least at which every corner of the subject's bounding box lies inside the image,
    times `margin`."""
    geoms = _subject_geoms(model)
    low = np.full(3, np.inf)
    high = np.full(3, -np.inf)
    # Each geom's bounding box in its own frame (geom_aabb: centre, half sizes), capped so an
    # unbounded geom (a plane) cannot swallow the view.
    box_centre = model.geom_aabb[geoms, :3]
    box_half = np.minimum(model.geom_aabb[geoms, 3:], 0.3)
    for data in datas:
        rotations = data.geom_xmat[geoms].reshape(-1, 3, 3)
        centres = data.geom_xpos[geoms] + np.einsum("nij,nj->ni", rotations, box_centre)
        halves = np.einsum("nij,nj->ni", np.abs(rotations), box_half)
        low = np.minimum(low, (centres - halves).min(axis=0))
        high = np.maximum(high, (centres + halves).max(axis=0))
    centre = (low + high) / 2
    if azimuth is None:
        azimuth = hand_azimuth(model, datas[0], centre)
    a, e = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    right = np.array([math.sin(a), -math.cos(a), 0.0])
    up = np.cross(right, forward)
    tan_v = math.tan(math.radians(float(model.vis.global_.fovy)) / 2)
    tan_h = tan_v * aspect
    half = (high - low) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    points = corners * half
    # The camera sits at centre - distance * forward; a point at depth distance + p.forward
    # is in view while |p.right| <= depth tan_h and |p.up| <= depth tan_v.
    depth = points @ forward
    needed = np.maximum(np.abs(points @ right) / tan_h - depth, np.abs(points @ up) / tan_v - depth)
    distance = margin * float(max(needed.max(), np.linalg.norm(half) * 0.5, 0.05))
    return CameraView(tuple(float(c) for c in centre), distance, azimuth, elevation)
