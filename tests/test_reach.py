"""The reach corrected on touch: the wrist moves toward the digits that miss the object, only
while another touches it, within its bound; a scenario can switch it off."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.perturbation import Perturbation
from glovesim.sim.reach import TOUCH_N, ReachCorrection
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario

# A precision pinch whose wrist is turned 9 degrees: the index ends 20-25 mm short of the ball
# while the thumb touches it (the failure the correction is for).
_TURNED = Perturbation((-2.0, 3.76, 4.78), (1.12, -9.39, -1.36), 1.13, 0.98)


def _setup(rate: float | None = None):
    scenario = load_scenario(SCENARIOS_DIR / "precision.toml")
    scenario = dataclasses.replace(
        scenario, source=dataclasses.replace(scenario.source, subject="s11", seed=1)
    )
    if rate is not None:
        scenario = dataclasses.replace(
            scenario, grip=dataclasses.replace(scenario.grip, reach_rate_mm_s=rate)
        )
    return prepare_scenario(scenario, perturbation=_TURNED)


@pytest.fixture(scope="module")
def setup():
    return _setup()


def test_it_moves_only_while_one_digit_touches_and_another_misses(setup) -> None:
    episode = Episode(setup, log_fps=None)
    model, data = episode.model, episode.data
    objects = np.flatnonzero(episode.object_geom)
    reach = ReachCorrection(("thumb", "index"), rate_m_s=0.04, max_m=0.02)
    nobody = {"thumb": 0.0, "index": 0.0}
    everybody = {"thumb": 1.0, "index": 1.0}
    assert not np.any(reach.direction(model, data, nobody, objects))
    assert not np.any(reach.direction(model, data, everybody, objects))
    thumb_only = {"thumb": 1.0, "index": TOUCH_N / 2}
    direction = reach.direction(model, data, thumb_only, objects)
    # Toward the ball from the index pad.
    pad = model.geom("index_distal").id
    toward = data.xpos[episode.object] - data.geom_xpos[pad]
    assert np.linalg.norm(direction) == pytest.approx(1.0)
    assert direction @ toward > 0.5 * np.linalg.norm(toward)
    # Nothing touches the object, but thumb and index press each other beside it (a pinch
    # closed on air): toward the object, the mean of both pads' directions; one digit pressing
    # the hand alone is not that.
    on_air = reach.direction(model, data, nobody, objects, self_force={"thumb": 2.0, "index": 2.0})
    assert np.linalg.norm(on_air) > 0.5 and on_air @ toward > 0.0
    lone = reach.direction(model, data, nobody, objects, self_force={"thumb": 2.0})
    assert not np.any(lone)
    # A pre-shaped digit still closing is not missing yet: nothing moves.
    assert not np.any(reach.direction(model, data, thumb_only, objects, closing=("index",)))
    for _ in range(200):
        reach.update(model, data, thumb_only, objects, 0.01)
    assert np.linalg.norm(reach.shift_m) == pytest.approx(0.02)
    reach.reset()
    assert not np.any(reach.shift_m)


def test_a_rate_of_zero_keeps_the_scripted_wrist() -> None:
    """[grip] reach_rate_mm_s = 0: the wrist exactly where the phases put it (the behaviour
    before the correction), through the whole episode."""
    episode = Episode(_setup(rate=0.0), log_fps=None)
    while episode.tick():
        assert not np.any(episode.reach.shift_m)
    lifted = episode.mocap_start + np.array([0.0, 0.0, episode.scenario_phases.lift_m])
    np.testing.assert_allclose(episode.data.mocap_pos[episode.mocap], lifted, atol=1e-12)


def test_the_turned_pinch_is_reached_and_held(setup) -> None:
    corrected = Episode(setup, log_fps=None)
    result = corrected.run_to_end()
    shift = corrected.reach.shift_m
    assert 0.0 < np.linalg.norm(shift) <= 0.02 + 1e-12
    assert result.reach_correction_mm == pytest.approx(np.linalg.norm(shift) * 1000.0)
    assert result.success, result.reason
    # Without the correction the thumb alone pushes the ball away at the hand-over.
    rigid = Episode(_setup(rate=0.0), log_fps=None).run_to_end()
    assert not rigid.success


def test_the_correction_is_applied_on_top_of_the_script(setup) -> None:
    episode = Episode(setup, log_fps=None)
    while episode.tick():
        if episode.phase == "hold":
            break
    scripted = episode.mocap_start + np.array([0.0, 0.0, episode.scenario_phases.lift_m])
    mocap = episode.data.mocap_pos[episode.mocap]
    np.testing.assert_allclose(mocap, scripted + episode.reach.shift_m, atol=1e-9)
