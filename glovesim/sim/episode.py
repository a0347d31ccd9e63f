"""One grasp episode, tick by tick: the engine under `glovesim run`, the gymnasium environment
and live teleoperation.

An Episode owns the MuJoCo state of one scenario setup (glovesim.sim.runner.prepare_scenario)
and advances it one control tick (CONTROL_DT, 10 ms: the DG5's 100 Hz) per `tick()`; the physics
steps inside a tick run inside MuJoCo (mj_step with nstep). Each tick:

  1. the phase machine moves on when the tick's time reaches the next phase's start (entering
     every phase it passes, in order);
  2. the fingers get their joint targets: the caller's (`tick(targets_deg)`), else the phase's
     script (`tick()`: the glove frame due now plus the phase's share of the squeeze);
     a non-finite target ends the episode as a failure and never reaches data.ctrl;
  3. the phase drives the world (wrist reach and lift, the support's release);
  4. the state is logged at the log rate, the physics steps run;
  5. the checks and the metrics: a new MuJoCo warning or a NaN ends the episode as a failure
     with its reason (never an exception); the deepest hand-object contact is kept.

Phases are data (`Phase`: name, duration and the callables that script it), built by
`grasp_phases` for a scenario and `live_phases` for teleoperation:

  settle   the object rests on its support; the hand waits open at the approach pose, holding
           the glove's first frame
  close    the glove signal closes the hand: each frame's angles become the actuator targets at
           the frame's time (zero-order hold between frames, as a live glove would); with a
           [hand].approach the wrist starts that far short and arrives during its last
           approach_s (a hand that reaches while it shapes the grasp)
  squeeze  the scenario's squeeze offsets ramp in on the flexion targets (a grasp closes a
           little past contact: a position servo pushes with kp x how far its target lies
           inside the object, so targets at the surface hold nothing)
  release  the support goes (a held object's weld is switched off); the fingers alone hold it
  lift     the wrist rises lift_m (10 cm) in lift_s (1 s) along a minimum-jerk profile
  hold     the hand keeps still for hold_s (2 s)
  live     (teleoperation) never ends: the fingers hold the last command, the wrist and the
           object stay where the scenario puts them (a "held" object stays held)

To add a phase, give `grasp_phases` one more `Phase(name, duration_s, frame=..., squeeze=...,
drive=..., enter=...)`; to add a metric, extend `Metrics` and `Episode._measure` (every tick)
or `Episode.result` (the end); success is judged in `judge` alone.

Metrics: success; lift of the object; its slip relative to the palm from the start of the lift
to the end; the deepest hand-object contact (from contact dist); hand-object contacts at the
end; simulated and wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints
from glovesim.sim.contacts import (
    DIGITS,
    ContactReader,
    ContactSnapshot,
    ferrari_canny,
    missing_contacts,
)
from glovesim.sim.grip import GripController, press_directions
from glovesim.sim.hand import (
    MOCAP_BODY,
    NOMINAL_HAND_LENGTH_M,
    OBJECT_BODY,
    OBJECT_HOLD,
    HandActuators,
    hand_qpos,
)

if TYPE_CHECKING:
    from glovesim.sim.scenario import Scenario, SuccessSection
    from glovesim.sources import GloveFrames

__all__ = [
    "CONTROL_DT",
    "LIVE_PHASE",
    "LOG_FPS",
    "PHASES",
    "Episode",
    "Metrics",
    "Phase",
    "RunLog",
    "RunResult",
    "ScenarioSetup",
    "grasp_phases",
    "judge",
    "live_phases",
    "minimum_jerk",
]

PHASES: tuple[str, ...] = ("settle", "close", "squeeze", "release", "lift", "hold", "disturb")
# The disturbance test (DexGraspNet's): gravity turned into each of these world directions in
# turn, [success].disturbance_s each, with the hand holding still at the top of the lift.
DISTURBANCE_DIRECTIONS: np.ndarray = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
# The grip loop's press directions change slowly: refreshed every this many ticks (50 ms).
_PRESS_DIRECTION_TICKS = 5
LIVE_PHASE = "live"
LOG_FPS = 30.0
# Joint targets and the wrist are updated at 100 Hz, the DG5's rate.
CONTROL_DT = 0.01
# A hand that starts deeper than this inside its object is a badly posed scenario.
INITIAL_OVERLAP_M = 0.001
# Phase boundaries are sums of durations: a tick this close to one belongs to the next phase.
_PHASE_EPS = 1e-9
_HAND_ROOT = "palm"


def minimum_jerk(tau: float) -> float:
    """The minimum-jerk profile from 0 to 1 over tau in [0, 1]: wrist reaches and lifts."""
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


@dataclass
class ScenarioSetup:
    """Everything a run needs, before the first step: the model, where things start, and the
    joint targets of every glove frame (degrees, JOINT_NAMES order).

    scenario is None only for a live session of the hand alone (teleop without a scenario)."""

    scenario: Scenario | None
    model: mujoco.MjModel
    frames: GloveFrames
    targets: np.ndarray
    method: str | None
    hand_length_m: float
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    # The reach: the wrist starts this far (world, m) short of hand_pos and arrives during the
    # last [hand].approach_s of the close (glovesim.sim.runner.place_wrist); None: the
    # scenario's [hand].approach scaled to the hand.
    approach: np.ndarray | None = None
    # The reach ends before the glove starts closing (during the settle: a wrapping hand's
    # palm comes to the object before its fingers close on it) instead of with the close.
    reach_before_close: bool = False

    def __post_init__(self) -> None:
        # What the episodes change on the shared model and put back at every reset: gravity
        # (the disturbance test turns it) and the held object's weld (the hand-over softens
        # it), as the model was built.
        self.gravity = self.model.opt.gravity.copy()
        self.eq_solref = self.model.eq_solref.copy()


@dataclass
class RunLog:
    """States at a video frame rate, for pictures and videos (glovesim.sim.render).

    qpos: (T, nq); reference_qpos: (T, nq) with the hand at the reference posture where the
    source has one, else None; mocap_pos / mocap_quat: (T, nmocap, 3|4); phase: per frame."""

    fps: float
    time: np.ndarray
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    reference_qpos: np.ndarray | None
    phase: list[str]


@dataclass
class RunResult:
    scenario: str
    path: str | None
    grasp: str
    source: str
    method: str | None
    success: bool
    reason: str
    lift_m: float
    slip_mm: float
    max_penetration_mm: float
    contacts: int
    sim_time_s: float
    wall_time_s: float
    steps: int
    setup_s: float = 0.0
    timestep_s: float = 0.0
    phase_times: dict[str, float] = field(default_factory=dict)
    log: RunLog | None = None
    model: mujoco.MjModel | None = None
    # The grasp (glovesim.sim.contacts): digits touching the object at the end of the hold;
    # the fraction of the hold's ticks with all the grasp's required contacts; the median
    # normal force per digit during the hold, their sum, and the sum over the object's weight;
    # the object's turn in the palm from the release to the end of the hold; how far the
    # disturbance test moved it in the palm (NaN without the test); the Ferrari-Canny epsilon
    # of the contacts at the end of the hold.
    fingers_in_contact: tuple[str, ...] = ()
    contact_fraction: float = 0.0
    normal_force_n: dict[str, float] = field(default_factory=dict)
    total_normal_force_n: float = 0.0
    force_per_weight: float = math.nan
    rotation_deg: float = math.nan
    disturbance_mm: float = math.nan
    epsilon: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated time over the whole wall time (setup included)."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    @property
    def loop_realtime_factor(self) -> float:
        """Simulated time over the wall time of the phases alone (setup excluded)."""
        loop = self.wall_time_s - self.setup_s
        return self.sim_time_s / loop if loop > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        def num(value: float, digits: int) -> float | None:
            return round(float(value), digits) if math.isfinite(value) else None

        return {
            "scenario": self.scenario,
            "path": self.path,
            "grasp": self.grasp,
            "source": self.source,
            "method": self.method,
            "success": self.success,
            "reason": self.reason,
            "lift_m": num(self.lift_m, 4),
            "slip_mm": num(self.slip_mm, 2),
            "max_penetration_mm": num(self.max_penetration_mm, 3),
            "contacts": self.contacts,
            "sim_time_s": num(self.sim_time_s, 3),
            "wall_time_s": num(self.wall_time_s, 3),
            "realtime_factor": num(self.realtime_factor, 1),
            "setup_s": num(self.setup_s, 3),
            "loop_realtime_factor": num(self.loop_realtime_factor, 1),
            "steps": self.steps,
            "timestep_s": self.timestep_s,
            "phase_times_s": {k: round(v, 3) for k, v in self.phase_times.items()},
            "fingers_in_contact": " ".join(self.fingers_in_contact),
            "contact_fraction": num(self.contact_fraction, 3),
            **{f"force_{digit}_n": num(self.normal_force_n.get(digit, 0.0), 3) for digit in DIGITS},
            "total_normal_force_n": num(self.total_normal_force_n, 3),
            "force_per_weight": num(self.force_per_weight, 2),
            "rotation_deg": num(self.rotation_deg, 2),
            "disturbance_mm": num(self.disturbance_mm, 2),
            "epsilon": num(self.epsilon, 4),
        }


# --- phases ------------------------------------------------------------------------------------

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
    enter: once, at the first tick of the phase (or when a tick passes it)."""

    name: str
    duration_s: float
    frame: FrameRule | None = None
    squeeze: ShareRule | None = None
    drive: DriveRule | None = None
    enter: EnterRule | None = None


