"""The phases of an episode, as data: what each stretch of a grasp does, and for how long.

A `Phase` names a stretch of an Episode (glovesim.sim.episode) and scripts it with callables:
which glove frame the fingers follow, the share of the scenario's squeeze added to it, what it
does to the world each tick (the wrist, the support, forces) and once when it begins.
`grasp_phases` builds the scenario's grasp (PHASES), `live_phases` teleoperation's:

  settle   the object rests on its support; the hand waits open at the approach pose, holding
           the glove's first frame
  close    the glove signal closes the hand: each frame's angles become the actuator targets at
           the frame's time (zero-order hold between frames, as a live glove would); with a
           [hand].approach the wrist starts that far short and arrives during its last
           approach_s (a hand that reaches while it shapes the grasp); a wrap's reach (during
           the settle) is finished by touch: it stops at the first touch, or carries on along
           the palm's normal during the close until one (`_wrap_reach`); with [phases]
           thumb_lag_s the thumb's close starts that much later and catches up with the
           fingers by the end of the close (`lagging_frame`: a wrap's fingers enclose the can
           before the thumb comes round it)
  squeeze  the grip force loop (glovesim.sim.grip) presses each working finger onto the
           object with its target force (or, [grip] mode = "squeeze", the scenario's fixed
           squeeze offsets ramp in on the flexion targets)
  release  the hand-over: a held object's weld softens 100-fold, so the object settles into
           the fingers' balance; the lift switches it off
  lift     the wrist rises lift_m (10 cm) in lift_s (1 s) along a minimum-jerk profile
  hold     the hand keeps still for hold_s (2 s)
  disturb  the disturbance test: gravity turned into +x, -x, +y, -y, +z, -z in turn,
           [success].disturbance_s each (DexGraspNet's test), the wrist still
  live     (teleoperation) never ends: the fingers hold the last command, the wrist and the
           object stay where the scenario puts them (a "held" object stays held)

A new phase is one more `Phase(name, duration_s, frame=..., squeeze=..., drive=..., enter=...)`
in `grasp_phases` (or in the `phases` an Episode is given); its rules read and write the
episode's state (episode.data, episode.mocap_start, episode.metrics, ...).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from glovesim.sim.hand import HOLD_TORQUESCALE, HOLD_TORQUESCALE_INDEX

if TYPE_CHECKING:
    from glovesim.sim.episode import Episode
    from glovesim.sim.scenario import Scenario

__all__ = [
    "CONTROL_DT",
    "DISTURBANCE_DIRECTIONS",
    "GIVER_FIRM_TURNING",
    "GIVER_RELAX_S",
    "LIVE_PHASE",
    "PHASES",
    "WRAP_REACH_ON_M",
    "WRAP_REACH_ON_M_S",
    "Phase",
    "grasp_phases",
    "lagging_frame",
    "live_phases",
    "minimum_jerk",
]

# Joint targets and the wrist are updated at 100 Hz, the DG5's rate: one engine tick.
CONTROL_DT = 0.01

PHASES: tuple[str, ...] = ("settle", "close", "squeeze", "release", "lift", "hold", "disturb")
# The disturbance test (DexGraspNet's): gravity turned into each of these world directions in
# turn, [success].disturbance_s each, with the hand holding still at the top of the lift.
DISTURBANCE_DIRECTIONS: np.ndarray = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
LIVE_PHASE = "live"
# A wrap's reach that arrives without touching carries on along the palm's normal this fast
# (m/s) and at most this far (m) during the close, until the hand touches (`_wrap_reach`).
# Measured with a perturbed wrist (docs/hand-model.md): the reach finished by touch holds 18
# of 40 power grasps instead of 12 (16 stopping at the first touch alone).
WRAP_REACH_ON_M_S = 0.08
WRAP_REACH_ON_M = 0.03
# The giver's hold against turning while the receiver's hand reaches and closes, per grasp: this
# many times the held weld's own rotational stiffness during the settle and the close, relaxing
# to it over the first GIVER_RELAX_S of the squeeze (`_giver_hold`). Measured on the lateral
# pinch (docs/hand-model.md): with the wrist perturbed 25 -> 28 of 40 (seeds 1, 2) and 24 -> 29
# (seeds 3, 4, not tuned on).
GIVER_FIRM_TURNING: dict[str, float] = {"lateral": 5.0}
GIVER_RELAX_S = 0.5


def minimum_jerk(tau: float) -> float:
    """The minimum-jerk profile from 0 to 1 over tau in [0, 1]: wrist reaches and lifts."""
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


FrameRule = Callable[["Episode", float], int]
ShareRule = Callable[["Episode", float], float]
DriveRule = Callable[["Episode", float], None]
EnterRule = Callable[["Episode"], None]


@dataclass(frozen=True)
class Phase:
    """One stretch of an episode. Every callable gets the episode and the tick's time t (s
    since the episode began; `episode.phase_start(name)` gives where a phase began).

    frame: which glove frame's targets the fingers follow (an index into setup.targets);
        None: they hold the last command (live).
    squeeze: the share (0..1) of the scenario's squeeze offsets added to those targets; None
        adds none.
    drive: what the phase does to the world each tick besides the fingers (the wrist's mocap
        body, forces), before the physics steps.
    enter: once, at the first tick of the phase (or when a tick passes it).
    thumb_frame: the frame the thumb's four joints follow instead of `frame`'s (a thumb that
        closes after the fingers: `lagging_frame`); None: the same frame as the fingers."""

    name: str
    duration_s: float
    frame: FrameRule | None = None
    squeeze: ShareRule | None = None
    drive: DriveRule | None = None
    enter: EnterRule | None = None
    thumb_frame: FrameRule | None = None


def _first_frame(episode: Episode, t: float) -> int:
    return 0


def _frame_due(episode: Episode, glove_t: float) -> int:
    """The frame due at glove time glove_t (zero-order hold: the latest frame whose time has
    come)."""
    due = int(np.searchsorted(episode.frame_t, glove_t, side="right")) - 1
    return max(due, 0)


def _glove_frame(episode: Episode, t: float) -> int:
    """The frame due at t, the glove's time counted from the start of the close."""
    return _frame_due(episode, t - episode.phase_start("close"))


