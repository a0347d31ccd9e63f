"""Grip force control: fingers close until they touch, then press with a human-scale force.

A glove records where a person's fingers rest on an object, not the motor command that presses
them into it. The hand's position servos push with kp x (how far the target lies inside the
object): with this hand's gains one degree of flexion past contact is about 3 N at an index
pad, so a fixed squeeze of 10-20 degrees pressed a 12 g ball with 26 N. People do otherwise:
Johansson and Westling ("Roles of glabrous skin receptors and sensorimotor memory in automatic
control of precision grip when lifting rougher or more slippery objects", Exp. Brain Res. 56,
1984; Westling and Johansson, Exp. Brain Res. 53, 1984) measured that the grip force of a lift
follows the load force at a ratio a safety margin above the slip ratio (the least grip that
holds: load / (2 x friction) at each of two digits), adapted to the object's weight and
friction within 0.1 s of lift-off; the margin is 10-40 % of the grip force (a grip of about
1.1-1.7 times the slip limit), more for unfamiliar objects.

`GripController` does the same with a force loop around the servos, once per control tick.
Each working finger of the grasp (GRIP_FINGERS) gets offsets on its four joint targets, on top
of the glove's posture, along `press_directions`: the joint motion that moves its pad straight
toward the nearest point of the object (the pad's Jacobian transposed; "more flexion" would
slide a thumb across a ball instead of onto it):
  - not touching the object: the offset grows at `close_rate_deg_s` (the finger closes until
    it meets the object);
  - touching: the offset integrates the force error, `gain` x (target - normal force), so the
    finger presses with its target force, and backs off when the posture alone already presses
    too hard (a glove posture a little inside the object); every joint's offset stays within
    `max_offset_deg`.
Before the glove has finished closing the hand only the backing off acts (the force limit);
the squeeze starts with the squeeze phase.

Re-grasp (REGRASP_GRASPS: the pinches of a ball). Pads that meet a ball off its diameter, both
above its equator say (a wrist tracker a few mm or degrees off, an estimate a few degrees
off), press it out of the pinch as soon as the giver lets go: their normals do not oppose,
and beyond the friction cone nothing holds it. People adjust the digits on an object before
they take its load. So during the squeeze, while the giver still holds the object, a touching
pad also slides over it toward opposition (`opposition_slides`: its contact normal turned
toward the opposite side's), at `slide_rate_deg_s` per unit of misalignment; it stops at the
release (sliding under load dropped 37 of 40 perturbed balls). Measured on reference runs
with a perturbed wrist (`evaluate --perturb wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1`,
20 subjects x seeds 1,2): precision 8 -> 23 of 40, tripod 8 -> 23; unperturbed, both stay 40
of 40. (Slide rates 40, 80, 160 gave 19/18, 22/21, 24/21 with a cruder normal, the line to the
capsule's centre; the normals are glovesim.sim.contacts.outward_normal's.)

Touching pads kept in place while the arm corrects the reach (KEEP_TOUCH_GRASPS: the tripod).
The arm's correction on touch (glovesim.sim.reach) moves the wrist toward the digits that miss
the object, which drives the digits that already touch it into it: in the tripod the hand moves
toward index and middle, and the thumb, opposite them, pressed the held ball with 3-7 N against
its 1 N target (the loop backs off far slower than the wrist moves), pushing it about in the
giver's hand and storing an imbalance that the release set free (the ball rolled 19-22 degrees
or was squeezed out). A hand transported on an object it already touches keeps that contact:
grip and transport are one coordinated movement (Jeannerod, J. Mot. Behav. 16, 1984), and
contact is kept by touch within about 0.1 s (Johansson and Flanagan, Nat. Rev. Neurosci. 10,
2009). So in these grasps each tick's correction of the wrist is matched by the touching
digits: `keep_pads` moves each one's joints by the pseudo-inverse of its pad's Jacobian times
the wrist's step backwards, so that its pad stays where it touches while the missing digits are
brought in. Measured on reference runs with the wrist perturbed (20 subjects): tripod 35 -> 37
of 40 on seeds 1, 2 and 32 -> 35 on seeds 3, 4 (not tuned on); unperturbed and at the 2 ms step
40 of 40 unchanged. Not for the precision pinch: 38 -> 35 and 36 -> 32 (its thumb, often on the
ball's top with the index missing opposite, uses up its offset bound holding still and loses
the ball); only the component along the pad's normal kept: tripod 32 of 40.

In a wrap (FLEXION_PRESS: the power grasp) the digits press along their flexion instead (every
flexion joint of the digit equally, abduction unchanged): a finger wrapped round a can curls
further round it, as a hand's wrap tightens. Pressing a hooked fingertip straight toward the
can's nearest point pushed the can along the palm toward the wrist (the pads meet it on its
far rim along the fingers, normals 30-40 degrees from the palm's plane): the can slid 10-20 mm
in the hand during the lift, and a can still standing on the table was shoved over.

In the lateral pinch (SIDE_PRESS) the index presses the key with its side, along its abduction
toward it, whichever phalanx meets the key (the pad's direction hardly pressed a key lying on
the proximal phalanx).

Target forces: the sum of the grasp's normal forces is `safety_margin` x (weight / friction),
the force at which the friction of all contacts just carries the weight (the slip limit of
Johansson and Westling summed over digits), split over the working fingers: in the opposition
grasps (precision, lateral, tripod, extension) the thumb takes half, opposite the fingers,
which share the other half; in the power grasp the palm opposes the digits and each working
digit takes an equal share. No finger presses with less than `min_finger_n` (0.5 N: the
lightest objects still need a firm touch, and a soft contact model holds nothing with
millinewtons). The weight and friction are the model's (a perturbed mass or friction is
felt, as people feel it).

Why a force loop and not lower servo `forcerange`s: a torque limit bounds the force but does
not scale it to the load, and two opposed digits at their torque limits are not in a stable
equilibrium (the stronger pushes the object into the weaker); servo springs with a slow force
loop are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from glovesim.joints import FINGERS, JOINT_NAMES, abduction_joint, flexion_joints
from glovesim.sim.contacts import nearest_object_point, outward_normal
from glovesim.sim.reach import TOUCH_N

__all__ = [
    "FLEXION_PRESS",
    "GRIP_FINGERS",
    "GRIP_MODES",
    "KEEP_TOUCH_GRASPS",
    "REGRASP_GRASPS",
    "SIDE_PRESS",
    "SUPPORT_FINGERS",
    "GripController",
    "GripSettings",
    "aperture_directions",
    "opposition_slides",
    "press_directions",
]

# "force": this module's force loop; "squeeze": the fixed [squeeze] offsets ramped in after the
# close (the earlier behaviour, position targets past contact).
GRIP_MODES: tuple[str, ...] = ("force", "squeeze")

# The fingers whose force the controller regulates, per grasp type; the others follow the glove.
GRIP_FINGERS: dict[str, tuple[str, ...]] = {
    "power": FINGERS,
    "precision": ("thumb", "index"),
    "lateral": ("thumb", "index"),
    # Extension: thumb and index press with the regulated force; middle, ring and little lie on
    # the far cover at the glove's posture (stiff servos). With all four force-regulated, a
    # thumb not opposite their force centroid turns the book (each finger yields to keep its
    # force): 15-25 degrees about the upright in most trials.
    "extension": ("thumb", "index"),
    "tripod": ("thumb", "index", "middle"),
}

_OPPOSITION = frozenset({"precision", "lateral", "tripod", "extension"})

# Fingers that support a grasp without regulating their force: during the squeeze each closes
# until it touches the object and then stays where it touched (its servo then holds it there,
# stiff), so an estimate or a wrist a little short of the object still puts it on the object.
# Extension: middle, ring and little on the far cover (force-regulated, they yield one by one
# to keep their force and the book turns; at the glove's posture, a posture a few degrees short
# leaves them off the cover and the index alone cannot stop the thumb pushing the book out).
# Reference extension runs 40/40 either way; with the wrist perturbed 20/40 against 14/40.
SUPPORT_FINGERS: dict[str, tuple[str, ...]] = {
    "extension": ("middle", "ring", "little"),
}
# A pad whose normal is within this misalignment (the sine: about 6 degrees) of opposition
# does not slide.
SLIDE_DEADBAND = 0.1
# The grasps whose pads slide into opposition while the object is still held: pinches of a
# curved object, whose contact normals turn as a pad moves over it. On the flat faces of a
# key or a book a pad's normal is the face's wherever it slides, and sliding only moved the
# pinch off its balance (lateral 35 and extension 38 of 40 with it, 37 and 40 without).
REGRASP_GRASPS: frozenset[str] = frozenset({"precision", "tripod"})
# The grasps whose touching pads stay in place while the arm corrects the reach on touch
# (`GripController.keep_pads`; measured in the module docstring).
KEEP_TOUCH_GRASPS: frozenset[str] = frozenset({"tripod"})

# Grasps whose digits press along their own flexion (a wrap curls round the object) instead of
# straight toward the object's nearest point (`press_directions`, for pads opposing each other).
FLEXION_PRESS: frozenset[str] = frozenset({"power"})

# Fingers that press the object with their side, per grasp: along their abduction toward it,
# instead of moving the distal pad toward the object's nearest point. In the lateral (key)
# pinch the thumb pad presses the key against the radial side of the index, which holds it
# by abducting (the first dorsal interosseous is the index's abductor and the prime mover
# against the thumb in key pinch): abduction presses whichever phalanx meets the key, where
# the distal pad's direction (extension of the MCP, 20 degrees, with the key on the proximal
# phalanx) hardly pressed it. The sign comes from the distal pad's direction (a key that ended
# on the index's ulnar side, a wrist far off, is pressed toward the ulnar side, not crushed
# against the middle finger at 20-37 N). Measured on reference runs, 20 subjects x seeds 1,2,
# with the wrist perturbed: lateral 19 -> 23 of 40 (with [grip] gain 20: 25-26).
SIDE_PRESS: dict[str, tuple[str, ...]] = {"lateral": ("index",)}


@dataclass(frozen=True)
class GripSettings:
    """safety_margin: grasp normal force over the slip limit (weight / friction).
    min_finger_n: least target force of a working finger, N. max_offset_deg: bound of each
    joint's offset from the glove's target, either way. gain: deg per (N s).
    close_rate_deg_s: closing speed of a finger that does not touch yet. slide_rate_deg_s:
    how fast a touching pad slides toward opposition (`opposition_slides`), per unit of
    misalignment (the sine of the angle its normal is off). reach_rate_mm_s, reach_max_mm:
    the arm's correction of the reach on touch during the squeeze (glovesim.sim.reach: how fast
    the wrist moves toward the digits that miss the object, and how far at most; 0 keeps the
    wrist where the script puts it, the behaviour before glovesim 0.4). preshape_deg: the
    thumb's opening before a descending reach (glovesim.sim.aperture). touch_stop_deg: during
    the close, a working digit that touches the object holds its flexion targets at most this
    far past where its joints are (`stop_on_touch`; 0: off, the glove drives it on).
    retry_shift_mm, retry_retreat_mm: a grasp touched by a digit it must not use opens, moves
    the wrist this far sideways after retreating that far, and closes again, once
    (glovesim.sim.retry; 0: off). mode: GRIP_MODES."""

    mode: str = "force"
    safety_margin: float = 2.0
    min_finger_n: float = 0.5
    max_offset_deg: float = 20.0
    gain: float = 10.0
    close_rate_deg_s: float = 40.0
    slide_rate_deg_s: float = 160.0
    reach_rate_mm_s: float = 40.0
    reach_max_mm: float = 20.0
    preshape_deg: float = 0.0
    touch_stop_deg: float = 0.0
    retry_shift_mm: float = 0.0
    retry_retreat_mm: float = 35.0


class GripController:
    """Per-finger flexion offsets that hold each working finger at its target normal force.

    grip = GripController("tripod", mass_kg=0.03, friction=0.8)
    offsets = grip.update(snapshot.force, dt=0.01, squeezing=True)   # degrees, 20 joints
    """

    def __init__(
        self,
        grasp: str,
        *,
        mass_kg: float,
        friction: float,
        gravity: float = 9.81,
        settings: GripSettings | None = None,
        fingers: tuple[str, ...] | None = None,
    ) -> None:
        self.settings = settings or GripSettings()
        self.fingers = tuple(fingers if fingers is not None else GRIP_FINGERS[grasp])
        # A pinch of a curved object slides its pads into opposition while the object is
        # still held (REGRASP_GRASPS, `opposition_slides`; the shares weigh the fingers'
        # normals against the thumb's).
        self.regrasps = (
            grasp in REGRASP_GRASPS and "thumb" in self.fingers and len(self.fingers) > 1
        )
        # Touching pads stay in place while the arm corrects the reach (KEEP_TOUCH_GRASPS).
        self.keeps_touch = grasp in KEEP_TOUCH_GRASPS
        slip_limit = mass_kg * gravity / max(friction, 1e-3)
        self.total_target_n = self.settings.safety_margin * slip_limit
        shares = self._shares(grasp)
        # The floor raises the whole grip, not single fingers: the shares are what balances the
        # object between opposed digits (the thumb against the fingers' sum), and a finger
        # floored on its own (tripod: thumb 0.5 N against two fingers at 0.5 N each) asks for
        # forces no equilibrium has; the loop then pushes the object toward the thumb for as
        # long as it runs (a steady creep of the pinched ball, 10 mm over the hold).
        least_share = min(shares[f] for f in self.fingers)
        self.total_target_n = max(self.total_target_n, self.settings.min_finger_n / least_share)
        self.target_n = {f: shares[f] * self.total_target_n for f in self.fingers}
        self.shares = shares
        self.offset_deg = np.zeros(len(JOINT_NAMES))
        self.support = tuple(f for f in SUPPORT_FINGERS.get(grasp, ()) if f not in self.fingers)
        self._joints = {
            f: np.array([JOINT_NAMES.index(j) for j in (*flexion_joints(f), abduction_joint(f))])
            for f in (*self.fingers, *self.support)
        }
        self._flexion_rows = {
            f: np.array([JOINT_NAMES.index(j) for j in flexion_joints(f)]) for f in self.fingers
        }
        self._joint_rows = {f: tuple(rows.tolist()) for f, rows in self._joints.items()}
        self._flexion_row_tuples = {
            f: tuple(rows.tolist()) for f, rows in self._flexion_rows.items()
        }
        # A wrap's press directions: each digit's flexion joints, whatever the posture.
        self._flexion: dict[str, np.ndarray] | None = None
        if grasp in FLEXION_PRESS:
            self._flexion = {}
            for f in self.fingers:
                direction = np.zeros(len(JOINT_NAMES))
                direction[self._flexion_rows[f]] = 1.0
                self._flexion[f] = direction

        # Fingers pressing with their side (SIDE_PRESS): their abduction joint's row.
        self._side = {
            f: JOINT_NAMES.index(abduction_joint(f))
            for f in SIDE_PRESS.get(grasp, ())
            if f in self.fingers
        }

    @property
    def presses_along_flexion(self) -> bool:
        """A wrap (FLEXION_PRESS): `update` ignores the press directions it is given."""
        return self._flexion is not None

    def _shares(self, grasp: str) -> dict[str, float]:
        fingers = [f for f in self.fingers if f != "thumb"]
        if grasp in _OPPOSITION and "thumb" in self.fingers and fingers:
            return {"thumb": 0.5, **{f: 0.5 / len(fingers) for f in fingers}}
        return {f: 1.0 / len(self.fingers) for f in self.fingers}

    def reset(self) -> None:
        self.offset_deg[:] = 0.0

    def _advance(self, finger: str, degrees: float, direction: np.ndarray) -> None:
        """Move the finger's offsets `degrees` along `direction` (20 entries), each joint's
        within max_offset_deg either way."""
        # Joint by joint on floats: numpy's calls on four entries cost more than the
        # arithmetic, and this runs for every finger every control tick. The same floats as
        # np.clip(offset + degrees * direction, -bound, bound), signed zeros and NaN included
        # (a bound replaces the value only when the value lies beyond it).
        high = self.settings.max_offset_deg
        low = -high
        offset = self.offset_deg
        for row in self._joint_rows[finger]:
            moved = float(offset[row]) + degrees * float(direction[row])
            offset[row] = low if moved < low else (high if moved > high else moved)

    def update(
        self,
        force: Mapping[str, float],
        directions: Mapping[str, np.ndarray],
        dt: float,
        *,
        squeezing: bool,
        self_force: Mapping[str, float] | None = None,
        slides: Mapping[str, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Advance the loop by `dt`; returns the joint-target offsets (degrees, JOINT_NAMES
        order) to add to the glove's targets.

        force: the measured normal force per finger, N. directions: per finger, the joint
        motion (20 entries, degrees per degree, largest 1) that moves its pad into the object
        (`press_directions`; a wrap of FLEXION_PRESS presses along flexion instead and ignores
        them). squeezing: the glove has closed the hand and the fingers may
        press past its posture; before, only backing off acts (a force limit). self_force: per
        finger, the force it presses on another part of the hand with; a finger pressing its
        own hand counts that force as its own pressing. slides: per finger, the joint motion
        that slides its pad toward opposition, scaled by how far off it is
        (`opposition_slides`), added at slide_rate_deg_s to a touching finger's offsets."""
        s = self.settings
        if self._flexion is not None:
            directions = self._flexion
        if self._side:
            directions = {**directions, **self._side_directions(directions)}
        for finger in self.fingers:
            # Pressing on another part of the hand counts as pressing: a thumb closed onto the
            # index (a posture that leaves no room for the key) opens until it presses with
            # no more than its target, instead of crushing its own finger.
            measured = _pressing(force, self_force, finger)
            if measured <= 0.0:
                rate = s.close_rate_deg_s if squeezing else 0.0
            else:
                rate = s.gain * (self.target_n[finger] - measured)
                if not squeezing:
                    rate = min(rate, 0.0)
            if slides is not None and measured > 0.0 and finger in slides:
                self._advance(finger, s.slide_rate_deg_s * dt, slides[finger])
            if rate != 0.0:
                self._advance(finger, rate * dt, directions[finger])
        for finger in self.support:
            # Closes until it touches (the object, or another part of the hand), then stays.
            if squeezing and finger in directions and _pressing(force, self_force, finger) <= 0:
                self._advance(finger, s.close_rate_deg_s * dt, directions[finger])
        return self.offset_deg.copy()

    def stop_on_touch(
        self, force: Mapping[str, float], joint_deg: np.ndarray, glove_deg: np.ndarray
    ) -> None:
        """During the close: each working digit that touches the object (TOUCH_N) holds its
        flexion targets at most touch_stop_deg past its joints' angles now (joint_deg, degrees,
        JOINT_NAMES order; glove_deg: the glove's targets the offsets are added to)."""
        lead = self.settings.touch_stop_deg
        high = self.settings.max_offset_deg
        low = -high
        offset = self.offset_deg
        for finger in self.fingers:
            if float(force.get(finger, 0.0)) < TOUCH_N:
                continue
            # Joint by joint on floats, as `_advance`: the floats of
            # np.clip(np.minimum(offset, joint + lead - glove), -bound, bound), np.minimum's
            # choice on a tie (the second) and its NaN (from either) included.
            for row in self._flexion_row_tuples[finger]:
                stop = float(joint_deg[row]) + lead - float(glove_deg[row])
                value = float(offset[row])
                value = value if value < stop or value != value else stop
                offset[row] = low if value < low else (high if value > high else value)

    def keep_pads(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        fingers: Sequence[str],
        wrist_step_m: np.ndarray,
        joint_dofs: np.ndarray,
    ) -> None:
        """Move each of `fingers` (the touching ones) so that its pad stays where it is while
        the wrist moves by `wrist_step_m` (world, m): its four joints' offsets change by the
        pseudo-inverse of the pad centre's Jacobian times -wrist_step_m, each within
        max_offset_deg (KEEP_TOUCH_GRASPS)."""
        jac = np.zeros((3, model.nv))
        step = -np.asarray(wrist_step_m, dtype=float)
        bound = self.settings.max_offset_deg
        for finger in fingers:
            rows = self._joints.get(finger)
            if rows is None:
                continue
            pad = model.geom(f"{finger}_distal").id
            mujoco.mj_jac(model, data, jac, None, data.geom_xpos[pad], int(model.geom_bodyid[pad]))
            motion = np.linalg.pinv(jac[:, joint_dofs[rows]], rcond=1e-3) @ step
            moved = self.offset_deg[rows] + np.degrees(motion)
            self.offset_deg[rows] = np.clip(moved, -bound, bound)

    def open_aperture(self, directions: Mapping[str, np.ndarray], share: float) -> None:
        """Set each digit of `directions` (`aperture_directions`) open by `share` (0-1) of
        preshape_deg past the glove's posture (glovesim.sim.aperture.Preshape)."""
        for finger, direction in directions.items():
            rows = self._joints.get(finger)
            if rows is None:
                continue
            self.offset_deg[rows] = -self.settings.preshape_deg * share * direction[rows]

    def _side_directions(self, directions: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """SIDE_PRESS fingers: abduction alone, toward the side the distal pad's direction
        abducts to (radial, toward the thumb, when it does not say)."""
        out = {}
        for finger, row in self._side.items():
            given = directions.get(finger)
            direction = np.zeros(len(JOINT_NAMES))
            direction[row] = -1.0 if given is not None and given[row] < 0.0 else 1.0
            out[finger] = direction
        return out


def _pressing(
    force: Mapping[str, float], self_force: Mapping[str, float] | None, finger: str
) -> float:
    """The force a finger presses with: on the object, and on another part of the hand."""
    pressing = float(force.get(finger, 0.0))
    if self_force is not None:
        pressing += float(self_force.get(finger, 0.0))
    return pressing


def press_directions(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    fingers: Sequence[str],
    object_geoms: np.ndarray,
    joint_dofs: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per finger, the joint motion that moves its pad (the distal phalanx) straight toward
    the nearest point of the object: J^T u, with J the pad centre's positional Jacobian over
    the finger's four joints and u the unit vector from the pad to that point; scaled so its
    largest entry is 1 (20 entries, JOINT_NAMES order; joint_dofs: the dof of each joint).
    Pressing along it presses the pad into the object whatever the finger's posture, where
    "more flexion" would slide a thumb across a ball."""
    out: dict[str, np.ndarray] = {}
    jac = np.zeros((3, model.nv))
    for finger in fingers:
        pad = model.geom(f"{finger}_distal").id
        _, target = nearest_object_point(model, data, pad, object_geoms, 0.05)
        direction = np.zeros(len(JOINT_NAMES))
        if target is not None:
            _pad_motion(model, data, jac, finger, pad, target - data.geom_xpos[pad], joint_dofs,
                        direction)  # fmt: skip
        out[finger] = direction
    return out


def _pad_motion(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    jac: np.ndarray,
    finger: str,
    pad: int,
    toward: np.ndarray,
    joint_dofs: np.ndarray,
    out: np.ndarray,
    size: float = 1.0,
) -> None:
    """Write into `out` (20 entries, JOINT_NAMES order) the motion of the finger's four joints
    that moves its pad centre along `toward`: J^T u, scaled so its largest entry is `size`;
    nothing when `toward` or the motion vanishes."""
    length = float(np.linalg.norm(toward))
    if length <= 1e-9:
        return
    mujoco.mj_jac(model, data, jac, None, data.geom_xpos[pad], int(model.geom_bodyid[pad]))
    rows = [JOINT_NAMES.index(j) for j in (*flexion_joints(finger), abduction_joint(finger))]
    motion = jac[:, joint_dofs[rows]].T @ (toward / length)
    largest = float(np.abs(motion).max())
    if largest > 1e-12:
        out[rows] = size * motion / largest


def aperture_directions(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    digits: Sequence[str],
    opposing: Sequence[str],
    joint_dofs: np.ndarray,
) -> dict[str, np.ndarray]:
    """Per digit, the joint motion that moves its pad toward the centroid of the `opposing`
    digits' pads (closing the grasp's aperture; its negative opens it), J^T u scaled so its
    largest entry is 1. Unlike `press_directions` it does not depend on where the object is:
    a thumb above a book's top edge still opens away from the fingers, not upward."""
    jac = np.zeros((3, model.nv))
    centre = np.mean([data.geom_xpos[model.geom(f"{f}_distal").id] for f in opposing], axis=0)
    out: dict[str, np.ndarray] = {}
    for digit in digits:
        pad = model.geom(f"{digit}_distal").id
        direction = np.zeros(len(JOINT_NAMES))
        _pad_motion(model, data, jac, digit, pad, centre - data.geom_xpos[pad], joint_dofs,
                    direction)  # fmt: skip
        out[digit] = direction
    return out


def opposition_slides(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    shares: Mapping[str, float],
    object_geoms: np.ndarray,
    joint_dofs: np.ndarray,
    *,
    touching_m: float = 0.001,
) -> dict[str, np.ndarray]:
    """Per finger of an opposition grasp (shares: the grip share of each, the thumb's among
    them), the joint motion that slides its pad over the object toward opposition: toward
    where its contact normal points against the opposite side's (the thumb's against the
    share-weighted fingers', a finger's against the thumb's). Pads that meet a ball off its
    diameter (both above the equator: a wrist a few mm off, an estimate a few degrees off)
    squeeze it out of the pinch once the giver lets go; people re-grasp before they take the
    load. J^T t, t the normal's wanted direction projected onto the contact's tangent plane
    (its length the sine of the misalignment), scaled so its largest entry is |t|; zero for a
    pad not touching (within touching_m) or with nothing touching opposite it."""
    jac = np.zeros((3, model.nv))
    normals: dict[str, np.ndarray] = {}
    for finger in shares:
        pad = model.geom(f"{finger}_distal").id
        best, point = nearest_object_point(model, data, pad, object_geoms, 0.01)
        if point is None or best > touching_m:
            continue
        normal = outward_normal(model, data, pad, point)
        if np.any(normal):
            normals[finger] = normal
    out = {finger: np.zeros(len(JOINT_NAMES)) for finger in shares}
    fingers = [f for f in normals if f != "thumb"]
    if "thumb" not in normals or not fingers:
        return out
    weight = sum(shares[f] for f in fingers)
    opposite = {f: normals["thumb"] for f in fingers}
    opposite["thumb"] = sum(shares[f] * normals[f] for f in fingers) / weight
    for finger, normal in normals.items():
        wanted = -opposite[finger]
        tangent = wanted - float(wanted @ normal) * normal
        size = float(np.linalg.norm(tangent))
        if size < SLIDE_DEADBAND:
            continue
        pad = model.geom(f"{finger}_distal").id
        _pad_motion(model, data, jac, finger, pad, tangent, joint_dofs, out[finger], size)
    return out
