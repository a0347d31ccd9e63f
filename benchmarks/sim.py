"""Simulation speed: our hand holding an object against Menagerie's Shadow Hand, and the
real-time factor of a whole scenario with the estimator in the loop.

    python benchmarks/sim.py [--scenario power] [--subjects average,s01,...] [--steps 4000]
                             [--repeats 3] [--menagerie DIR]

1. Steps per second while grasping, at the model's own 2 ms step. Our hand: for each of
   --subjects (default the average subject and s01-s05), the scenario's grasp is closed from
   the reference posture (glovesim/Grasp-v0 driven by its reference) and lifted at 2 ms, and
   then mj_step is timed with the targets held while the hand-object contacts persist; the
   figure is all the holds' steps over all their time (one hold is one state of a contact
   problem whose cost depends on where the contacts lie: 1-5 solver iterations a step across
   these holds). Baseline: the Shadow Hand of the MuJoCo Menagerie
   (shadow_hand/scene_right.xml, Apache-2.0; --menagerie names a checkout of
   github.com/google-deepmind/mujoco_menagerie, by default the one in the shared folder of
   glovesim.paths.shared_dir) with its fingers closed on the scene's ellipsoid, timed the same
   way in the same run. Both single-threaded, interleaved, best of --repeats. Printed: steps/s
   each, contacts, Newton iterations a step, ratio ours / Shadow. Skipped with a message
   without a Menagerie.
2. Real-time factor (simulated s / wall s; baseline: real time, 1.0) of the scenario with the
   paper's estimator: (a) `glovesim run`'s path (run_scenario: estimates the glove trial, then
   the phases), with and without the one-off setup (synthetic calibration, model build);
   (b) the gymnasium environment driven by glovesim.envs.policies.GlovePolicy with the
   estimator streaming one frame per step (estimate_frame -> action), as teleoperation would.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from glovesim.paths import SCENARIOS_DIR, shared_dir

SHADOW_CLOSE = {
    # Thumb opposed over the object, fingers flexed at MCP and the coupled PIP/DIP.
    "rh_A_THJ5": 0.6, "rh_A_THJ4": 1.1, "rh_A_THJ2": 0.3, "rh_A_THJ1": 0.8,
    "rh_A_FFJ3": 1.0, "rh_A_FFJ0": 1.6, "rh_A_MFJ3": 1.0, "rh_A_MFJ0": 1.6,
    "rh_A_RFJ3": 1.0, "rh_A_RFJ0": 1.6, "rh_A_LFJ5": 0.3, "rh_A_LFJ3": 1.0, "rh_A_LFJ0": 1.6,
}  # fmt: skip
CHUNK = 100
SHADOW_TIMESTEP = 0.002  # the Shadow Hand scene's step, and our model's own (mjcf/hand.xml)
SUBJECTS = ("average", "s01", "s02", "s03", "s04", "s05")


def _timed_steps(
    model: mujoco.MjModel, data: mujoco.MjData, steps: int, touching
) -> tuple[float, float, float]:
    """(steps/s, mean contacts, mean solver iterations a step): mj_step in chunks, failing if
    the grasp comes apart."""
    elapsed = 0.0
    contacts = 0
    iterations = 0
    chunks = max(1, steps // CHUNK)
    for _ in range(chunks):
        start = time.perf_counter()
        mujoco.mj_step(model, data, nstep=CHUNK)
        elapsed += time.perf_counter() - start
        contacts += data.ncon
        iterations += int(data.solver_niter[0])
        if not touching():
            raise SystemExit("benchmark invalid: the object left the hand while timing")
    return chunks * CHUNK / elapsed, contacts / chunks, iterations / chunks


class OurHand:
    """The scenario's grasp for one subject, closed and lifted by the reference at the model's
    own 2 ms step, then held."""

    def __init__(self, scenario_name: str, subject: str) -> None:
        from glovesim.envs.grasp import GraspEnv
        from glovesim.envs.policies import ReferencePolicy
        from glovesim.sim.scenario import load_scenario

        scenario = load_scenario(SCENARIOS_DIR / f"{scenario_name}.toml")
        # The grasp is made at the step it is timed at: a hold made at the scenario's 5 ms
        # step (where MuJoCo softens every contact to solref 0.01) and then stepped at 2 ms
        # (solref 0.005) is not at rest; measured on the average subject's can, it rocked
        # on the palm for seconds at 6.3 solver iterations a step (1.0-2.6 once made at 2 ms).
        scenario = dataclasses.replace(
            scenario,
            source=dataclasses.replace(scenario.source, subject=subject),
            physics=dataclasses.replace(scenario.physics, timestep_s=SHADOW_TIMESTEP),
        )
        self.name = f"glovesim hand, {subject}"
        env = GraspEnv(scenario, approach_jitter_m=0.0)
        policy = ReferencePolicy(env)
        env.reset(seed=0)
        while env.phase_at(env.time_s) != "hold":
            env.step(policy())
        self.model, self.data = env.model, env.data
        self.env = env
        self.state = self._save()

    def holds(self) -> bool:
        return self.env.hand_object_contacts() > 0

    def _save(self) -> np.ndarray:
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, state, spec)
        return state

    def run(self, steps: int) -> tuple[float, float, float]:
        mujoco.mj_setState(self.model, self.data, self.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        return _timed_steps(self.model, self.data, steps, self.holds)


class ShadowHand:
    """Menagerie's Shadow Hand E3M5 (scene_right.xml) with its fingers closed on the ellipsoid."""

    name = "Shadow Hand (Menagerie)"

    def __init__(self, scene: Path) -> None:
        self.model = mujoco.MjModel.from_xml_path(str(scene))
        self.data = mujoco.MjData(self.model)
        self.object = self.model.body("object").id
        mujoco.mj_step(self.model, self.data, nstep=1500)  # the object settles on the palm
        for name, value in SHADOW_CLOSE.items():
            self.data.actuator(name).ctrl = value
        mujoco.mj_step(self.model, self.data, nstep=1500)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self.state = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, self.state, spec)
        if self.object_contacts() < 2:
            raise SystemExit("benchmark invalid: the Shadow Hand did not close on its object")

    def object_contacts(self) -> int:
        ncon = self.data.ncon
        bodies = self.model.geom_bodyid[self.data.contact.geom[:ncon]]
        return int((bodies == self.object).any(axis=1).sum())

    def run(self, steps: int) -> tuple[float, float, float]:
        mujoco.mj_setState(self.model, self.data, self.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.model, self.data)
        return _timed_steps(self.model, self.data, steps, lambda: self.object_contacts() > 0)


