"""The wrist solver puts each subject's grasp pads on the object, nothing else inside it; the
reach starts the open hand clear of it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.placement import _Scene, solve_placement
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario


@pytest.mark.parametrize("subject", ["average", "s01", "s03"])
def test_pinch_pads_land_on_the_ball_for_every_hand(subject: str) -> None:
    scenario = load_scenario(SCENARIOS_DIR / "precision.toml")
    scenario = dataclasses.replace(
        scenario, source=dataclasses.replace(scenario.source, subject=subject)
    )
    setup = prepare_scenario(scenario)
    posture = setup.frames.reference[-1]
    placed = solve_placement(setup.model, "precision", posture, setup.hand_pos, setup.hand_quat)
    # Both pads at the ball (within what the grip loop closes or backs off), nothing else in it.
    assert all(abs(gap) < 6.0 for gap in placed.pad_gap_mm)
    assert placed.clearance_mm > 0.0


def test_the_open_hand_starts_clear_of_the_object() -> None:
    for path in sorted(SCENARIOS_DIR.glob("*.toml")):
        setup = prepare_scenario(load_scenario(path))
        scene = _Scene(setup.model, setup.targets[0])
        scene.pose(setup.hand_pos - setup.approach, setup.hand_quat)
        nearest = min(scene.object_distance(int(g)) for g in scene.hand)
        assert nearest > 0.0, path.stem


def test_glove_runs_take_the_wrist_of_the_true_grasp() -> None:
    reference = prepare_scenario(load_scenario(SCENARIOS_DIR / "tripod.toml"))
    estimated = prepare_scenario(load_scenario(SCENARIOS_DIR / "paper" / "tripod.toml"))
    assert np.allclose(reference.hand_pos, estimated.hand_pos)
    assert np.allclose(reference.hand_quat, estimated.hand_quat)