def _first_frame(episode: Episode, t: float) -> int:
    return 0


def _glove_frame(episode: Episode, t: float) -> int:
    """The frame due at t (zero-order hold: the latest frame whose time has come)."""
    tc = t - episode.phase_start("close")
    due = int(np.searchsorted(episode.frame_t, tc, side="right")) - 1
    return max(due, 0)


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
    reach before the close, when the close begins)."""
    if not episode.reaching:
        return
    if episode.setup.reach_before_close:
        settle_s = episode.phase_start("close")
        tau = t / settle_s if settle_s > 0 else 1.0
    else:
        approach_s = episode.approach_s
        reach_start = episode.phase_start("squeeze") - approach_s
        tau = (t - reach_start) / approach_s if approach_s > 0 else 1.0
    episode.data.mocap_pos[episode.mocap] = episode.mocap_start - episode.approach * (
        1.0 - minimum_jerk(tau)
    )


def _at_approach_pose(episode: Episode, t: float) -> None:
    if episode.reaching:
        episode.data.mocap_pos[episode.mocap] = episode.mocap_start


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
    """Gravity turned into the next of DISTURBANCE_DIRECTIONS every disturbance_s; the wrist
    stays at the top of the lift."""
    _lift(episode, t)
    assert episode.scenario is not None
    each = episode.scenario.success.disturbance_s
    turn = min(len(DISTURBANCE_DIRECTIONS) - 1, int((t - episode.phase_start("disturb")) / each))
    episode.model.opt.gravity[:] = episode.gravity_norm * DISTURBANCE_DIRECTIONS[turn]


def grasp_phases(scenario: Scenario, close_s: float) -> tuple[Phase, ...]:
    """The scripted grasp of a scenario (PHASES); the close lasts `close_s` (the glove trial)."""
    timing = scenario.phases
    return (
        Phase("settle", timing.settle_s, frame=_first_frame, drive=_reach),
        Phase("close", close_s, frame=_glove_frame, drive=_reach),
        Phase("squeeze", timing.squeeze_s, _last_frame, _squeeze_ramp, _at_approach_pose),
        Phase("release", timing.release_s, _last_frame, _squeezed, _hand_over, _start_release),
        Phase("lift", timing.lift_s, _last_frame, _squeezed, _lift, _start_lift),
        Phase("hold", timing.hold_s, _last_frame, _squeezed, _lift),
        Phase(
            "disturb",
            len(DISTURBANCE_DIRECTIONS) * scenario.success.disturbance_s,
            _last_frame,
            _squeezed,
            _disturb,
            _start_disturbance,
        ),
    )


def live_phases() -> tuple[Phase, ...]:
    """Teleoperation: one phase that never ends, the fingers held at the last command."""
    return (Phase(LIVE_PHASE, math.inf),)


# --- metrics -----------------------------------------------------------------------------------


@dataclass
class Metrics:
    """What an episode measures while it runs (Episode._measure, every tick)."""

    max_penetration_m: float = 0.0
    lift_start_pos: np.ndarray | None = None  # the object's centre when the lift began (world)
    lift_start_rel: np.ndarray | None = None  # ... and in the palm's frame
    release_rel: np.ndarray | None = None  # the object in the palm's frame at the release
    release_quat: np.ndarray | None = None  # ... and its orientation there
    hold_ticks: int = 0
    hold_complete: int = 0  # hold ticks with every contact the grasp requires
    hold_forces: list[list[float]] = field(default_factory=list)  # per tick, DIGITS order
    end_of_hold: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # world, palm, quat
    end_parts: tuple[str, ...] = ()  # the touching parts at the end of the hold
    epsilon: float = 0.0
    disturbance_m: float = math.nan

    def mark_lift_start(self, state: tuple[np.ndarray, np.ndarray]) -> None:
        self.lift_start_pos, self.lift_start_rel = state

    def mark_end_of_hold(self, episode: Episode) -> None:
        if self.end_of_hold is not None:
            return
        pos, rel = episode.object_state()
        self.end_of_hold = (pos, rel, episode.object_quat())
        snapshot = episode.read_contacts(geometry=True)
        self.end_parts = tuple(sorted(snapshot.parts))
        self.epsilon = ferrari_canny(
            snapshot.points,
            snapshot.normals,
            episode.data.xipos[episode.object],
            episode.contact_reader.friction,
            episode.object_length,
        )
        self.disturbance_m = 0.0


def judge(
    criteria: SuccessSection,
    *,
    contacts: int,
    lift_m: float,
    slip_mm: float,
    max_penetration_mm: float,
    grasp: str | None = None,
    contact_fraction: float = 1.0,
    end_parts: Sequence[str] = (),
    rotation_deg: float = 0.0,
    disturbance_mm: float = math.nan,
) -> str:
    """Every failed criterion of a finished grasp, "; "-joined ("" when it succeeded)."""
    problems = []
    if contacts == 0:
        problems.append("the object is not touching the hand")
    if grasp is not None and contact_fraction < criteria.min_contact_fraction:
        missing = missing_contacts(grasp, end_parts)
        problems.append(
            f"the grasp's contacts in {contact_fraction:.0%} of the hold "
            f"< {criteria.min_contact_fraction:.0%}"
            + (f" (missing at its end: {', '.join(missing)})" if missing else "")
        )
    if rotation_deg > criteria.max_rotation_deg:
        problems.append(f"turned {rotation_deg:.0f} deg > {criteria.max_rotation_deg:.0f} deg")
    if disturbance_mm > criteria.max_disturbance_mm:
        problems.append(
            f"the disturbance moved it {disturbance_mm:.0f} mm > "
            f"{criteria.max_disturbance_mm:.0f} mm"
        )
    if lift_m < criteria.min_lift_m:
        problems.append(f"lifted {lift_m * 100:.1f} cm < {criteria.min_lift_m * 100:.1f} cm")
    if slip_mm > criteria.max_slip_mm:
        problems.append(f"slipped {slip_mm:.1f} mm > {criteria.max_slip_mm:.1f} mm")
    if max_penetration_mm > criteria.max_penetration_mm:
        problems.append(
            f"penetration {max_penetration_mm:.2f} mm > {criteria.max_penetration_mm:.2f} mm"
        )
    return "; ".join(problems)


def _squeeze_vector(scenario: Scenario | None) -> np.ndarray:
    offsets = np.zeros(len(JOINT_NAMES))
    if scenario is None:
        return offsets
    for finger in FINGERS:
        for joint in flexion_joints(finger):
            offsets[JOINT_NAMES.index(joint)] = scenario.squeeze.degrees[finger]
    return offsets


def _warning_names(data: mujoco.MjData, before: np.ndarray) -> str:
    counts = data.warning.number
    names = [
        mujoco.mjtWarning(index).name.removeprefix("mjWARN_")
        for index in range(len(counts))
        if counts[index] > before[index]
    ]
    return ", ".join(names) or "unknown"


def _body_geoms(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Mask over geoms of `root` and its descendants."""
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        inside[b] = a == root
    return inside[model.geom_bodyid]


