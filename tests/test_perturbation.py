"""Perturbations: the --perturb spec is parsed and validated, draws stay within it and are
reproducible, and a run applies them to the wrist and the object."""

from __future__ import annotations

import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.hand import OBJECT_BODY
from glovesim.sim.perturbation import (
    PERTURBATION_COLUMNS,
    Perturbation,
    PerturbationError,
    PerturbationSpec,
)
from glovesim.sim.runner import prepare_scenario, run_scenario
from glovesim.sim.scenario import load_scenario

FULL = "wrist_mm=5,wrist_deg=10,mass=0.5:2,friction=0.5:1"


def test_the_spec_parses_and_prints_back() -> None:
    spec = PerturbationSpec.parse(FULL)
    assert spec == PerturbationSpec(
        wrist_mm=5.0, wrist_deg=10.0, mass=(0.5, 2.0), friction=(0.5, 1.0)
    )
    assert PerturbationSpec.parse(spec.text()) == spec
    assert PerturbationSpec.parse("mass=1.5").mass == (1.5, 1.5)
    assert PerturbationSpec.parse(None).is_identity
    assert PerturbationSpec.parse("").text() == ""


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("wrist_cm=5", "wrist_cm"),
        ("wrist_mm=abc", "wrist_mm"),
        ("wrist_mm=-1", "wrist_mm"),
        ("wrist_deg=90", "wrist_deg"),
        ("mass=2:0.5", "mass"),
        ("mass=0.5:1:2", "mass"),
        ("friction=nan", "friction"),
        ("friction", "friction"),
        ("mass=1,mass=2", "mass"),
        ("wrist_shape=sphere", "wrist_shape"),
    ],
)
def test_a_malformed_spec_names_its_key(text: str, key: str) -> None:
    with pytest.raises(PerturbationError, match=key):
        PerturbationSpec.parse(text)


def test_draws_stay_within_the_spec_and_repeat_with_the_seed() -> None:
    spec = PerturbationSpec.parse(FULL)
    draws = [spec.draw(np.random.default_rng(seed)) for seed in range(200)]
    offsets = np.array([d.wrist_offset_mm for d in draws])
    rotations = np.array([d.wrist_rotation_deg for d in draws])
    masses = np.array([d.mass_scale for d in draws])
    frictions = np.array([d.friction_scale for d in draws])
    assert np.abs(offsets).max() <= 5.0 and np.abs(offsets).max() > 4.5
    assert np.abs(rotations).max() <= 10.0 and np.abs(rotations).max() > 9.0
    assert masses.min() >= 0.5 and masses.max() <= 2.0 and np.ptp(masses) > 1.2
    assert frictions.min() >= 0.5 and frictions.max() <= 1.0
    assert spec.draw(np.random.default_rng(7)) == spec.draw(np.random.default_rng(7))
    # A key left out does not shift the other keys' draws.
    only_mass = PerturbationSpec.parse("mass=0.5:2").draw(np.random.default_rng(7))
    assert only_mass.mass_scale == spec.draw(np.random.default_rng(7)).mass_scale
    assert only_mass.wrist_offset_mm == (0.0, 0.0, 0.0)
    assert list(draws[0].columns()) == list(PERTURBATION_COLUMNS)


def test_a_ball_bounds_the_wrist_error_in_length_and_angle() -> None:
    import mujoco

    ball = PerturbationSpec.parse(FULL + ",wrist_shape=ball")
    assert ball.wrist_shape == "ball" and PerturbationSpec.parse(ball.text()) == ball
    box = PerturbationSpec.parse(FULL)
    draws = [ball.draw(np.random.default_rng(seed)) for seed in range(300)]
    lengths = np.array([np.linalg.norm(d.wrist_offset_mm) for d in draws])
    angles = []
    for d in draws:
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.radians(d.wrist_rotation_deg), "XYZ")
        angles.append(2.0 * np.degrees(np.arccos(min(1.0, abs(quat[0])))))
    # Within the ball (up to the 4-decimal rounding), and filling it: a box's corners reach
    # sqrt(3) times as far.
    assert lengths.max() <= 5.0 + 1e-3 and lengths.max() > 4.7
    assert max(angles) <= 10.0 + 1e-2 and max(angles) > 9.5
    # The uniform ball: half its volume lies beyond 0.79 of its radius.
    assert 0.7 < np.median(lengths) / 5.0 < 0.88
    assert ball.draw(np.random.default_rng(7)) == ball.draw(np.random.default_rng(7))
    # The object's draws are the box's.
    same = ball.draw(np.random.default_rng(7)), box.draw(np.random.default_rng(7))
    assert same[0].mass_scale == same[1].mass_scale
    assert same[0].friction_scale == same[1].friction_scale


def test_a_perturbation_moves_the_wrist_and_changes_the_object() -> None:
    scenario = load_scenario(SCENARIOS_DIR / "power.toml")
    plain = prepare_scenario(scenario)
    perturbation = Perturbation(
        wrist_offset_mm=(3.0, -2.0, 1.0),
        wrist_rotation_deg=(0.0, 0.0, 90.0),
        mass_scale=2.0,
        friction_scale=0.5,
    )
    moved = prepare_scenario(scenario, perturbation=perturbation)
    assert np.allclose(moved.hand_pos - plain.hand_pos, [0.003, -0.002, 0.001])
    # 90 degrees about the world z axis, applied after the approach orientation.
    turn = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    expected = np.zeros(4)
    import mujoco

    mujoco.mju_mulQuat(expected, turn, plain.hand_quat)
    assert np.allclose(moved.hand_quat, expected)
    body = plain.model.body(OBJECT_BODY).id
    assert moved.model.body_mass[body] == pytest.approx(2.0 * plain.model.body_mass[body])
    assert np.allclose(moved.model.body_inertia[body], 2.0 * plain.model.body_inertia[body])
    geoms = plain.model.geom_bodyid == body
    assert np.allclose(moved.model.geom_friction[geoms], 0.5 * plain.model.geom_friction[geoms])
    hand = ~geoms
    assert np.array_equal(moved.model.geom_friction[hand], plain.model.geom_friction[hand])
    # The run uses it (and a setup prepared otherwise is refused).
    assert run_scenario(scenario, log_fps=None, setup=moved).model.body_mass[body] == pytest.approx(
        2.0 * plain.model.body_mass[body]
    )
    with pytest.raises(ValueError, match="another perturbation"):
        run_scenario(scenario, setup=plain, perturbation=perturbation)


def test_an_invalid_perturbation_is_refused() -> None:
    with pytest.raises(PerturbationError, match="mass_scale"):
        Perturbation(mass_scale=0.0)
    with pytest.raises(PerturbationError, match="finite"):
        Perturbation(wrist_offset_mm=(float("nan"), 0.0, 0.0))
