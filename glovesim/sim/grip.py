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
Each working finger of the grasp (GRIP_FINGERS) gets a flexion offset (degrees, added to its
flexion joints' targets on top of the glove's posture):
  - not touching the object: the offset grows at `close_rate_deg_s` (the finger closes until
    it meets the object), up to `max_squeeze_deg`;
  - touching: the offset integrates the force error, `gain` x (target - normal force), so the
    finger presses with its target force; it may back off down to -`max_backoff_deg` when the
    posture alone already presses too hard (a glove posture a little inside the object).
Before the glove has finished closing the hand only the backing off acts (the force limit);
the squeeze starts with the squeeze phase.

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

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints

__all__ = [
    "GRIP_FINGERS",
    "GripController",
    "GripSettings",
]

# The fingers whose force the controller regulates, per grasp type; the others follow the glove.
GRIP_FINGERS: dict[str, tuple[str, ...]] = {
    "power": FINGERS,
    "precision": ("thumb", "index"),
    "lateral": ("thumb", "index"),
    # The thumb holds its posture: in this hand its flexion joints turn the pad across the
    # cover rather than onto it (docs/hand-model.md); the fingers press the book onto it.
    "extension": ("index", "middle", "ring", "little"),
    "tripod": ("thumb", "index", "middle"),
}

_OPPOSITION = frozenset({"precision", "lateral", "tripod", "extension"})


@dataclass(frozen=True)
class GripSettings:
    """safety_margin: grasp normal force over the slip limit (weight / friction).
    min_finger_n: least target force of a working finger, N. max_squeeze_deg / max_backoff_deg:
    bounds of a finger's offset. gain: deg per (N s). close_rate_deg_s: closing speed of a
    finger that does not touch yet."""

    safety_margin: float = 2.0
    min_finger_n: float = 0.5
    max_squeeze_deg: float = 20.0
    max_backoff_deg: float = 15.0
    gain: float = 3.0
    close_rate_deg_s: float = 40.0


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
        slip_limit = mass_kg * gravity / max(friction, 1e-3)
        self.total_target_n = self.settings.safety_margin * slip_limit
        shares = self._shares(grasp)
        self.target_n = {
            f: max(self.settings.min_finger_n, shares[f] * self.total_target_n)
            for f in self.fingers
        }
        self.offset_deg = dict.fromkeys(self.fingers, 0.0)
        self._rows = {
            f: np.array([JOINT_NAMES.index(j) for j in flexion_joints(f)]) for f in self.fingers
        }

    def _shares(self, grasp: str) -> dict[str, float]:
        fingers = [f for f in self.fingers if f != "thumb"]
        if grasp in _OPPOSITION and "thumb" in self.fingers and fingers:
            return {"thumb": 0.5, **{f: 0.5 / len(fingers) for f in fingers}}
        return {f: 1.0 / len(self.fingers) for f in self.fingers}

    def reset(self) -> None:
        self.offset_deg = dict.fromkeys(self.fingers, 0.0)

    def update(self, force: Mapping[str, float], dt: float, *, squeezing: bool) -> np.ndarray:
        """Advance the loop by `dt` with the measured normal force per finger (N); returns the
        flexion offsets (degrees, JOINT_NAMES order). `squeezing`: the glove has closed the hand,
        fingers may close past its posture (before, only backing off acts)."""
        s = self.settings
        high = s.max_squeeze_deg if squeezing else 0.0
        for finger in self.fingers:
            measured = float(force.get(finger, 0.0))
            if measured <= 0.0:
                rate = s.close_rate_deg_s if squeezing else 0.0
            else:
                rate = s.gain * (self.target_n[finger] - measured)
                if not squeezing:
                    rate = min(rate, 0.0)
            value = self.offset_deg[finger] + rate * dt
            self.offset_deg[finger] = float(np.clip(value, -s.max_backoff_deg, max(high, 0.0)))
            if not squeezing and self.offset_deg[finger] > 0.0:
                self.offset_deg[finger] = 0.0
        return self.vector()

    def vector(self) -> np.ndarray:
        """The current offsets on the flexion joints, degrees, JOINT_NAMES order."""
        out = np.zeros(len(JOINT_NAMES))
        for finger, rows in self._rows.items():
            out[rows] = self.offset_deg[finger]
        return out
