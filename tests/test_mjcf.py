"""Every scene compiles and steps 1 s under random controls without a single MuJoCo warning."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.hand import HAND_XML, OBJECTS, SCENE_XML, ObjectPlacement, build_scene
from glovesim.sim.runner import euler_quat
from glovesim.sim.scenario import TIMESTEP_RANGE_S, Scenario, load_scenario

SCENARIO_FILES = sorted(SCENARIOS_DIR.glob("*.toml"))


def _random_steps(model: mujoco.MjModel, seconds: float = 1.0, seed: int = 0) -> mujoco.MjData:
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    low, high = model.actuator_ctrlrange.T
    steps = round(seconds / model.opt.timestep)
    hold = round(0.1 / model.opt.timestep)
    for _ in range(0, steps, hold):
        data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data, nstep=hold)
    return data


def _assert_clean(data: mujoco.MjData) -> None:
    counts = data.warning.number
    names = [mujoco.mjtWarning(i).name for i in range(len(counts)) if counts[i]]
    assert not names, f"MuJoCo warnings: {names}"
    assert np.all(np.isfinite(data.qpos))


def test_hand_xml_compiles_alone() -> None:
    model = mujoco.MjModel.from_xml_path(str(HAND_XML))
    assert model.nu == 20
    _assert_clean(_random_steps(model))


def test_scene_xml_steps_clean() -> None:
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    _assert_clean(_random_steps(model))


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_every_object_file_compiles_standalone(name: str) -> None:
    model = mujoco.MjModel.from_xml_path(str(OBJECTS[name]))
    assert model.body("object").id > 0
    assert model.site("object").id >= 0


def _scenario_scene(scenario: Scenario, *, raise_hand_m: float = 0.0) -> mujoco.MjModel:
    """The scene of a scenario with the hand at its offset, raised by raise_hand_m."""
    placement = ObjectPlacement(
        scenario.object.name,
        scenario.object.position,
        tuple(euler_quat(scenario.object.euler)),
        scenario.object.support,
    )
    hand_pos = np.asarray(scenario.object.position) + np.asarray(scenario.hand.offset)
    hand_pos[2] += raise_hand_m
    return build_scene(
        None, placement, hand_pos=hand_pos, hand_quat=euler_quat(scenario.hand.euler)
    )


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_every_scenario_scene_steps_clean(path) -> None:
    # Random flailing would hit the object; the hand is lifted clear so that the test checks
    # the model, not a collision the scenario never makes.
    model = _scenario_scene(load_scenario(path), raise_hand_m=0.15)
    _assert_clean(_random_steps(model, seed=len(path.stem)))


def test_random_controls_with_object_in_reach_stay_finite() -> None:
    # The hand flails at a can standing right beside it: contacts, no warnings.
    placement = ObjectPlacement("can", (0.45, 0.0, 0.781))
    model = build_scene(
        None, placement, hand_pos=(0.40, 0.07, 0.77), hand_quat=euler_quat((65, -90, 0))
    )
    data = _random_steps(model, seconds=1.0, seed=3)
    _assert_clean(data)


@pytest.mark.parametrize(
    "path",
    [*SCENARIO_FILES, *sorted((SCENARIOS_DIR / "paper").glob("*.toml"))],
    ids=lambda p: f"{p.parent.name}/{p.stem}",
)
def test_no_time_constant_depends_on_the_step(path) -> None:
    # MuJoCo raises a solref time constant below two steps to two steps: a contact or weld
    # stiffer than that at the longest step a scenario may take would be a different one at
    # the model's own 2 ms, and the two steps would simulate different physics
    # (docs/hand-model.md).
    model = _scenario_scene(load_scenario(path))
    least = 2.0 * TIMESTEP_RANGE_S[1]
    # Positive solref entries are time constants (negative ones: direct stiffness, damping).
    for label, solref in (("geom", model.geom_solref), ("equality", model.eq_solref)):
        constants = solref[:, 0][solref[:, 0] > 0]
        assert constants.size
        assert constants.min() >= least - 1e-12, f"{label} solref {constants.min()} < {least}"


def test_a_standing_can_rests_on_its_rim() -> None:
    # The table's top collides as a plane: a can standing on it touches it at several points
    # spread over its rim (against a box it got one point, and rocked where it stood).
    scenario = load_scenario(SCENARIOS_DIR / "power.toml")
    model = _scenario_scene(scenario, raise_hand_m=0.15)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    table, can = model.geom("table_top").id, model.body("object").id
    for _ in range(200):
        mujoco.mj_step(model, data)
    points = [
        data.contact[i].pos - data.xpos[can]
        for i in range(data.ncon)
        if table in (data.contact[i].geom1, data.contact[i].geom2)
    ]
    assert len(points) >= 3
    radial = [np.hypot(p[0], p[1]) for p in points]
    assert min(radial) > 0.02  # on the rim (26.5 mm), not near the axis
    base = np.array(points)[:, :2]
    # The points surround the can's axis: no half-plane through it holds them all.
    angles = np.sort(np.arctan2(base[:, 1], base[:, 0]))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi]))
    assert gaps.max() < np.pi
    tilt = np.degrees(np.arccos(np.clip(data.xmat[can].reshape(3, 3)[2, 2], -1.0, 1.0)))
    assert tilt < 0.05