# --- the episode -------------------------------------------------------------------------------


class Episode:
    """One episode of a scenario setup, advanced a control tick at a time.

    setup: from glovesim.sim.runner.prepare_scenario (or prepare_live).
    log_fps: states kept for pictures and videos at about this rate; None keeps none (fastest).
    configure: may change the compiled model before the episode (benchmarks, tests).
    live: teleoperation: `live_phases()` instead of the scenario's grasp; never done unless it
        fails. phases: any other schedule (default: `grasp_phases` of the setup's scenario).

        episode = Episode(prepare_scenario(scenario))
        episode.reset()
        while not episode.done:
            episode.tick()           # the scenario's own fingers; tick(targets_deg) for yours
        result = episode.result()    # a RunResult, as `glovesim run` prints it
    """

    def __init__(
        self,
        setup: ScenarioSetup,
        *,
        log_fps: float | None = LOG_FPS,
        configure: Callable[[mujoco.MjModel], None] | None = None,
        live: bool = False,
        phases: Sequence[Phase] | None = None,
    ) -> None:
        self._created = time.perf_counter()
        self.setup = setup
        scenario = setup.scenario
        if scenario is None and not live:
            raise ValueError("an episode without a scenario can only be live")
        self.scenario = scenario
        model = setup.model
        if scenario is not None and scenario.physics.timestep_s is not None:
            # The scenario's step (a setup may be shared between runs: setting it is idempotent).
            model.opt.timestep = scenario.physics.timestep_s
        if configure is not None:
            configure(model)
        self.model = model
        self.data = mujoco.MjData(model)
        self.actuators = HandActuators(model)
        self.dt = float(model.opt.timestep)
        # Controls change at the glove's rate, not every physics step: one Python tick per
        # CONTROL_DT, the steps in between run inside MuJoCo (mj_step with nstep).
        self.substeps = max(1, round(CONTROL_DT / self.dt))
        self.tick_s = self.substeps * self.dt

        self.frame_t = np.asarray(setup.frames.t, dtype=float)
        self.targets = np.asarray(setup.targets, dtype=float)
        self.squeeze = _squeeze_vector(scenario)
        self.close_s = float(self.frame_t[-1]) + self.dt
        if phases is None:
            phases = live_phases() if live else grasp_phases(scenario, self.close_s)
        self.phases: tuple[Phase, ...] = tuple(phases)
        if not self.phases:
            raise ValueError("an episode needs at least one phase")
        self.live = live
        self._starts: dict[str, float] = {}
        clock = 0.0
        for phase in self.phases:
            self._starts[phase.name] = clock
            clock += phase.duration_s
        self.duration_s = clock
        self.total_ticks: int | None = (
            math.ceil(clock / self.tick_s) if math.isfinite(clock) else None
        )

        hand_root = model.body(_HAND_ROOT).id
        self.hand_root = hand_root
        self.hand_root_qpos = int(model.jnt_qposadr[model.body_jntadr[hand_root]])
        self.object = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        self.hand_geom = _body_geoms(model, hand_root)
        self.object_geom = (
            model.geom_bodyid == self.object if self.object >= 0 else np.zeros(model.ngeom, bool)
        )
        self.mocap = int(model.body_mocapid[model.body(MOCAP_BODY).id])
        self.hold_eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OBJECT_HOLD)
        # The hand-over softens the held object's weld: every episode starts from the model's.
        self.hold_solref = setup.eq_solref[self.hold_eq].copy() if self.hold_eq >= 0 else None
        hand_scale = setup.hand_length_m / NOMINAL_HAND_LENGTH_M
        if scenario is None or live:
            self.approach = np.zeros(3)
        elif setup.approach is not None:
            self.approach = np.asarray(setup.approach, dtype=float)
        else:
            self.approach = hand_scale * np.asarray(scenario.hand.approach)
        self.approach_s = 0.0 if scenario is None else min(scenario.hand.approach_s, self.close_s)
        self.reaching = bool(np.any(self.approach))
        self.joint_qpos = model.jnt_qposadr[[model.joint(name).id for name in JOINT_NAMES]]
        joint_range = model.jnt_range[[model.joint(name).id for name in JOINT_NAMES]]
        reference = setup.frames.reference
        self._reference_rad = (
            None
            if reference is None
            else np.clip(np.radians(reference), joint_range[:, 0], joint_range[:, 1])
        )
        self._log_fps = log_fps
        # Contacts, the grip force loop and the disturbance's gravity (glovesim.sim.contacts,
        # glovesim.sim.grip): only for a scripted grasp of an object.
        self.gravity = setup.gravity.copy()
        self.gravity_norm = float(np.linalg.norm(self.gravity))
        self.contact_reader = ContactReader(model) if self.object >= 0 else None
        self.object_length = (
            float(model.geom_rbound[self.object_geom].max()) if self.object >= 0 else 0.0
        )
        self.object_weight_n = (
            float(model.body_subtreemass[self.object]) * self.gravity_norm
            if self.object >= 0
            else 0.0
        )
        self._object_geom_ids = np.flatnonzero(self.object_geom)
        self._joint_dofs = model.jnt_dofadr[[model.joint(name).id for name in JOINT_NAMES]]
        self.grip: GripController | None = None
        if (
            scenario is not None
            and not live
            and self.contact_reader is not None
            and scenario.grip.mode == "force"
        ):
            # The loop feels the model's mass and friction: a perturbed object is held as a
            # person would hold it.
            self.grip = GripController(
                scenario.grasp,
                mass_kg=float(model.body_subtreemass[self.object]),
                friction=self.contact_reader.friction,
                gravity=self.gravity_norm,
                settings=scenario.grip,
                fingers=scenario.grip.fingers,
            )
        self._press: dict[str, np.ndarray] = {}
        self._snapshot = ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        self.reset()

    # --- state --------------------------------------------------------------------------------

    @property
    def scenario_phases(self) -> Any:
        """The scenario's [phases] timings (glovesim.sim.scenario.PhaseSection)."""
        assert self.scenario is not None
        return self.scenario.phases

    @property
    def time_s(self) -> float:
        """The time of the coming tick, s since the episode began (settle included)."""
        # As ticks x substeps x dt, in that order: phase boundaries are compared with it.
        return self.ticks * self.substeps * self.dt

    @property
    def phase(self) -> str:
        """The phase of the last tick (the first phase before any)."""
        return self.phases[self._phase_index].name

    @property
    def done(self) -> bool:
        """The episode is over: it failed, or ran all its phases."""
        return bool(self.failure) or (
            self.total_ticks is not None and self.ticks >= self.total_ticks
        )

    def phase_start(self, name: str) -> float:
        """When the phase `name` begins, s since the episode began."""
        return self._starts[name]

    @property
    def phase_times(self) -> dict[str, float]:
        return dict(self._starts)

    def phase_at(self, t: float) -> str:
        """The phase a tick at time t belongs to."""
        return self.phases[self._phase_index_at(t, 0)].name

    def _phase_index_at(self, t: float, index: int) -> int:
        while index + 1 < len(self.phases) and t >= self._starts[self.phases[index + 1].name] - (
            _PHASE_EPS
        ):
            index += 1
        return index

    def reset(self, wrist_offset_m: Sequence[float] | None = None) -> None:
        """Back to the start: the hand in the glove's first posture (so the fingers do not swing
        in from flat) at the approach pose, moved by `wrist_offset_m` (world axes, m) where
        given; with a [hand].approach the wrist starts that far short of it. The engine draws
        nothing at random: randomness lives in the setup (the source's seed) and the caller."""
        model, data = self.model, self.data
        # The disturbance test turns gravity: every episode starts with the model's own.
        model.opt.gravity[:] = self.gravity
        if self.hold_solref is not None:
            model.eq_solref[self.hold_eq] = self.hold_solref
        mujoco.mj_resetData(model, data)
        first = dict(zip(JOINT_NAMES, self.targets[0], strict=True))
        hand_qpos(model, data.qpos, first)
        self.actuators.apply_vector(data, self.targets[0])
        if wrist_offset_m is not None:
            offset = np.asarray(wrist_offset_m, dtype=float)
            data.mocap_pos[self.mocap] += offset
            data.qpos[self.hand_root_qpos : self.hand_root_qpos + 3] += offset
        mujoco.mj_forward(model, data)
        # mocap_start: the approach pose, where the lift begins.
        self.mocap_start = data.mocap_pos[self.mocap].copy()
        if self.reaching:
            data.mocap_pos[self.mocap] = self.mocap_start - self.approach
            data.qpos[self.hand_root_qpos : self.hand_root_qpos + 3] -= self.approach
            mujoco.mj_forward(model, data)
        self.command = np.array(self.targets[0], dtype=float)
        self.frame_index = 0
        self.ticks = 0
        self.steps = 0
        self.failure = ""
        self.released = False
        self.metrics = Metrics()
        if self.grip is not None:
            self.grip.reset()
        self._press = {}
        self._snapshot = ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        self._phase_index = 0
        self._warnings_before = data.warning.number.copy()
        self._warnings_total = int(self._warnings_before.sum())
        self._log: dict[str, list[Any]] = {
            k: [] for k in ("time", "qpos", "ref", "mocap_pos", "mocap_quat", "phase")
        }
        self._logging = self._log_fps is not None and self._log_fps > 0
        self._log_every = (
            max(1, round(1.0 / (self._log_fps * self.substeps * self.dt))) if self._logging else 0
        )
        self._wall_start = time.perf_counter()
        enter = self.phases[0].enter
        if enter is not None:
            enter(self)
        if self.object >= 0:
            initial = self._deepest()
            if initial > INITIAL_OVERLAP_M:
                self.failure = (
                    f"the open hand overlaps the object by {initial * 1000:.1f} mm at the "
                    "approach pose ([hand].offset)"
                )

    # --- commands -----------------------------------------------------------------------------

    def _coming_phase(self) -> Phase:
        return self.phases[self._phase_index_at(self.time_s, self._phase_index)]

    def scripted_targets(self) -> np.ndarray:
        """The joint targets (degrees) the phase's script gives the coming tick: the glove frame
        due plus its share of the squeeze; the held command in a live phase."""
        phase = self._coming_phase()
        t = self.time_s
        if phase.frame is None:
            return self.command.copy()
        base = self.targets[phase.frame(self, t)]
        if self.grip is not None:
            return base + self.grip.offset_deg
        if phase.squeeze is None:
            return base.copy()
        return base + phase.squeeze(self, t) * self.squeeze

    def squeeze_offsets(self) -> np.ndarray:
        """What the coming tick's script adds to the glove's targets (degrees per joint): the
        grip force loop's offsets, or the scenario's fixed squeeze; for a caller that replaces
        the glove but keeps the grip (glovesim.envs.policies)."""
        if self.grip is not None:
            return self.grip.offset_deg.copy()
        phase = self._coming_phase()
        if phase.squeeze is None:
            return np.zeros(len(JOINT_NAMES))
        return phase.squeeze(self, self.time_s) * self.squeeze

    def _update_grip(self, phase: Phase) -> None:
        """One step of the grip force loop on the contacts the last tick left, for the coming
        tick (so `scripted_targets` before a tick is what the tick's own script uses). It
        presses once the glove has closed the hand (phases that squeeze); before, it only backs
        off."""
        if self.grip is None:
            return
        if not self._press or self.ticks % _PRESS_DIRECTION_TICKS == 0:
            self._press = press_directions(
                self.model, self.data, self.grip.fingers, self._object_geom_ids, self._joint_dofs
            )
        self.grip.update(
            self._snapshot.force,
            self._press,
            self.tick_s,
            squeezing=phase.squeeze is not None,
            self_force=self._snapshot.self_force,
        )

    def set_command(self, targets_deg: np.ndarray) -> bool:
        """Write joint targets (degrees, JOINT_NAMES order) to the actuators now, between ticks
        (live teleoperation: a frame reaches data.ctrl as soon as it arrives). A non-finite
        target is refused (False), the actuators keep the last command."""
        targets = np.asarray(targets_deg, dtype=float)
        if targets.shape != (len(JOINT_NAMES),):
            raise ValueError(f"targets must have shape ({len(JOINT_NAMES)},), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            return False
        self.command = targets.copy()
        self.actuators.apply_vector(self.data, targets)
        return True

    def release_support(self) -> None:
        """Switch off a held object's weld (once)."""
        if not self.released:
            self.released = True
            if self.hold_eq >= 0:
                self.data.eq_active[self.hold_eq] = 0

    # --- the tick -----------------------------------------------------------------------------

    def tick(self, targets_deg: np.ndarray | None = None) -> bool:
        """Advance one control tick. targets_deg: the 20 joint targets (degrees, JOINT_NAMES
        order) for this tick, clipped to the actuators' ranges; None: the phase's script.
        Returns False once the episode is over (done), True while it goes on."""
        if self.done:
            return False
        model, data = self.model, self.data
        t = self.time_s
        index = self._phase_index_at(t, self._phase_index)
        while self._phase_index < index:
            self._phase_index += 1
            enter = self.phases[self._phase_index].enter
            if enter is not None:
                enter(self)
        phase = self.phases[index]
        if phase.frame is not None:
            self.frame_index = phase.frame(self, t)
        if targets_deg is None:
            command = self.scripted_targets()
        else:
            command = np.asarray(targets_deg, dtype=float)
            if command.shape != (len(JOINT_NAMES),):
                raise ValueError(
                    f"targets must have shape ({len(JOINT_NAMES)},), got {command.shape}"
                )
        if not np.all(np.isfinite(command)):
            self.failure = f"non-finite joint target at t={t:.3f} s"
            return False
        self.command = command
        self.actuators.apply_vector(data, command)
        if phase.drive is not None:
            phase.drive(self, t)
        if self._logging and self.ticks % self._log_every == 0:
            self._log_state(t, phase.name)

        mujoco.mj_step(model, data, nstep=self.substeps)

        if data.warning.number.sum() > self._warnings_total:
            names = _warning_names(data, self._warnings_before)
            self.failure = f"unstable at t={t:.2f} s: MuJoCo warning {names}"
            return False
        if not np.all(np.isfinite(data.qpos)):
            self.failure = f"NaN in the state at t={t:.2f} s"
            return False
        self.ticks += 1
        self.steps += self.substeps
        self._measure()
        return not self.done

    def run_to_end(self, *, setup_s: float = 0.0) -> RunResult:
        """Tick the phases' own script to the end; the result (see `result`)."""
        while self.tick():
            pass
        return self.result(setup_s=setup_s)

    def _measure(self) -> None:
        """The metrics kept while the episode runs (after every tick)."""
        metrics = self.metrics
        if self.contact_reader is None:
            metrics.max_penetration_m = max(metrics.max_penetration_m, self._deepest())
            return
        snapshot = self._snapshot = self.contact_reader.read(self.data)
        metrics.max_penetration_m = max(metrics.max_penetration_m, snapshot.deepest)
        phase = self.phase
        if phase == "hold" and self.scenario is not None:
            metrics.hold_ticks += 1
            metrics.hold_complete += not missing_contacts(self.scenario.grasp, snapshot.parts)
            metrics.hold_forces.append([snapshot.force[d] for d in DIGITS])
        elif phase == "disturb" and metrics.end_of_hold is not None:
            moved = self.object_state()[1] - metrics.end_of_hold[1]
            metrics.disturbance_m = max(metrics.disturbance_m, float(np.linalg.norm(moved)))
        if not self.done:
            self._update_grip(self._coming_phase())

    def read_contacts(self, *, geometry: bool = False) -> ContactSnapshot:
        """The hand-object contacts now (glovesim.sim.contacts.ContactReader.read)."""
        if self.contact_reader is None:
            return ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        return self.contact_reader.read(self.data, geometry=geometry)

    def _log_state(self, t: float, phase: str) -> None:
        log, data = self._log, self.data
        log["time"].append(t)
        log["qpos"].append(data.qpos.copy())
        log["mocap_pos"].append(data.mocap_pos.copy())
        log["mocap_quat"].append(data.mocap_quat.copy())
        log["phase"].append(phase)
        if self._reference_rad is not None:
            row = data.qpos.copy()
            row[self.joint_qpos] = self._reference_rad[self.frame_index]
            log["ref"].append(row)

    def stop_logging(self) -> None:
        """Keep the log so far but add nothing more (a bounded recording)."""
        self._logging = False

    # --- measurements ---------------------------------------------------------------------------

    def _pair_mask(self) -> np.ndarray:
        ncon = self.data.ncon
        geoms = self.data.contact.geom[:ncon]
        hand, obj = self.hand_geom, self.object_geom
        return (hand[geoms[:, 0]] & obj[geoms[:, 1]]) | (hand[geoms[:, 1]] & obj[geoms[:, 0]])

    def _deepest(self) -> float:
        """Deepest hand-object penetration now (m, >= 0)."""
        if not self.data.ncon:
            return 0.0
        pair = self._pair_mask()
        if not pair.any():
            return 0.0
        return max(0.0, -float(self.data.contact.dist[: self.data.ncon][pair].min()))

    def contacts(self) -> int:
        """How many contacts join the hand and the object now."""
        if not self.data.ncon:
            return 0
        return int(self._pair_mask().sum())

    def object_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's centre in the world, and in the palm's frame."""
        data = self.data
        pos = data.xpos[self.object].copy()
        palm = data.xmat[self.hand_root].reshape(3, 3)
        rel = palm.T @ (pos - data.xpos[self.hand_root])
        return pos, rel

    def object_quat(self) -> np.ndarray:
        """The object's orientation in the palm's frame (w, x, y, z)."""
        inverse = np.zeros(4)
        mujoco.mju_negQuat(inverse, self.data.xquat[self.hand_root])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, inverse, self.data.xquat[self.object])
        return quat

    def lift_m(self) -> float:
        """How far the object rose since the lift began (NaN before)."""
        start = self.metrics.lift_start_pos
        if start is None:
            return math.nan
        return float(self.data.xpos[self.object][2] - start[2])

    def slip_mm(self) -> float:
        """How far the object moved in the palm's frame since the lift began (NaN before)."""
        start = self.metrics.lift_start_rel
        if start is None:
            return math.nan
        return float(np.linalg.norm(self.object_state()[1] - start) * 1000.0)

    @property
    def max_penetration_mm(self) -> float:
        return self.metrics.max_penetration_m * 1000.0

    # --- the outcome ----------------------------------------------------------------------------

    def log(self) -> RunLog | None:
        """The states logged so far (None when nothing was)."""
        log = self._log
        if not log["qpos"]:
            return None
        return RunLog(
            fps=1.0 / (self._log_every * self.substeps * self.dt) if self._log_every else 0.0,
            time=np.asarray(log["time"]),
            qpos=np.asarray(log["qpos"]),
            mocap_pos=np.asarray(log["mocap_pos"]),
            mocap_quat=np.asarray(log["mocap_quat"]),
            reference_qpos=np.asarray(log["ref"]) if log["ref"] else None,
            phase=list(log["phase"]),
        )

    def grasp_motion(self) -> tuple[float, float, float]:
        """(lift_m, slip_mm, rotation_deg) of the grasp: the object's rise from the start of
        the lift, its travel and turn in the palm from the release (else the lift's start), all
        to the end of the hold (now, without a disturbance test). NaN before the lift."""
        metrics = self.metrics
        if metrics.lift_start_pos is None or metrics.lift_start_rel is None:
            return math.nan, math.nan, math.nan
        if metrics.end_of_hold is not None:
            pos, rel, quat = metrics.end_of_hold
        else:
            (pos, rel), quat = self.object_state(), self.object_quat()
        start = metrics.release_rel if metrics.release_rel is not None else metrics.lift_start_rel
        lift = float(pos[2] - metrics.lift_start_pos[2])
        slip = float(np.linalg.norm(rel - start) * 1000.0)
        rotation = 0.0
        if metrics.release_quat is not None:
            inverse = np.zeros(4)
            mujoco.mju_negQuat(inverse, metrics.release_quat)
            delta = np.zeros(4)
            mujoco.mju_mulQuat(delta, quat, inverse)
            rotation = float(np.degrees(2.0 * np.arccos(min(1.0, abs(float(delta[0]))))))
        return lift, slip, rotation

    @property
    def contact_fraction(self) -> float:
        """The fraction of the hold's ticks with every contact the grasp requires."""
        metrics = self.metrics
        return metrics.hold_complete / metrics.hold_ticks if metrics.hold_ticks else 0.0

    def outcome(self) -> tuple[str, float, float]:
        """(reason, lift_m, slip_mm) now: the failure, or the judged criteria ("" = success)."""
        if self.failure:
            return self.failure, math.nan, math.nan
        if self.metrics.lift_start_pos is None:
            return "the run ended before the lift", math.nan, math.nan
        lift, slip, rotation = self.grasp_motion()
        assert self.scenario is not None
        metrics = self.metrics
        parts = metrics.end_parts if metrics.end_of_hold is not None else self.read_contacts().parts
        reason = judge(
            self.scenario.success,
            contacts=self.contacts(),
            lift_m=lift,
            slip_mm=slip,
            max_penetration_mm=self.max_penetration_mm,
            grasp=self.scenario.grasp if self.contact_reader is not None else None,
            contact_fraction=self.contact_fraction,
            end_parts=tuple(parts),
            rotation_deg=rotation,
            disturbance_mm=metrics.disturbance_m * 1000.0,
        )
        return reason, lift, slip

    def result(self, *, setup_s: float = 0.0) -> RunResult:
        """The episode's RunResult (judged now: call it when done). setup_s: the time spent
        preparing the setup, counted into wall_time_s."""
        reason, lift, slip = self.outcome()
        rotation = self.grasp_motion()[2] if not self.failure else math.nan
        # The disturbance turned gravity, the hand-over softened the weld; the model may be
        # shared with another run.
        self.model.opt.gravity[:] = self.gravity
        if self.hold_solref is not None:
            self.model.eq_solref[self.hold_eq] = self.hold_solref
        metrics = self.metrics
        forces = (
            np.median(np.asarray(metrics.hold_forces), axis=0)
            if metrics.hold_forces
            else np.zeros(len(DIGITS))
        )
        total_force = float(forces.sum())
        parts = metrics.end_parts if metrics.end_of_hold is not None else self.read_contacts().parts
        scenario = self.scenario
        frames = self.setup.frames
        loop_s = time.perf_counter() - self._wall_start
        return RunResult(
            scenario="live" if scenario is None else scenario.name,
            path=None if scenario is None or scenario.path is None else str(scenario.path),
            grasp="" if scenario is None else scenario.grasp,
            source=frames.label,
            method=self.setup.method,
            success=not reason,
            reason=reason or "ok",
            lift_m=lift,
            slip_mm=slip,
            max_penetration_mm=self.max_penetration_mm,
            contacts=self.contacts(),
            sim_time_s=self.steps * self.dt,
            wall_time_s=setup_s + loop_s,
            steps=self.ticks * self.substeps,
            setup_s=setup_s,
            timestep_s=self.dt,
            phase_times=self.phase_times,
            log=self.log(),
            model=self.model,
            fingers_in_contact=tuple(d for d in DIGITS if d in parts),
            contact_fraction=self.contact_fraction,
            normal_force_n=dict(zip(DIGITS, (float(f) for f in forces), strict=True)),
            total_normal_force_n=total_force,
            force_per_weight=(
                total_force / self.object_weight_n if self.object_weight_n > 0 else math.nan
            ),
            rotation_deg=rotation,
            disturbance_mm=metrics.disturbance_m * 1000.0,
            epsilon=metrics.epsilon,
        )
