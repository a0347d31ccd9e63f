"""A gymnasium environment for grasp evaluations: the agent sets the hand's 20 joint targets
while the scenario carries the wrist through release, lift and hold.

The episode is the engine's (glovesim.sim.episode.Episode, the one `glovesim run` ticks): the
same setup (glovesim.sim.runner.prepare_scenario: the scenario's source, estimator and scene),
phases, checks, metrics and success criteria. Only the fingers' targets come from the agent.

  reset    the object on its support, the hand at the scenario's approach pose (jittered by
           up to `approach_jitter_m` per axis from `np_random`) in the glove's first posture,
           settled for settle_s by the scenario's script; not part of the episode's steps
  close    the agent closes the hand, for as long as the scenario's glove trial ...
  squeeze  ... and the squeeze after it (the reference policy adds the scenario's squeeze)
  release  the support goes (a held object's weld is switched off)
  lift     the wrist rises lift_m (10 cm) in lift_s (1 s), minimum-jerk
  hold     the wrist keeps still for hold_s (2 s); the episode terminates at its end

One step = `frame_skip` physics steps = a whole number of the engine's 10 ms control ticks
(default two: 50 Hz). With one tick per step and action_type="degrees", a policy that gives the
engine's own script (reference_angles(), GlovePolicy) reproduces `glovesim run` exactly.

Observation (float64): the 20 canonical joint angles (rad, JOINT_NAMES order); the object's
centre in the palm's frame (3, m); the object's orientation quaternion (4, w x y z); the
object's rise above its height at reset (1, m); progress through the episode (1, 0..1) = 29.
glove_observation=True appends the five DG5 sensor values (thumb..little, raw 0..1000) of the
episode subject's glove frame due now: the glove the reference motion would have produced (or
the recording's), so a policy can be glove-conditioned. touch_observation=True appends the
object's normal contact force on each of the 16 hand bodies (N, palm first, Episode.hand_bodies
order, clipped at 100 N). Observations are clipped to the space's bounds.

Action (action_type): "normalized" (default): float32, 20 values in [-1, 1], linearly mapped
onto each actuator's range (-1: lower limit, +1: upper limit). "degrees": float64, the 20 joint
targets in degrees (the box is the actuators' ranges; values beyond are clipped to them in
radians, as `glovesim run` clips). `action_from_degrees` converts canonical angles for either.
A NaN or infinite action raises glovesim.errors.ActionError (a ValueError) before anything is
applied: it never reaches data.ctrl. A finite normalized action outside [-1, 1] is clipped.

Reward: during lift and hold each step earns clip(rise / lift_m, 0, 1) * step / (lift_s +
hold_s), at most 1 in all; the terminating step adds 1 if the grasp succeeded (the scenario's
criteria, glovesim.sim.metrics.judge). An unstable simulation (NaN, MuJoCo warning) terminates
the episode with reward 0 and info["failure"] (a failure while settling, at the first step).

info: "is_success" (every step: the criteria judged on the state now; False before the lift),
"phase", "time_s", "rise_m", "slip_mm", "max_penetration_mm", "contacts", "subject", and at the
end "success" and "reason". The registered ids carry a TimeLimit of 1000 steps, a guard well
past the grasp's own end (about 275 steps at 50 Hz, where it terminates).

    import gymnasium as gym
    import glovesim.envs  # registers the ids
    from glovesim.envs.policies import GlovePolicy

    env = gym.make("glovesim/PowerGrasp-v0")
    policy = GlovePolicy(env, method="paper")   # glove -> estimator -> action
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        done = terminated or truncated
    print(info["success"], info["reason"])

render_mode: "rgb_array" (width x height pixels, offscreen EGL) or "human" (the MuJoCo viewer,
where a display exists: glovesim.sim.viewer; without one the constructor raises RenderError).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from glovesim.errors import ActionError, RenderError, SimulationError
from glovesim.joints import JOINT_NAMES
from glovesim.sim.episode import CONTROL_DT, Episode
from glovesim.sim.phases import PHASES
from glovesim.sim.scenario import Scenario, SourceSection, load_scenario
from glovesim.sources import GloveFrames, glove_frames

__all__ = ["ACTION_TYPES", "EPISODE_PHASES", "GraspEnv"]

EPISODE_PHASES: tuple[str, ...] = PHASES[1:]
ACTION_TYPES: tuple[str, ...] = ("normalized", "degrees")
GLOVE_RANGE = (0.0, 1000.0)  # the DG5's raw values
TOUCH_MAX_N = 100.0
_DEFAULT_TICKS_PER_STEP = 2  # 20 ms, 50 Hz


def _resolve_scenario(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)  # a file, or a packaged scenario by name ("paper/power")


class GraspEnv(gym.Env[np.ndarray, np.ndarray]):
    """One grasp scenario as an episodic task (see the module docstring).

    scenario: a grasp name ("power": scenarios/power.toml), a scenario file, or a Scenario.
    frame_skip: physics steps per environment step, a whole number of control ticks (10 ms);
        default two ticks (20 ms, 50 Hz) at the scenario's physics step.
    approach_jitter_m: the wrist's start is shifted by up to this much on each axis.
    subjects: 0 keeps the scenario's subject; N > 0 draws, at each reset, synthetic subject
        sNN (1..N) and the seed of their population and trial from `np_random`, so hand size,
        reference posture and closing trial change between episodes.
    glove_observation / touch_observation: append the glove's five values / the touch forces.
    action_type: "normalized" or "degrees" (see the module docstring).
    render_mode: None, "rgb_array" (width x height, offscreen) or "human" (the viewer)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        scenario: str | Path | Scenario = "power",
        *,
        frame_skip: int | None = None,
        approach_jitter_m: float = 0.003,
        subjects: int = 0,
        glove_observation: bool = False,
        touch_observation: bool = False,
        action_type: str = "normalized",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if render_mode == "human":
            from glovesim.sim.viewer import display_available

            if not display_available():
                raise RenderError(
                    "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is "
                    "unset); use render_mode='rgb_array' headless"
                )
        if action_type not in ACTION_TYPES:
            raise ValueError(f"action_type must be one of {ACTION_TYPES}, got {action_type!r}")
        if frame_skip is not None and frame_skip < 1:
            raise ValueError(f"frame_skip must be at least 1, got {frame_skip}")
        if not (math.isfinite(approach_jitter_m) and 0.0 <= approach_jitter_m <= 0.02):
            raise ValueError(f"approach_jitter_m must lie in 0..0.02 m, got {approach_jitter_m}")
        if not 0 <= subjects <= 99:
            raise ValueError(
                f"subjects must be 0 (the scenario's) or a count up to 99, got {subjects}"
            )
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ValueError(f"width and height must lie in 16..4096, got {width} x {height}")
        self.scenario = _resolve_scenario(scenario)
        self.subjects = subjects
        self.render_mode = render_mode
        self.width = width
        self.height = height
        self.approach_jitter_m = approach_jitter_m
        self.glove_observation = glove_observation
        self.touch_observation = touch_observation
        self.action_type = action_type
        self._requested_frame_skip = frame_skip
        self._renderer: Any = None
        self._viewer: Any = None
        self._view: Any = None
        self._last_frame_time = 0.0
        self._load(self.scenario.source)
        fps = round(1.0 / self.dt)
        if fps != self.metadata["render_fps"]:
            self.metadata = {**self.metadata, "render_fps": fps}

        low_deg = np.degrees(self.episode.actuators.low)
        high_deg = np.degrees(self.episode.actuators.high)
        if action_type == "degrees":
            self.action_space = spaces.Box(low_deg, high_deg, dtype=np.float64)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(len(JOINT_NAMES),), dtype=np.float32)
        # Finite bounds (checked by gymnasium): joints within their range plus a margin, the
        # object within 5 m of the palm; observations are clipped to them.
        joint_range = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES]]
        low = [joint_range[:, 0] - 0.5, [-5.0] * 3, [-1.0] * 4, [-5.0, 0.0]]
        high = [joint_range[:, 1] + 0.5, [5.0] * 3, [1.0] * 4, [5.0, 1.0]]
        if glove_observation:
            low.append([GLOVE_RANGE[0]] * 5)
            high.append([GLOVE_RANGE[1]] * 5)
        if touch_observation:
            low.append([0.0] * len(self.episode.hand_bodies))
            high.append([TOUCH_MAX_N] * len(self.episode.hand_bodies))
        self.observation_space = spaces.Box(
            np.concatenate(low), np.concatenate(high), dtype=np.float64
        )
        self._start()

    def _load(self, source: SourceSection) -> None:
        """The episode for the subject of `source`: the scenario's setup, as `glovesim run`."""
        from glovesim.sim.runner import prepare_scenario

        scenario = dataclasses.replace(self.scenario, source=source)
        setup = prepare_scenario(scenario)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            # The viewer shows one model: a new subject's hand needs a new window.
            self._viewer.close()
            self._viewer = None
        self.source = source
        self.setup = setup
        self.episode = Episode(setup, log_fps=None)
        self.model: mujoco.MjModel = self.episode.model
        self.data: mujoco.MjData = self.episode.data
        self.actuators = self.episode.actuators
        substeps = self.episode.substeps
        requested = self._requested_frame_skip
        if requested is None:
            requested = _DEFAULT_TICKS_PER_STEP * substeps
        if requested % substeps:
            raise ValueError(
                f"frame_skip must be a multiple of the {substeps} physics steps of one "
                f"{CONTROL_DT * 1000:.0f} ms control tick, got {requested}"
            )
        self.frame_skip = requested
        self.ticks_per_step = requested // substeps
        self.dt = self.frame_skip * float(self.model.opt.timestep)
        self._ctrl_low = self.actuators.low.copy()
        self._ctrl_span = self.actuators.high - self.actuators.low
        self._close_start = self.episode.phase_start("close")
        self._first_tick = 0
        self._glove: GloveFrames | None = None

    @property
    def episode_s(self) -> float:
        """How long the episode proper lasts, s (the settle excluded; a grasp tried again,
        glovesim.sim.retry, lasts longer from when it starts)."""
        return self.episode.duration_s - self._close_start

    @property
    def episode_steps(self) -> int:
        """Steps of the episode proper: the ticks after the settling, a step's worth at a time
        (as episode_s, longer from a retry's start)."""
        total = self.episode.total_ticks
        assert total is not None
        return math.ceil((total - self._first_tick) / self.ticks_per_step)

    # --- helpers a scripted policy uses --------------------------------------------------------

    def action_from_degrees(self, angles_deg: np.ndarray) -> np.ndarray:
        """The action that sets the 20 joint targets (degrees, JOINT_NAMES order): in
        "degrees" the angles themselves (float64, the engine clips), else normalized."""
        angles = np.asarray(angles_deg, dtype=float)
        if self.action_type == "degrees":
            return angles.copy()
        targets = self.actuators.ctrl_vector(angles)
        action = 2.0 * (targets - self._ctrl_low) / self._ctrl_span - 1.0
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def reference_angles(self, time_s: float | None = None) -> np.ndarray:
        """The subject's reference posture (degrees, 20 joints) for the coming step, scripted
        as the engine scripts its glove: the closing trial's frame due, held at its last
        frame, plus the scenario's squeeze as it ramps in. time_s (s into the episode) asks
        for another time (the reference frame then, and the squeeze share as of then)."""
        reference = self.setup.frames.reference
        if reference is None:
            raise SimulationError(f"{self.scenario.name}: the source has no reference angles")
        if time_s is None:
            return self.episode.scripted_targets(reference)
        return self.episode.scripted_targets(reference, t=float(time_s) + self._close_start)

    def glove_frames(self) -> GloveFrames:
        """The episode subject's glove frames (the five sensor values): the scenario's own when
        its source has them, else the synthetic glove on the same motion (same subject, seed)."""
        if self._glove is None:
            frames = self.setup.frames
            if frames.sensors is None:
                synthetic = dataclasses.replace(self.source, kind="synthetic")
                frames = glove_frames(synthetic, self.scenario.pattern)
            self._glove = frames
        return self._glove

    def glove_values(self) -> np.ndarray:
        """The five sensor values of the glove frame due at the coming step."""
        frames = self.glove_frames()
        assert frames.sensors is not None
        index = min(self.episode.due_frame(), len(frames) - 1)
        return np.asarray(frames.sensors[index], dtype=float)

    @property
    def time_s(self) -> float:
        """Simulated time since the episode's steps began (reset's settling excluded)."""
        return self.episode.time_s - self._close_start

    def hand_object_contacts(self) -> int:
        """How many contacts join the hand and the object now."""
        return self.episode.contacts()

    def phase_at(self, time_s: float) -> str:
        """The phase at `time_s` into the episode."""
        return self.episode.phase_at(time_s + self._close_start)

    # --- gymnasium API ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self.subjects:
            index = int(self.np_random.integers(1, self.subjects + 1))
            trial_seed = int(self.np_random.integers(0, 2**31 - 1))
            source = dataclasses.replace(
                self.scenario.source, subject=f"s{index:02d}", seed=trial_seed
            )
            self._load(source)
        jitter = self.np_random.uniform(-self.approach_jitter_m, self.approach_jitter_m, 3)
        self._start(jitter)
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset()")
        targets = self._targets(action)
        episode = self.episode
        for _ in range(self.ticks_per_step):
            if not episode.tick(targets):
                break
        failure = episode.failure
        terminated = episode.done
        reward = 0.0 if failure else self._progress_reward()
        info = self._info()
        if terminated:
            self._done = True
            if failure:
                info.update(success=False, reason=failure, failure=failure)
            else:
                success = info["is_success"]
                info.update(success=success, reason=episode.outcome()[0] or "ok")
                reward += 1.0 if success else 0.0
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(reward), terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "human":
            self._render_human()
            return None
        if self.render_mode != "rgb_array":
            return None
        from glovesim.sim.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.model, self.width, self.height)
        return self._renderer.render(self.data, self._camera())

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # --- internals -----------------------------------------------------------------------------

    def _start(self, jitter: np.ndarray | None = None) -> None:
        """The episode from the start: reset, then the settle phase by the scenario's script."""
        episode = self.episode
        offset = None if jitter is None or not np.any(jitter) else jitter
        episode.reset(wrist_offset_m=offset)
        while not episode.done and episode.phase_at(episode.time_s) == PHASES[0]:
            episode.tick()
        self._object_start_z = float(self.data.xpos[episode.object][2])
        self._first_tick = episode.ticks
        self._done = False
        self._view = None

    def _targets(self, action: np.ndarray) -> np.ndarray:
        """The action as joint targets in degrees; a malformed action raises ActionError."""
        values = np.asarray(action, dtype=float)
        if values.shape != (len(JOINT_NAMES),):
            raise ActionError(f"action must have shape ({len(JOINT_NAMES)},), got {values.shape}")
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            names = ", ".join(JOINT_NAMES[i] for i in bad[:4])
            raise ActionError(f"action holds NaN or inf for {names}: nothing was applied")
        if self.action_type == "degrees":
            return values
        ctrl = self._ctrl_low + (np.clip(values, -1.0, 1.0) + 1.0) / 2.0 * self._ctrl_span
        return np.degrees(ctrl)

    def _camera(self) -> Any:
        if self._view is None:
            from glovesim.sim.camera import frame_subject

            # Frame the start and the lifted end, so the camera keeps still through a lift.
            lifted = mujoco.MjData(self.model)
            lifted.qpos[:] = self.data.qpos
            root = self.episode.hand_root_qpos
            lifted.qpos[root : root + 3] += np.array([0.0, 0.0, self.scenario.phases.lift_m])
            mujoco.mj_kinematics(self.model, lifted)
            self._view = frame_subject(
                self.model, [self.data, lifted], aspect=self.width / self.height, margin=0.85
            )
        return self._view

    def _render_human(self) -> None:
        if self._viewer is None:
            from glovesim.sim.viewer import open_viewer

            self._viewer = open_viewer(self.model, self.data, frame=False)
            with self._viewer.lock():
                self._camera().apply(self._viewer.cam)
        if not self._viewer.is_running():
            return  # the user closed the window: the episode goes on headless
        self._viewer.sync()
        # Real time at render_fps, as gymnasium's human rendering runs.
        pause = self._last_frame_time + 1.0 / self.metadata["render_fps"] - time.perf_counter()
        if pause > 0:
            time.sleep(pause)
        self._last_frame_time = time.perf_counter()

    def _rise(self) -> float:
        return float(self.data.xpos[self.episode.object][2]) - self._object_start_z

    def _progress_reward(self) -> float:
        phases = self.scenario.phases
        if self.phase_at(self.time_s - 1e-9) not in ("lift", "hold") or phases.lift_m <= 0:
            return 0.0
        share = self.dt / (phases.lift_s + phases.hold_s)
        return float(np.clip(self._rise() / phases.lift_m, 0.0, 1.0)) * share

    def _observation(self) -> np.ndarray:
        episode, data = self.episode, self.data
        joints = data.qpos[episode.joint_qpos]
        object_qpos = int(self.model.jnt_qposadr[self.model.body_jntadr[episode.object]])
        quat = data.qpos[object_qpos + 3 : object_qpos + 7]
        progress = min(1.0, max(0.0, self.time_s / self.episode_s))
        parts = [joints, episode.object_state()[1], quat, [self._rise(), progress]]
        if self.glove_observation:
            parts.append(self.glove_values())
        if self.touch_observation:
            parts.append(episode.touch_forces())
        obs = np.concatenate(parts).astype(np.float64)
        # After a blow-up the state may hold NaN; the episode has terminated, keep obs finite.
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self) -> dict[str, Any]:
        episode = self.episode
        slip = episode.slip_mm()
        reason = episode.outcome()[0]
        return {
            "is_success": not reason,
            "phase": self.phase_at(self.time_s),
            "time_s": self.time_s,
            "rise_m": self._rise(),
            "slip_mm": 0.0 if math.isnan(slip) else slip,
            "max_penetration_mm": episode.max_penetration_mm,
            "contacts": episode.contacts(),
            "subject": self.source.subject,
        }
