"""Who touches the object, how hard, and how good the grasp is.

`ContactReader` reads MuJoCo's contacts between the hand and the object each control tick:
which digit (thumb, index, middle, ring, little, palm) touches it, with which part (its distal
pad, the radial side of the index, any phalanx) and with what normal force (mj_contactForce:
the first value of a contact's force in its own frame is the normal force, newtons).

`GRASP_REQUIREMENTS` names the contacts each grasp type needs (power: thumb, palm and at least
three fingers; precision: thumb and index tips; lateral: thumb pad and the side of the index;
extension: the thumb against at least two fingers; tripod: thumb, index and middle), and
`missing_contacts` says which of them a set of touching parts lacks.

`ferrari_canny` is the grasp-quality metric of Ferrari and Canny ("Planning optimal grasps",
ICRA 1992): the radius of the largest ball about the origin of wrench space inside the convex
hull of the contact wrenches, each contact's friction cone linearised into a few edges of unit
normal force (their L1 metric), torques divided by a characteristic length of the object so
that forces and torques are commensurable. 0 means the contacts cannot resist every wrench.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from glovesim.joints import FINGERS

__all__ = [
    "DIGITS",
    "GRASP_REQUIREMENTS",
    "ContactReader",
    "ContactSnapshot",
    "GraspRequirement",
    "ferrari_canny",
    "missing_contacts",
    "nearest_object_point",
    "outward_normal",
]

# The five digits and the palm: what a contact on the hand is attributed to.
DIGITS: tuple[str, ...] = (*FINGERS, "palm")

# A contact on the index counts as its radial side when the contact normal makes less than
# 60 degrees with the phalanx's radial (+y, toward the thumb) axis.
_SIDE_COSINE = 0.5
_INDEX = DIGITS.index("index")


@dataclass(frozen=True)
class GraspRequirement:
    """The contacts a grasp type needs during the hold.

    parts: every one of these must touch ("thumb" = any part of the thumb, "thumb_pad" = its
    distal phalanx, "index_tip" = the index's distal phalanx, "index_side" = the radial side of
    any index phalanx, "palm" = any palm geom). fingers_at_least: at least this many of
    index, middle, ring, little must touch as well (beyond those named in parts)."""

    parts: tuple[str, ...]
    fingers_at_least: int = 0

    def describe(self) -> str:
        words = list(self.parts)
        if self.fingers_at_least:
            words.append(f">= {self.fingers_at_least} fingers")
        return ", ".join(words)


GRASP_REQUIREMENTS: dict[str, GraspRequirement] = {
    "power": GraspRequirement(("thumb", "palm"), fingers_at_least=3),
    "precision": GraspRequirement(("thumb_tip", "index_tip")),
    "lateral": GraspRequirement(("thumb_pad", "index_side")),
    "extension": GraspRequirement(("thumb",), fingers_at_least=2),
    "tripod": GraspRequirement(("thumb", "index", "middle")),
}


def missing_contacts(grasp: str, touching: Iterable[str]) -> list[str]:
    """The required parts of `grasp` that are not among `touching` (part names of
    ContactSnapshot.parts), plus a "fingers" entry when too few fingers touch."""
    requirement = GRASP_REQUIREMENTS[grasp]
    touching = set(touching)
    missing = [part for part in requirement.parts if part not in touching]
    if requirement.fingers_at_least:
        fingers = sum(f in touching for f in FINGERS[1:])
        if fingers < requirement.fingers_at_least:
            missing.append(f"{requirement.fingers_at_least - fingers} more fingers")
    return missing


@dataclass
class ContactSnapshot:
    """Hand-object contacts at one instant.

    force: normal force per digit (DIGITS), N. parts: the touching parts (digit names, plus
    "thumb_tip"/"thumb_pad", "<finger>_tip" and "index_side"). points, normals (into the
    object) and digit of each contact, world frame. deepest: deepest penetration, m (>= 0)."""

    force: dict[str, float] = field(default_factory=dict)
    parts: set[str] = field(default_factory=set)
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    count: int = 0
    deepest: float = 0.0
    # Normal force of the contacts between a digit and another part of the hand, N (a thumb
    # closed onto the index).
    self_force: dict[str, float] = field(default_factory=dict)

    @property
    def total_force(self) -> float:
        return float(sum(self.force.values()))


class ContactReader:
    """Classifies the hand-object contacts of a scene built by glovesim.sim.hand.build_scene.

    A hand geom belongs to the digit of the body it hangs from (palm geoms to "palm"); a
    distal phalanx is that digit's pad (tip)."""

    def __init__(self, model: mujoco.MjModel, object_body: str = "object") -> None:
        self.model = model
        object_id = model.body(object_body).id
        self.object_geom = model.geom_bodyid == object_id
        # digit index (into DIGITS) of every geom, -1 for geoms not on the hand
        digit_of = np.full(model.ngeom, -1, dtype=np.intp)
        distal = np.zeros(model.ngeom, dtype=bool)
        for g in range(model.ngeom):
            name = model.body(int(model.geom_bodyid[g])).name
            head = name.split("_", 1)[0]
            if name == "palm":
                digit_of[g] = DIGITS.index("palm")
            elif head in FINGERS:
                digit_of[g] = DIGITS.index(head)
                distal[g] = name.endswith("_distal")
        self.digit_of = digit_of
        self.distal = distal
        self.hand_geom = digit_of >= 0
        self.friction = float(model.geom_friction[self.object_geom][:, 0].max())
        self._wrench = np.zeros(6)
        self._elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._digit_list: list[int] = digit_of.tolist()
        self._distal_list: list[bool] = distal.tolist()
        self._object_list: list[bool] = self.object_geom.tolist()
        self._body_list: list[int] = model.geom_bodyid.tolist()

    def _normal_forces(
        self, data: mujoco.MjData, rows: list[int], addresses: list[int], efc: list[float]
    ) -> list[float]:
        """The normal force of each contact in `rows`, N (>= 0). addresses, efc: the contacts'
        efc_address and data.efc_force as lists (read once a tick)."""
        if self._elliptic:
            # An elliptic cone's constraint force is in the contact frame: its first row is the
            # normal force (what mj_contactForce returns first), read without a call per contact.
            forces = []
            for i in rows:
                row = addresses[i]
                forces.append(max(efc[row], 0.0) if row >= 0 else 0.0)
            return forces
        forces = []
        for i in rows:
            mujoco.mj_contactForce(self.model, data, i, self._wrench)
            forces.append(max(float(self._wrench[0]), 0.0))
        return forces

    def read(
        self, data: mujoco.MjData, *, geometry: bool = False, parts: bool = True
    ) -> ContactSnapshot:
        """The contacts now; with `geometry`, also their points and normals (for ferrari_canny);
        without `parts`, the snapshot's parts stay empty (for a caller that reads only the
        forces and the depth: the side of the index costs a vector product per contact).

        (Plain Python over the few contacts of a grasp, each of MuJoCo's arrays turned into a
        list once: this runs every control tick, and numpy calls on arrays of five to ten
        entries, or indexing them one entry at a time, cost more than the loop.)"""
        snapshot = ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        ncon = data.ncon
        if not ncon:
            return snapshot
        contact = data.contact
        digit_of, on_object = self._digit_list, self._object_list
        own: list[int] = []
        rows: list[int] = []
        hands: list[int] = []
        signs: list[float] = []
        pairs = contact.geom[:ncon].tolist()
        for i, (first, second) in enumerate(pairs):
            a, b = digit_of[first], digit_of[second]
            if a >= 0 and b >= 0:
                if a != b:
                    own.append(i)
            elif a >= 0 and on_object[second]:
                rows.append(i)
                hands.append(first)
                signs.append(1.0)
            elif b >= 0 and on_object[first]:
                rows.append(i)
                hands.append(second)
                # The contact normal points from geom1 to geom2: make it point into the object.
                signs.append(-1.0)
        if not own and not rows:
            return snapshot
        addresses: list[int] = contact.efc_address[:ncon].tolist()
        efc: list[float] = data.efc_force.tolist() if self._elliptic else []
        if own:
            self_force = [0.0] * len(DIGITS)
            for i, force in zip(own, self._normal_forces(data, own, addresses, efc), strict=True):
                first, second = pairs[i]
                self_force[digit_of[first]] += force
                self_force[digit_of[second]] += force
            snapshot.self_force = {DIGITS[d]: f for d, f in enumerate(self_force) if f}
        if not rows:
            return snapshot
        snapshot.count = len(rows)
        dist = contact.dist[:ncon].tolist()
        snapshot.deepest = max(0.0, -min([dist[i] for i in rows]))
        per_digit = [0.0] * len(DIGITS)
        for g, force in zip(hands, self._normal_forces(data, rows, addresses, efc), strict=True):
            per_digit[digit_of[g]] += force
        snapshot.force = dict(zip(DIGITS, per_digit, strict=True))
        if parts:
            self._touching_parts(data, rows, hands, signs, snapshot.parts)
        if geometry:
            snapshot.points = contact.pos[rows].copy()
            snapshot.normals = contact.frame[rows, :3] * np.asarray(signs)[:, None]
        return snapshot

    def _touching_parts(
        self,
        data: mujoco.MjData,
        rows: list[int],
        hands: list[int],
        signs: list[float],
        parts: set[str],
    ) -> None:
        """Add to `parts` the parts of the hand-object contacts `rows` (their hand geoms and
        the signs that turn their normals into the object)."""
        digit_of, distal = self._digit_list, self._distal_list
        for g in hands:
            digit = digit_of[g]
            parts.add(DIGITS[digit])
            if distal[g]:
                parts.add(f"{DIGITS[digit]}_tip")
        if "thumb_tip" in parts:
            parts.add("thumb_pad")
        if "index" not in parts:
            return
        frame = data.contact.frame
        body_of = self._body_list
        for i, g, sign in zip(rows, hands, signs, strict=True):
            if digit_of[g] != _INDEX:
                continue
            # The phalanx body's +y axis is radial (toward the thumb); a capsule geom's own
            # frame has only its z axis defined (along the capsule).
            radial = data.xmat[body_of[g]].reshape(3, 3)[:, 1]
            if abs(float(radial @ frame[i, :3]) * sign) >= _SIDE_COSINE:
                parts.add("index_side")
                return