def lagging_frame(lag_s: float, close_s: float) -> FrameRule:
    """A close's frame rule for a digit that starts lag_s after the glove and catches up with
    it at the end of the close: at close time tc it follows the glove frame due at
    max(tc - lag, 0) x close_s / (close_s - lag), so it waits lag_s at the glove's first
    posture and then makes the whole glove motion in the rest of the close (the lag is at most
    half the close: the digit moves at most twice the glove's speed).

    Measured on the power grasp (thumb_lag_s = 0.5, reference runs, 20 subjects;
    docs/hand-model.md): a thumb that closes with the fingers meets the free-standing can
    first, or at once with them, and its push (toward the fingers, opposite their hooked
    tips) tips or squeezes it out of the closing hand, the more so the lower the can's
    friction; closing it last, the fingers have the can against the palm when it arrives."""
    lag = min(max(lag_s, 0.0), 0.5 * close_s)

    def frame(episode: Episode, t: float) -> int:
        tc = t - episode.phase_start("close")
        glove_t = max(tc - lag, 0.0) * close_s / (close_s - lag) if close_s > 0 else tc
        return _frame_due(episode, glove_t)

    return frame


def _last_frame(episode: Episode, t: float) -> int:
    return len(episode.frame_t) - 1


def _squeeze_ramp(episode: Episode, t: float) -> float:
    squeeze_s = episode.scenario_phases.squeeze_s
    if squeeze_s > 0:
        return (t - episode.phase_start("squeeze")) / squeeze_s
    return 1.0


def _squeezed(episode: Episode, t: float) -> float:
    return 1.0


def _reach(episode: Episode, t: float) -> None:
    """The wrist travels in from the reach's start, arriving when the squeeze begins (or, for a
    reach before the close, when the close begins: `_wrap_reach`)."""
    _giver_hold(episode, t)
    if episode.setup.reach_before_close:
        _wrap_reach(episode, t)
        return
    if not episode.reaching:
        return
    approach_s = episode.approach_s
    reach_start = episode.phase_start("squeeze") - approach_s
    _reach_along(episode, (t - reach_start) / approach_s if approach_s > 0 else 1.0)


