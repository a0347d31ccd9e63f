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
from glovesim.sim.episode import CONTROL_DT, LOG_FPS, Episode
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
from glovesim.sim.placement import (
    FITTED_DIGITS,
    WRAP_GRASPS,
    Placement,
    approach_directions,
    approach_distance,
    set_hand_pose,
    solve_placement,
)
from glovesim.sim.scenario import Scenario, load_scenario, scenario_files
from glovesim.sim.setup import ScenarioSetup
from glovesim.sources import GloveFrames, calibrate_for_source, frame_angles, glove_frames
from glovesim.subjects import PostureFit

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
    "object_fit_for",
    "place_wrist",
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
    """The scenario's scene for a hand of that length: (model, nominal wrist position,
    orientation); with a perturbation, the object as it asks (the wrist's error is applied to
    the placed wrist, `place_wrist`)."""
    scale = hand_length_m / NOMINAL_HAND_LENGTH_M
    object_pos = np.asarray(scenario.object.position)
    hand_pos = object_pos + scale * np.asarray(scenario.hand.offset)
    hand_quat = euler_quat(scenario.hand.euler)
    placement = ObjectPlacement(
        name=scenario.object.name,
        pos=tuple(object_pos),
        quat=tuple(euler_quat(scenario.object.euler)),
        support=scenario.object.support,
    )
    model = build_scene(hand_length_m, placement, hand_pos=hand_pos, hand_quat=hand_quat)
    if perturbation is not None and not perturbation.is_identity:
        perturbation.apply_to_object(model, model.body(OBJECT_BODY).id)
        # The constants MuJoCo derives from masses at compile time (subtree masses, the bodies'
        # inverse weights its constraint softness is scaled by) follow the new mass; stale
        # ones made the scaled key's contacts diverge (BADQACC) in the perturbed grid.
        mujoco.mj_setConst(model, mujoco.MjData(model))
    return model, hand_pos, hand_quat


def prepare_scenario(
    scenario: Scenario, *, perturbation: Perturbation | None = None
) -> ScenarioSetup:
    """Frames from the source, the estimator when the source needs one, and the scene; with a
    `perturbation`, the wrist's approach pose and the object as it asks
    (glovesim.sim.perturbation)."""
    perturbation = perturbation or Perturbation()
    fitted: list[Placement] = []
    scene = None
    if _fits_posture(scenario):
        # The subject's hand length is known before its trial is: the scene is built once, for
        # the fit and the run (a perturbed mass or friction does not move a distance query).
        from glovesim.sources import subject_for

        source = scenario.source
        length_mm = (
            scenario.hand.length_mm or subject_for(source.subject, source.seed).hand_length_mm
        )
        scene = _scene(scenario, length_mm / 1000.0, perturbation)
    fit = _object_fit(scenario, scene, fitted) if scene is not None else None
    frames = glove_frames(scenario.source, scenario.pattern, fit)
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
    if scene is None:
        scene = _scene(scenario, hand_length_m, perturbation)
    model, hand_pos, hand_quat = scene
    hand_pos, hand_quat, approach = place_wrist(
        model,
        scenario,
        frames,
        targets,
        hand_pos,
        hand_quat,
        hand_length_m,
        perturbation,
        placed=fitted[-1] if fitted else None,
    )
    reach_before_close = scenario.grasp in WRAP_GRASPS and not np.any(scenario.hand.approach)
    return ScenarioSetup(
        scenario=scenario,
        model=model,
        frames=frames,
        targets=targets,
        method=method,
        hand_length_m=hand_length_m,
        hand_pos=hand_pos,
        hand_quat=hand_quat,
        approach=approach,
        reach_before_close=reach_before_close,
        perturbation=perturbation,
    )


# How far the solver may move the wrist up or down on an object standing on the table.
_STANDING_VERTICAL_SHIFT_M = 0.005


def _solve(
    model: mujoco.MjModel,
    scenario: Scenario,
    posture: np.ndarray,
    hand_pos: np.ndarray,
    hand_quat: np.ndarray,
    fit_digits: Sequence[str] = (),
) -> Placement:
    return solve_placement(
        model,
        scenario.grasp,
        posture,
        hand_pos,
        hand_quat,
        max_vertical_shift_m=_STANDING_VERTICAL_SHIFT_M
        if scenario.object.support == "table"
        else None,
        fit_digits=fit_digits,
    )


def _fits_posture(scenario: Scenario) -> bool:
    """Whether a run fits its synthetic subject's grasp to the object ([source].posture =
    "object", a grasp of glovesim.sim.placement.FITTED_DIGITS, the wrist solved)."""
    return (
        scenario.source.kind != "recording"
        and scenario.source.posture == "object"
        and bool(FITTED_DIGITS.get(scenario.grasp))
        and scenario.hand.placement == "solve"
    )


def _object_fit(
    scenario: Scenario,
    scene: tuple[mujoco.MjModel, np.ndarray, np.ndarray],
    fitted: list[Placement],
) -> PostureFit:
    """The fit of a synthetic subject's grasp to the scenario's object, in the run's scene
    (model, nominal wrist position, orientation) for the subject's own hand: the wrist pose and
    the grasp's digits (FITTED_DIGITS) solved together. Each solution is appended to `fitted`
    (the run's wrist pose is the last one's)."""
    model, hand_pos, hand_quat = scene
    digits = FITTED_DIGITS[scenario.grasp]

    def fit(posture: np.ndarray) -> np.ndarray:
        placed = _solve(model, scenario, np.asarray(posture), hand_pos, hand_quat, digits)
        fitted.append(placed)
        assert placed.posture_deg is not None
        return placed.posture_deg

    return fit