def nearest_object_point(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    geom: int,
    object_geoms: Iterable[int],
    distmax: float,
) -> tuple[float, np.ndarray | None]:
    """(signed distance, the object's nearest point) of a hand geom to the object's nearest
    geom (mujoco.mj_geomDistance, looking no farther than distmax); (inf, None) when the object
    has no geom."""
    fromto = np.zeros(6)
    best, point = np.inf, None
    for g in object_geoms:
        distance = mujoco.mj_geomDistance(model, data, int(geom), int(g), distmax, fromto)
        if distance < best:
            best, point = distance, fromto[3:].copy()
    return best, point


def outward_normal(
    model: mujoco.MjModel, data: mujoco.MjData, geom: int, point: np.ndarray
) -> np.ndarray:
    """The normal of a hand geom's contact with the object at the object's surface `point`,
    pointing out of the object (toward the geom): from `point` to the geom's centre, or for a
    capsule (a phalanx) to the nearest point of its axis; zero when they coincide. Unlike the
    line to a capsule's centre, it is the contact's normal wherever along the phalanx it is."""
    centre = data.geom_xpos[geom]
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CAPSULE:
        axis = data.geom_xmat[geom].reshape(3, 3)[:, 2]
        half = float(model.geom_size[geom][1])
        along = float(np.clip(axis @ (point - centre), -half, half))
        centre = centre + along * axis
    direction = centre - point
    length = float(np.linalg.norm(direction))
    return direction / length if length > 1e-9 else np.zeros(3)