def bench_grasp_steps(
    scenario: str, subjects: list[str], steps: int, repeats: int, menagerie: Path | None
) -> None:
    print("== steps per second while holding an object (one thread, 2 ms steps)")
    scene = None if menagerie is None else menagerie / "shadow_hand" / "scene_right.xml"
    ours = []
    for subject in subjects:
        hand = OurHand(scenario, subject)
        if hand.holds():
            ours.append(hand)
        else:
            print(f"  {hand.name}: skipped, the reference grasp did not hold the object")
    if not ours:
        raise SystemExit("benchmark invalid: no subject's reference grasp held the object")
    shadow = ShadowHand(scene) if scene is not None and scene.is_file() else None
    best: dict[str, tuple[float, float, float]] = {}
    for _ in range(repeats):
        for hand in [*ours, shadow]:
            if hand is None:
                continue
            rate, contacts, iterations = hand.run(steps)
            if hand.name not in best or rate > best[hand.name][0]:
                best[hand.name] = (rate, contacts, iterations)
    for name, (rate, contacts, iterations) in best.items():
        print(f"  {name:<26} {rate:>9.0f} steps/s   {contacts:4.1f} contacts   "
              f"{iterations:4.2f} iterations/step")  # fmt: skip
    # All the holds' steps over all their time: the rate of a run that spends as long in each.
    ours_rate = len(ours) / sum(1.0 / best[hand.name][0] for hand in ours)
    print(f"  {'glovesim hand, all holds':<26} {ours_rate:>9.0f} steps/s")
    if shadow is None:
        print(f"  Shadow Hand baseline skipped: no {scene or 'Menagerie'} (see --menagerie)")
        return
    ratio = ours_rate / best[shadow.name][0]
    print(f"  ratio ours / Shadow Hand: {ratio:.2f}x (target >= 1)")


