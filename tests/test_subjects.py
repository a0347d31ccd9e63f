"""Synthetic subjects: postures within anatomical ranges, smooth open-to-close motions, distinct
patterns, variability between subjects and trials, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from glovesim.errors import GlovesimError
from glovesim.joints import FINGERS, JOINT_NAMES
from glovesim.subjects import (
    ADL_GRASPS,
    ALL_PATTERNS,
    GRASP_POSTURES,
    JOINT_RANGES,
    OPTIONAL_PATTERNS,
    REPRESENTATIVE_PATTERNS,
    Subject,
    UnknownPatternError,
    average_subject,
    make_subjects,
)

LONG = FINGERS[1:]


def test_pattern_sets_are_the_papers() -> None:
    assert REPRESENTATIVE_PATTERNS == ("cylindrical", "spherical", "tip")
    assert OPTIONAL_PATTERNS == ("parallel_extension",)
    assert ADL_GRASPS == ("power", "precision", "lateral", "extension", "tripod")
    assert set(ALL_PATTERNS) == set(GRASP_POSTURES)


def test_motion_covers_all_joints_and_stays_in_range() -> None:
    subjects = make_subjects(8, seed=3)
    rng = np.random.default_rng(0)
    for subject in subjects:
        for pattern in ALL_PATTERNS:
            t, angles = subject.motion(pattern, rng)
            assert tuple(angles) == JOINT_NAMES
            assert np.allclose(np.diff(t), 0.01)
            for name, values in angles.items():
                low, high = JOINT_RANGES[name]
                assert values.shape == t.shape
                assert np.all(np.isfinite(values))
                assert values.min() >= low - 1e-9 and values.max() <= high + 1e-9, name


def test_motion_opens_closes_and_holds() -> None:
    subject = make_subjects(1, seed=0)[0]
    t, angles = subject.motion("cylindrical", np.random.default_rng(1))
    pip = angles["middle_pip"]
    assert pip[0] < 20 and pip[-1] > 45
    # Smooth and monotone closing (minimum jerk): no step bigger than a few degrees at 100 Hz.
    assert np.max(np.abs(np.diff(pip))) < 3.0
    assert np.all(np.diff(pip) >= -1e-9)
    # The final hold: the last 0.3 s do not move.
    hold = t >= t[-1] - 0.3
    for values in angles.values():
        assert np.ptp(values[hold]) < 1e-6
    # Open rest at the start: nothing moves in the first 0.05 s.
    start = t <= 0.05
    assert all(np.ptp(v[start]) < 1e-6 for v in angles.values())


def test_a_fitted_motion_closes_to_the_fitted_posture_with_the_same_draws() -> None:
    subject = make_subjects(1, seed=0)[0]
    seen: list[np.ndarray] = []

    def fit(final: np.ndarray) -> np.ndarray:
        seen.append(final.copy())
        fitted = final.copy()
        fitted[JOINT_NAMES.index("index_mcp")] -= 7.0
        return fitted

    t, free = subject.motion("precision", np.random.default_rng(3))
    t_fit, fitted = subject.motion("precision", np.random.default_rng(3), fit=fit)
    assert np.array_equal(t, t_fit)  # same timing: the fit draws nothing
    # The close runs to the fitted posture; the subject's own final posture was what it got.
    assert fitted["index_mcp"][-1] == pytest.approx(free["index_mcp"][-1] - 7.0)
    assert seen[0][JOINT_NAMES.index("index_mcp")] == pytest.approx(free["index_mcp"][-1])
    for name in JOINT_NAMES:
        if name != "index_mcp":
            assert np.allclose(fitted[name], free[name]), name
        assert fitted[name][0] == pytest.approx(free[name][0])  # the same open start


def test_fingers_have_their_own_timing() -> None:
    subject = make_subjects(1, seed=5)[0]
    t, angles = subject.motion("power", np.random.default_rng(2))

    def onset(name: str) -> float:
        values = angles[name]
        moved = np.abs(values - values[0]) > 0.05 * abs(values[-1] - values[0])
        return float(t[np.argmax(moved)])

    onsets = [onset(f"{f}_pip") for f in LONG]
    assert np.ptp(onsets) > 0.005


def test_dip_coupling_is_per_finger_and_not_two_thirds() -> None:
    subjects = make_subjects(12, seed=1)
    couplings = np.array([s.dip_coupling for s in subjects])
    assert couplings.shape == (12, 4)
    assert np.all((couplings > 0.4) & (couplings < 1.0))
    assert not np.allclose(couplings, 2.0 / 3.0, atol=0.02)
    assert np.std(couplings) > 0.03
    # In a cylindrical grasp DIP follows PIP with the subject's coupling.
    s = subjects[0]
    final = s.final_posture("cylindrical")
    for k, finger in enumerate(LONG):
        ratio = final[f"{finger}_dip"] / final[f"{finger}_pip"]
        assert ratio == pytest.approx(min(s.dip_coupling[k], 80.0 / final[f"{finger}_pip"]))


def test_patterns_relate_sensed_joints_to_the_others_differently() -> None:
    avg = average_subject()
    postures = {p: avg.final_posture(p) for p in ALL_PATTERNS}
    # MCP/PIP ratio: parallel extension and the ADL extension grip flex the MCP with flat
    # fingers; the cylinder flexes both; the tip pinch curls the PIP more than the MCP.
    ratio = {p: postures[p]["middle_mcp"] / postures[p]["middle_pip"] for p in ALL_PATTERNS}
    assert ratio["parallel_extension"] > 4 and ratio["extension"] > 2
    assert 0.6 < ratio["cylindrical"] < 1.2
    assert ratio["tip"] < 0.7
    # Spherical spreads the fingers; lateral adducts the thumb onto the side of the index.
    spread = {p: postures[p]["index_abd"] - postures[p]["little_abd"] for p in ALL_PATTERNS}
    assert spread["spherical"] > spread["cylindrical"] + 10
    assert postures["lateral"]["thumb_abd"] < 15 < postures["tip"]["thumb_abd"]
    # Power is a tighter wrap than the cylinder; precision and tripod are pinches like tip.
    assert all(postures["power"][f"{f}_pip"] > postures["cylindrical"][f"{f}_pip"] for f in LONG)
    assert postures["precision"]["index_dip"] < postures["tip"]["index_dip"]
    assert postures["tripod"]["thumb_abd"] == pytest.approx(postures["tip"]["thumb_abd"])


def test_adl_grasps_are_not_blends_of_the_calibration_patterns() -> None:
    # The best non-negative blend of the representative postures leaves a residual of
    # several degrees per joint for every ADL grasp (a real hand is not a mixture).
    from scipy.optimize import nnls

    avg = average_subject()
    basis = np.column_stack(
        [[avg.final_posture(p)[j] for j in JOINT_NAMES] for p in REPRESENTATIVE_PATTERNS]
    )
    for grasp in ADL_GRASPS:
        target = np.array([avg.final_posture(grasp)[j] for j in JOINT_NAMES])
        _, residual = nnls(basis, target)
        assert residual / np.sqrt(len(JOINT_NAMES)) > 4.0, grasp


def test_subjects_differ_and_trials_differ() -> None:
    a, b = make_subjects(2, seed=0)
    assert a.name == "s01" and b.name == "s02"
    pa = np.array(list(a.final_posture("tip").values()))
    pb = np.array(list(b.final_posture("tip").values()))
    assert np.mean(np.abs(pa - pb)) > 2.0
    assert a.speed != b.speed and a.hand_length_mm != b.hand_length_mm
    t1, m1 = a.motion("tip", np.random.default_rng(1))
    t2, m2 = a.motion("tip", np.random.default_rng(2))
    assert len(t1) != len(t2) or not np.allclose(m1["index_pip"], m2["index_pip"])
    assert abs(m1["index_pip"][-1] - m2["index_pip"][-1]) < 20


def test_make_subjects_is_seeded_and_prefix_stable() -> None:
    five = make_subjects(5, seed=9)
    assert make_subjects(5, seed=9) == five
    assert make_subjects(2, seed=9) == five[:2]
    assert make_subjects(5, seed=10) != five
    t1, m1 = five[3].motion("power", np.random.default_rng(4))
    t2, m2 = make_subjects(5, seed=9)[3].motion("power", np.random.default_rng(4))
    assert np.array_equal(t1, t2)
    assert all(np.array_equal(m1[j], m2[j]) for j in JOINT_NAMES)


def test_sample_draws_from_the_generator() -> None:
    one = Subject.sample(np.random.default_rng(7), "x")
    two = Subject.sample(np.random.default_rng(7), "x")
    assert one == two and one.name == "x"


def test_average_subject_is_the_population_mean() -> None:
    avg = average_subject()
    assert avg.name == "avg"
    assert all(v == 0.0 for v in avg.open_offsets)
    couplings = np.array([s.dip_coupling for s in make_subjects(200, seed=2)])
    assert np.mean(couplings) == pytest.approx(np.mean(avg.dip_coupling), abs=0.02)


def test_hand_size_changes_wraps() -> None:
    small = Subject(name="small", hand_length_mm=165.0)
    large = Subject(name="large", hand_length_mm=205.0)
    assert (
        small.final_posture("cylindrical")["middle_pip"]
        > large.final_posture("cylindrical")["middle_pip"]
    )
    assert small.final_posture("tip") == large.final_posture("tip")


def test_unknown_pattern_and_bad_rate() -> None:
    subject = average_subject()
    with pytest.raises(UnknownPatternError, match="unknown pattern 'pointing'"):
        subject.motion("pointing", np.random.default_rng(0))
    with pytest.raises(GlovesimError):
        subject.motion("tip", np.random.default_rng(0), rate_hz=0)
    with pytest.raises(GlovesimError):
        make_subjects(0, seed=1)


def test_a_subject_is_drawn_from_its_own_seed():
    from glovesim.subjects import make_subject

    cohort = make_subjects(5, seed=7)
    assert [make_subject(k, 7) for k in range(1, 6)] == cohort
    assert make_subject(999_999, 7).name == "s999999"
    with pytest.raises(GlovesimError):
        make_subject(0, 7)
    with pytest.raises(GlovesimError):
        make_subject(1, -1)
