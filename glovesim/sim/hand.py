"""The glovesim hand in MuJoCo: built from mjcf/ with MjSpec, scaled to a subject, given an object.

`build_scene` is the one way to get a model: the scene of mjcf/scene.xml (hand, table, floor,
light), the hand scaled to a hand length, and optionally one object of mjcf/objects/ at a pose,
supported the way a scenario asks. `HandActuators` turns canonical joint angles in degrees into
actuator targets. Joint and actuator names are glovesim.joints.JOINT_NAMES, so every mapping
here is a lookup by name.

Why objects are attached in code rather than written as one XML scene per grasp: a scenario file
decides the object's pose and support, and a subject decides the hand's size; composing with
MjSpec keeps a single hand.xml and scene.xml, and one small XML file per object, as the only
sources of the model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from glovesim.errors import ScenarioError, SimulationError
from glovesim.joints import JOINT_NAMES
from glovesim.paths import MJCF_DIR

__all__ = [
    "HAND_XML",
    "HOME_POS",
    "HOME_QUAT",
    "NOMINAL_HAND_LENGTH_M",
    "OBJECTS",
    "OBJECTS_DIR",
    "SCENE_XML",
    "SUPPORTS",
    "HandActuators",
    "ObjectPlacement",
    "build_scene",
    "hand_length_of",
    "hand_qpos",
    "load_scene_spec",
    "scale_hand",
    "subtree_bodies",
]

HAND_XML: Path = MJCF_DIR / "hand.xml"
SCENE_XML: Path = MJCF_DIR / "scene.xml"
OBJECTS_DIR: Path = MJCF_DIR / "objects"

# The everyday objects of the five ADL grasps, by name (mjcf/objects/<name>.xml).
OBJECTS: dict[str, Path] = {
    name: OBJECTS_DIR / f"{name}.xml"
    for name in ("can", "cube", "small_ball", "key", "book", "ball")
}

# How an object waits for the hand: resting on the table; or held in place (a weld to the world,
# as if handed over) until the fingers have closed, then released.
SUPPORTS: tuple[str, ...] = ("table", "held")

HAND_ROOT = "palm"
MOCAP_BODY = "hand_mocap"
OBJECT_BODY = "object"
OBJECT_HOLD = "object_hold"
OBJECT_HOLDER = "object_holder"
# The held object's weld: its torquescale (eq_data[10]), how stiffly it resists turning against
# how stiffly it resists moving (glovesim.sim.phases firms it up for some grasps' reach).
HOLD_TORQUESCALE = 1.0
HOLD_TORQUESCALE_INDEX = 10
_OBJECT_PREFIX = "object_"

# Where the hand waits when nothing else is asked: 20 cm above the table top (0.72 m), palm
# down, fingers pointing along +x.
HOME_POS: tuple[float, float, float] = (0.25, 0.0, 0.92)
HOME_QUAT: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def load_scene_spec() -> mujoco.MjSpec:
    """A fresh, editable spec of mjcf/scene.xml."""
    try:
        return mujoco.MjSpec.from_file(str(SCENE_XML))
    except Exception as error:  # MuJoCo raises ValueError with the parser's message
        raise SimulationError(f"{SCENE_XML}: cannot load the scene: {error}") from None


def _hand_bodies(spec: mujoco.MjSpec) -> list[mujoco.MjsBody]:
    root = spec.body(HAND_ROOT)
    return [root, *root.find_all(mujoco.mjtObj.mjOBJ_BODY)]


def hand_length_of(model: mujoco.MjModel) -> float:
    """Wrist crease (the palm's origin) to the end of the middle fingertip, flat hand, metres."""
    geom = model.geom("middle_distal")
    body = model.body("middle_distal")
    # Body chain of the flat hand lies along the palm's x axis (positions are in parent frames).
    x = 0.0
    b = body.id
    while b != model.body(HAND_ROOT).id:
        x += float(model.body_pos[b][0])
        b = int(model.body_parentid[b])
    # The distal capsule starts at its body's origin: half-length twice plus its radius.
    return x + 2.0 * float(model.geom_size[geom.id][1]) + float(model.geom_size[geom.id][0])


@lru_cache(maxsize=1)
def _nominal_hand_length() -> float:
    return hand_length_of(mujoco.MjModel.from_xml_path(str(HAND_XML)))


NOMINAL_HAND_LENGTH_M: float = _nominal_hand_length()


def scale_hand(spec: mujoco.MjSpec, factor: float) -> None:
    """Scale the hand's geometry in place (positions, sizes); masses follow through density.

    Joint strength (kp, forcerange) is left alone: grip strength hardly depends on hand size,
    and the wrap of a smaller hand around the same object is the subject's posture's business.
    """
    if not (np.isfinite(factor) and 0.5 <= factor <= 1.5):
        raise SimulationError(f"hand scale {factor:.3f} is outside 0.5..1.5")
    for body in _hand_bodies(spec):
        if body.name != HAND_ROOT:
            body.pos = np.asarray(body.pos) * factor
        for geom in body.geoms:
            geom.pos = np.asarray(geom.pos) * factor
            geom.size = np.asarray(geom.size) * factor
            fromto = np.asarray(geom.fromto)
            if np.all(np.isfinite(fromto)):
                geom.fromto = fromto * factor
        for site in body.sites:
            site.pos = np.asarray(site.pos) * factor
            site.size = np.asarray(site.size) * factor
        for joint in body.joints:
            joint.pos = np.asarray(joint.pos) * factor


@dataclass(frozen=True)
class ObjectPlacement:
    """One object of OBJECTS (or an MJCF file with a body named "object") at a world pose.

    pos: metres; quat: (w, x, y, z); support: one of SUPPORTS."""

    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    support: str = "table"

    def path(self) -> Path:
        if self.name in OBJECTS:
            return OBJECTS[self.name]
        return Path(self.name)


def _attach_object(spec: mujoco.MjSpec, placement: ObjectPlacement) -> None:
    path = placement.path()
    if not path.is_file():
        known = ", ".join(OBJECTS)
        raise ScenarioError(f"object '{placement.name}' is neither one of {known} nor a file")
    try:
        child = mujoco.MjSpec.from_file(str(path))
    except Exception as error:
        raise ScenarioError(f"{path}: cannot load the object: {error}") from None
    try:
        body = child.body(OBJECT_BODY)
    except Exception:
        body = None
    if body is None:
        raise ScenarioError(f"{path}: has no body named '{OBJECT_BODY}'")
    frame = spec.worldbody.add_frame(pos=list(placement.pos), quat=list(placement.quat))
    attached = frame.attach_body(body, _OBJECT_PREFIX, "")
    # Plain names for the runner and the renderer: body, free joint and centre site "object".
    attached.name = OBJECT_BODY
    for joint in attached.joints:
        joint.name = OBJECT_BODY
    for site in attached.sites:
        if site.name == _OBJECT_PREFIX + OBJECT_BODY:
            site.name = OBJECT_BODY
    if placement.support == "held":
        # A mocap "hand" of the person handing the object over, welded to it at the initial
        # pose; the runner switches the weld off once the fingers have closed. (A weld to the
        # world body with a relative pose from qpos0 drifts in mujoco 4.0.1; a mocap anchor
        # holds to 0.1 mm.)
        holder = spec.worldbody.add_body()
        holder.name = OBJECT_HOLDER
        holder.mocap = True
        holder.pos = list(placement.pos)
        holder.quat = list(placement.quat)
        hold = spec.add_equality()
        hold.name = OBJECT_HOLD
        hold.type = mujoco.mjtEq.mjEQ_WELD
        hold.objtype = mujoco.mjtObj.mjOBJ_BODY
        hold.name1 = OBJECT_BODY
        hold.name2 = OBJECT_HOLDER
        # Soft, like the giver's hand: the object settles between the closing fingers before
        # it is let go, instead of storing the fingers' imbalance and shooting out on release.
        hold.solref = [0.02, 1.0]
        # Anchor at the object's origin, relative pose identity (both start at the same pose).
        data = np.zeros(len(hold.data))
        data[6] = 1.0
        data[HOLD_TORQUESCALE_INDEX] = HOLD_TORQUESCALE
        hold.data = data
    elif placement.support != "table":
        raise ScenarioError(
            f"object support '{placement.support}' is not one of {', '.join(SUPPORTS)}"
        )


def build_scene(
    hand_length_m: float | None = None,
    placement: ObjectPlacement | None = None,
    *,
    hand_pos: Sequence[float] = HOME_POS,
    hand_quat: Sequence[float] = HOME_QUAT,
    timestep: float | None = None,
    noslip_iterations: int | None = None,
) -> mujoco.MjModel:
    """The compiled scene: hand (scaled to `hand_length_m`, default nominal) + optional object.

    The wrist is carried by the mocap body "hand_mocap" (weld "wrist"); hand and mocap start at
    `hand_pos` / `hand_quat` (w, x, y, z), which is where mj_resetData puts them. The object,
    when given, is the free body "object" with a site "object" at its centre."""
    spec = load_scene_spec()
    for name in (HAND_ROOT, MOCAP_BODY):
        spec.body(name).pos = list(hand_pos)
        spec.body(name).quat = list(hand_quat)
    if hand_length_m is not None:
        scale_hand(spec, hand_length_m / NOMINAL_HAND_LENGTH_M)
    if placement is not None:
        _attach_object(spec, placement)
    if timestep is not None:
        spec.option.timestep = timestep
    if noslip_iterations is not None:
        spec.option.noslip_iterations = noslip_iterations
    try:
        return spec.compile()
    except Exception as error:
        raise SimulationError(f"the scene does not compile: {error}") from None


def subtree_bodies(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Mask over the model's bodies: `root` and its descendants (index geoms with
    `mask[model.geom_bodyid]`)."""
    inside = np.zeros(model.nbody, dtype=bool)
    for body in range(model.nbody):
        ancestor = body
        while ancestor > 0 and ancestor != root:
            ancestor = int(model.body_parentid[ancestor])
        inside[body] = ancestor == root
    return inside


def hand_qpos(model: mujoco.MjModel, qpos: np.ndarray, angles_deg: Mapping[str, float]) -> None:
    """Write canonical joint angles (degrees) into qpos by joint name, clipped to range."""
    for name, value in angles_deg.items():
        joint = model.joint(name)
        low, high = model.jnt_range[joint.id]
        qpos[model.jnt_qposadr[joint.id]] = np.clip(np.radians(float(value)), low, high)


class HandActuators:
    """Canonical joint angles in degrees -> the hand's position-actuator targets.

    Each actuator carries its joint's name; angles are converted to radians and clipped to the
    actuator's ctrlrange (the joint's range). Joints missing from a frame keep their last target.

        actuators = HandActuators(model)
        actuators.apply(data, {"index_pip": 45.0, "index_mcp": 30.0})
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str] = JOINT_NAMES) -> None:
        ids = []
        for name in joint_names:
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if index < 0:
                raise SimulationError(f"the model has no actuator named '{name}'")
            ids.append(index)
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self.ids = np.asarray(ids, dtype=np.intp)
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        self.low = model.actuator_ctrlrange[self.ids, 0].copy()
        self.high = model.actuator_ctrlrange[self.ids, 1].copy()

    def ctrl(self, angles_deg: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """(actuator ids, clipped targets in radians) for the joints named in `angles_deg`."""
        rows = np.fromiter((self._index[n] for n in angles_deg), dtype=np.intp)
        values = np.radians(np.fromiter(angles_deg.values(), dtype=float, count=len(rows)))
        return self.ids[rows], np.clip(values, self.low[rows], self.high[rows])

    def ctrl_vector(self, angles_deg: np.ndarray) -> np.ndarray:
        """Clipped targets (radians) for a full vector of angles in `joint_names` order."""
        return np.clip(np.radians(np.asarray(angles_deg, dtype=float)), self.low, self.high)

    def apply(self, data: mujoco.MjData, angles_deg: Mapping[str, float]) -> None:
        """Set data.ctrl for the named joints (degrees in, radians out, clipped)."""
        ids, values = self.ctrl(angles_deg)
        data.ctrl[ids] = values

    def apply_vector(self, data: mujoco.MjData, angles_deg: np.ndarray) -> None:
        """Set data.ctrl from a full vector of angles (degrees) in `joint_names` order."""
        data.ctrl[self.ids] = self.ctrl_vector(angles_deg)