def _best_run(scenario, setup, repeats: int):
    """(result, least wall seconds) of `repeats` runs of the phases (the setup made once)."""
    from glovesim.sim.runner import run_scenario

    best = None
    for _ in range(repeats):
        start = time.perf_counter()
        result = run_scenario(scenario, setup=setup, log_fps=None)
        wall = time.perf_counter() - start
        if best is None or wall < best[1]:
            best = (result, wall)
    assert best is not None
    return best


def bench_realtime(scenario_name: str, repeats: int) -> None:
    from glovesim.sim.runner import prepare_scenario
    from glovesim.sim.scenario import load_scenario

    print("== real-time factor of a whole scenario with the paper's estimator (baseline: 1.0)")
    scenario = load_scenario(SCENARIOS_DIR / f"{scenario_name}.toml")
    source = dataclasses.replace(scenario.source, kind="synthetic")
    estimator = dataclasses.replace(scenario.estimator, method="paper", calibration="synthetic")
    scenario = dataclasses.replace(scenario, source=source, estimator=estimator)

    start = time.perf_counter()
    setup = prepare_scenario(scenario)
    setup_s = time.perf_counter() - start
    result, run_s = _best_run(scenario, setup, repeats)
    sim = result.sim_time_s
    print(
        f"  run_scenario ({result.grasp}, {result.source}, {result.method}): "
        f"{'success' if result.success else 'FAILED: ' + result.reason}"
    )
    print(f"    phases only:          {sim:.2f} s simulated in {run_s:.3f} s wall -> "
          f"{sim / run_s:6.1f}x real time (target >= 30)")  # fmt: skip
    print(f"    with setup ({setup_s:.2f} s: calibration, model): "
          f"{sim / (run_s + setup_s):6.1f}x real time")  # fmt: skip
    reference = load_scenario(SCENARIOS_DIR / f"{scenario_name}.toml")
    if reference.source.kind == "reference":
        plain, plain_s = _best_run(reference, prepare_scenario(reference), repeats)
        print(f"    same scenario from reference angles (no estimator): "
              f"{plain.sim_time_s / plain_s:6.1f}x real time")  # fmt: skip

    # Streaming: one estimate_frame per control step, as a live glove would feed the hand:
    # the package's glove-driven policy (glove frame -> estimator -> action).
    from glovesim.envs.grasp import GraspEnv
    from glovesim.envs.policies import GlovePolicy

    env = GraspEnv(scenario, approach_jitter_m=0.0)
    policy = GlovePolicy(env, method="paper", calibration="synthetic", streaming=True)
    obs, info = env.reset(seed=0)
    policy(obs, info)  # calibrates once for the subject: setup, not streaming
    terminated = False
    start = time.perf_counter()
    while not terminated:
        obs, _, terminated, _, info = env.step(policy(obs, info))
    wall = time.perf_counter() - start
    outcome = "success" if info.get("success") else f"FAILED: {info.get('reason')}"
    print(f"  environment, estimator streaming per {env.dt * 1000:.0f} ms step: {outcome}")
    print(
        f"    {env.time_s:.2f} s simulated in {wall:.3f} s wall -> "
        f"{env.time_s / wall:6.1f}x real time"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="power", help="grasp scenario (default power)")
    parser.add_argument(
        "--subjects",
        default=",".join(SUBJECTS),
        help="whose holds to time, comma-separated (default %(default)s)",
    )
    parser.add_argument("--steps", type=int, default=4000, help="timed steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    shared = shared_dir()
    parser.add_argument(
        "--menagerie",
        type=Path,
        default=None if shared is None else shared / "menagerie",
        help="a MuJoCo Menagerie checkout, for the Shadow Hand baseline",
    )
    args = parser.parse_args(argv)
    print(f"mujoco {mujoco.__version__}, scenario {args.scenario}")
    from glovesim.errors import GlovesimError
    from glovesim.evaluation import subject_names

    try:  # "average" or sNN, each once (as `glovesim evaluate --subjects` takes them)
        subjects = subject_names([name.strip() for name in args.subjects.split(",")])
    except GlovesimError as error:
        parser.error(str(error))
    bench_grasp_steps(args.scenario, subjects, args.steps, args.repeats, args.menagerie)
    bench_realtime(args.scenario, args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
