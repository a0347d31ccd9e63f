"""Run a grasp scenario headless: phases, the control loop, and the metrics.

Phases (durations from the scenario's [phases]):
  settle   the object rests on its support; the hand waits open at the approach pose, holding
           the glove's first frame
  close    the glove signal closes the hand: each frame's angles become the actuator targets
           at the frame's time (zero-order hold between frames, as a live glove would); with a
           [hand].approach the wrist starts that far short and arrives during its last
           approach_s (a hand that reaches while it shapes the grasp)
  squeeze  the scenario's squeeze offsets ramp in on the flexion targets (a grasp closes a
           little past contact: a position servo pushes with kp x how far its target lies
           inside the object, so targets at the surface hold nothing)
  release  the support goes (a held object's weld is switched off); the fingers alone hold it
  lift     the wrist rises lift_m (10 cm) in lift_s (1 s) along a minimum-jerk profile
  hold     the hand keeps still for hold_s (2 s)

Metrics: success; lift of the object; its slip relative to the palm from the end of release to
the end; the deepest hand-object contact (from contact dist); hand-object contacts at the end;
simulated and wall time. A run that becomes unstable (NaN, any MuJoCo warning) is a failure
with its reason, never an exception.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from glovesim.errors import GlovesimError
from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints
from glovesim.sim.hand import (
    MOCAP_BODY,
    NOMINAL_HAND_LENGTH_M,
    OBJECT_BODY,
    OBJECT_HOLD,
    HandActuators,
    ObjectPlacement,
    build_scene,
    hand_qpos,
)
from glovesim.sim.perturbation import Perturbation
from glovesim.sim.scenario import Scenario, load_scenario, scenario_files
from glovesim.sources import GloveFrames, calibrate_for_source, frame_angles, glove_frames

__all__ = [
    "PHASES",
    "RunLog",
    "RunResult",
    "ScenarioSetup",
    "format_table",
    "minimum_jerk",
    "prepare_scenario",
    "render_result",
    "run_path",
    "run_scenario",
]

PHASES: tuple[str, ...] = ("settle", "close", "squeeze", "release", "lift", "hold")
LOG_FPS = 30.0
# Joint targets and the wrist are updated at 100 Hz, the DG5's rate.
CONTROL_DT = 0.01
# A hand that starts deeper than this inside its object is a badly posed scenario.
INITIAL_OVERLAP_M = 0.001


def euler_quat(euler_deg: Sequence[float]) -> np.ndarray:
    """(w, x, y, z) of xyz Euler angles in degrees (MJCF's default sequence)."""
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(np.asarray(euler_deg, dtype=float)), "xyz")
    return quat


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
        }


@dataclass
class ScenarioSetup:
    """Everything a run needs, before the first step: the model, where things start, and the
    joint targets of every glove frame (degrees, JOINT_NAMES order)."""

    scenario: Scenario
    model: mujoco.MjModel
    frames: GloveFrames
    targets: np.ndarray
    method: str | None
    hand_length_m: float
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    perturbation: Perturbation = field(default_factory=Perturbation)