def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(normal, helper)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(normal, t1)


def ferrari_canny(
    points: np.ndarray,
    normals: np.ndarray,
    centre: np.ndarray,
    friction: float,
    length: float,
    edges: int = 8,
) -> float:
    """Ferrari-Canny epsilon (L1) of point contacts with Coulomb friction.

    points, normals: (n, 3), normals pointing into the object; centre: the object's centre of
    mass; friction: the coefficient; length: the characteristic length that scales torques (the
    object's radius of gyration or half its largest extent), m. Returns epsilon in units of the
    unit contact force (0 when the wrench hull does not contain the origin)."""
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    if len(points) < 2 or not (length > 0 and friction >= 0):
        return 0.0
    angles = 2.0 * np.pi * np.arange(edges) / edges
    # Each edge's cosine and sine taken one angle at a time (as a scalar call, not numpy's
    # vector loop, which may round differently); a contact's edges are then one array
    # operation each, the same arithmetic per entry.
    cosines = np.array([np.cos(a) for a in angles])[:, None]
    sines = np.array([np.sin(a) for a in angles])[:, None]
    wrenches = []
    for p, n in zip(points, normals, strict=True):
        n = n / np.linalg.norm(n)
        t1, t2 = _tangents(n)
        arm = p - centre
        f = n + friction * (cosines * t1 + sines * t2)
        wrenches.append(np.concatenate([f, np.cross(arm, f) / length], axis=1))
    wrenches = np.concatenate(wrenches)
    try:
        hull = ConvexHull(wrenches)
    except (QhullError, ValueError):
        # Fewer than 7 affinely independent wrenches: the hull is flat, it holds no ball.
        return 0.0
    # Facet equations: normal . x + offset <= 0 inside; the distance of the origin to each
    # facet is -offset (unit normals); the origin is inside when every offset is negative.
    offsets = hull.equations[:, -1]
    if np.any(offsets >= 0.0):
        return 0.0
    return float(-offsets.max())
