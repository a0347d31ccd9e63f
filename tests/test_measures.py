"""What an episode says about itself: nothing before the lift, the grasp's motion and contacts
after it, a result that restores what the episode changed in a shared model."""

from __future__ import annotations

import math

import numpy as np

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario


def test_before_the_lift_there_is_no_grasp_to_judge() -> None:
    episode = Episode(prepare_scenario(load_scenario(SCENARIOS_DIR / "tripod.toml")), log_fps=None)
    for _ in range(5):
        episode.tick()
    assert math.isnan(episode.lift_m()) and math.isnan(episode.slip_mm())
    assert all(math.isnan(v) for v in episode.grasp_motion())
    assert episode.outcome()[0] == "the run ended before the lift"


def test_a_held_ball_is_measured_in_the_hand_and_the_model_is_restored() -> None:
    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "tripod.toml"))
    gravity = setup.model.opt.gravity.copy()
    episode = Episode(setup, log_fps=None)
    result = episode.run_to_end()
    assert result.success, result.reason
    lift, slip, rotation = episode.grasp_motion()
    assert lift > 0.08 and slip < 10.0 and rotation < 15.0
    assert result.lift_m == lift and result.slip_mm == slip
    # The ball in the palm's frame sits where the pads hold it, and the pads touch it.
    assert episode.contacts() >= 3
    forces = episode.touch_forces()
    assert forces.sum() > 0 and np.all(forces >= 0)
    assert {"thumb", "index", "middle"} <= set(result.fingers_in_contact)
    # The disturbance turned gravity: the result put it back for the next run of the model.
    assert np.allclose(setup.model.opt.gravity, gravity)
