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
  3. the phase drives the world (wrist reach and lift, the support's release); the arm's
     corrections by touch are added to the wrist (glovesim.sim.reach, glovesim.sim.retry: a
     retry also replaces the glove's targets while it lasts and delays the later phases);
  4. the state is logged at the log rate, the physics steps run;
  5. the checks and the metrics: a new MuJoCo warning or a NaN ends the episode as a failure
     with its reason (never an exception); the deepest hand-object contact is kept.

The phases are data (glovesim.sim.phases: `grasp_phases` for a scenario, `live_phases` for
teleoperation); what is measured and how success is judged is glovesim.sim.metrics (`Metrics`,
`judge`), what an episode says about itself (the object's motion in the hand, the contacts,
`outcome`, `result`) glovesim.sim.measures, its base class. To add a phase, give the schedule
one more `Phase`; to add a metric, extend `Metrics` and `Episode._measure` (every tick) or
`EpisodeMeasures.result` (the end).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints
from glovesim.sim.aperture import Preshape
from glovesim.sim.contacts import DIGITS, ContactReader, ContactSnapshot, missing_contacts
from glovesim.sim.grip import GripController, opposition_slides, press_directions
from glovesim.sim.hand import (
    MOCAP_BODY,
    NOMINAL_HAND_LENGTH_M,
    OBJECT_BODY,
    OBJECT_HOLD,
    HandActuators,
    hand_qpos,
    subtree_bodies,
)
from glovesim.sim.measures import EpisodeMeasures
from glovesim.sim.metrics import Metrics, RunResult
from glovesim.sim.phases import CONTROL_DT as CONTROL_DT
from glovesim.sim.phases import DISTURBANCE_DIRECTIONS as DISTURBANCE_DIRECTIONS

# PHASES and minimum_jerk (glovesim.sim.phases) stay importable from here, as when the engine
# was one module; so do the names the engine itself uses.
from glovesim.sim.phases import PHASES as PHASES
from glovesim.sim.phases import Phase, grasp_phases, live_phases
from glovesim.sim.phases import minimum_jerk as minimum_jerk
from glovesim.sim.reach import TOUCH_N, ReachCorrection
from glovesim.sim.retry import RETRY_DIGITS, GraspRetry

# What a run needs before its first step; importable from here, where it was first defined.
from glovesim.sim.setup import ScenarioSetup as ScenarioSetup

if TYPE_CHECKING:
    from glovesim.sim.scenario import Scenario

__all__ = ["CONTROL_DT", "LOG_FPS", "Episode", "ScenarioSetup"]

LOG_FPS = 30.0
# A hand that starts deeper than this inside its object is a badly posed scenario.
INITIAL_OVERLAP_M = 0.001
# Phase boundaries are sums of durations: a tick this close to one belongs to the next phase.
_PHASE_EPS = 1e-9
# The grip loop's press directions change slowly: refreshed every this many ticks (50 ms).
_PRESS_DIRECTION_TICKS = 5
_HAND_ROOT = "palm"
# The thumb's joints (JOINT_NAMES order): what a phase's thumb_frame rule drives.
_THUMB_JOINTS = np.array([i for i, name in enumerate(JOINT_NAMES) if name.startswith("thumb_")])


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
    return subtree_bodies(model, root)[model.geom_bodyid]


# --- the episode -------------------------------------------------------------------------------


class Episode(EpisodeMeasures):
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
        # MuJoCo's warning counters, a view kept for the check after every tick's steps.
        self._warning_counts = self.data.warning.number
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
        # A retry delays the later phases (`_delay_after`): every reset starts from these.
        self._nominal_schedule = (dict(self._starts), self.duration_s, self.total_ticks)

        hand_root = model.body(_HAND_ROOT).id
        self.hand_root = hand_root
        self.hand_root_qpos = int(model.jnt_qposadr[model.body_jntadr[hand_root]])
        self.object = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT_BODY)
        self.hand_geom = _body_geoms(model, hand_root)
        # The hand's bodies (the palm and its descendants), in model order: touch_forces' slots.
        self.hand_bodies = np.unique(model.geom_bodyid[self.hand_geom])
        self._touch_slot = np.full(model.nbody, -1, dtype=np.intp)
        self._touch_slot[self.hand_bodies] = np.arange(len(self.hand_bodies))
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
        self._slides: dict[str, np.ndarray] | None = None
        self._snapshot = ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        # The arm finishes the reach by touch (glovesim.sim.reach): its correction is added to
        # the wrist the phases script.
        self.reach: ReachCorrection | None = None
        if self.grip is not None and scenario is not None:
            self.reach = ReachCorrection(
                self.grip.fingers,
                rate_m_s=scenario.grip.reach_rate_mm_s / 1000.0,
                max_m=scenario.grip.reach_max_mm / 1000.0,
            )
        # A grasp touched by a digit it must not use is tried again (glovesim.sim.retry).
        self.retry: GraspRetry | None = None
        if (
            self.reach is not None
            and scenario is not None
            and scenario.grasp in RETRY_DIGITS
            and scenario.grip.retry_shift_mm > 0.0
        ):
            self.retry = GraspRetry(
                RETRY_DIGITS[scenario.grasp],
                shift_mm=scenario.grip.retry_shift_mm,
                retreat_mm=scenario.grip.retry_retreat_mm,
            )
        # A descending reach's pre-shaped thumb (glovesim.sim.aperture).
        self.preshape: Preshape | None = None
        if (
            self.grip is not None
            and self.grip.settings.preshape_deg > 0.0
            and self.reaching
            and not setup.reach_before_close
            and "thumb" in self.grip.fingers
        ):
            self.preshape = Preshape(self.grip)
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
        # The disturbance test turns gravity, the hand-over softens the held object's weld:
        # every episode starts from the model as it was built.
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
        # A wrap's reach finished by touch (glovesim.sim.phases._wrap_reach): it has touched;
        # where it carries on from, and along what, when it arrived untouched.
        self.reach_touched = False
        self.reach_on_from: np.ndarray | None = None
        self.reach_on_direction = np.zeros(3)
        self.metrics = Metrics()
        if self.grip is not None:
            self.grip.reset()
        self._press = {}
        if self.preshape is not None:
            self.preshape.reset()
        self._snapshot = ContactSnapshot(force=dict.fromkeys(DIGITS, 0.0))
        if self.reach is not None:
            self.reach.reset()
        if self.retry is not None:
            self.retry.reset()
            starts, self.duration_s, self.total_ticks = self._nominal_schedule
            self._starts = dict(starts)
        # The wrist as the phases script it, before the reach's correction.
        self._scripted_wrist = data.mocap_pos[self.mocap].copy()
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

    def due_frame(self) -> int:
        """The glove frame the coming tick's script follows (the last one's in a live phase)."""
        phase = self._coming_phase()
        return self.frame_index if phase.frame is None else phase.frame(self, self.time_s)

    def scripted_targets(
        self, targets: np.ndarray | None = None, *, t: float | None = None
    ) -> np.ndarray:
        """The joint targets (degrees) the phases' script gives the coming tick (or a tick at
        time t): the glove frame due plus the phase's share of the squeeze; the held command
        in a live phase. targets: (N, 20) angles per glove frame to script from instead of the
        setup's (another estimate of the same frames, the reference angles), computed exactly
        as for the setup's own."""
        if t is None:
            t = self.time_s
            phase = self._coming_phase()
        else:
            phase = self.phases[self._phase_index_at(t, 0)]
        return self._script(phase, t, self.targets if targets is None else targets)

    def _glove_targets(self, phase: Phase, t: float, rows: np.ndarray) -> np.ndarray:
        """The glove's targets a scripted phase follows at time t (its frame, the thumb's own
        frame where it lags), before any grip offset or squeeze."""
        base = rows[phase.frame(self, t)]
        if phase.thumb_frame is not None:
            base = base.copy()
            base[_THUMB_JOINTS] = rows[phase.thumb_frame(self, t)][_THUMB_JOINTS]
        return base

    def _script(self, phase: Phase, t: float, rows: np.ndarray) -> np.ndarray:
        if phase.frame is None:
            return self.command.copy()
        base = self._glove_targets(phase, t, rows)
        if self.retry is not None and self.retry.busy(t):
            base = self.retry.targets(t, rows[0], rows[-1])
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

    def _update_grip(self, phase: Phase) -> None:
        """One step of the grip force loop on the contacts the last tick left, for the coming
        tick (so `scripted_targets` before a tick is what the tick's own script uses). It
        presses once the glove has closed the hand (phases that squeeze); before, it only backs
        off."""
        if self.grip is None:
            return
        # While the giver still holds the object (the squeeze), opposed pads slide into
        # opposition (glovesim.sim.grip.opposition_slides) and the arm brings the hand to the
        # digits that miss it (glovesim.sim.reach); after it, the digits only press.
        squeeze = phase.name == "squeeze"
        if self.retry is not None and phase.name in ("close", "squeeze"):
            self.retry.watch(self._snapshot.force)
            if squeeze and self.retry.due:
                # The key belongs on the index's radial side: its proximal's -y axis.
                index = self.model.body("index_proximal").id
                radial = -self.data.xmat[index].reshape(3, 3)[:, 1]
                self.retry.start(self.time_s, radial, self.approach)
                self._delay_after("squeeze", self.retry.delay_s)
            if squeeze and self.retry.busy(self.time_s):
                # The hand lets go and closes again: the grip loop rests, then only backs off.
                if self.retry.opening(self.time_s):
                    self.grip.reset()
                else:
                    self.grip.update(
                        self._snapshot.force, self._press, self.tick_s, squeezing=False,
                        self_force=self._snapshot.self_force,
                    )  # fmt: skip
                return
        if phase.name == "close" and self.preshape is not None:
            self.preshape.update(
                self.model, self.data, self._snapshot.force, self.time_s,
                self.phase_start("squeeze") - self.approach_s, self._joint_dofs,
            )  # fmt: skip
        if squeeze and self.reach is not None:
            before = self.reach.shift_m.copy()
            self.reach.update(
                self.model, self.data, self._snapshot.force, self._object_geom_ids, self.tick_s,
                closing=self.preshape.closing() if self.preshape is not None else (),
                self_force=self._snapshot.self_force,
            )  # fmt: skip
            step = self.reach.shift_m - before
            if self.grip.keeps_touch and np.any(step):
                # The touching pads stay where they are while the wrist moves
                # (glovesim.sim.grip.KEEP_TOUCH_GRASPS).
                touching = [f for f in self.grip.fingers if self._snapshot.force[f] >= TOUCH_N]
                self.grip.keep_pads(self.model, self.data, touching, step, self._joint_dofs)
        regrasp = self.grip.regrasps and squeeze
        # (A wrap presses along its digits' flexion: it needs no press directions.)
        due = not self._press or self.ticks % _PRESS_DIRECTION_TICKS == 0
        if due and not self.grip.presses_along_flexion:
            self._press = press_directions(
                self.model,
                self.data,
                (*self.grip.fingers, *self.grip.support),
                self._object_geom_ids,
                self._joint_dofs,
            )
        if due:
            self._slides = (
                opposition_slides(
                    self.model, self.data, self.grip.shares, self._object_geom_ids,
                    self._joint_dofs,
                )
                if regrasp
                else None
            )  # fmt: skip
        self.grip.update(
            self._snapshot.force,
            self._press,
            self.tick_s,
            squeezing=phase.squeeze is not None,
            self_force=self._snapshot.self_force,
            slides=self._slides if regrasp else None,
        )
        if phase.name == "close" and self.grip.settings.touch_stop_deg > 0.0:
            glove = self._glove_targets(phase, self.time_s, self.targets)
            joints = np.degrees(self.data.qpos[self.joint_qpos])
            self.grip.stop_on_touch(self._snapshot.force, joints, glove)

    def _delay_after(self, name: str, seconds: float) -> None:
        """The phases after `name` begin `seconds` later (the episode lasts that much longer)."""
        names = [phase.name for phase in self.phases]
        for later in names[names.index(name) + 1 :]:
            self._starts[later] += seconds
        self.duration_s += seconds
        self.total_ticks = math.ceil(self.duration_s / self.tick_s)

    def touches_object(self) -> bool:
        """The hand touched the object at the last tick: its normal forces on it (digits and
        palm) sum to at least glovesim.sim.reach.TOUCH_N."""
        return sum(self._snapshot.force.values()) >= TOUCH_N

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
            command = self._script(phase, t, self.targets)
        else:
            command = np.asarray(targets_deg, dtype=float)
            if command.shape != (len(JOINT_NAMES),):
                raise ValueError(
                    f"targets must have shape ({len(JOINT_NAMES)},), got {command.shape}"
                )
        # (The array's own all(): np.all's dispatch costs more than the check, every tick.)
        if not np.isfinite(command).all():
            self.failure = f"non-finite joint target at t={t:.3f} s"
            return False
        self.command = command
        self.actuators.apply_vector(data, command)
        if self.reach is not None:
            # A drive that leaves the wrist alone must find it where it scripted it.
            data.mocap_pos[self.mocap] = self._scripted_wrist
        if phase.drive is not None:
            phase.drive(self, t)
        if self.reach is not None:
            self._scripted_wrist = data.mocap_pos[self.mocap].copy()
            data.mocap_pos[self.mocap] = self._scripted_wrist + self.reach.shift_m
            if self.retry is not None and self.retry.started:
                data.mocap_pos[self.mocap] += self.retry.offset_m(t)
        if self._logging and self.ticks % self._log_every == 0:
            self._log_state(t, phase.name)

        mujoco.mj_step(model, data, nstep=self.substeps)

        if self._warning_counts.sum() > self._warnings_total:
            names = _warning_names(data, self._warnings_before)
            self.failure = f"unstable at t={t:.2f} s: MuJoCo warning {names}"
            return False
        if not np.isfinite(data.qpos).all():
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
        phase = self.phase
        judged = phase == "hold" and self.scenario is not None
        # The touching parts are judged in the hold only: elsewhere the tick reads the forces
        # (the grip, the reach) and the depth alone.
        snapshot = self._snapshot = self.contact_reader.read(self.data, parts=judged)
        metrics.max_penetration_m = max(metrics.max_penetration_m, snapshot.deepest)
        if judged:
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