def _reach_along(episode: Episode, tau: float) -> None:
    """The wrist at the share `tau` of its reach, along the minimum-jerk path."""
    episode.data.mocap_pos[episode.mocap] = episode.mocap_start - episode.approach * (
        1.0 - minimum_jerk(tau)
    )


def _wrap_reach(episode: Episode, t: float) -> None:
    """A wrap's reach (the palm comes to the object before the fingers close on it), finished
    by touch. A wrist a few millimetres or degrees off (a tracker's error) puts the planned
    approach pose inside the can or short of it; a person's hand stops where it meets the can
    and moves on while it has not. So the wrist stops at the first touch (any part of the
    hand, `Episode.touches_object`) and stays there, that pose becoming the approach pose the
    lift starts from; a hand that arrives untouched carries on along its palm's normal at
    WRAP_REACH_ON_M_S during the close, at most WRAP_REACH_ON_M, until it touches. The can
    stands free on the table and tips over under about a newton at its middle: a reach driven
    on into it (the palm pressing 1-3 N) tilted or shoved it before the fingers closed."""
    if episode.reach_touched:
        return
    if t > 0.0 and episode.touches_object():
        episode.reach_touched = True
        episode.mocap_start = episode.data.mocap_pos[episode.mocap].copy()
        return
    settle_s = episode.phase_start("close")
    if t < settle_s:
        if episode.reaching:
            _reach_along(episode, t / settle_s if settle_s > 0 else 1.0)
        return
    if episode.reach_on_from is None:
        # The palm faces its frame's -z (docs/hand-model.md).
        palm = episode.data.xmat[episode.hand_root].reshape(3, 3)
        episode.reach_on_from = episode.mocap_start.copy()
        episode.reach_on_direction = -palm[:, 2].copy()
    shift = min(WRAP_REACH_ON_M_S * (t - settle_s), WRAP_REACH_ON_M)
    episode.mocap_start = episode.reach_on_from + shift * episode.reach_on_direction
    episode.data.mocap_pos[episode.mocap] = episode.mocap_start


def _at_approach_pose(episode: Episode, t: float) -> None:
    _giver_hold(episode, t)
    if episode.reaching:
        episode.data.mocap_pos[episode.mocap] = episode.mocap_start


def _giver_hold(episode: Episode, t: float) -> None:
    """How firmly the giver holds a held object against turning (GIVER_FIRM_TURNING, per
    grasp): firm while the receiver's hand reaches and closes, relaxing to the weld's own over
    the first GIVER_RELAX_S of the squeeze, as the receiver's grip rises (Mason and MacKenzie,
    Exp. Brain Res. 163, 2005: the giver's grip holds until the receiver's grip force starts to
    rise, then decays with it). Why: the weld's stiffness is an acceleration's, so it scales
    with the object's inertia; a 20 g key's weld resists turning with about 0.005 N m/rad, and a
    closing fingertip that brushes it with half a newton turned it 20-30 degrees in the giver's
    hand, the pinch then closing on a turned key. A giver's pinch holds a key far more firmly.
    Firm for the whole hand-over it fails the other way: the pads' imbalance is stored against
    the stiff hold and set free at the release (torquescale 10 throughout: 35 of 40 unperturbed
    lateral pinches held, 100: 18), so the hold relaxes before the giver lets go."""
    firm = GIVER_FIRM_TURNING.get(episode.scenario.grasp) if episode.scenario else None
    if firm is None or episode.hold_eq < 0:
        return
    if t < episode.phase_start("squeeze"):
        scale = firm
    else:
        relax_s = min(GIVER_RELAX_S, episode.scenario_phases.squeeze_s)
        tau = (t - episode.phase_start("squeeze")) / relax_s if relax_s > 0 else 1.0
        # Geometric, as the release's softening: equal ratios in equal times.
        scale = firm ** (1.0 - min(max(tau, 0.0), 1.0))
    episode.model.eq_data[episode.hold_eq, HOLD_TORQUESCALE_INDEX] = HOLD_TORQUESCALE * scale


