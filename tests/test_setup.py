"""A scenario setup keeps the model's gravity and welds as built, for every episode's reset."""

from __future__ import annotations

import numpy as np

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.episode import ScenarioSetup as EpisodeScenarioSetup
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario
from glovesim.sim.setup import ScenarioSetup


def test_a_setup_keeps_the_model_as_built_for_every_reset() -> None:
    assert EpisodeScenarioSetup is ScenarioSetup
    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "lateral.toml"))
    assert isinstance(setup, ScenarioSetup) and setup.perturbation.is_identity
    gravity, solref = setup.model.opt.gravity.copy(), setup.model.eq_solref.copy()
    np.testing.assert_array_equal(setup.gravity, gravity)
    np.testing.assert_array_equal(setup.eq_solref, solref)
    # An episode's disturbance turns gravity and its hand-over softens the weld; the next
    # reset puts them back.
    episode = Episode(setup, log_fps=None)
    setup.model.opt.gravity[:] = (0.0, 9.81, 0.0)
    setup.model.eq_solref[episode.hold_eq] = (0.5, 1.0)
    episode.reset()
    np.testing.assert_array_equal(setup.model.opt.gravity, gravity)
    np.testing.assert_array_equal(setup.model.eq_solref, solref)
