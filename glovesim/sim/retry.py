"""A grasp tried again: the hand that closed on the object with the wrong digit lets go, moves
and closes once more.

A lateral (key) pinch wants the key between the thumb pad and the radial side of the index. A
wrist a few millimetres off toward the ulnar side (a tracker's error, `evaluate --perturb`)
lets the closing middle finger meet the key first: the key ends on the index's ulnar side,
wedged between index and middle, the thumb pressing it into the gap. No force the grip loop can
set holds it there; with the wrist perturbed, every run in which the middle finger touched the
key before the hand-over failed (4 of 4; 20 subjects x seeds 1,2), and no successful run had
that touch. A person who feels the key under the wrong finger does not squeeze harder: the
hand opens, shifts and closes again while the giver still holds the key (a grasp corrected by
touch: Johansson and Flanagan, Nat. Rev. Neurosci. 10, 2009).

`GraspRetry` does that once per episode. While the hand closes and in the hand-over (the
squeeze), it watches the digits a grasp must not touch the object with (RETRY_DIGITS); on the
first squeeze tick after such a touch it starts the retry, and the episode's later phases wait
for it (`delay_s`):

  1. OPEN_S: the fingers go back to the glove's first (open) posture while the wrist retreats
     `retreat_mm` against the approach direction, off the key;
  2. SHIFT_S: the wrist moves `shift_mm` toward the radial side of the index (against the
     index's +y axis, the side the key should be on), the fingers still open;
  3. CLOSE_S: the wrist comes back in while the fingers close from the first posture to the
     last by a minimum-jerk profile (the grip loop only backs off);
  4. SETTLE_S: the squeeze goes on (the grip loop presses, the reach's correction on touch
     works) before the hand-over.

The shift stays for the rest of the episode. Measured on reference runs, 20 subjects x seeds,
`--perturb wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1`: lateral 30 -> 33 of 40 (seeds
1,2), 29 -> 33 (3,4), 24 -> 26 (5,6), only runs that retried changed; unperturbed runs never
retry (the 80 runs of seeds 1-4, and seeds 1,2 at the model's own 2 ms step). The retry is off
unless a scenario asks for it (`[grip] retry_shift_mm`; scenarios/lateral.toml: 20).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from glovesim.sim.phases import minimum_jerk
from glovesim.sim.reach import TOUCH_N

__all__ = ["CLOSE_S", "OPEN_S", "RETRY_DIGITS", "SETTLE_S", "SHIFT_S", "GraspRetry"]

# The digits that must not touch the object in a grasp that can retry, by grasp type.
RETRY_DIGITS: dict[str, tuple[str, ...]] = {"lateral": ("middle", "ring", "little")}
# The retry's stages, s (above): a person's re-grasp of a small object takes about a second.
OPEN_S = 0.3
SHIFT_S = 0.3
CLOSE_S = 0.5
SETTLE_S = 0.8


class GraspRetry:
    """The retry of one episode: what it watches, when it started, where it puts the wrist.

    retry = GraspRetry(("middle", "ring", "little"), shift_mm=20.0, retreat_mm=35.0)
    retry.watch(snapshot.force)                      # every tick of the close and the squeeze
    if retry.due:                                    # a squeeze tick
        retry.start(t, sideways, approach)           # unit vectors, world axes
    data.mocap_pos[mocap] += retry.offset_m(t)
    targets = retry.targets(t, first_frame, last_frame) if retry.busy(t) else ...
    """

    def __init__(
        self, wrong_digits: tuple[str, ...], *, shift_mm: float, retreat_mm: float
    ) -> None:
        if not (shift_mm > 0.0 and retreat_mm >= 0.0):
            raise ValueError("shift_mm must be > 0 and retreat_mm >= 0")
        self.wrong_digits = tuple(wrong_digits)
        self.shift_m = float(shift_mm) / 1000.0
        self.retreat_m = float(retreat_mm) / 1000.0
        self.reset()

    @property
    def duration_s(self) -> float:
        """From the start to the closed hand (open, shift, close)."""
        return OPEN_S + SHIFT_S + CLOSE_S

    @property
    def delay_s(self) -> float:
        """How much later the phases after the squeeze begin once the retry has started."""
        return self.duration_s + SETTLE_S

    def reset(self) -> None:
        self.wrong_touch = False
        self.start_s: float | None = None
        self._shift = np.zeros(3)
        self._retreat = np.zeros(3)

    @property
    def started(self) -> bool:
        return self.start_s is not None

    @property
    def due(self) -> bool:
        """A wrong digit has touched and the retry has not been tried yet."""
        return self.wrong_touch and self.start_s is None

    def watch(self, force: Mapping[str, float]) -> None:
        """One tick's normal forces on the object per digit (N): a wrong digit's touch makes
        the retry due (until it has started: one retry per episode)."""
        if self.start_s is None and not self.wrong_touch:
            self.wrong_touch = any(force.get(d, 0.0) >= TOUCH_N for d in self.wrong_digits)

    def start(self, t: float, sideways: np.ndarray, approach: np.ndarray) -> None:
        """Start at time t (s): the wrist will move `shift_mm` along `sideways` and retreat
        against `approach` (world vectors; normalised here, a zero approach retreats nowhere)."""
        if self.start_s is not None:
            raise RuntimeError("the retry has already started")
        self.start_s = float(t)
        self._shift = self.shift_m * _unit(sideways)
        self._retreat = -self.retreat_m * _unit(approach)

    def busy(self, t: float) -> bool:
        """The retry drives the fingers at time t (it has started and the hand has not closed)."""
        return self.start_s is not None and self.start_s <= t < self.start_s + self.duration_s

    def opening(self, t: float) -> bool:
        """At time t the hand is open (the retreat and the shift): the grip loop rests."""
        start = self.start_s
        return start is not None and start <= t < start + OPEN_S + SHIFT_S

    def offset_m(self, t: float) -> np.ndarray:
        """The retry's wrist offset at time t (world axes, m): zero before it starts."""
        if self.start_s is None:
            return np.zeros(3)
        tau = t - self.start_s
        out = minimum_jerk(tau / OPEN_S)
        sideways = minimum_jerk((tau - OPEN_S) / SHIFT_S)
        back_in = minimum_jerk((tau - OPEN_S - SHIFT_S) / CLOSE_S)
        return sideways * self._shift + (out - back_in) * self._retreat

    def targets(self, t: float, first: np.ndarray, last: np.ndarray) -> np.ndarray:
        """The fingers' targets at time t while busy (degrees): the glove's first posture while
        the hand is open, then closing to its last."""
        assert self.start_s is not None
        k = minimum_jerk((t - self.start_s - OPEN_S - SHIFT_S) / CLOSE_S)
        if k <= 0.0:
            return np.array(first, dtype=float)
        return first + k * (last - first)


def _unit(vector: np.ndarray) -> np.ndarray:
    vector = np.asarray(vector, dtype=float)
    length = float(np.linalg.norm(vector))
    return vector / length if length > 1e-9 else np.zeros(3)
