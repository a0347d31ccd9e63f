"""Run a grasp scenario headless: the setup (glove frames, estimator, scene) and one episode of
the engine (glovesim.sim.episode, which holds the phases, the control loop and the metrics).

Entry points: `prepare_scenario` (everything before the first step), `run_scenario` (one run,
a RunResult), `run_path` (a file or a folder, as `glovesim run`), `prepare_live` (the scene of a
live session, for teleop). A run that becomes unstable (NaN, any MuJoCo warning) is a failure
with its reason, never an exception.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from glovesim.errors import GlovesimError
from glovesim.joints import JOINT_NAMES
from glovesim.outputs import check_outputs
from glovesim.sim.episode import CONTROL_DT, LOG_FPS, Episode, ScenarioSetup
from glovesim.sim.hand import (
    HOME_POS,
    HOME_QUAT,
    NOMINAL_HAND_LENGTH_M,
    OBJECT_BODY,
    ObjectPlacement,
    build_scene,
)
from glovesim.sim.metrics import RunLog, RunResult
from glovesim.sim.perturbation import Perturbation
from glovesim.sim.phases import PHASES, minimum_jerk
from glovesim.sim.scenario import Scenario, load_scenario, scenario_files
from glovesim.sources import GloveFrames, calibrate_for_source, frame_angles, glove_frames

__all__ = [
    "CONTROL_DT",
    "LOG_FPS",
    "PHASES",
    "RunLog",
    "RunResult",
    "ScenarioSetup",
    "euler_quat",
    "format_table",
    "minimum_jerk",
    "prepare_live",
    "prepare_scenario",
    "render_result",
    "run_path",
    "run_scenario",
]


def euler_quat(euler_deg: Sequence[float]) -> np.ndarray:
    """(w, x, y, z) of xyz Euler angles in degrees (MJCF's default sequence)."""
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians(np.asarray(euler_deg, dtype=float)), "xyz")
    return quat


def _scene(
    scenario: Scenario, hand_length_m: float, perturbation: Perturbation | None = None
) -> tuple[mujoco.MjModel, np.ndarray, np.ndarray]:
    """The scenario's scene for a hand of that length: (model, wrist position, orientation);
    with a perturbation, the wrist's approach pose and the object as it asks."""
    scale = hand_length_m / NOMINAL_HAND_LENGTH_M
    object_pos = np.asarray(scenario.object.position)
    hand_pos = object_pos + scale * np.asarray(scenario.hand.offset)
    hand_quat = euler_quat(scenario.hand.euler)
    if perturbation is not None and not perturbation.is_identity:
        hand_pos, hand_quat = perturbation.wrist_pose(hand_pos, hand_quat)
    placement = ObjectPlacement(
        name=scenario.object.name,
        pos=tuple(object_pos),
        quat=tuple(euler_quat(scenario.object.euler)),
        support=scenario.object.support,
    )
    model = build_scene(hand_length_m, placement, hand_pos=hand_pos, hand_quat=hand_quat)
    if perturbation is not None and not perturbation.is_identity:
        perturbation.apply_to_object(model, model.body(OBJECT_BODY).id)
    return model, hand_pos, hand_quat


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
    model, hand_pos, hand_quat = _scene(scenario, hand_length_m, perturbation)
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


def prepare_live(scenario: Scenario | str | Path | None = None) -> ScenarioSetup:
    """The scene of a live session (teleop): the hand alone, or a scenario's object where the
    file puts it and the hand at its approach pose, sized by [hand].length_mm (else nominal:
    a live glove brings no hand length). The hand starts flat; no glove frames are read."""
    hand_length_m = NOMINAL_HAND_LENGTH_M
    if scenario is None:
        model = build_scene()
        hand_pos, hand_quat = np.asarray(HOME_POS), np.asarray(HOME_QUAT)
    else:
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario)
        if scenario.hand.length_mm:
            hand_length_m = scenario.hand.length_mm / 1000.0
        model, hand_pos, hand_quat = _scene(scenario, hand_length_m)
    frames = GloveFrames(
        t=np.zeros(1),
        sensors=None,
        reference=None,
        pattern="" if scenario is None else scenario.pattern,
        hand_length_mm=None,
        label="live glove",
    )
    return ScenarioSetup(
        scenario=scenario,
        model=model,
        frames=frames,
        targets=np.zeros((1, len(JOINT_NAMES))),
        method=None,
        hand_length_m=hand_length_m,
        hand_pos=hand_pos,
        hand_quat=hand_quat,
    )


def run_scenario(
    scenario: Scenario | str | Path,
    *,
    log_fps: float | None = LOG_FPS,
    configure: Callable[[mujoco.MjModel], None] | None = None,
    setup: ScenarioSetup | None = None,
    perturbation: Perturbation | None = None,
) -> RunResult:
    """Run one scenario: one Episode ticked through its phases by the scenario's own script.
    `configure(model)` may change the compiled model before the run (the benchmark and the
    tests use it); `log_fps=None` keeps no log (fastest); `setup` reuses a prepared setup;
    `perturbation` moves the wrist and changes the object (glovesim.sim.perturbation; a given
    `setup` must have been prepared with the same one)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if setup is not None and perturbation is not None and setup.perturbation != perturbation:
        raise ValueError("run_scenario: the setup was prepared with another perturbation")
    wall_start = time.perf_counter()
    setup = setup or prepare_scenario(scenario, perturbation=perturbation)
    setup_s = time.perf_counter() - wall_start
    episode = Episode(setup, log_fps=log_fps, configure=configure)
    return episode.run_to_end(setup_s=setup_s)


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


def run_path(
    path: str | Path, *, render: str | Path | None = None, allow_outside: bool = False
) -> list[RunResult]:
    """Run a scenario file, or every *.toml of a folder in name order (or a packaged scenario
    or folder by name); with `render`, write a picture or video of the (single) scenario's
    run. `allow_outside` lets the scenarios read files outside their folder."""
    files = scenario_files(path)
    if render is not None and len(files) != 1:
        raise GlovesimError(f"--render takes one scenario file, {path} holds {len(files)}")
    scenarios = [load_scenario(file, allow_outside=allow_outside) for file in files]
    if render is not None:
        check_outputs([render], scenarios[0].input_files())
    results = [run_scenario(s, log_fps=LOG_FPS if render else None) for s in scenarios]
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