def object_fit_for(grasp: str, hand_length_mm: float) -> PostureFit | None:
    """The fit of a grasp to the object of its packaged scenario (scenarios/<grasp>.toml), for a
    hand of that length; None for a grasp that is not fitted (FITTED_DIGITS, or the scenario
    does not fit). What `glovesim synth --posture object` makes its people grasp."""
    from glovesim.paths import SCENARIOS_DIR

    path = SCENARIOS_DIR / f"{grasp}.toml"
    if not FITTED_DIGITS.get(grasp) or not path.is_file():
        return None
    scenario = load_scenario(path)
    if not _fits_posture(scenario):
        return None
    return _object_fit(scenario, _scene(scenario, hand_length_mm / 1000.0), [])


def place_wrist(
    model: mujoco.MjModel,
    scenario: Scenario,
    frames: GloveFrames,
    targets: np.ndarray,
    hand_pos: np.ndarray,
    hand_quat: np.ndarray,
    hand_length_m: float,
    perturbation: Perturbation | None = None,
    placed: Placement | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The wrist pose of a run and its reach (glovesim.sim.placement), written into `model` as
    the hand's initial pose: (position, orientation, approach vector: the wrist starts that far
    short of the pose and arrives during the last [hand].approach_s of the close).

    The wrist goes where the subject's TRUE grasp meets the object (what a wrist tracker gives
    in teleoperation): the reference posture where the source has one, else the population's
    mean posture of the pattern; an estimator's error then shows in the fingers only. The reach
    is the shortest of a few directions (the scenario's own [hand].approach when it gives
    one) along which the glove's closing hand never sweeps through the object and its open
    hand starts clear of it. A perturbation's wrist error (glovesim.sim.perturbation) is added
    to the placed wrist, as a tracker's error would be, before the reach is found. `placed`:
    the pose already solved with the grasp's posture fit (`_object_fit`), used as it is."""
    from glovesim.subjects import final_posture

    if frames.reference is not None:
        posture = np.asarray(frames.reference[-1], dtype=float)
    else:
        mean = final_posture(scenario.pattern)
        posture = np.array([mean[j] for j in JOINT_NAMES])
    if scenario.hand.placement == "solve":
        if placed is None:
            placed = _solve(model, scenario, posture, hand_pos, hand_quat)
        hand_pos, hand_quat = placed.pos, placed.quat
    if perturbation is not None and not perturbation.is_identity:
        hand_pos, hand_quat = perturbation.wrist_pose(hand_pos, hand_quat)
    set_hand_pose(model, hand_pos, hand_quat)
    nominal = (hand_length_m / NOMINAL_HAND_LENGTH_M) * np.asarray(scenario.hand.approach)
    approach_s = min(scenario.hand.approach_s, float(frames.t[-1]))
    if np.any(nominal):
        directions = [nominal / np.linalg.norm(nominal)]
    else:
        directions = approach_directions(hand_quat)
    best: tuple[float, np.ndarray] | None = None
    for direction in directions:
        back = approach_distance(
            model,
            frames.t,
            targets,
            hand_pos,
            hand_quat,
            direction,
            approach_s,
            at_least_m=float(np.linalg.norm(nominal)),
            before_close=scenario.grasp in WRAP_GRASPS and not np.any(nominal),
            limit_m=0.06 if best is None else best[0],
        )
        if best is None or back < best[0]:
            best = (back, direction)
        if back == 0.0:
            break
    assert best is not None
    return np.asarray(hand_pos), np.asarray(hand_quat), best[1] * best[0]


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
    """A picture (.png) or a video (.mp4 / .gif) of a logged run, with the reference posture
    beside it when the source has one (glovesim.sim.render), and the outcome written under it
    ("held: ..." or "FAILED: <reason>").

    The picture is the end of the hold (before the disturbance test turns gravity), framed
    together with the first state, so the table the object was lifted from is in view."""
    if result.log is None or result.model is None:
        raise GlovesimError("this run kept no log to render (run with log_fps set)")
    try:
        from glovesim.sim.render import PICTURE_SUFFIXES, render_file, render_picture
    except ImportError as error:
        raise GlovesimError(f"rendering is unavailable: {error}") from None
    log = result.log
    caption = _outcome_caption(result)
    if Path(path).suffix.lower() in PICTURE_SUFFIXES:
        held = [i for i, phase in enumerate(log.phase) if phase == "hold"]
        last = held[-1] if held else len(log.phase) - 1
        rows = [0, last]
        reference = None if log.reference_qpos is None else log.reference_qpos[last]
        return render_picture(
            result.model,
            log.qpos[rows],
            path,
            reference_qpos=reference,
            mocap_pos=log.mocap_pos[last],
            mocap_quat=log.mocap_quat[last],
            caption=caption,
        )
    return render_file(
        result.model,
        log.qpos,
        path,
        fps=log.fps,
        reference_frames=log.reference_qpos,
        mocap_pos=log.mocap_pos,
        mocap_quat=log.mocap_quat,
        caption=caption,
    )


def _outcome_caption(result: RunResult, width: int = 64) -> str:
    if result.success:
        return (
            f"held: lifted {result.lift_m * 100:.1f} cm, slip {result.slip_mm:.1f} mm, "
            f"{result.total_normal_force_n:.1f} N ({result.force_per_weight:.0f} x weight)"
        )
    text = f"FAILED: {result.reason}"
    return text if len(text) <= width else text[: width - 3] + "..."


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