def prepare_scenario(
    scenario: Scenario, *, perturbation: Perturbation | None = None
) -> ScenarioSetup:
    """Frames from the source, the estimator when the source needs one, and the scene; with a
    `perturbation`, the wrist's approach pose and the object as it asks
    (glovesim.sim.perturbation)."""
    perturbation = perturbation or Perturbation()
    frames = glove_frames(scenario.source, scenario.pattern)
    if len(frames) < 2:
        raise GlovesimError(f"{frames.label}: fewer than two glove frames")
    method = None
    estimator = None
    if scenario.source.kind != "reference":
        method = scenario.estimator.method
        estimator = calibrate_for_source(
            scenario.source,
            method,
            scenario.estimator.calibration,
            trials=scenario.estimator.trials,
        )
    targets = frame_angles(frames, estimator)
    length_mm = scenario.hand.length_mm or frames.hand_length_mm
    hand_length_m = length_mm / 1000.0 if length_mm else NOMINAL_HAND_LENGTH_M
    scale = hand_length_m / NOMINAL_HAND_LENGTH_M
    object_pos = np.asarray(scenario.object.position)
    hand_pos = object_pos + scale * np.asarray(scenario.hand.offset)
    hand_quat = euler_quat(scenario.hand.euler)
    if not perturbation.is_identity:
        hand_pos, hand_quat = perturbation.wrist_pose(hand_pos, hand_quat)
    placement = ObjectPlacement(
        name=scenario.object.name,
        pos=tuple(object_pos),
        quat=tuple(euler_quat(scenario.object.euler)),
        support=scenario.object.support,
    )
    model = build_scene(hand_length_m, placement, hand_pos=hand_pos, hand_quat=hand_quat)
    if not perturbation.is_identity:
        perturbation.apply_to_object(model, model.body(OBJECT_BODY).id)
    return ScenarioSetup(
        scenario=scenario,
        model=model,
        frames=frames,
        targets=targets,
        method=method,
        hand_length_m=hand_length_m,
        hand_pos=hand_pos,
        hand_quat=hand_quat,
        perturbation=perturbation,
    )


def minimum_jerk(tau: float) -> float:
    """The minimum-jerk profile from 0 to 1 over tau in [0, 1]: wrist reaches and lifts."""
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


def _squeeze_vector(scenario: Scenario) -> np.ndarray:
    offsets = np.zeros(len(JOINT_NAMES))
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
    body_of = model.geom_bodyid
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        inside[b] = a == root
    return inside[body_of]


