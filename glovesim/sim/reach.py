"""The reach corrected on touch: the arm brings the hand to the digits that miss the object.

A wrist placed a few millimetres or degrees off (a tracker's error: `evaluate --perturb`; or a
subject whose hand is not the one the pose was solved for) leaves some digits of the grasp
short of the object while others already touch it. The grip loop (glovesim.sim.grip) closes a
digit that does not touch by at most `max_offset_deg` past the glove's posture: a pinch whose
index lies 20-25 mm from the ball never reaches it, and at the hand-over the thumb alone pushes
the ball away. People do not leave it there. Touch signals from the fingertips start corrective
actions within about 0.1 s of contact (Johansson and Flanagan, "Coding and use of tactile
signals from the fingertips in object manipulation tasks", Nat. Rev. Neurosci. 10, 2009), and
a hand that meets an object with one digit moves on until the others arrive: the reach is
finished by touch, not only by sight.

`ReachCorrection` does that, once per control tick of the squeeze (the giver still holds the
object, or it still stands on the table): while at least one working digit of the grasp touches
the object and at least one does not, the wrist moves toward the missing digits (the mean of
the unit vectors from each missing pad to the object's nearest point) at `rate_m_s`, its total
correction within `max_m` of where the script puts it. The touching digits keep their force
through the grip loop as the hand moves. The correction stays for the rest of the episode (the
lift carries the hand from where it ended); it stops when every working digit touches, and it
never starts without a touch (a hand far from the object is not pulled onto it), except when
the digits have closed on each other beside the object: a pinch closed on air, whose pads
feel each other and nothing else, moves toward the object the same way (the mean of all the
working digits' directions) until one of them touches it.

Measured on reference runs with `--perturb wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1`
(20 subjects x seeds 1,2; docs/hand-model.md): precision 26 -> 37 of 40 and tripod 22 -> 35
with the squeeze at 1.2 s; unperturbed runs unchanged within a run or two.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from glovesim.sim.contacts import nearest_object_point

__all__ = ["TOUCH_N", "ReachCorrection"]

# A digit with at least this normal force on the object touches it.
TOUCH_N = 0.05
# How far a missing pad's nearest object point is looked for, m (farther: no direction).
_LOOK_M = 0.06


class ReachCorrection:
    """The wrist's correction (world axes, m) toward the digits that miss the object.

    reach = ReachCorrection(("thumb", "index"), rate_m_s=0.04, max_m=0.02)
    reach.update(model, data, snapshot.force, object_geoms, dt=0.01)   # each squeeze tick
    data.mocap_pos[mocap] = scripted_pos + reach.shift_m
    """

    def __init__(self, fingers: Sequence[str], *, rate_m_s: float, max_m: float) -> None:
        if not (rate_m_s >= 0.0 and max_m >= 0.0):
            raise ValueError("rate_m_s and max_m must be >= 0")
        self.fingers = tuple(fingers)
        self.rate_m_s = float(rate_m_s)
        self.max_m = float(max_m)
        self.shift_m = np.zeros(3)
        self._pads: dict[str, int] = {}

    def reset(self) -> None:
        self.shift_m = np.zeros(3)

    def direction(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        force: Mapping[str, float],
        object_geoms: np.ndarray,
        closing: Sequence[str] = (),
        self_force: Mapping[str, float] | None = None,
    ) -> np.ndarray:
        """The unit-mean direction toward the missing digits' nearest object points; zero when
        no digit touches or none misses. `closing`: digits still closing from an opened
        aperture (a pre-shaped thumb): not missing yet, and nothing moves while they close."""
        if any(force.get(f, 0.0) < TOUCH_N for f in closing):
            return np.zeros(3)
        missing = [f for f in self.fingers if force.get(f, 0.0) < TOUCH_N]
        if not missing:
            return np.zeros(3)
        if len(missing) == len(self.fingers):
            # Nothing touches the object: the hand moves only when its digits have closed on
            # each other beside it (a pinch closed on air: the pads feel each other, not it).
            pressing = [f for f in self.fingers if (self_force or {}).get(f, 0.0) >= TOUCH_N]
            if len(pressing) < 2:
                return np.zeros(3)
        move = np.zeros(3)
        for finger in missing:
            pad = self._pads.get(finger)
            if pad is None:
                pad = self._pads[finger] = model.geom(f"{finger}_distal").id
            _, point = nearest_object_point(model, data, pad, object_geoms, _LOOK_M)
            if point is None:
                continue
            gap = point - data.geom_xpos[pad]
            length = float(np.linalg.norm(gap))
            if length > 1e-9:
                move += gap / length
        return move / len(missing)

    def update(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        force: Mapping[str, float],
        object_geoms: np.ndarray,
        dt: float,
        closing: Sequence[str] = (),
        self_force: Mapping[str, float] | None = None,
    ) -> None:
        """One tick: the correction moves `rate_m_s * dt` along `direction`, within max_m."""
        if self.rate_m_s <= 0.0 or self.max_m <= 0.0:
            return
        move = self.direction(model, data, force, object_geoms, closing, self_force)
        if not np.any(move):
            return
        shifted = self.shift_m + self.rate_m_s * dt * move
        length = float(np.linalg.norm(shifted))
        if length > self.max_m:
            shifted *= self.max_m / length
        self.shift_m = shifted