def _start_release(episode: Episode) -> None:
    # Slip and rotation count from the moment the support begins to go.
    episode.metrics.release_rel = episode.object_state()[1]
    episode.metrics.release_quat = episode.object_quat()
    if episode.hold_eq < 0:
        episode.release_support()


def _hand_over(episode: Episode, t: float) -> None:
    """A giver lets go gradually (Mason and MacKenzie, "Grip forces when passing an object to a
    partner", Exp. Brain Res. 163, 2005: the giver's grip decays over a few hundred ms while
    the receiver's rises): the held object's weld softens from its time constant to 100 times
    it over the release phase, so the object settles into the fingers' own balance (which the
    grip loop keeps) instead of being dropped into it; the lift switches it off."""
    if episode.hold_eq < 0 or episode.released:
        return
    release_s = episode.scenario_phases.release_s
    tau = (t - episode.phase_start("release")) / release_s if release_s > 0 else 1.0
    base = episode.hold_solref[0]
    episode.model.eq_solref[episode.hold_eq, 0] = base * 100.0 ** min(max(tau, 0.0), 1.0)


def _start_lift(episode: Episode) -> None:
    episode.release_support()
    episode.metrics.mark_lift_start(episode.object_state())


def _lift(episode: Episode, t: float) -> None:
    """The wrist rises lift_m along a minimum-jerk profile (and stays up after it)."""
    phases = episode.scenario_phases
    rise = phases.lift_m * minimum_jerk((t - episode.phase_start("lift")) / phases.lift_s)
    episode.data.mocap_pos[episode.mocap] = episode.mocap_start + np.array([0.0, 0.0, rise])


def _start_disturbance(episode: Episode) -> None:
    """The end of the hold: the state the disturbance is measured from, the grasp's quality."""
    episode.metrics.mark_end_of_hold(episode)


def _disturb(episode: Episode, t: float) -> None:
    """Gravity turned into the next of DISTURBANCE_DIRECTIONS every disturbance_s, when the hand
    still touches the object; the wrist stays at the top of the lift."""
    _lift(episode, t)
    if not episode.metrics.end_parts:
        # Nothing touches the object at the end of the hold: there is no grasp to disturb, and
        # a turned gravity would only fling the loose object about.
        return
    assert episode.scenario is not None
    each = episode.scenario.success.disturbance_s
    turn = min(len(DISTURBANCE_DIRECTIONS) - 1, int((t - episode.phase_start("disturb")) / each))
    episode.model.opt.gravity[:] = episode.gravity_norm * DISTURBANCE_DIRECTIONS[turn]


def grasp_phases(scenario: Scenario, close_s: float) -> tuple[Phase, ...]:
    """The scripted grasp of a scenario (PHASES); the close lasts `close_s` (the glove trial)."""
    timing = scenario.phases
    held = {"frame": _last_frame, "squeeze": _squeezed}
    thumb = lagging_frame(timing.thumb_lag_s, close_s) if timing.thumb_lag_s > 0 else None
    return (
        Phase("settle", timing.settle_s, frame=_first_frame, drive=_reach),
        Phase("close", close_s, frame=_glove_frame, drive=_reach, thumb_frame=thumb),
        Phase("squeeze", timing.squeeze_s, _last_frame, _squeeze_ramp, drive=_at_approach_pose),
        Phase("release", timing.release_s, **held, drive=_hand_over, enter=_start_release),
        Phase("lift", timing.lift_s, **held, drive=_lift, enter=_start_lift),
        Phase("hold", timing.hold_s, **held, drive=_lift),
        Phase(
            "disturb",
            len(DISTURBANCE_DIRECTIONS) * scenario.success.disturbance_s,
            **held,
            drive=_disturb,
            enter=_start_disturbance,
        ),
    )


def live_phases() -> tuple[Phase, ...]:
    """Teleoperation: one phase that never ends, the fingers held at the last command."""
    return (Phase(LIVE_PHASE, math.inf),)