def run_scenario(
    scenario: Scenario | str | Path,
    *,
    log_fps: float | None = LOG_FPS,
    configure: Callable[[mujoco.MjModel], None] | None = None,
    setup: ScenarioSetup | None = None,
    perturbation: Perturbation | None = None,
) -> RunResult:
    """Run one scenario. `configure(model)` may change the compiled model before the run (the
    benchmark and the tests use it); `log_fps=None` keeps no log (fastest); `perturbation`
    moves the wrist and changes the object (glovesim.sim.perturbation; a given `setup` must
    have been prepared with the same one)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if setup is not None and perturbation is not None and setup.perturbation != perturbation:
        raise ValueError("run_scenario: the setup was prepared with another perturbation")
    wall_start = time.perf_counter()
    setup = setup or prepare_scenario(scenario, perturbation=perturbation)
    setup_s = time.perf_counter() - wall_start
    model = setup.model
    if scenario.physics.timestep_s is not None:
        # The scenario's step (a setup may be shared between runs: setting it is idempotent).
        model.opt.timestep = scenario.physics.timestep_s
    if configure is not None:
        configure(model)
    data = mujoco.MjData(model)
    actuators = HandActuators(model)
    phases = scenario.phases
    dt = model.opt.timestep

    frame_t = setup.frames.t
    targets = setup.targets
    reference = setup.frames.reference
    squeeze = _squeeze_vector(scenario)
    close_s = float(frame_t[-1]) + dt
    durations = {
        "settle": phases.settle_s,
        "close": close_s,
        "squeeze": phases.squeeze_s,
        "release": phases.release_s,
        "lift": phases.lift_s,
        "hold": phases.hold_s,
    }
    starts: dict[str, float] = {}
    clock = 0.0
    for name in PHASES:
        starts[name] = clock
        clock += durations[name]
    total = clock

    # Start in the glove's first posture so the fingers do not swing in from flat.
    mujoco.mj_resetData(model, data)
    first = dict(zip(JOINT_NAMES, targets[0], strict=True))
    hand_qpos(model, data.qpos, first)
    actuators.apply_vector(data, targets[0])
    mujoco.mj_forward(model, data)

    hand_root = model.body("palm").id
    object_id = model.body(OBJECT_BODY).id
    hand_geom = _body_geoms(model, hand_root)
    object_geom = model.geom_bodyid == object_id
    mocap = int(model.body_mocapid[model.body(MOCAP_BODY).id])
    hold_eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, OBJECT_HOLD)
    # mocap_start: the approach pose, where the lift begins. With [hand].approach the wrist
    # starts that far short of it and travels in during the last approach_s of the close.
    mocap_start = data.mocap_pos[mocap].copy()
    approach = (setup.hand_length_m / NOMINAL_HAND_LENGTH_M) * np.asarray(scenario.hand.approach)
    approach_s = min(scenario.hand.approach_s, close_s)
    reaching = bool(np.any(approach))
    if reaching:
        root_adr = int(model.jnt_qposadr[model.body_jntadr[hand_root]])
        data.mocap_pos[mocap] = mocap_start - approach
        data.qpos[root_adr : root_adr + 3] -= approach
        mujoco.mj_forward(model, data)

    logging = log_fps is not None and log_fps > 0
    log_time: list[float] = []
    log_qpos: list[np.ndarray] = []
    log_ref: list[np.ndarray] = []
    log_mpos: list[np.ndarray] = []
    log_mquat: list[np.ndarray] = []
    log_phase: list[str] = []

    warnings_before = data.warning.number.copy()
    warnings_total = int(warnings_before.sum())
    # Controls change at the glove's rate, not every physics step: one Python tick per
    # CONTROL_DT, the steps in between run inside MuJoCo (mj_step with nstep).
    substeps = max(1, round(CONTROL_DT / dt))
    n_ticks = math.ceil(total / (substeps * dt))
    log_every = max(1, round(1.0 / (log_fps * substeps * dt))) if logging else 0
    qpos_adr = model.jnt_qposadr[[model.joint(name).id for name in JOINT_NAMES]]
    low = model.jnt_range[[model.joint(name).id for name in JOINT_NAMES], 0]
    high = model.jnt_range[[model.joint(name).id for name in JOINT_NAMES], 1]
    ref_rad = None if reference is None else np.clip(np.radians(reference), low, high)
    max_pen = 0.0
    reason = ""
    lift_start_obj: np.ndarray | None = None
    lift_start_rel: np.ndarray | None = None
    frame_index = 0
    released = False
    tick = 0
    phase = "settle"
    current = targets[0]
    initial = _deepest(data, hand_geom, object_geom)
    if initial > INITIAL_OVERLAP_M:
        reason = (
            f"the open hand overlaps the object by {initial * 1000:.1f} mm at the approach "
            "pose ([hand].offset)"
        )
        n_ticks = 0
    for tick in range(n_ticks):
        t = tick * substeps * dt
        while phase != "hold" and t >= starts[PHASES[PHASES.index(phase) + 1]] - 1e-9:
            phase = PHASES[PHASES.index(phase) + 1]
        if phase == "close":
            tc = t - starts["close"]
            while frame_index + 1 < len(frame_t) and frame_t[frame_index + 1] <= tc:
                frame_index += 1
            current = targets[frame_index]
        elif phase != "settle":
            frame_index = len(frame_t) - 1
            current = targets[-1]
        if phase in ("squeeze", "release", "lift", "hold"):
            ramp = 1.0
            if phase == "squeeze" and phases.squeeze_s > 0:
                ramp = (t - starts["squeeze"]) / phases.squeeze_s
            command = current + ramp * squeeze
        else:
            command = current
        if not np.all(np.isfinite(command)):
            reason = f"non-finite joint target at t={t:.3f} s"
            break
        actuators.apply_vector(data, command)
        if reaching and phase in ("settle", "close"):
            reach_start = starts["squeeze"] - approach_s
            tau = (t - reach_start) / approach_s if approach_s > 0 else 1.0
            data.mocap_pos[mocap] = mocap_start - approach * (1.0 - minimum_jerk(tau))
        elif reaching and phase == "squeeze":
            data.mocap_pos[mocap] = mocap_start
        if phase in ("release", "lift", "hold") and not released:
            released = True
            if hold_eq >= 0:
                data.eq_active[hold_eq] = 0
        if phase in ("lift", "hold"):
            if lift_start_obj is None:
                lift_start_obj, lift_start_rel = _object_state(data, object_id, hand_root)
            rise = phases.lift_m * minimum_jerk((t - starts["lift"]) / phases.lift_s)
            data.mocap_pos[mocap] = mocap_start + np.array([0.0, 0.0, rise])

        if logging and tick % log_every == 0:
            log_time.append(t)
            log_qpos.append(data.qpos.copy())
            log_mpos.append(data.mocap_pos.copy())
            log_mquat.append(data.mocap_quat.copy())
            log_phase.append(phase)
            if ref_rad is not None:
                row = data.qpos.copy()
                row[qpos_adr] = ref_rad[frame_index if phase != "settle" else 0]
                log_ref.append(row)

        mujoco.mj_step(model, data, nstep=substeps)

        if data.warning.number.sum() > warnings_total:
            names = _warning_names(data, warnings_before)
            reason = f"unstable at t={t:.2f} s: MuJoCo warning {names}"
            break
        max_pen = max(max_pen, _deepest(data, hand_geom, object_geom))
    else:
        tick = n_ticks

    if not reason and not np.all(np.isfinite(data.qpos)):
        reason = "NaN in the state"
    steps_done = (tick if reason else n_ticks) * substeps
    sim_time = steps_done * dt

    lift = math.nan
    slip = math.nan
    contacts = _hand_object_contacts(data, hand_geom, object_geom)
    if not reason:
        end_obj, end_rel = _object_state(data, object_id, hand_root)
        if lift_start_obj is None or lift_start_rel is None:
            reason = "the run ended before the lift"
        else:
            lift = float(end_obj[2] - lift_start_obj[2])
            slip = float(np.linalg.norm(end_rel - lift_start_rel) * 1000.0)
            crit = scenario.success
            problems = []
            if contacts == 0:
                problems.append("the object is not touching the hand")
            if lift < crit.min_lift_m:
                problems.append(f"lifted {lift * 100:.1f} cm < {crit.min_lift_m * 100:.1f} cm")
            if slip > crit.max_slip_mm:
                problems.append(f"slipped {slip:.1f} mm > {crit.max_slip_mm:.1f} mm")
            if max_pen * 1000.0 > crit.max_penetration_mm:
                problems.append(
                    f"penetration {max_pen * 1000:.2f} mm > {crit.max_penetration_mm:.2f} mm"
                )
            reason = "; ".join(problems)
    success = not reason
    wall = time.perf_counter() - wall_start

    log = None
    if logging and log_qpos:
        log = RunLog(
            fps=1.0 / (log_every * substeps * dt),
            time=np.asarray(log_time),
            qpos=np.asarray(log_qpos),
            mocap_pos=np.asarray(log_mpos),
            mocap_quat=np.asarray(log_mquat),
            reference_qpos=np.asarray(log_ref) if log_ref else None,
            phase=log_phase,
        )
    return RunResult(
        scenario=scenario.name,
        path=None if scenario.path is None else str(scenario.path),
        grasp=scenario.grasp,
        source=setup.frames.label,
        method=setup.method,
        success=success,
        reason=reason or "ok",
        lift_m=lift,
        slip_mm=slip,
        max_penetration_mm=max_pen * 1000.0,
        contacts=contacts,
        sim_time_s=sim_time,
        wall_time_s=wall,
        steps=steps_done,
        setup_s=setup_s,
        timestep_s=float(dt),
        phase_times=starts,
        log=log,
        model=model,
    )


def _object_state(
    data: mujoco.MjData, object_id: int, hand_root: int
) -> tuple[np.ndarray, np.ndarray]:
    """Object centre in the world, and in the palm's frame."""
    pos = data.xpos[object_id].copy()
    rel = data.xmat[hand_root].reshape(3, 3).T @ (pos - data.xpos[hand_root])
    return pos, rel


