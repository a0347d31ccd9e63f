"""A gymnasium environment for scripted grasp evaluations: the agent sets the hand's 20 joint
targets while the scenario carries the wrist through release, lift and hold.

Episode (timings from the scenario's [phases]; one step = `frame_skip` physics steps):

  reset    the object on its support, the open hand at the scenario's approach pose (jittered
           by up to `approach_jitter_m` per axis from `np_random`), settled for settle_s with
           the open posture's targets; not part of the episode's steps
  close    the agent closes the hand; lasts as long as the scenario's reference closing
           trial plus squeeze_s, so a policy replaying the reference has time to squeeze
  release  the support goes (a held object's weld is switched off)
  lift     the wrist rises lift_m (10 cm) in lift_s (1 s), minimum-jerk
  hold     the wrist keeps still for hold_s (2 s); the episode terminates at its end

Observation (float64, 29 values): the 20 canonical joint angles (rad, JOINT_NAMES order); the
object's centre in the palm's frame (3, m); the object's orientation quaternion (4, w x y z);
the object's rise above its height at reset (1, m); progress through the episode (1, 0..1).

Action (float32, 20 values in [-1, 1]): joint targets, linearly mapped onto each actuator's
range (-1: lower limit, +1: upper limit). `action_from_degrees` converts canonical angles.

Reward: the scenario's success criteria (glovesim.sim.scenario.SuccessSection). During lift and
hold each step earns clip(rise / lift_m, 0, 1) * step / (lift_s + hold_s), at most 1 in all;
the terminating step adds 1 if the grasp succeeded (lifted at least min_lift_m, slipped at most
max_slip_mm relative to the palm since the lift began, penetrated at most max_penetration_mm,
still touching the hand). An unstable simulation (NaN, MuJoCo warning) terminates the episode
with reward 0 and info["failure"].

info: "phase", "time_s", "rise_m", "slip_mm", "max_penetration_mm", "contacts", "subject", and
at the end "success" and "reason". The reference posture of the episode's subject is available
as `reference_angles(time_s)` (degrees) for scripted policies:

    import glovesim.envs  # registers the ids

    env = gymnasium.make("glovesim/PowerGrasp-v0").unwrapped
    env.reset(seed=0)
    done = False
    while not done:
        action = env.action_from_degrees(env.reference_angles(env.time_s))
        _, reward, done, _, info = env.step(action)

The physics is `glovesim run`'s: the scenario and scene come from glovesim.sim.runner's
prepare_scenario, the wrist command and the penetration check run once per control tick
(runner.CONTROL_DT), and success is judged by the same criteria.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from glovesim.errors import SimulationError
from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints
from glovesim.sim.hand import (
    MOCAP_BODY,
    NOMINAL_HAND_LENGTH_M,
    OBJECT_BODY,
    OBJECT_HOLD,
    HandActuators,
    hand_qpos,
)
from glovesim.sim.runner import minimum_jerk
from glovesim.sim.scenario import Scenario, SourceSection, load_scenario

__all__ = ["EPISODE_PHASES", "GraspEnv"]

EPISODE_PHASES: tuple[str, ...] = ("close", "release", "lift", "hold")
_HAND_ROOT = "palm"


def _resolve_scenario(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)  # a file, or a packaged scenario by name ("paper/power")


class GraspEnv(gym.Env[np.ndarray, np.ndarray]):
    """One grasp scenario as an episodic task (see the module docstring).

    scenario: a grasp name ("power": scenarios/power.toml), a scenario file, or a Scenario.
    frame_skip: physics steps per environment step; by default those of a 20 ms control period
        (50 Hz) at the scenario's physics step ([physics] timestep_s, else the model's 2 ms).
    approach_jitter_m: the wrist's start is shifted by up to this much on each axis.
    subjects: 0 keeps the scenario's subject; N > 0 draws, at each reset, synthetic subject
        sNN (1..N) and the seed of their population and trial from `np_random`, so hand size,
        reference posture and closing trial change between episodes.
    render_mode: None or "rgb_array" (width x height pixels, offscreen EGL)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        scenario: str | Path | Scenario = "power",
        *,
        frame_skip: int | None = None,
        approach_jitter_m: float = 0.003,
        subjects: int = 0,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if frame_skip is not None and frame_skip < 1:
            raise ValueError(f"frame_skip must be at least 1, got {frame_skip}")
        if not (math.isfinite(approach_jitter_m) and 0.0 <= approach_jitter_m <= 0.02):
            raise ValueError(f"approach_jitter_m must lie in 0..0.02 m, got {approach_jitter_m}")
        if subjects < 0:
            raise ValueError(f"subjects must be 0 (the scenario's) or a count, got {subjects}")
        self.scenario = _resolve_scenario(scenario)
        self.subjects = subjects
        self.render_mode = render_mode
        self.width = width
        self.height = height
        self.approach_jitter_m = approach_jitter_m
        self._requested_frame_skip = frame_skip
        self._renderer: Any = None
        self._view: Any = None
        self._load(self.scenario.source)
        timestep = float(self.model.opt.timestep)
        self.dt = self.frame_skip * timestep
        # The wrist command and the penetration check run once per control tick of the runner
        # (CONTROL_DT), the physics steps between inside MuJoCo, so a policy sees the same
        # physics as `glovesim run`.
        from glovesim.sim.runner import CONTROL_DT

        self._tick_steps = max(1, round(CONTROL_DT / float(self.model.opt.timestep)))
        fps = round(1.0 / self.dt)
        if fps != self.metadata["render_fps"]:
            self.metadata = {**self.metadata, "render_fps": fps}

        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(JOINT_NAMES),), dtype=np.float32)
        # Finite bounds (checked by gymnasium): joints within their range plus a margin, the
        # object within 5 m of the palm; observations are clipped to them.
        joint_range = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES]]
        low = np.concatenate([joint_range[:, 0] - 0.5, [-5.0] * 3, [-1.0] * 4, [-5.0, 0.0]])
        high = np.concatenate([joint_range[:, 1] + 0.5, [5.0] * 3, [1.0] * 4, [5.0, 1.0]])
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._reset_state()

    def _load(self, source: SourceSection) -> None:
        """Build the scene for the subject of `source` (hand size, reference closing trial)."""
        from glovesim.sim.runner import prepare_scenario

        # The environment's agent replaces the glove and the estimator: the source only
        # supplies the subject, so it is read as a reference source.
        source = dataclasses.replace(source, kind="reference", file=None, trial=None)
        setup = prepare_scenario(dataclasses.replace(self.scenario, source=source))
        if self.scenario.physics.timestep_s is not None:
            setup.model.opt.timestep = self.scenario.physics.timestep_s  # as `glovesim run`
        timestep = float(setup.model.opt.timestep)
        requested = self._requested_frame_skip
        self.frame_skip = max(1, round(0.02 / timestep)) if requested is None else requested
        if setup.frames.reference is None:
            raise SimulationError(f"{self.scenario.name}: the source has no reference angles")
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.source = source
        self.model: mujoco.MjModel = setup.model
        self.data = mujoco.MjData(self.model)
        self._reference_t = np.asarray(setup.frames.t, dtype=float)
        self._reference = np.asarray(setup.frames.reference, dtype=float)
        # [hand].approach: the wrist starts short of its pose and arrives while the hand
        # closes, ending when the glove's trial does (as the runner does).
        hand_scale = setup.hand_length_m / NOMINAL_HAND_LENGTH_M
        self._approach = hand_scale * np.asarray(self.scenario.hand.approach, dtype=float)
        self._approach_s = min(self.scenario.hand.approach_s, float(self._reference_t[-1]))
        self._squeeze = np.zeros(len(JOINT_NAMES))
        for finger in FINGERS:
            for joint in flexion_joints(finger):
                self._squeeze[JOINT_NAMES.index(joint)] = self.scenario.squeeze.degrees[finger]

        self.actuators = HandActuators(self.model)
        self._ctrl_low = self.actuators.low.copy()
        self._ctrl_span = self.actuators.high - self.actuators.low
        self._joint_qpos = np.array(
            [self.model.jnt_qposadr[self.model.joint(name).id] for name in JOINT_NAMES]
        )
        self._hand_root = self.model.body(_HAND_ROOT).id
        self._hand_root_qpos = int(self.model.jnt_qposadr[self.model.body_jntadr[self._hand_root]])
        self._object = self.model.body(OBJECT_BODY).id
        self._object_qpos = int(self.model.jnt_qposadr[self.model.body_jntadr[self._object]])
        self._mocap = int(self.model.body_mocapid[self.model.body(MOCAP_BODY).id])
        self._hold_eq = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, OBJECT_HOLD)
        self._hand_geom = self._subtree_geoms(self._hand_root)
        self._object_geom = self.model.geom_bodyid == self._object

        phases = self.scenario.phases
        durations = {
            "close": float(self._reference_t[-1]) + phases.squeeze_s,
            "release": phases.release_s,
            "lift": phases.lift_s,
            "hold": phases.hold_s,
        }
        self._phase_start: dict[str, float] = {}
        clock = 0.0
        for name in EPISODE_PHASES:
            self._phase_start[name] = clock
            clock += durations[name]
        self.episode_s = clock
        dt = self.frame_skip * float(self.model.opt.timestep)
        self.episode_steps = math.ceil(self.episode_s / dt - 1e-9)

    # --- helpers a scripted policy uses --------------------------------------------------------

    def action_from_degrees(self, angles_deg: np.ndarray) -> np.ndarray:
        """The action that sets the 20 joint targets (degrees, JOINT_NAMES order), clipped."""
        targets = self.actuators.ctrl_vector(np.asarray(angles_deg, dtype=float))
        action = 2.0 * (targets - self._ctrl_low) / self._ctrl_span - 1.0
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def reference_angles(self, time_s: float) -> np.ndarray:
        """The subject's reference posture at `time_s` into the episode (degrees, 20 joints):
        the closing trial, held at its last frame, plus the scenario's squeeze ramped in after
        the trial as the runner does."""
        index = int(np.searchsorted(self._reference_t, time_s, side="right")) - 1
        angles = self._reference[max(index, 0)].copy()
        end = float(self._reference_t[-1])
        squeeze_s = self.scenario.phases.squeeze_s
        if time_s > end:
            ramp = 1.0 if squeeze_s <= 0 else min(1.0, (time_s - end) / squeeze_s)
            angles += ramp * self._squeeze
        return angles

    @property
    def time_s(self) -> float:
        """Simulated time since the episode began (reset's settling excluded)."""
        return self._time

    def hand_object_contacts(self) -> int:
        """How many contacts join the hand and the object now."""
        return int(self._hand_object_contacts().sum())

    def phase_at(self, time_s: float) -> str:
        phase = EPISODE_PHASES[0]
        for name in EPISODE_PHASES:
            if time_s >= self._phase_start[name] - 1e-9:
                phase = name
        return phase

    # --- gymnasium API ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self.subjects:
            index = int(self.np_random.integers(1, self.subjects + 1))
            trial_seed = int(self.np_random.integers(0, 2**31 - 1))
            source = dataclasses.replace(self.source, subject=f"s{index:02d}", seed=trial_seed)
            self._load(source)
        jitter = self.np_random.uniform(-self.approach_jitter_m, self.approach_jitter_m, 3)
        self._reset_state(jitter)
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset()")
        action = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        if action.shape != (len(JOINT_NAMES),):
            raise ValueError(f"action must have shape ({len(JOINT_NAMES)},), got {action.shape}")
        ctrl = self._ctrl_low + (action + 1.0) / 2.0 * self._ctrl_span
        self.data.ctrl[self.actuators.ids] = ctrl
        failure = ""
        remaining = self.frame_skip
        while remaining and not failure:
            steps = min(self._tick_steps, remaining)
            failure = self._tick(steps)
            remaining -= steps
        if not failure and not np.all(np.isfinite(self.data.qpos)):
            failure = f"NaN in the state at t={self._time:.3f} s"
        self._steps += 1
        terminated = bool(failure) or self._steps >= self.episode_steps
        reward = 0.0
        if not failure:
            reward = self._progress_reward()
        info = self._info()
        if terminated:
            self._done = True
            if failure:
                info.update(success=False, reason=failure, failure=failure)
            else:
                success, reason = self._judge()
                info.update(success=success, reason=reason)
                reward += 1.0 if success else 0.0
        return self._observation(), float(reward), terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from glovesim.sim.render import Renderer, frame_subject

        if self._renderer is None:
            self._renderer = Renderer(self.model, self.width, self.height)
        if self._view is None:
            # Frame the start and the lifted end, so the camera keeps still through a lift.
            lifted = mujoco.MjData(self.model)
            lifted.qpos[:] = self.data.qpos
            lift = np.array([0.0, 0.0, self.scenario.phases.lift_m])
            lifted.qpos[self._hand_root_qpos : self._hand_root_qpos + 3] += lift
            mujoco.mj_kinematics(self.model, lifted)
            self._view = frame_subject(
                self.model, [self.data, lifted], aspect=self.width / self.height, margin=0.85
            )
        return self._renderer.render(self.data, self._view)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- the simulation ---------------------------------------------------------------------------

    def _subtree_geoms(self, root: int) -> np.ndarray:
        inside = np.zeros(self.model.nbody, dtype=bool)
        for body in range(self.model.nbody):
            b = body
            while b > 0 and b != root:
                b = int(self.model.body_parentid[b])
            inside[body] = b == root
        return inside[self.model.geom_bodyid]

    def _reset_state(self, jitter: np.ndarray | None = None) -> None:
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        shift = -self._approach if jitter is None else jitter - self._approach
        data.mocap_pos[self._mocap] += shift
        data.qpos[self._hand_root_qpos : self._hand_root_qpos + 3] += shift
        open_posture = self._reference[0]
        hand_qpos(model, data.qpos, dict(zip(JOINT_NAMES, open_posture, strict=True)))
        self.actuators.apply_vector(data, open_posture)
        mujoco.mj_forward(model, data)
        self._warnings = int(data.warning.number.sum())
        settle_steps = round(self.scenario.phases.settle_s / model.opt.timestep)
        for _ in range(settle_steps):
            mujoco.mj_step(model, data)
        if int(data.warning.number.sum()) > self._warnings or not np.all(np.isfinite(data.qpos)):
            raise SimulationError(f"{self.scenario.name}: the scene is unstable while settling")
        # Where the lift begins: the (jittered) approach pose, the reach completed.
        self._mocap_start = data.mocap_pos[self._mocap] + self._approach
        self._object_start_z = float(data.xpos[self._object][2])
        self._time = 0.0
        self._steps = 0
        self._done = False
        self._released = False
        self._lift_start_rel: np.ndarray | None = None
        self._lift_start_z = 0.0
        self._max_penetration = 0.0
        self._view = None

    def _tick(self, steps: int) -> str:
        """`steps` physics steps at one wrist command: one control tick of the runner."""
        model, data = self.model, self.data
        t = self._time
        phase = self.phase_at(t)
        if phase != "close" and not self._released:
            self._released = True
            if self._hold_eq >= 0:
                data.eq_active[self._hold_eq] = 0
        if phase == "close" and self._approach.any():
            reach_end = float(self._reference_t[-1])
            tau = 1.0 - (reach_end - t) / self._approach_s if self._approach_s > 0 else 1.0
            data.mocap_pos[self._mocap] = self._mocap_start - self._approach * (
                1.0 - minimum_jerk(tau)
            )
        if phase in ("lift", "hold"):
            if self._lift_start_rel is None:
                self._lift_start_rel = self._object_in_palm()
                self._lift_start_z = float(self.data.xpos[self._object][2])
            phases = self.scenario.phases
            rise = phases.lift_m * minimum_jerk((t - self._phase_start["lift"]) / phases.lift_s)
            data.mocap_pos[self._mocap] = self._mocap_start + np.array([0.0, 0.0, rise])
        mujoco.mj_step(model, data, nstep=steps)
        self._time = t + steps * float(model.opt.timestep)
        ncon = data.ncon
        if ncon:
            dist = data.contact.dist[:ncon]
            # Only contacts deeper than the deepest so far matter: usually none, so the
            # hand-object test (the costly part) is skipped.
            if -float(dist.min()) > self._max_penetration:
                pair = self._hand_object_contacts()
                if pair.any():
                    self._max_penetration = max(self._max_penetration, -float(dist[pair].min()))
        if data.warning.number.any() and int(data.warning.number.sum()) > self._warnings:
            return f"unstable at t={t:.3f} s (MuJoCo warning)"
        return ""

    def _hand_object_contacts(self) -> np.ndarray:
        ncon = self.data.ncon
        if not ncon:
            return np.zeros(0, dtype=bool)
        geoms = self.data.contact.geom[:ncon]
        hand, obj = self._hand_geom, self._object_geom
        return (hand[geoms[:, 0]] & obj[geoms[:, 1]]) | (hand[geoms[:, 1]] & obj[geoms[:, 0]])

    def _object_in_palm(self) -> np.ndarray:
        palm = self.data.xmat[self._hand_root].reshape(3, 3)
        return palm.T @ (self.data.xpos[self._object] - self.data.xpos[self._hand_root])

    def _rise(self) -> float:
        return self._lift_z() - self._object_start_z

    def _lift_z(self) -> float:
        return float(self.data.xpos[self._object][2])

    def _slip_mm(self) -> float:
        if self._lift_start_rel is None:
            return 0.0
        return float(np.linalg.norm(self._object_in_palm() - self._lift_start_rel) * 1000.0)

    def _progress_reward(self) -> float:
        phases = self.scenario.phases
        if self.phase_at(self._time - 1e-9) not in ("lift", "hold") or phases.lift_m <= 0:
            return 0.0
        share = self.dt / (phases.lift_s + phases.hold_s)
        return float(np.clip(self._rise() / phases.lift_m, 0.0, 1.0)) * share

    def _judge(self) -> tuple[bool, str]:
        criteria = self.scenario.success
        problems = []
        if not self._hand_object_contacts().any():
            problems.append("the object is not touching the hand")
        # As `glovesim run`: the lift counts from where the object was when the lift began
        # (a handed-over object settles into the grip when its support goes).
        rise = 0.0 if self._lift_start_rel is None else self._lift_z() - self._lift_start_z
        if rise < criteria.min_lift_m:
            problems.append(f"lifted {rise * 100:.1f} cm < {criteria.min_lift_m * 100:.1f} cm")
        slip = self._slip_mm()
        if slip > criteria.max_slip_mm:
            problems.append(f"slipped {slip:.1f} mm > {criteria.max_slip_mm:.1f} mm")
        if self._max_penetration * 1000.0 > criteria.max_penetration_mm:
            problems.append(
                f"penetration {self._max_penetration * 1000:.2f} mm > "
                f"{criteria.max_penetration_mm:.2f} mm"
            )
        return not problems, "; ".join(problems) or "ok"

    def _observation(self) -> np.ndarray:
        data = self.data
        joints = data.qpos[self._joint_qpos]
        quat = data.qpos[self._object_qpos + 3 : self._object_qpos + 7]
        progress = min(1.0, self._time / self.episode_s)
        obs = np.concatenate(
            [joints, self._object_in_palm(), quat, [self._rise(), progress]]
        ).astype(np.float64)
        # After a blow-up the state may hold NaN; the episode has terminated, keep obs finite.
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self) -> dict[str, Any]:
        return {
            "phase": self.phase_at(self._time),
            "time_s": self._time,
            "rise_m": self._rise(),
            "slip_mm": self._slip_mm(),
            "max_penetration_mm": self._max_penetration * 1000.0,
            "contacts": int(self._hand_object_contacts().sum()),
            "subject": self.source.subject,
        }
