"""The phases of a grasp as data: the schedule follows the scenario's timings, the wrist path
is minimum-jerk, and teleoperation's one phase never ends."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.hand import HOLD_TORQUESCALE, HOLD_TORQUESCALE_INDEX
from glovesim.sim.phases import (
    GIVER_FIRM_TURNING,
    GIVER_RELAX_S,
    LIVE_PHASE,
    PHASES,
    WRAP_REACH_ON_M,
    grasp_phases,
    lagging_frame,
    live_phases,
    minimum_jerk,
)
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario


def test_the_grasp_schedule_follows_the_scenario() -> None:
    scenario = load_scenario(SCENARIOS_DIR / "extension.toml")
    phases = grasp_phases(scenario, close_s=1.25)
    assert tuple(p.name for p in phases) == PHASES
    durations = {p.name: p.duration_s for p in phases}
    timing = scenario.phases
    assert durations == {
        "settle": timing.settle_s,
        "close": 1.25,
        "squeeze": timing.squeeze_s,
        "release": timing.release_s,
        "lift": timing.lift_s,
        "hold": timing.hold_s,
        "disturb": 6 * scenario.success.disturbance_s,
    }
    by_name = {p.name: p for p in phases}
    # The glove's frames drive the close; no squeeze before the squeeze phase, all of it after.
    assert by_name["settle"].squeeze is None and by_name["close"].squeeze is None
    assert all(
        by_name[n].squeeze is not None for n in ("squeeze", "release", "lift", "hold", "disturb")
    )
    # The hand-over begins with the release, the support is gone when the lift begins (and
    # the lift is measured from its own start), the disturbance starts from the hold's end.
    assert by_name["release"].drive is not None and by_name["disturb"].enter is not None
    assert by_name["release"].enter is not None and by_name["lift"].enter is not None
    assert all(p.frame is not None for p in phases)
    # Without a thumb lag the thumb follows the fingers' frame.
    assert timing.thumb_lag_s == 0.0 and all(p.thumb_frame is None for p in phases)


def test_minimum_jerk_goes_from_rest_to_rest() -> None:
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0
    assert minimum_jerk(0.5) == pytest.approx(0.5)
    assert minimum_jerk(-1.0) == 0.0 and minimum_jerk(2.0) == 1.0
    h = 1e-6
    for tau in (0.0, 1.0):  # zero velocity at both ends
        slope = (minimum_jerk(tau + h) - minimum_jerk(tau - h)) / (2 * h)
        assert abs(slope) < 1e-5
    values = [minimum_jerk(k / 100) for k in range(101)]
    assert all(b >= a for a, b in itertools.pairwise(values))


def test_the_live_schedule_never_ends() -> None:
    (phase,) = live_phases()
    assert phase.name == LIVE_PHASE and math.isinf(phase.duration_s)
    assert phase.frame is None and phase.drive is None and phase.enter is None


@pytest.fixture(scope="module")
def wrap_setup():
    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "power.toml"))
    assert setup.reach_before_close
    return setup


def test_a_wraps_reach_stops_at_the_first_touch(wrap_setup) -> None:
    episode = Episode(wrap_setup, log_fps=None)
    while not episode.reach_touched and episode.phase in ("settle", "close"):
        episode.tick()
    assert episode.reach_touched and episode.time_s < episode.phase_start("squeeze")
    stopped = episode.data.mocap_pos[episode.mocap].copy()
    # Where it touched is the approach pose: the wrist stays there through the close, and the
    # lift starts from it.
    assert np.array_equal(episode.mocap_start, stopped)
    while episode.time_s < episode.phase_start("squeeze") - 1e-9:
        episode.tick()
        assert np.array_equal(episode.data.mocap_pos[episode.mocap], stopped)


def test_a_wraps_reach_that_arrives_untouched_carries_on_along_the_palms_normal(
    wrap_setup,
) -> None:
    episode = Episode(wrap_setup, log_fps=None)
    # The wrist 40 mm back from the can (out of the back of the hand): the reach arrives
    # without touching it.
    palm = episode.data.xmat[episode.hand_root].reshape(3, 3)
    toward = -palm[:, 2]
    episode.reset(wrist_offset_m=-0.04 * toward)
    planned = episode.mocap_start.copy()
    along = 0.0
    while episode.time_s < episode.phase_start("close") - 1e-9:
        episode.tick()
    assert not episode.reach_touched
    while not episode.reach_touched and episode.time_s < episode.phase_start("squeeze") - 1e-9:
        episode.tick()
        moved = episode.data.mocap_pos[episode.mocap] - planned
        # Along the palm's normal as it is when the reach arrives (the hand settles a little
        # on its weld), never past its bound; the lift starts where it is.
        direction = episode.reach_on_direction
        assert direction @ toward > math.cos(math.radians(2.0))
        along = float(moved @ direction)
        assert np.linalg.norm(moved - along * direction) < 1e-9
        assert -1e-12 <= along <= WRAP_REACH_ON_M + 1e-12
        assert np.array_equal(episode.mocap_start, episode.data.mocap_pos[episode.mocap])
    assert along > 0.01


def _giver_turning(episode: Episode) -> float:
    return float(episode.model.eq_data[episode.hold_eq, HOLD_TORQUESCALE_INDEX])


def test_the_giver_holds_the_key_firmly_against_turning_until_the_squeeze() -> None:
    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "lateral.toml"))
    episode = Episode(setup, log_fps=None)
    firm = HOLD_TORQUESCALE * GIVER_FIRM_TURNING["lateral"]
    assert firm > HOLD_TORQUESCALE
    squeeze = episode.phase_start("squeeze")
    seen = []
    while episode.time_s < squeeze + GIVER_RELAX_S + 0.05:
        t = episode.time_s
        episode.tick()
        seen.append((t, _giver_turning(episode)))
    before = [scale for t, scale in seen if t < squeeze - 1e-9]
    relaxing = [scale for t, scale in seen if squeeze - 1e-9 <= t <= squeeze + GIVER_RELAX_S]
    assert before and all(scale == pytest.approx(firm) for scale in before)
    # It relaxes during the squeeze, never below the weld's own, and is the weld's own by the
    # end of GIVER_RELAX_S: the release lets go of a hold as soft as the other grasps'.
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(relaxing))
    assert all(scale >= HOLD_TORQUESCALE - 1e-12 for scale in relaxing)
    assert seen[-1][1] == pytest.approx(HOLD_TORQUESCALE)
    # A new episode on the same model holds firmly again.
    episode.reset()
    episode.tick()
    assert _giver_turning(episode) == pytest.approx(firm)


def test_other_grasps_keep_the_giver_as_it_is() -> None:
    assert "precision" not in GIVER_FIRM_TURNING
    setup = prepare_scenario(load_scenario(SCENARIOS_DIR / "precision.toml"))
    episode = Episode(setup, log_fps=None)
    while episode.phase in ("settle", "close", "squeeze"):
        episode.tick()
        assert _giver_turning(episode) == HOLD_TORQUESCALE


def test_a_lagging_thumb_waits_then_catches_up_with_the_glove(wrap_setup) -> None:
    episode = Episode(wrap_setup, log_fps=None)
    close_s = episode.close_s
    frame_t = episode.frame_t
    start = episode.phase_start("close")
    rule = lagging_frame(0.5, close_s)
    # It holds the glove's first frame for the lag, then runs through every frame at up to
    # twice the glove's pace and is at the glove's last frame when the close ends.
    assert rule(episode, start) == 0 and rule(episode, start + 0.49) == 0
    frames = [rule(episode, start + k * 0.01) for k in range(round(close_s / 0.01) + 1)]
    assert all(b >= a for a, b in itertools.pairwise(frames))
    assert frames[-1] == len(frame_t) - 1
    glove_t = frame_t[frames]
    assert np.all(np.diff(glove_t) <= 2 * 0.01 * close_s / (close_s - 0.5) + 1e-9)
    # A lag longer than half the close is held to half of it.
    assert lagging_frame(10.0, close_s)(episode, start + 0.5 * close_s - 0.01) == 0
    assert lagging_frame(10.0, close_s)(episode, start + close_s) == len(frame_t) - 1


def test_the_power_grasps_thumb_closes_after_the_fingers(wrap_setup) -> None:
    scenario = wrap_setup.scenario
    assert scenario.phases.thumb_lag_s == pytest.approx(0.5)
    episode = Episode(wrap_setup, log_fps=None)
    by_name = {p.name: p for p in episode.phases}
    assert by_name["close"].thumb_frame is not None
    assert all(p.thumb_frame is None for p in episode.phases if p.name != "close")
    # A quarter of a second into the close the fingers follow the glove, the thumb still
    # holds its first posture; at the end of the close both are at the glove's last frame.
    start = episode.phase_start("close")
    t = start + 0.25
    scripted = episode.scripted_targets(t=t)
    glove = episode.targets
    due = by_name["close"].frame(episode, t)
    assert due > 0
    assert np.allclose(scripted[4:], glove[due][4:])
    assert np.allclose(scripted[:4], glove[0][:4])
    end = start + episode.close_s - 1e-6
    assert np.allclose(episode.scripted_targets(t=end), glove[-1])
    # Without the lag (the same setup), the thumb moves with the fingers.
    plain = dataclasses.replace(
        scenario, phases=dataclasses.replace(scenario.phases, thumb_lag_s=0.0)
    )
    unlagged = Episode(dataclasses.replace(wrap_setup, scenario=plain), log_fps=None)
    assert np.allclose(unlagged.scripted_targets(t=t), glove[due])
