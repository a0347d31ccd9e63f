"""The episode engine: it reproduces the pinned reference outcomes of every shipped scenario,
its phase machine runs the phases in order and is extended by data, and a bad target or an
unstable model ends an episode as a failure."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from glovesim.cli import main
from glovesim.joints import JOINT_NAMES
from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.phases import LIVE_PHASE, PHASES, Phase, grasp_phases, live_phases
from glovesim.sim.runner import prepare_live, prepare_scenario, run_scenario
from glovesim.sim.scenario import load_scenario

# `glovesim run` of every shipped scenario (MuJoCo 4.0.1, this repository's physics: the wrist
# placement, the grip force loop, the hand-over and the disturbance test of docs/hand-model.md):
# success, lift_m, slip_mm, max_penetration_mm, contacts at the end, physics steps. A change of
# the physics re-pins them; a change of the engine alone must not.
PINNED: dict[str, tuple[bool, float, float, float, int, int]] = {
    "extension.toml": (True, 0.10105801639251022, 2.342420625981444, 0.7069028463110045, 5, 1692),
    "lateral.toml": (True, 0.0999384674847944, 0.11300465045034834, 0.33155059170823786, 4, 1686),
    "power.toml": (True, 0.09730853308381393, 0.15992226082759325, 0.6395954039076857, 8, 1698),
    "precision.toml": (True, 0.09891943398453695, 2.122666429527675, 0.40280099504410183, 2, 1694),
    "tripod.toml": (True, 0.09892907561251674, 2.997340905384451, 0.5511224973422111, 3, 1654),
    "paper/extension.toml": (
        False, -0.12863868938463807, 256.4105016581155, 0.7308535181743698, 0, 1692,
    ),
    "paper/lateral.toml": (
        False, -0.1633164891335701, 290.6815395305834, 0.25517004494329465, 0, 1686,
    ),
    "paper/power.toml": (
        True, 0.09579930493835409, 1.4256914037905892, 0.6878835604687134, 8, 1698,
    ),
    "paper/precision.toml": (
        True, 0.09910519515976657, 2.0288172174670223, 0.8945377200492997, 2, 1694,
    ),
    "paper/tripod.toml": (
        True, 0.09981828993696373, 1.6979826753918024, 0.7102860644666977, 3, 1654,
    ),
}  # fmt: skip
TIGHT = {"rel": 1e-9, "abs": 1e-12}


@pytest.fixture(scope="module")
def grasp_setup():
    # A grasp that holds with reference angles (docs/hand-model.md lists which do).
    return prepare_scenario(load_scenario(SCENARIOS_DIR / "precision.toml"))


@pytest.mark.parametrize("name", sorted(PINNED))
def test_the_engine_gives_the_pinned_outcomes(name: str) -> None:
    result = run_scenario(SCENARIOS_DIR / name, log_fps=None)
    success, lift, slip, penetration, contacts, steps = PINNED[name]
    assert result.success is success, result.reason
    assert result.lift_m == pytest.approx(lift, **TIGHT)
    assert result.slip_mm == pytest.approx(slip, **TIGHT)
    assert result.max_penetration_mm == pytest.approx(penetration, **TIGHT)
    assert (result.contacts, result.steps) == (contacts, steps)


def test_cli_json_keeps_the_pinned_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    everything_holds = all(pinned[0] for name, pinned in PINNED.items() if "/" not in name)
    assert main(["run", str(SCENARIOS_DIR), "--json"]) == (0 if everything_holds else 1)
    for row in json.loads(capsys.readouterr().out):
        _, lift, slip, penetration, contacts, steps = PINNED[f"{row['scenario']}.toml"]
        assert row["lift_m"] == round(lift, 4) and row["slip_mm"] == round(slip, 2)
        assert row["max_penetration_mm"] == round(penetration, 3)
        assert (row["contacts"], row["steps"]) == (contacts, steps)


def test_phases_run_in_order_and_enter_once(grasp_setup) -> None:
    entered: list[str] = []

    def noting(phase: Phase) -> Phase:
        def enter(episode: Episode) -> None:
            entered.append(phase.name)
            if phase.enter is not None:
                phase.enter(episode)

        return dataclasses.replace(phase, enter=enter)

    close_s = Episode(grasp_setup, log_fps=None).close_s
    phases = [noting(phase) for phase in grasp_phases(grasp_setup.scenario, close_s)]
    episode = Episode(grasp_setup, log_fps=None, phases=phases)
    seen = []
    while episode.tick():
        if not seen or seen[-1] != episode.phase:
            seen.append(episode.phase)
    assert tuple(seen) == PHASES and tuple(entered) == PHASES
    # The same schedule and script as the default: the same outcome.
    default = Episode(grasp_setup, log_fps=None).run_to_end()
    assert episode.result().lift_m == default.lift_m
    assert episode.phase_start("lift") == pytest.approx(sum(p.duration_s for p in phases[:4]))
    assert episode.done and not episode.tick()


def test_a_new_phase_is_data(grasp_setup) -> None:
    """A disturbance after the hold: one more Phase in the schedule, its own drive."""
    pushed = []

    def shake(episode: Episode, t: float) -> None:
        episode.data.xfrc_applied[episode.object, 2] = -0.5  # half a newton down
        pushed.append(t)

    base = Episode(grasp_setup, log_fps=None)
    schedule = (
        *base.phases,
        Phase("shake", 0.2, base.phases[-1].frame, base.phases[-1].squeeze, shake),
    )
    episode = Episode(grasp_setup, log_fps=None, phases=schedule)
    result = episode.run_to_end()
    assert pushed and min(pushed) >= episode.phase_start("shake") - 1e-9
    assert result.phase_times["shake"] == pytest.approx(base.duration_s)
    assert result.steps == math.ceil((base.duration_s + 0.2) / episode.tick_s) * episode.substeps
    assert result.success, result.reason


def test_external_targets_equal_to_the_script_change_nothing(grasp_setup) -> None:
    scripted = Episode(grasp_setup, log_fps=None).run_to_end()
    episode = Episode(grasp_setup, log_fps=None)
    while not episode.done:
        episode.tick(episode.scripted_targets())
    result = episode.result()
    assert (result.lift_m, result.slip_mm, result.max_penetration_mm) == (
        scripted.lift_m,
        scripted.slip_mm,
        scripted.max_penetration_mm,
    )
    # The script is the glove frame plus the squeeze offsets the engine reports.
    episode.reset()
    while episode.phase_at(episode.time_s) != "lift":
        episode.tick()
    expected = grasp_setup.targets[-1] + episode.squeeze_offsets()
    np.testing.assert_array_equal(episode.scripted_targets(), expected)
    assert episode.squeeze_offsets().max() > 0


def test_a_non_finite_target_never_reaches_the_actuators(grasp_setup) -> None:
    episode = Episode(grasp_setup, log_fps=None)
    episode.tick()
    before = episode.data.ctrl.copy()
    bad = np.zeros(len(JOINT_NAMES))
    bad[3] = math.nan
    assert episode.tick(bad) is False
    assert "non-finite joint target" in episode.failure and episode.done
    np.testing.assert_array_equal(episode.data.ctrl, before)
    result = episode.result()
    assert not result.success and "non-finite" in result.reason
    with pytest.raises(ValueError, match="shape"):
        Episode(grasp_setup, log_fps=None).tick(np.zeros(3))
    assert episode.set_command(np.full(len(JOINT_NAMES), math.inf)) is False


def test_a_wrist_offset_moves_the_start(grasp_setup) -> None:
    episode = Episode(grasp_setup, log_fps=None)
    start = episode.mocap_start.copy()
    episode.reset(wrist_offset_m=(0.002, -0.001, 0.0))
    np.testing.assert_allclose(episode.mocap_start - start, (0.002, -0.001, 0.0), atol=1e-12)
    episode.reset()
    np.testing.assert_array_equal(episode.mocap_start, start)


def test_live_episode_holds_the_command_and_never_ends() -> None:
    setup = prepare_live(SCENARIOS_DIR / "precision.toml")
    episode = Episode(setup, live=True, log_fps=30.0)
    assert episode.phases == live_phases() and episode.total_ticks is None
    targets = np.zeros(len(JOINT_NAMES))
    targets[JOINT_NAMES.index("index_pip")] = 40.0
    assert episode.set_command(targets)
    for _ in range(300):  # 3 s
        assert episode.tick()
    assert episode.phase == LIVE_PHASE and not episode.done
    pip = episode.model.joint("index_pip").id
    assert math.degrees(episode.data.qpos[episode.model.jnt_qposadr[pip]]) == pytest.approx(
        40.0, abs=3.0
    )
    # The held object stays where the scenario puts it: no release without a release phase.
    assert not episode.released
    log = episode.log()
    assert log is not None and len(log.qpos) == 3.0 * log.fps
    hand_alone = Episode(prepare_live(None), live=True, log_fps=None)
    assert hand_alone.object < 0 and hand_alone.tick() and hand_alone.contacts() == 0
    with pytest.raises(ValueError, match="live"):
        Episode(prepare_live(None))


def test_an_unstable_model_is_a_failure(grasp_setup) -> None:
    def destabilise(model) -> None:
        model.dof_damping[6:] = -50.0
        model.dof_armature[6:] = 1e-7

    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "precision.toml"))
    result = Episode(setup, configure=destabilise, log_fps=None).run_to_end()
    assert not result.success
    assert "unstable" in result.reason or "NaN" in result.reason
    assert result.steps < 1000
