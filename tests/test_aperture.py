"""The grip's aperture pre-shaped for a descending reach: the thumb opens before the hand comes
down onto the book, the arm waits while it closes, and the grasp holds."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glovesim.joints import FINGERS, JOINT_NAMES
from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.aperture import PRESHAPE_LEAD_S
from glovesim.sim.episode import Episode
from glovesim.sim.grip import aperture_directions
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario


def test_the_thumb_opens_its_aperture_before_a_descending_reach_and_closes_in_the_squeeze() -> None:
    scenario = load_scenario(SCENARIOS_DIR / "extension.toml")
    assert scenario.grip.preshape_deg > 0 and any(scenario.hand.approach)
    shut = dataclasses.replace(scenario, grip=dataclasses.replace(scenario.grip, preshape_deg=0.0))

    def thumb_gap_at_descent(s) -> tuple[float, Episode]:
        episode = Episode(prepare_scenario(s), log_fps=None)
        descent = episode.phase_start("squeeze") - episode.approach_s
        while episode.time_s < descent:
            episode.tick()
        m, d = episode.model, episode.data
        thumb = d.geom_xpos[m.geom("thumb_distal").id]
        fingers = np.mean([d.geom_xpos[m.geom(f"{f}_distal").id] for f in FINGERS[1:]], axis=0)
        return float(np.linalg.norm(thumb - fingers)), episode

    opened, episode = thumb_gap_at_descent(scenario)
    closed, _ = thumb_gap_at_descent(shut)
    # 15 degrees of thumb opening: the pad some 10 mm farther from the fingers as the hand comes
    # down over the book.
    assert opened > closed + 0.008
    assert PRESHAPE_LEAD_S > 0
    # The opening is along the aperture (away from the fingers, as the thumb was when it began
    # to open), whatever the object: the thumb's four joints, the largest by preshape_deg.
    m, d = episode.model, episode.data
    rows = [JOINT_NAMES.index(f"thumb_{j}") for j in ("ip", "mcp", "cmc", "abd")]
    others = [i for i in range(len(JOINT_NAMES)) if i not in rows]
    fresh = aperture_directions(m, d, ("thumb",), FINGERS[1:], episode._joint_dofs)["thumb"]
    assert np.abs(fresh[rows]).max() == pytest.approx(1.0) and not np.any(fresh[others])
    used = episode.preshape.directions["thumb"]
    np.testing.assert_allclose(
        episode.grip.offset_deg[rows], -scenario.grip.preshape_deg * used[rows], atol=1e-9
    )
    assert np.abs(episode.grip.offset_deg[rows]).max() == pytest.approx(scenario.grip.preshape_deg)
    # In the squeeze the loop closes the thumb onto the cover: it ends touching, holding.
    result = episode.run_to_end()
    assert result.success, result.reason
    assert result.normal_force_n["thumb"] > 1.0


def test_only_a_descending_reach_pre_shapes_and_the_arm_waits_while_it_closes() -> None:
    book = load_scenario(SCENARIOS_DIR / "extension.toml")
    shut = dataclasses.replace(book, grip=dataclasses.replace(book.grip, preshape_deg=0.0))
    assert Episode(prepare_scenario(shut), log_fps=None).preshape is None
    # The book is the one shipped grasp that pre-shapes (the others follow the glove).
    for name in ("power", "precision", "lateral", "tripod"):
        assert load_scenario(SCENARIOS_DIR / f"{name}.toml").grip.preshape_deg == 0.0

    episode = Episode(prepare_scenario(book), log_fps=None)
    preshape = episode.preshape
    assert preshape is not None and preshape.digits == ("thumb",)
    assert "thumb" not in preshape.opposing and "index" in preshape.opposing
    assert preshape.closing() == ()  # nothing opened yet
    while episode.phase != "squeeze":
        episode.tick()
    # Opened: the thumb is closing, and the arm's correction does not count it as missing.
    assert preshape.closing() == ("thumb",)
    while episode.phase == "squeeze" and preshape.closing():
        episode.tick()
    assert episode.phase == "squeeze"  # closed onto the cover before the hand-over
    preshape.reset()
    assert preshape.directions is None and preshape.closing() == ()
