"""The grasp tried again: a wrong digit's touch makes it due once, the wrist's path and the
fingers' targets follow the stages, and a perturbed key pinch lost without it is held with it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.episode import Episode
from glovesim.sim.perturbation import Perturbation
from glovesim.sim.reach import TOUCH_N
from glovesim.sim.retry import CLOSE_S, OPEN_S, SETTLE_S, SHIFT_S, GraspRetry
from glovesim.sim.runner import prepare_scenario
from glovesim.sim.scenario import load_scenario

# A key pinch whose wrist is off toward the ulnar side (drawn by `evaluate --perturb
# wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1`, subject s19, seed 2): the middle finger
# meets the key before the hand-over.
_ULNAR = Perturbation((2.592, 4.9362, -2.0316), (0.339, -5.7798, 7.7001), 1.059, 0.7656)


def _episode(subject: str, seed: int, perturbation: Perturbation | None, shift_mm: float | None):
    scenario = load_scenario(SCENARIOS_DIR / "lateral.toml")
    scenario = dataclasses.replace(
        scenario, source=dataclasses.replace(scenario.source, subject=subject, seed=seed)
    )
    if shift_mm is not None:
        scenario = dataclasses.replace(
            scenario, grip=dataclasses.replace(scenario.grip, retry_shift_mm=shift_mm)
        )
    return Episode(prepare_scenario(scenario, perturbation=perturbation), log_fps=None)


def test_a_wrong_digits_touch_makes_it_due_once() -> None:
    retry = GraspRetry(("middle", "ring"), shift_mm=20.0, retreat_mm=35.0)
    retry.watch({"thumb": 3.0, "index": 2.0, "middle": TOUCH_N / 2})
    assert not retry.due
    retry.watch({"middle": TOUCH_N})
    assert retry.due
    # The touch is remembered after the finger leaves the object.
    retry.watch({"middle": 0.0})
    assert retry.due
    retry.start(1.0, np.array([0.0, 2.0, 0.0]), np.array([0.0, 0.0, -0.05]))
    assert retry.started and not retry.due
    with pytest.raises(RuntimeError):
        retry.start(2.0, np.ones(3), np.ones(3))
    retry.reset()
    assert not retry.started and not retry.due
    with pytest.raises(ValueError):
        GraspRetry(("middle",), shift_mm=0.0, retreat_mm=35.0)


def test_the_wrist_backs_off_moves_sideways_and_comes_back() -> None:
    retry = GraspRetry(("middle",), shift_mm=20.0, retreat_mm=35.0)
    np.testing.assert_array_equal(retry.offset_m(5.0), np.zeros(3))
    start = 1.0
    # Sideways along +y (normalised), the approach comes down -z: the retreat is up.
    retry.start(start, np.array([0.0, 3.0, 0.0]), np.array([0.0, 0.0, -0.05]))
    np.testing.assert_allclose(retry.offset_m(start), np.zeros(3), atol=1e-15)
    np.testing.assert_allclose(retry.offset_m(start + OPEN_S), [0.0, 0.0, 0.035], atol=1e-12)
    np.testing.assert_allclose(
        retry.offset_m(start + OPEN_S + SHIFT_S), [0.0, 0.020, 0.035], atol=1e-12
    )
    # Back in; the shift stays for the rest of the episode.
    for t in (start + retry.duration_s, start + 10.0):
        np.testing.assert_allclose(retry.offset_m(t), [0.0, 0.020, 0.0], atol=1e-12)
    assert retry.delay_s == pytest.approx(OPEN_S + SHIFT_S + CLOSE_S + SETTLE_S)


def test_the_fingers_open_then_close_to_the_last_posture() -> None:
    retry = GraspRetry(("middle",), shift_mm=20.0, retreat_mm=35.0)
    first, last = np.zeros(20), np.full(20, 40.0)
    retry.start(0.0, np.array([1.0, 0.0, 0.0]), np.zeros(3))
    assert retry.busy(0.0) and retry.opening(0.0)
    np.testing.assert_array_equal(retry.targets(OPEN_S + SHIFT_S / 2, first, last), first)
    middle = OPEN_S + SHIFT_S + CLOSE_S / 2
    assert retry.busy(middle) and not retry.opening(middle)
    np.testing.assert_allclose(retry.targets(middle, first, last), 20.0)
    assert not retry.busy(retry.duration_s)
    assert not retry.busy(-0.01)
    # A zero approach retreats nowhere.
    np.testing.assert_array_equal(retry.offset_m(OPEN_S)[1:], [0.0, 0.0])


def test_the_perturbed_key_pinch_is_tried_again_and_held() -> None:
    without = _episode("s19", 2, _ULNAR, 0.0)
    lost = without.run_to_end()
    assert without.retry is None and not lost.retried
    assert not lost.success
    episode = _episode("s19", 2, _ULNAR, None)
    squeeze = episode.phase_start("squeeze")
    nominal_lift = episode.phase_start("lift")
    nominal_ticks = episode.total_ticks
    result = episode.run_to_end()
    assert result.retried and result.success, result.reason
    assert result.to_dict()["retried"] is True
    retry = episode.retry
    assert retry is not None and squeeze <= retry.start_s < nominal_lift
    # The later phases waited for it, by exactly its delay.
    assert episode.phase_start("lift") == pytest.approx(nominal_lift + retry.delay_s)
    assert "middle" not in result.fingers_in_contact
    assert {"thumb", "index"} <= set(result.fingers_in_contact)
    # A reset puts the schedule back.
    episode.reset()
    assert episode.phase_start("lift") == nominal_lift
    assert episode.total_ticks == nominal_ticks and not episode.retry.started


def test_an_unperturbed_key_pinch_never_tries_again() -> None:
    for subject in ("average", "s03"):
        episode = _episode(subject, 1, None, None)
        assert episode.retry is not None
        result = episode.run_to_end()
        assert result.success and not result.retried, (subject, result.reason)


def test_only_the_key_pinches_try_again() -> None:
    for path in (*SCENARIOS_DIR.glob("*.toml"), *(SCENARIOS_DIR / "paper").glob("*.toml")):
        scenario = load_scenario(path)
        expected = 20.0 if scenario.grasp == "lateral" else 0.0
        assert scenario.grip.retry_shift_mm == expected, path