def _deepest(data: mujoco.MjData, hand_geom: np.ndarray, object_geom: np.ndarray) -> float:
    """Deepest hand-object penetration now (m, >= 0)."""
    ncon = data.ncon
    if not ncon:
        return 0.0
    geoms = data.contact.geom[:ncon]
    pair = (hand_geom[geoms[:, 0]] & object_geom[geoms[:, 1]]) | (
        hand_geom[geoms[:, 1]] & object_geom[geoms[:, 0]]
    )
    if not pair.any():
        return 0.0
    return max(0.0, -float(data.contact.dist[:ncon][pair].min()))


def _hand_object_contacts(
    data: mujoco.MjData, hand_geom: np.ndarray, object_geom: np.ndarray
) -> int:
    ncon = data.ncon
    if not ncon:
        return 0
    geoms = data.contact.geom[:ncon]
    pair = (hand_geom[geoms[:, 0]] & object_geom[geoms[:, 1]]) | (
        hand_geom[geoms[:, 1]] & object_geom[geoms[:, 0]]
    )
    return int(pair.sum())


def render_result(result: RunResult, path: str | Path) -> Path:
    """A picture (.png: the held grasp at the end) or a video (.mp4 / .gif) of a logged run,
    with the reference posture beside it when the source has one (glovesim.sim.render)."""
    if result.log is None or result.model is None:
        raise GlovesimError("this run kept no log to render (run with log_fps set)")
    try:
        from glovesim.sim.render import render_file
    except ImportError as error:
        raise GlovesimError(f"rendering is unavailable: {error}") from None
    log = result.log
    return render_file(
        result.model,
        log.qpos,
        path,
        fps=log.fps,
        reference_frames=log.reference_qpos,
        mocap_pos=log.mocap_pos,
        mocap_quat=log.mocap_quat,
    )


