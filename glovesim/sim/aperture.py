"""The grip's aperture pre-shaped for a descending reach: the thumb opens past the glove's
posture while the hand comes down onto the object, and closes onto it once the hand is there.

People open their grip wider than the object while they reach for it and close it as the hand
arrives (Jeannerod, "The timing of natural prehension movements", J. Mot. Behav. 16, 1984: a
peak aperture some 20-30 mm past the object's size). A thumb already at its grasp posture over a
book's near cover lands on the book's top edge when the wrist is a few millimetres or degrees
off (a tracker's error, `evaluate --perturb`), and presses it down with 20-80 N.

`Preshape` does that for a run whose reach brings the hand in during the last `approach_s` of
the close (`[hand] approach`, or the approach the placement adds when the open hand would start
inside the object) and whose `[grip] preshape_deg` is above 0 (the book's 15; 0 elsewhere):
over the PRESHAPE_LEAD_S before the descent the thumb opens to preshape_deg past the glove's
posture, away from the grasp's other digits (`glovesim.sim.grip.aperture_directions`: away from
them, not from the object, so a thumb above the book still opens sideways), and stays open
during the descent; in the squeeze the grip loop closes it onto the object like any digit that
does not touch yet. While it closes, the arm's reach correction waits for it (`closing`: a
pre-shaped digit is not missing yet). Measured on the perturbed reference grid
(docs/hand-model.md): with the wider book, extension 27 -> 36 of 40 (10 or 20 degrees: 34).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mujoco
import numpy as np

from glovesim.sim.grip import GripController, aperture_directions
from glovesim.sim.reach import TOUCH_N

__all__ = ["PRESHAPE_LEAD_S", "Preshape"]

# The grip opens over this long before the descending reach starts.
PRESHAPE_LEAD_S = 0.3


class Preshape:
    """The pre-shaped digits' opening, written into the grip loop's offsets.

    preshape = Preshape(grip)
    preshape.update(model, data, snapshot.force, t, descent_s, joint_dofs)  # each close tick
    reach.update(..., closing=preshape.closing())
    """

    def __init__(self, grip: GripController, digits: Sequence[str] = ("thumb",)) -> None:
        self.grip = grip
        self.digits = tuple(digits)
        self.opposing = tuple(f for f in (*grip.fingers, *grip.support) if f not in self.digits)
        # The opening's joint motion per digit, taken where the digits are when it starts.
        self.directions: dict[str, np.ndarray] | None = None

    def reset(self) -> None:
        self.directions = None

    def update(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        force: Mapping[str, float],
        t: float,
        descent_s: float,
        joint_dofs: np.ndarray,
    ) -> None:
        """One tick of the close at time t (the descent starts at descent_s): open each
        pre-shaped digit that does not touch the object to its share of preshape_deg."""
        share = (t - (descent_s - PRESHAPE_LEAD_S)) / PRESHAPE_LEAD_S
        if share <= 0.0:
            return
        if self.directions is None:
            self.directions = aperture_directions(
                model, data, self.digits, self.opposing, joint_dofs
            )
        free = {d: v for d, v in self.directions.items() if force.get(d, 0.0) < TOUCH_N}
        self.grip.open_aperture(free, min(share, 1.0))

    def closing(self) -> tuple[str, ...]:
        """The pre-shaped digits still on the open side of the glove's posture (their offsets
        against the aperture's direction): they close on their own, the arm waits for them."""
        if self.directions is None:
            return ()
        return tuple(
            digit
            for digit, direction in self.directions.items()
            if float(self.grip.offset_deg @ direction) < 0.0
        )