def run_path(path: str | Path, *, render: str | Path | None = None) -> list[RunResult]:
    """Run a scenario file, or every *.toml of a folder in name order; with `render`, write a
    picture or video of the (single) scenario's run."""
    files = scenario_files(path)
    if render is not None and len(files) != 1:
        raise GlovesimError(f"--render takes one scenario file, {path} holds {len(files)}")
    results = [run_scenario(file, log_fps=LOG_FPS if render else None) for file in files]
    if render is not None:
        render_result(results[0], render)
    return results


def format_table(results: Sequence[RunResult]) -> str:
    """The results as a fixed-width table, one row per scenario."""
    width = max([12, *(len(r.scenario) for r in results)])
    header = (
        f"{'scenario':<{width}} {'ok':<4} {'lift cm':>7} {'slip mm':>7} {'pen mm':>6} "
        f"{'contacts':>8} {'sim s':>6} {'wall s':>6} {'x real':>6}  reason"
    )
    lines = [header, "-" * len(header)]
    for r in results:

        def cell(value: float, scale: float, width: int, digits: int) -> str:
            return (
                f"{value * scale:>{width}.{digits}f}" if math.isfinite(value) else f"{'-':>{width}}"
            )

        lines.append(
            f"{r.scenario:<{width}} {'yes' if r.success else 'NO':<4} {cell(r.lift_m, 100, 7, 1)} "
            f"{cell(r.slip_mm, 1, 7, 1)} {cell(r.max_penetration_mm, 1, 6, 2)} "
            f"{r.contacts:>8d} {r.sim_time_s:>6.2f} {r.wall_time_s:>6.2f} "
            f"{r.realtime_factor:>6.0f}  {r.reason}"
        )
    passed = sum(r.success for r in results)
    lines.append(f"{passed}/{len(results)} scenarios succeeded")
    return "\n".join(lines)
